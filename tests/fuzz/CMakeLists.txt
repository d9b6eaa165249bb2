# The fuzz targets: each parser and the fit on arbitrary bytes. Seed corpora are in
# corpus/<target>/.
#  - CML_BUILD_FUZZERS (clang, scripts/run_fuzzers.sh): the libFuzzer executables.
#  - Otherwise (added by the tests): <target>_replay, the same entry point run once on each
#    seed (replay_main.cc), as the ctest test fuzz_replay.<target>.
find_package(nlohmann_json 3.10 REQUIRED)
foreach(target csv_fuzzer model_json_fuzzer spec_fuzzer fit_fuzzer basis_fuzzer)
  if(CML_BUILD_FUZZERS)
    set(exe ${target})
    add_executable(${exe} ${target}.cc)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    set(exe ${target}_replay)
    add_executable(${exe} ${target}.cc replay_main.cc)
    add_test(NAME fuzz_replay.${target} COMMAND ${exe} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
  endif()
  target_link_libraries(${exe} PRIVATE cml::cml cml::io)
  if(CML_BUILD_FUZZERS)
    cml_set_options(${exe})
  else()
    cml_set_test_options(${exe})  # tests/CMakeLists.txt: CML_TEST_OPTIMIZATION
  endif()
endforeach()
