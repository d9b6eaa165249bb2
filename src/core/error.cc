#include "cml/error.h"

namespace cml {

std::string Where(const std::string& file, long line, long column) {
  std::string s = file;
  if (line > 0) s += ":" + std::to_string(line);
  if (line > 0 && column > 0) s += ":" + std::to_string(column);
  return s;
}

}  // namespace cml
