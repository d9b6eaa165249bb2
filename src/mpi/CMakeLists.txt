# cml-mpi: cml fit on MPI (Open MPI: Debian's libopenmpi-dev), built only when MPI is found.
# A program of its own, so that cml and the libraries do not link MPI.
find_package(MPI COMPONENTS CXX)
if(NOT MPI_CXX_FOUND)
  message(STATUS "cml: MPI not found: cml-mpi is not built (scripts/install-deps.sh build installs it)")
  return()
endif()
find_package(CLI11 2.1 REQUIRED)
add_executable(cml_mpi
  mpi_main.cc
  ${PROJECT_SOURCE_DIR}/src/cli/fit_command.cc
)
target_include_directories(cml_mpi PRIVATE ${PROJECT_SOURCE_DIR}/src/cli)
target_link_libraries(cml_mpi PRIVATE cml::cml cml::io CLI11::CLI11 MPI::MPI_CXX)
set_target_properties(cml_mpi PROPERTIES OUTPUT_NAME cml-mpi RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
cml_set_options(cml_mpi)
install(TARGETS cml_mpi RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
