// Reading logs: CSV files with a header of column names, one row per control step.
// The reader streams (one pass, a bounded buffer: memory does not grow with the rows),
// parses the chosen columns strictly as finite decimal numbers, and reports every problem
// as "file:line:column: what" with the column's name.
//
// Accepted: a UTF-8 byte-order mark, LF or CRLF line ends, blank lines (skipped), spaces
// around fields, a last line without a line end. Not accepted: quoted fields, NaN or Inf,
// empty fields, trailing characters after a number, NUL bytes, lines over 1 MiB.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace cml::io {

// Longest accepted line (bytes); longer lines are an error, never an allocation.
inline constexpr std::size_t kMaxCsvLineBytes = std::size_t{1} << 20;
// Longest accepted numeric field (bytes): far beyond any printed double.
inline constexpr std::size_t kMaxNumberBytes = 256;

class CsvReader {
 public:
  // Opens path and reads the header. Throws cml::Error: missing or unreadable file, empty
  // file, duplicate or empty column names, binary data.
  explicit CsvReader(std::string path);
  ~CsvReader();
  CsvReader(const CsvReader&) = delete;
  CsvReader& operator=(const CsvReader&) = delete;

  const std::string& path() const { return path_; }
  const std::vector<std::string>& columns() const { return columns_; }
  // Index of a column by name, or -1.
  int FindColumn(std::string_view name) const;
  // Index of a column by name; throws cml::Error listing the available columns.
  int RequireColumn(std::string_view name) const;

  // The columns ReadRow() parses, in the order it returns them (others are only counted).
  void Select(std::vector<int> columns);
  int num_selected() const { return static_cast<int>(selected_.size()); }

  // Reads the next data row into values (num_selected()). False at the end of the file.
  // Throws cml::Error on ragged rows, non-numeric, empty or non-finite fields.
  bool ReadRow(double* values);

  long line() const { return line_; }  // line number of the row last read (1-based)
  long rows() const { return rows_; }  // data rows read so far
  std::uint64_t bytes_read() const { return bytes_consumed_; }
  std::uint64_t file_size() const { return file_size_; }

 private:
  // Next line without its line end into line; false at end of file.
  bool NextLine(std::string_view& line);
  [[noreturn]] void Fail(long column, const std::string& what) const;
  double ParseNumber(std::string_view field, long column, int index) const;

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t file_size_ = 0;
  std::uint64_t bytes_consumed_ = 0;
  std::vector<char> buffer_;
  std::size_t begin_ = 0, end_ = 0;
  bool at_eof_ = false;
  long line_ = 0;
  long rows_ = 0;
  std::vector<std::string> columns_;
  std::vector<int> selected_;
  std::vector<int> slot_of_column_;  // per column: position in selected_, or -1
};

}  // namespace cml::io
