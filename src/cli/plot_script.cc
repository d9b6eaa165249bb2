// Runs a plotting script in a child process (plot_script.h).
#include "plot_script.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

namespace cml::cli {

bool IsFile(const std::string& path) {
  std::error_code no;  // a path that cannot be looked at is not a file here
  return std::filesystem::is_regular_file(path, no);
}

std::string FindScript(const std::string& name) {
  std::vector<char> self(4096, '\0');
  const ssize_t n = ::readlink("/proc/self/exe", self.data(), self.size() - 1);
  if (n > 0) {
    std::string bin(self.data(), static_cast<std::size_t>(n));
    bin = bin.substr(0, bin.rfind('/'));
    std::string installed = bin + "/" CML_DATA_FROM_PROGRAM "/" + name;
    if (IsFile(installed)) return installed;
  }
  const std::string source = std::string(CML_SCRIPTS_DIR) + "/" + name;
  return IsFile(source) ? source : "";
}

std::string RunPlotScript(const std::string& python, const std::string& script_name,
                          const std::string& folder) {
  const std::string script = FindScript(script_name);
  if (script.empty()) {
    return script_name + " not found (neither installed nor in the source tree)";
  }
  if (::access(python.c_str(), X_OK) != 0) return python + " not found";
  const pid_t pid = ::fork();
  if (pid < 0) return "cannot start " + python;
  if (pid == 0) {
    const char* argv[] = {python.c_str(), script.c_str(), folder.c_str(), nullptr};
    ::execv(python.c_str(), const_cast<char* const*>(argv));
    std::_Exit(127);
  }
  int status = 0;
  if (::waitpid(pid, &status, 0) < 0) return "lost the plotting process";
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
  if (WIFEXITED(status) && WEXITSTATUS(status) == 3) {
    return "matplotlib is not available to " + python;
  }
  return script + " failed (see its message above)";
}

}  // namespace cml::cli
