# cml::cml, the learning and control core. Depends on Eigen, and optionally on a BLAS and
# LAPACK for large fits (src/core/dense.h).
add_library(cml
  basis.cc
  basis_growth.cc
  error.cc
  dense.cc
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
  exploration.cc
)
add_library(cml::cml ALIAS cml)
target_include_directories(cml PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# The online learner's worker thread (online_learner.h): std::thread.
find_package(Threads REQUIRED)
target_link_libraries(cml PUBLIC Eigen3::Eigen Threads::Threads)
# Large Gram matrices (rank-k updates) and least-squares fits in an optimized BLAS and LAPACK:
# OpenBLAS when there is one (Debian: libopenblas-dev), else whatever BLAS is found.
set(CML_HAVE_BLAS OFF)
if(CML_USE_BLAS)
  set(BLA_VENDOR OpenBLAS)
  find_package(BLAS QUIET)
  find_package(LAPACK QUIET)
  if(NOT (BLAS_FOUND AND LAPACK_FOUND))
    unset(BLA_VENDOR)
    find_package(BLAS)
    find_package(LAPACK)
  endif()
  if(BLAS_FOUND AND LAPACK_FOUND)
    set(CML_HAVE_BLAS ON)
    target_link_libraries(cml PRIVATE BLAS::BLAS LAPACK::LAPACK)
    target_compile_definitions(cml PRIVATE CML_HAVE_BLAS)
    message(STATUS "cml: large fits use BLAS ${BLAS_LIBRARIES}")
  else()
    message(STATUS "cml: no BLAS and LAPACK found; large fits use Eigen (CML_USE_BLAS)")
  endif()
endif()
set(CML_HAVE_BLAS ${CML_HAVE_BLAS} PARENT_SCOPE)
set_target_properties(cml PROPERTIES EXPORT_NAME cml OUTPUT_NAME cml)
cml_set_options(cml)
