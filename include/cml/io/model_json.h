// Model files: a ForwardModel as JSON (format "cml-forward-model", version 1; the fields
// are listed in docs/file-formats.md). Numbers are written in the shortest form that reads
// back to the same double, so a saved and loaded model predicts bit for bit the same.
// Loading validates everything: format and version, the presence and type of every field
// (errors name the JSON path, e.g. "outputs[3].coefficients"), sizes, finiteness, and the
// basis exponents against the basis rebuilt from the inputs and the degree.
#pragma once

#include <string>
#include <string_view>

#include "cml/forward_model.h"

namespace cml::io {

inline constexpr const char* kModelFormat = "cml-forward-model";
inline constexpr int kModelVersion = 1;

// The model as JSON text (indented, ends with a newline).
std::string ModelToJson(const ForwardModel& model);
// Parses and validates model JSON; source names the text in error messages (a file name).
// Throws cml::Error.
ForwardModel ModelFromJson(std::string_view text, const std::string& source);

// Writes the model to path atomically; an earlier file is replaced only on success.
void SaveModel(const ForwardModel& model, const std::string& path);
// Reads and validates a model file. Throws cml::Error naming the file and the field.
ForwardModel LoadModel(const std::string& path);

// Reads a whole file (for small files such as models). Throws cml::Error.
std::string ReadTextFile(const std::string& path);

}  // namespace cml::io
