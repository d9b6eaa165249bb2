# cml::sim: MuJoCo plants (plant files: states, actions, an inner-loop LQR, failures, knobs), their
# exploration and episodes, the paper's ramp experiment on the built-in uBot plant and, where EGL
# is found, offscreen video. The core library does not depend on it.
find_package(mujoco REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# The paper's robot (MJCF and plant file) is compiled into the library so that it works from
# any folder.
set(CML_UBOT5_MJCF ${PROJECT_SOURCE_DIR}/models/ubot5.xml)
set(CML_UBOT5_PLANT_FILE ${PROJECT_SOURCE_DIR}/plants/ubot5.json)
file(READ ${CML_UBOT5_MJCF} CML_UBOT5_XML)
file(READ ${CML_UBOT5_PLANT_FILE} CML_UBOT5_PLANT)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CML_UBOT5_MJCF} ${CML_UBOT5_PLANT_FILE})
configure_file(builtin_model.cc.in ${CMAKE_CURRENT_BINARY_DIR}/builtin_model.cc @ONLY)

add_library(cml_sim
  lqr.cc
  oracle.cc
  mujoco_errors.cc
  ramp.cc
  compare.cc
  contexts.cc
  plant.cc
  plant_file.cc
  plant_exploration.cc
  exploration_strategy.cc
  plant_tools.cc
  paper_plant.cc
  runner.cc
  study.cc
  task_json.cc
  ${CMAKE_CURRENT_BINARY_DIR}/builtin_model.cc
)
add_library(cml::sim ALIAS cml_sim)
# The plant file reader uses cml::io's internal JSON field reader (src/io/json_reader.h);
# cml::io does not depend on cml::sim.
target_include_directories(cml_sim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src/io)
target_link_libraries(cml_sim PUBLIC cml::cml PRIVATE cml::io mujoco::mujoco nlohmann_json::nlohmann_json)
set_target_properties(cml_sim PROPERTIES EXPORT_NAME sim)
cml_set_options(cml_sim)

# Offscreen rendering through EGL (headless Mesa): only where EGL is found.
option(CML_SIM_VIDEO "Build offscreen video and snapshots for cml::sim (needs EGL)" ON)
find_path(CML_EGL_INCLUDE_DIR EGL/egl.h)
find_library(CML_EGL_LIBRARY EGL)
if(CML_SIM_VIDEO AND CML_EGL_INCLUDE_DIR AND CML_EGL_LIBRARY)
  target_sources(cml_sim PRIVATE render.cc)
  target_include_directories(cml_sim PRIVATE ${CML_EGL_INCLUDE_DIR})
  target_link_libraries(cml_sim PRIVATE ${CML_EGL_LIBRARY})
  target_compile_definitions(cml_sim PUBLIC CML_SIM_HAVE_VIDEO)
  message(STATUS "cml::sim: offscreen video through EGL (${CML_EGL_LIBRARY})")
else()
  target_sources(cml_sim PRIVATE render_unavailable.cc)
  message(STATUS "cml::sim: no EGL, video and snapshots disabled")
endif()
