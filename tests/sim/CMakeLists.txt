# tests for src/sim (cml::sim): the Riccati solver, the robot, exploration runs.
cml_add_test(sim_lqr_test SOURCES lqr_test.cc LIBS cml::sim)
cml_add_test(sim_robot_test SOURCES robot_test.cc LIBS cml::sim)
cml_add_test(sim_exploration_test SOURCES exploration_test.cc LIBS cml::sim cml::io)
cml_add_test(sim_fault_test SOURCES fault_test.cc LIBS cml::sim cml::cml)
cml_add_test(sim_ramp_test SOURCES ramp_test.cc LIBS cml::sim)
find_package(mujoco REQUIRED)
cml_add_test(sim_mujoco_errors_test SOURCES mujoco_errors_test.cc LIBS cml::sim mujoco::mujoco)
target_include_directories(sim_mujoco_errors_test PRIVATE ${PROJECT_SOURCE_DIR}/src/sim)
