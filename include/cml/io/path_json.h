// Path files (`cml path`): the whole LARS-lasso path of one output as JSON, format
// "cml-lasso-path", version 1: target, features, set_aside, termination, knots (alpha,
// active in entry order, coefficients and intercept in original units, rss, df) and events
// ({"knot", "add" or "drop": feature index, "feature": its name}). See docs/file-formats.md.
#pragma once

#include <string>
#include <vector>

#include "cml/fit.h"

namespace cml::io {

inline constexpr const char* kPathFormat = "cml-lasso-path";
inline constexpr int kPathVersion = 1;

// The path as JSON text.
std::string PathToJson(const OutputPath& path);
// Writes it to file atomically. Throws cml::Error.
void SavePath(const OutputPath& path, const std::string& file);

}  // namespace cml::io
