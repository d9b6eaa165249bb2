#include "cml/error.h"

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace cml {

namespace {

// Length of the UTF-8 sequence at text[i] that encodes a printable character (not a C0
// or C1 control, not overlong, not a surrogate, at most U+10FFFF), or 0.
std::size_t PrintableSequence(std::string_view text, std::size_t i) {
  const auto byte = [&](std::size_t k) {
    return i + k < text.size() ? static_cast<unsigned char>(text[i + k]) : 0u;
  };
  const auto continuation = [&](std::size_t k, unsigned low = 0x80, unsigned high = 0xbf) {
    return byte(k) >= low && byte(k) <= high;
  };
  const unsigned c = byte(0);
  if (c >= 0x20 && c < 0x7f) return 1;
  if (c >= 0xc2 && c <= 0xdf) return continuation(1, c == 0xc2 ? 0xa0 : 0x80) ? 2 : 0;
  if (c >= 0xe0 && c <= 0xef) {
    const unsigned low = c == 0xe0 ? 0xa0 : 0x80, high = c == 0xed ? 0x9f : 0xbf;
    return continuation(1, low, high) && continuation(2) ? 3 : 0;
  }
  if (c >= 0xf0 && c <= 0xf4) {
    const unsigned low = c == 0xf0 ? 0x90 : 0x80, high = c == 0xf4 ? 0x8f : 0xbf;
    return continuation(1, low, high) && continuation(2) && continuation(3) ? 4 : 0;
  }
  return 0;
}

}  // namespace

std::string Printable(std::string_view text, std::size_t max_chars) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  std::size_t chars = 0;
  for (std::size_t i = 0; i < text.size(); ++chars) {
    if (max_chars > 0 && chars == max_chars) return out + "...";
    const std::size_t length = PrintableSequence(text, i);
    if (length > 0) {
      out.append(text.substr(i, length));
      i += length;
    } else {
      const auto c = static_cast<unsigned char>(text[i++]);
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

std::string Quoted(std::string_view text) { return "'" + Printable(text) + "'"; }

std::string JoinNames(const std::vector<std::string>& names) {
  if (names.empty()) return "none";
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + Printable(name);
  return out;
}

std::string ByteSize(std::uint64_t bytes) {
  if (bytes < 1000) return std::to_string(bytes) + " bytes";
  const char* const units[] = {"kB", "MB", "GB", "TB", "PB"};
  double size = static_cast<double>(bytes) / 1000.0;
  int unit = 0;
  while (size >= 1000.0 && unit + 1 < 5) {
    size /= 1000.0;
    ++unit;
  }
  char text[32];
  std::snprintf(text, sizeof text, "%.1f %s", size, units[unit]);
  return text;
}

std::string Where(const std::string& file, long line, long column) {
  std::string s = Printable(file, 0);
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
