# cml::io, files: CSV logs, model and path JSON, atomic writes.
find_package(nlohmann_json 3.10 REQUIRED)
add_library(cml_io
  atomic_file.cc
  csv_log.cc
  json_reader.cc
  transitions.cc
  model_json.cc
  path_json.cc
  statistics_file.cc
)
add_library(cml::io ALIAS cml_io)
target_link_libraries(cml_io PUBLIC cml::cml PRIVATE nlohmann_json::nlohmann_json)
set_target_properties(cml_io PROPERTIES EXPORT_NAME io)
cml_set_options(cml_io)
# json_reader.h, the JSON field reader that model files and plant files (cml::sim) share, is
# internal: it exposes nlohmann-json, which no installed header does, so it stays in src/io
# and is not installed; cml::sim adds this folder to its private include path.
