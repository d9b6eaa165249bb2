# The Python module `cml`: the compiled extension _cml (pybind11) over cml::cml and cml::io,
# and the pure-Python estimator layer, assembled as the package ${PROJECT_BINARY_DIR}/python/cml
# (import it with PYTHONPATH=<build>/python). Built for Debian's /usr/bin/python3, not
# whatever python3 comes first on PATH.
set(CML_PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is built for")
set(Python_EXECUTABLE ${CML_PYTHON_EXECUTABLE})
set(PYTHON_EXECUTABLE ${CML_PYTHON_EXECUTABLE})
find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

set(CML_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/cml)
set(CML_PYTHON_SOURCES
  cml/__init__.py
  cml/_estimator.py
  cml/_fit.py
  cml/_paths.py
  cml/_control.py
  cml/_online.py
  cml/_lasso_lars_ic.py
  cml/sim.py
)

pybind11_add_module(cml_python MODULE NO_EXTRAS
  src/module.cc
  src/bind_model.cc
  src/bind_lwpr.cc
  src/bind_lasso_lars_ic.cc
  src/bind_control.cc
  src/bind_online.cc
  src/bind_statistics.cc
)
target_link_libraries(cml_python PRIVATE cml::cml cml::io)
# The simulated robot as cml.sim when cml::sim is built.
if(TARGET cml_sim)
  target_sources(cml_python PRIVATE src/bind_sim.cc)
  target_compile_definitions(cml_python PRIVATE CML_PYTHON_WITH_SIM)
  target_link_libraries(cml_python PRIVATE cml::sim)
endif()
set_target_properties(cml_python PROPERTIES
  OUTPUT_NAME _cml
  LIBRARY_OUTPUT_DIRECTORY ${CML_PYTHON_PACKAGE_DIR})
cml_set_options(cml_python)

# The pure-Python files next to the extension (copied again whenever they change).
foreach(source ${CML_PYTHON_SOURCES})
  configure_file(${source} ${PROJECT_BINARY_DIR}/python/${source} COPYONLY)
endforeach()

# Installed into the interpreter's site folder under the prefix, e.g.
# /usr/local/lib/python3.11/dist-packages (on Debian's sys.path for /usr/bin/python3).
set(CML_PYTHON_INSTALL_DIR
  "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages"
  CACHE STRING "Where `cmake --install` puts the cml package, relative to the prefix")
install(TARGETS cml_python LIBRARY DESTINATION ${CML_PYTHON_INSTALL_DIR}/cml)
install(FILES ${CML_PYTHON_SOURCES} DESTINATION ${CML_PYTHON_INSTALL_DIR}/cml)

# pytest over the built package; round trips with the command line when it is built.
if(CML_BUILD_TESTS)
  set(cml_python_test_env "PYTHONPATH=${PROJECT_BINARY_DIR}/python" "CML_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  if(TARGET cml_cli)
    list(APPEND cml_python_test_env "CML_BINARY=$<TARGET_FILE:cml_cli>")
  endif()
  add_test(NAME python_tests
    COMMAND ${CML_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES ENVIRONMENT "${cml_python_test_env}")
endif()
