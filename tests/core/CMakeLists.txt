# tests for src/core
cml_add_test(error_test SOURCES error_test.cc LIBS cml::cml)
cml_add_test(basis_test SOURCES basis_test.cc LIBS cml::cml)
cml_add_test(basis_fit_test SOURCES basis_fit_test.cc LIBS cml::cml)
cml_add_test(basis_growth_test SOURCES basis_growth_test.cc LIBS cml::cml cml::io)
cml_add_test(statistics_test SOURCES statistics_test.cc LIBS cml::cml)
cml_add_test(feature_model_test SOURCES feature_model_test.cc LIBS cml::cml)
cml_add_test(lwpr_test SOURCES lwpr_test.cc LIBS cml::cml)
cml_add_test(fit_test SOURCES fit_test.cc LIBS cml::cml)
cml_add_test(objective_test SOURCES objective_test.cc LIBS cml::cml)
cml_add_test(controller_test SOURCES controller_test.cc LIBS cml::cml)
cml_add_test(task_priority_test SOURCES task_priority_test.cc LIBS cml::cml)
cml_add_test(feature_model_sparse_test SOURCES feature_model_sparse_test.cc LIBS cml::cml)
cml_add_test(comparison_test SOURCES comparison_test.cc LIBS cml::cml)
# Weighted and forgetting statistics, the online learner on one thread; its threads (the
# tsan preset's tests).
cml_add_test(online_test SOURCES online_test.cc LIBS cml::cml)
cml_add_test(online_thread_test SOURCES online_thread_test.cc LIBS cml::cml)
# The exploration's safety filter and predictive variance on planted models.
cml_add_test(exploration_test SOURCES exploration_test.cc LIBS cml::cml)
# LARS-lasso path, information criteria, parity with scikit-learn's reference files, and
# exact-arithmetic paths of wide designs.
cml_add_test(lars_test SOURCES lars_test.cc LIBS cml::cml)
cml_add_test(criterion_test SOURCES criterion_test.cc LIBS cml::cml)
find_package(nlohmann_json 3.10 REQUIRED)
cml_add_test(sklearn_parity_test SOURCES sklearn_parity_test.cc
  LIBS cml::cml nlohmann_json::nlohmann_json)
cml_add_test(ridge_test SOURCES ridge_test.cc LIBS cml::cml nlohmann_json::nlohmann_json)
# The paths' stopping rule keeps the chosen knot (parity data, wide designs, fits; threads).
cml_add_test(path_stop_test SOURCES path_stop_test.cc
  LIBS cml::cml nlohmann_json::nlohmann_json)
cml_add_test(lars_exact_test SOURCES lars_exact_test.cc
  LIBS cml::cml nlohmann_json::nlohmann_json)
# Numerical edge cases of the fit and regression tests for fuzz findings (docs/hardening.md).
cml_add_test(edge_cases_test SOURCES edge_cases_test.cc LIBS cml::cml cml::io)
