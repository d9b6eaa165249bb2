# The cml command-line tool: thin wrappers over the libraries.
find_package(CLI11 2.1 REQUIRED)
add_executable(cml_cli
  main.cc
  fit_command.cc
  path_command.cc
  inspect_command.cc
  predict_command.cc
)
target_link_libraries(cml_cli PRIVATE cml::cml cml::io CLI11::CLI11)
if(TARGET cml_sim)
  target_compile_definitions(cml_cli PRIVATE CML_WITH_SIM)
  target_link_libraries(cml_cli PRIVATE cml::sim)
  target_sources(cml_cli PRIVATE explore_command.cc)
endif()
set_target_properties(cml_cli PROPERTIES OUTPUT_NAME cml RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
cml_set_options(cml_cli)
