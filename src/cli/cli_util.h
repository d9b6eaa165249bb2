// Small helpers shared by the fit, path, inspect and predict commands.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace cml::cli {

// Seconds since start.
inline double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// "a, b, c", or "none".
inline std::string JoinOrNone(const std::vector<std::string>& names) {
  if (names.empty()) return "none";
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) out += (i ? ", " : "") + names[i];
  return out;
}

// Percentage of a file read, shown on stderr only when it is a terminal and the file is
// large enough for the wait to be noticeable; the line is erased when done.
class ReadProgress {
 public:
  ReadProgress(std::string label, bool enabled)
      : label_(std::move(label)), enabled_(enabled && ::isatty(STDERR_FILENO)) {}
  ~ReadProgress() { Finish(); }

  void Update(std::uint64_t bytes, std::uint64_t total) {
    constexpr std::uint64_t kMinBytes = 8u << 20;
    if (!enabled_ || total < kMinBytes) return;
    const int percent = static_cast<int>(100.0 * static_cast<double>(bytes) / static_cast<double>(total));
    if (percent == last_percent_) return;
    last_percent_ = percent;
    std::fprintf(stderr, "\rcml: reading %s: %3d%%", label_.c_str(), percent);
    std::fflush(stderr);
    shown_ = true;
  }

  void Finish() {
    if (!shown_) return;
    std::fprintf(stderr, "\r\033[K");
    std::fflush(stderr);
    shown_ = false;
  }

 private:
  std::string label_;
  bool enabled_;
  bool shown_ = false;
  int last_percent_ = -1;
};

}  // namespace cml::cli
