// Errors raised on bad input. The library never exits or prints: it throws cml::Error
// for input a caller can fix (a file, an argument, a field), with what is wrong and where.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace cml {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An input file that does not exist (Python raises FileNotFoundError for it).
class MissingFileError : public Error {
 public:
  using Error::Error;
};

// "file:line:column: what" (line and column 1-based; 0 leaves them out); the file name
// as Printable text, whole.
std::string Where(const std::string& file, long line = 0, long column = 0);

// Input text as it may appear in a message, whatever bytes it holds: valid UTF-8 is kept,
// control characters and bytes that are not UTF-8 become \xNN, and text longer than
// max_chars characters (0: no limit) is cut there and marked with "...".
inline constexpr std::size_t kQuotedChars = 60;
std::string Printable(std::string_view text, std::size_t max_chars = kQuotedChars);
// 'text' as Printable text.
std::string Quoted(std::string_view text);
// "a, b, c", each name as Printable text; "none" for no names.
std::string JoinNames(const std::vector<std::string>& names);

// A size in memory as a message gives it: "512 bytes", "3.2 MB", "67.6 GB" (powers of 1000).
std::string ByteSize(std::uint64_t bytes);

// Throws "<path>: cannot open: <reason for err>", a MissingFileError when err is ENOENT.
[[noreturn]] void ThrowCannotOpen(const std::string& path, int err);

}  // namespace cml
