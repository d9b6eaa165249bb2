# tests for src/cli: run the built cml binary and check exit codes, messages and files.
find_package(nlohmann_json 3.10 REQUIRED)
cml_add_test(cli_test SOURCES cli_test.cc LIBS nlohmann_json::nlohmann_json)
target_include_directories(cli_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/io)
target_compile_definitions(cli_test PRIVATE CML_BINARY="$<TARGET_FILE:cml_cli>")
add_dependencies(cli_test cml_cli)
cml_add_test(cli_fit_methods_test SOURCES fit_methods_test.cc LIBS nlohmann_json::nlohmann_json)
target_include_directories(cli_fit_methods_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/io)
target_compile_definitions(cli_fit_methods_test PRIVATE CML_BINARY="$<TARGET_FILE:cml_cli>")
add_dependencies(cli_fit_methods_test cml_cli)
if(TARGET cml_sim)
  cml_add_test(cli_reproduce_test SOURCES reproduce_test.cc LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(cli_reproduce_test PRIVATE CML_BINARY="$<TARGET_FILE:cml_cli>")
  add_dependencies(cli_reproduce_test cml_cli)
  cml_add_test(cli_plant_test SOURCES plant_cli_test.cc LIBS nlohmann_json::nlohmann_json)
  target_include_directories(cli_plant_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/io
                             ${PROJECT_SOURCE_DIR}/tests/sim)
  target_compile_definitions(cli_plant_test PRIVATE CML_BINARY="$<TARGET_FILE:cml_cli>")
  add_dependencies(cli_plant_test cml_cli)
  cml_add_test(cli_compare_test SOURCES compare_test.cc LIBS nlohmann_json::nlohmann_json)
  target_include_directories(cli_compare_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/io)
  target_compile_definitions(cli_compare_test PRIVATE CML_BINARY="$<TARGET_FILE:cml_cli>")
  add_dependencies(cli_compare_test cml_cli)
endif()
# The learning commands start without the simulator: cml needs neither MuJoCo nor OpenGL.
add_test(NAME cli_links_no_simulator
  COMMAND sh -c "! readelf -d \"$0\" | grep NEEDED | grep -qiE 'mujoco|egl|libgl|opengl'"
          $<TARGET_FILE:cml_cli>)
