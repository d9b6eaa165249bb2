// Errors raised on bad input. The library never exits or prints: it throws cml::Error
// for input a caller can fix (a file, an argument, a field), with what is wrong and where.
#pragma once

#include <stdexcept>
#include <string>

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

// "file:line:column: what" (line and column 1-based; 0 leaves them out).
std::string Where(const std::string& file, long line = 0, long column = 0);

// Throws "<path>: cannot open: <reason for err>", a MissingFileError when err is ENOENT.
[[noreturn]] void ThrowCannotOpen(const std::string& path, int err);

}  // namespace cml
