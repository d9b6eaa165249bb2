find_package(benchmark REQUIRED)

# cml_add_benchmark(name SOURCES ... LIBS ...)
function(cml_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark)
  cml_set_options(${name})
endfunction()

cml_add_benchmark(bench_fit SOURCES fit_bench.cc LIBS cml::cml)
cml_add_benchmark(bench_control SOURCES control_bench.cc LIBS cml::cml)
cml_add_benchmark(bench_basis SOURCES basis_bench.cc LIBS cml::cml)
# The online learner: one sample, one refit, the control tick with refits running.
cml_add_benchmark(bench_online SOURCES online_bench.cc LIBS cml::cml)

if(TARGET cml_sim)
  cml_add_benchmark(bench_sim SOURCES sim_bench.cc LIBS cml::sim)
  target_compile_definitions(bench_sim PRIVATE CML_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(bench_fit PRIVATE cml::sim)
  target_compile_definitions(bench_fit PRIVATE CML_WITH_SIM)
endif()

# LWPR: the validation table of docs/lwpr.md (a plain program) and the per-call timings.
add_executable(lwpr_cross lwpr_cross.cc)
target_link_libraries(lwpr_cross PRIVATE cml::cml)
cml_set_options(lwpr_cross)
cml_add_benchmark(bench_lwpr SOURCES lwpr_bench.cc LIBS cml::cml)

# The oracle on the whole-body plant (docs/control.md, "Oracle"): its cost per control step,
# and its finite-difference error against the step size (a plain program).
if(TARGET cml_sim)
  cml_add_benchmark(bench_oracle SOURCES oracle_bench.cc LIBS cml::sim)
  target_compile_definitions(bench_oracle PRIVATE CML_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_executable(oracle_fd oracle_fd.cc)
  target_link_libraries(oracle_fd PRIVATE cml::sim)
  target_compile_definitions(oracle_fd PRIVATE CML_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  cml_set_options(oracle_fd)
endif()

# Large fits (issue 19): 4185 features, 100000 rows; curves against rows and features.
cml_add_benchmark(bench_scale SOURCES scale_bench.cc LIBS cml::cml)
