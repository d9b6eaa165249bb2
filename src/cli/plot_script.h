// Figures through a Python script of scripts/ (matplotlib), for `cml reproduce` and
// `cml compare`: found installed in <prefix>/share/cml or in the source tree.
#pragma once

#include <string>

namespace cml::cli {

// Whether path is a regular file (false when it cannot be looked at).
bool IsFile(const std::string& path);

// Runs `python <script> folder` for the script of that name; returns "" on success, else why
// the figures were skipped (script or python missing, matplotlib missing: exit code 3, failure).
std::string RunPlotScript(const std::string& python, const std::string& script_name,
                          const std::string& folder);

}  // namespace cml::cli
