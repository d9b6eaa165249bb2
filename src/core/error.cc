#include "cml/error.h"

#include <cerrno>
#include <cstring>

namespace cml {

std::string Where(const std::string& file, long line, long column) {
  std::string s = file;
  if (line > 0) s += ":" + std::to_string(line);
  if (line > 0 && column > 0) s += ":" + std::to_string(column);
  return s;
}

void ThrowCannotOpen(const std::string& path, int err) {
  const std::string message = Where(path) + ": cannot open: " + std::strerror(err);
  if (err == ENOENT) throw MissingFileError(message);
  throw Error(message);
}

}  // namespace cml
