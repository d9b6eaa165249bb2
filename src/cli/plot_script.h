// Figures through a plotting script of scripts/ (matplotlib, run by an outside Python), shared
// by `cml reproduce` (plot_results.py) and `cml study` (plot_study.py).
#pragma once

#include <string>

namespace cml::cli {

bool IsFile(const std::string& path);

// The script: installed (<prefix>/share/cml, found from this program's folder), else in the
// source tree this binary was built from; "" when neither exists.
std::string FindScript(const std::string& name);

// Runs `python script folder`; returns "" on success, else why the figures were skipped.
std::string RunPlotScript(const std::string& python, const std::string& script_name,
                          const std::string& folder);

}  // namespace cml::cli
