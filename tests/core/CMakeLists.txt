# tests for src/core
cml_add_test(objective_test SOURCES objective_test.cc LIBS cml::cml)
cml_add_test(controller_test SOURCES controller_test.cc LIBS cml::cml)
