# libFuzzer targets (CML_BUILD_FUZZERS, clang): each parser and the fit on arbitrary bytes.
# Run them with scripts/run_fuzzers.sh; seed corpora are in corpus/<target>/.
find_package(nlohmann_json 3.10 REQUIRED)
foreach(target csv_fuzzer model_json_fuzzer spec_fuzzer fit_fuzzer)
  add_executable(${target} ${target}.cc)
  target_link_libraries(${target} PRIVATE cml::cml cml::io)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  cml_set_options(${target})
endforeach()
