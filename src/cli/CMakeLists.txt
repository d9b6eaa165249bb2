# The cml command-line tool: thin wrappers over the libraries. cml holds the learning
# commands and links neither MuJoCo nor OpenGL; the simulation commands are in cml-sim,
# which cml runs in its place (sim_commands.h).
find_package(CLI11 2.1 REQUIRED)
include(GNUInstallDirs)
add_executable(cml_cli
  main.cc
  run.cc
  fit_command.cc
  stats_command.cc
  path_command.cc
  inspect_command.cc
  predict_command.cc
)
target_link_libraries(cml_cli PRIVATE cml::cml cml::io CLI11::CLI11)
set_target_properties(cml_cli PROPERTIES OUTPUT_NAME cml RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
cml_set_options(cml_cli)
install(TARGETS cml_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(TARGET cml_sim)
  # cml-sim sits beside cml in the build tree and in <prefix>/libexec/cml when installed.
  set(sim_helper_dir ${CMAKE_INSTALL_LIBEXECDIR}/cml)
  file(RELATIVE_PATH sim_helper_from_cml ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}
       ${CMAKE_INSTALL_PREFIX}/${sim_helper_dir}/cml-sim)
  target_compile_definitions(cml_cli PRIVATE CML_WITH_SIM
                             CML_SIM_HELPER_INSTALLED="${sim_helper_from_cml}")

  # reproduce finds plot_results.py installed in <prefix>/share/cml or, in a build tree, in
  # the source folder compiled in here.
  find_package(nlohmann_json 3.10 REQUIRED)
  file(RELATIVE_PATH data_from_sim_helper ${CMAKE_INSTALL_PREFIX}/${sim_helper_dir}
       ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DATADIR}/cml)
  add_executable(cml_sim_cli
    sim_main.cc
    run.cc
    explore_command.cc
    run_command.cc
    plant_command.cc
    ramp_report.cc
    ramp_command.cc
    reproduce_command.cc
    plot_script.cc
    study_command.cc
    compare_command.cc
  )
  target_link_libraries(cml_sim_cli PRIVATE cml::cml cml::io cml::sim CLI11::CLI11
                        nlohmann_json::nlohmann_json)
  # study and compare write task runs with cml::sim's internal JSON of one (src/sim/task_json.h).
  target_include_directories(cml_sim_cli PRIVATE ${PROJECT_SOURCE_DIR}/src/sim)
  target_compile_definitions(cml_sim_cli PRIVATE CML_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scripts"
                             CML_STUDIES_DIR="${PROJECT_SOURCE_DIR}/studies"
                             CML_PLANTS_DIR="${PROJECT_SOURCE_DIR}/plants"
                             CML_DATA_FROM_PROGRAM="${data_from_sim_helper}")
  set_target_properties(cml_sim_cli PROPERTIES OUTPUT_NAME cml-sim
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
  cml_set_options(cml_sim_cli)
  # Building cml builds the program it runs.
  add_dependencies(cml_cli cml_sim_cli)
  install(TARGETS cml_sim_cli RUNTIME DESTINATION ${sim_helper_dir})
  install(FILES ${PROJECT_SOURCE_DIR}/scripts/plot_common.py ${PROJECT_SOURCE_DIR}/scripts/plot_results.py
                ${PROJECT_SOURCE_DIR}/scripts/plot_study.py ${PROJECT_SOURCE_DIR}/scripts/plot_contexts.py
                ${PROJECT_SOURCE_DIR}/scripts/plot_compare.py DESTINATION ${CMAKE_INSTALL_DATADIR}/cml)
endif()
