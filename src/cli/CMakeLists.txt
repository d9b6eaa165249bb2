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
  # cml ramp and cml reproduce; reproduce finds plot_results.py installed beside the binary
  # (../share/cml) or, in a build tree, in the source folder compiled in here.
  find_package(nlohmann_json 3.10 REQUIRED)
  target_sources(cml_cli PRIVATE ramp_report.cc ramp_command.cc reproduce_command.cc)
  target_link_libraries(cml_cli PRIVATE nlohmann_json::nlohmann_json)
  target_compile_definitions(cml_cli PRIVATE CML_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scripts")
  include(GNUInstallDirs)
  install(FILES ${PROJECT_SOURCE_DIR}/scripts/plot_results.py DESTINATION ${CMAKE_INSTALL_DATADIR}/cml)
endif()
set_target_properties(cml_cli PROPERTIES OUTPUT_NAME cml RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
cml_set_options(cml_cli)
