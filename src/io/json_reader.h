// The JSON field reader of the file formats (model files, src/io/model_json.cc; plant files,
// src/sim/plant_file.cc): typed reads of a parsed document that throw cml::Error naming the
// source and the JSON path of anything wrong ("plant.json: states[2].name: expected a
// string, got null"), and the line:column of a syntax error. Internal to the libraries and
// not installed: it exposes nlohmann-json, which no installed header does.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <exception>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace cml::io {

// Objects keep the file's key order, so that a message names the first wrong key in the file.
using Json = nlohmann::ordered_json;

// Whether String (and so Strings and Word) accepts "": plant files reject it (all their
// strings are names), model files accept it.
enum class EmptyStrings { kAllowed, kRejected };

// Reads fields of a parsed document, naming the JSON path of anything wrong. Paths are
// "a.b" for key b of a ("b" at the top level) and "a[3]" for an item of an array.
class JsonReader {
 public:
  // source names the document in messages (a file name); it must outlive the reader.
  explicit JsonReader(const std::string& source,
                      EmptyStrings empty_strings = EmptyStrings::kAllowed)
      : source_(source), empty_strings_(empty_strings) {}

  // Throws "<source>: <path>: <what>"; an empty path is "(top level)".
  [[noreturn]] void Fail(const std::string& path, const std::string& what) const;
  // Throws "<source>: <what>", for what concerns the whole document.
  [[noreturn]] void FailFile(const std::string& what) const;

  static std::string Child(const std::string& path, const std::string& key);
  static std::string Item(const std::string& path, std::size_t i);
  // "null", "a boolean", "an integer", "a number", "a string", "an array" or "an object".
  static const char* TypeName(const Json& j);
  // A number in a message, to 17 significant digits; a pair as "[a, b]".
  static std::string Text(double v);
  static std::string Text(double a, double b);

  // The field key of an object, null included; fails "expected an object" (no type named)
  // or "missing field".
  const Json& Field(const Json& object, const std::string& path, const char* key) const;
  // An object whose keys are all among the allowed ones (a typo is an error, not ignored).
  const Json& Object(const Json& j, const std::string& path,
                     std::initializer_list<const char*> allowed) const;
  // The field key of an object, or nullptr where it is absent or null.
  const Json* Optional(const Json& object, const char* key) const;
  // The field key of an object; "missing field" where it is absent or null.
  const Json& Required(const Json& object, const std::string& path, const char* key) const;

  // Values, each checked for its type: "expected X, got Y".
  // A finite number.
  double Number(const Json& j, const std::string& path) const;
  // A finite number > 0.
  double Positive(const Json& j, const std::string& path) const;
  // An integer >= min_value ("expected an integer >= min_value, got v").
  long Integer(const Json& j, const std::string& path, long min_value) const;
  // An integer in [min_value, max_value] ("expected an integer from min_value to max_value").
  long Integer(const Json& j, const std::string& path, long min_value, long max_value) const;
  bool Boolean(const Json& j, const std::string& path) const;
  // A string; a non-empty one under EmptyStrings::kRejected.
  std::string String(const Json& j, const std::string& path) const;
  // One of the given words.
  std::string Word(const Json& j, const std::string& path,
                   std::initializer_list<const char*> words) const;
  // An array, of expected_size entries unless that is -1.
  const Json& Array(const Json& j, const std::string& path, long expected_size = -1) const;
  std::vector<std::string> Strings(const Json& j, const std::string& path) const;
  // An array of finite numbers, of expected_size entries unless that is -1.
  Eigen::VectorXd Numbers(const Json& j, const std::string& path, long expected_size = -1) const;
  // A symmetric (to 1e-12, relative) matrix of rows arrays of cols numbers.
  Eigen::MatrixXd SymmetricMatrix(const Json& j, const std::string& path, long rows,
                                  long cols) const;
  // [min, max] with min < max.
  std::pair<double, double> Range(const Json& j, const std::string& path) const;

 private:
  const std::string& source_;
  EmptyStrings empty_strings_;
};

// Line and column (1-based) of a byte offset in text.
std::pair<long, long> LineColumn(std::string_view text, std::size_t offset);

// Why nlohmann-json rejected a text, for a message: what its error's what() says after
// "... column N: " (all of it where it names no column), as Printable text of at most
// 2 * kQuotedChars characters.
std::string JsonErrorReason(const std::exception& e);

// The JSON document in text; throws cml::Error "source:line:column: not valid JSON (reason)"
// for a syntax error.
Json ParseJsonText(std::string_view text, const std::string& source);

}  // namespace cml::io
