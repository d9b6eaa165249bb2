// Small helpers shared by the commands.
#pragma once

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "cml/error.h"

namespace cml::cli {

// Seconds since start.
inline double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// "1 row", "2 rows".
inline std::string Plural(long count, const std::string& noun) {
  return std::to_string(count) + " " + noun + (count == 1 ? "" : "s");
}

// printf to stdout, flushed at once, unless quiet: the progress lines of a long command.
inline auto ProgressPrinter(bool quiet) {
  return [quiet](const char* format, auto... args) {
    if (quiet) return;
    std::printf(format, args...);
    std::fflush(stdout);
  };
}

// For a comma-separated list option: trims the blanks around each item, so that
// --state "q1, q2" names the columns q1 and q2.
inline CLI::Validator TrimmedItems() {
  return CLI::Validator(
      [](std::string& item) {
        CLI::detail::trim(item);
        return std::string();
      },
      "", "trimmed");
}

// Library field names and the flags that set them, e.g. {"RampOptions.seconds", "--seconds"}.
using FlagNames = std::vector<std::pair<std::string, std::string>>;

// Runs a command and re-words a library error in the user's words: each field name of
// flags in the message becomes the name of its flag.
inline void RunInFlagNames(const FlagNames& flags, const std::function<void()>& run) {
  try {
    run();
  } catch (const Error& e) {
    std::string message = e.what();
    for (const auto& [field, flag] : flags) {
      for (std::size_t at = message.find(field); at != std::string::npos;
           at = message.find(field, at + flag.size())) {
        message.replace(at, field.size(), flag);
      }
    }
    throw Error(message);
  }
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
    const int percent =
        static_cast<int>(100.0 * static_cast<double>(bytes) / static_cast<double>(total));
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
