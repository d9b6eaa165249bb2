find_package(GTest REQUIRED)
include(GoogleTest)

# The tests' own code is compiled at CML_TEST_OPTIMIZATION (default -O1 in the optimized build
# types), given after the build type's flags so that it wins; the libraries and programs the
# tests run keep the build type's (Release: -O3). GoogleTest's macros and the tests' Eigen
# expressions are most of the build's compile time and no test measures speed: at -O1,
# online_test.cc, lars_test.cc and compare_test.cc compile in 12.0, 13.9 and 8.7 s of CPU
# against 19.2, 20.8 and 12.3 s at -O3 (docs/hardening.md, "CI"). Results compared bit for bit
# come from library code or the cml programs; without -ffast-math or -march, GCC gives the same
# IEEE results at any -O. Empty: the build type's flags.
if(CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo|MinSizeRel)$")
  set(cml_default_test_optimization -O1)
else()
  set(cml_default_test_optimization "")
endif()
set(CML_TEST_OPTIMIZATION "${cml_default_test_optimization}" CACHE STRING
    "Optimization flag for the tests' own code (e.g. -O1; empty: the build type's)")
function(cml_set_test_options target)
  cml_set_options(${target})
  if(CML_TEST_OPTIMIZATION)
    target_compile_options(${target} PRIVATE ${CML_TEST_OPTIMIZATION})
  endif()
endfunction()

# cml_add_test(name SOURCES a_test.cc ... LIBS lib ...): one GoogleTest executable.
function(cml_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} cml_test_support GTest::gtest_main)
  cml_set_test_options(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "CML_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data")
endfunction()

add_library(cml_test_support INTERFACE)
target_include_directories(cml_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(cml_test_support INTERFACE
  CML_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  CML_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(cml_test_support INTERFACE GTest::gtest cml::cml)

add_subdirectory(core)
add_subdirectory(io)
if(CML_BUILD_SIM)
  add_subdirectory(sim)
endif()
if(CML_BUILD_CLI)
  add_subdirectory(cli)
endif()
if(NOT CML_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# find_package(cml) from another project, against an installed copy of this build.
add_test(NAME install_consumer COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/run.sh ${PROJECT_BINARY_DIR})
