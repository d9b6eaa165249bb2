# cml::cml, the learning and control core. Depends on Eigen only.
add_library(cml
  basis.cc
  basis_growth.cc
  error.cc
  statistics.cc
  lars.cc
  criterion.cc
  fit.cc
  ridge.cc
  feature_model.cc
  lwpr.cc
  forward_model.cc
  objective.cc
  controller.cc
  task_priority.cc
  comparison.cc
  online_statistics.cc
  online_learner.cc
)
add_library(cml::cml ALIAS cml)
target_include_directories(cml PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# The online learner's worker thread (online_learner.h): std::thread.
find_package(Threads REQUIRED)
target_link_libraries(cml PUBLIC Eigen3::Eigen Threads::Threads)
set_target_properties(cml PROPERTIES EXPORT_NAME cml OUTPUT_NAME cml)
cml_set_options(cml)
