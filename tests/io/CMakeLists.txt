# tests for src/io
find_package(nlohmann_json 3.10 REQUIRED)
cml_add_test(atomic_file_test SOURCES atomic_file_test.cc LIBS cml::io)
cml_add_test(csv_log_test SOURCES csv_log_test.cc LIBS cml::io)
cml_add_test(transitions_test SOURCES transitions_test.cc LIBS cml::io)
cml_add_test(model_json_test SOURCES model_json_test.cc LIBS cml::io nlohmann_json::nlohmann_json)
cml_add_test(path_json_test SOURCES path_json_test.cc LIBS cml::io nlohmann_json::nlohmann_json)
cml_add_test(messages_test SOURCES messages_test.cc LIBS cml::io)
cml_add_test(model_conformance_test SOURCES model_conformance_test.cc LIBS cml::io)
# The internal JSON field reader (src/io/json_reader.h) that model and plant files share.
cml_add_test(json_reader_test SOURCES json_reader_test.cc LIBS cml::io nlohmann_json::nlohmann_json)
target_include_directories(json_reader_test PRIVATE ${PROJECT_SOURCE_DIR}/src/io)
cml_add_test(statistics_file_test SOURCES statistics_file_test.cc LIBS cml::io)
