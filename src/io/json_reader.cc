#include "json_reader.h"

#include <cmath>
#include <sstream>

#include "cml/error.h"

namespace cml::io {

void JsonReader::Fail(const std::string& path, const std::string& what) const {
  throw Error(Where(source_) + ": " + (path.empty() ? "(top level)" : path) + ": " + what);
}

void JsonReader::FailFile(const std::string& what) const {
  throw Error(Where(source_) + ": " + what);
}

std::string JsonReader::Child(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

std::string JsonReader::Item(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

const char* JsonReader::TypeName(const Json& j) {
  if (j.is_null()) return "null";
  if (j.is_boolean()) return "a boolean";
  if (j.is_number_integer()) return "an integer";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_array()) return "an array";
  return "an object";
}

std::string JsonReader::Text(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

std::string JsonReader::Text(double a, double b) { return "[" + Text(a) + ", " + Text(b) + "]"; }

const Json& JsonReader::Field(const Json& object, const std::string& path, const char* key) const {
  if (!object.is_object()) Fail(path, "expected an object");
  const auto it = object.find(key);
  if (it == object.end()) Fail(Child(path, key), "missing field");
  return *it;
}

const Json& JsonReader::Object(const Json& j, const std::string& path,
                               std::initializer_list<const char*> allowed) const {
  if (!j.is_object()) Fail(path, std::string("expected an object, got ") + TypeName(j));
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const char* key : allowed) known = known || it.key() == key;
    if (!known) {
      std::vector<std::string> names(allowed.begin(), allowed.end());
      Fail(Child(path, Printable(it.key())),
           "unknown field; the fields here are " + JoinNames(names));
    }
  }
  return j;
}

const Json* JsonReader::Optional(const Json& object, const char* key) const {
  const auto it = object.find(key);
  return it == object.end() || it->is_null() ? nullptr : &*it;
}

const Json& JsonReader::Required(const Json& object, const std::string& path,
                                 const char* key) const {
  const Json* j = Optional(object, key);
  if (!j) Fail(Child(path, key), "missing field");
  return *j;
}

double JsonReader::Number(const Json& j, const std::string& path) const {
  if (!j.is_number()) Fail(path, std::string("expected a number, got ") + TypeName(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) Fail(path, "expected a finite number");
  return v;
}

double JsonReader::Positive(const Json& j, const std::string& path) const {
  const double v = Number(j, path);
  if (!(v > 0.0)) Fail(path, "expected a number > 0, got " + Text(v));
  return v;
}

long JsonReader::Integer(const Json& j, const std::string& path, long min_value) const {
  if (!j.is_number_integer()) Fail(path, std::string("expected an integer, got ") + TypeName(j));
  const long v = j.get<long>();
  if (v < min_value) {
    Fail(path,
         "expected an integer >= " + std::to_string(min_value) + ", got " + std::to_string(v));
  }
  return v;
}

long JsonReader::Integer(const Json& j, const std::string& path, long min_value,
                         long max_value) const {
  if (!j.is_number_integer()) Fail(path, std::string("expected an integer, got ") + TypeName(j));
  const long v = j.get<long>();
  if (v < min_value || v > max_value) {
    Fail(path, "expected an integer from " + std::to_string(min_value) + " to " +
                   std::to_string(max_value) + ", got " + std::to_string(v));
  }
  return v;
}

bool JsonReader::Boolean(const Json& j, const std::string& path) const {
  if (!j.is_boolean()) Fail(path, std::string("expected true or false, got ") + TypeName(j));
  return j.get<bool>();
}

std::string JsonReader::String(const Json& j, const std::string& path) const {
  if (!j.is_string()) Fail(path, std::string("expected a string, got ") + TypeName(j));
  std::string s = j.get<std::string>();
  if (empty_strings_ == EmptyStrings::kRejected && s.empty()) {
    Fail(path, "expected a non-empty string");
  }
  return s;
}

std::string JsonReader::Word(const Json& j, const std::string& path,
                             std::initializer_list<const char*> words) const {
  std::string s = String(j, path);
  for (const char* w : words) {
    if (s == w) return s;
  }
  Fail(path, "expected one of " + JoinNames({words.begin(), words.end()}) + ", got " + Quoted(s));
}

const Json& JsonReader::Array(const Json& j, const std::string& path, long expected_size) const {
  if (!j.is_array()) Fail(path, std::string("expected an array, got ") + TypeName(j));
  if (expected_size >= 0 && static_cast<long>(j.size()) != expected_size) {
    Fail(path,
         "expected " + std::to_string(expected_size) + " entries, got " + std::to_string(j.size()));
  }
  return j;
}

std::vector<std::string> JsonReader::Strings(const Json& j, const std::string& path) const {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < Array(j, path).size(); ++i) {
    out.push_back(String(j[i], Item(path, i)));
  }
  return out;
}

Eigen::VectorXd JsonReader::Numbers(const Json& j, const std::string& path,
                                    long expected_size) const {
  Array(j, path, expected_size);
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    const auto at = static_cast<std::size_t>(i);
    v[i] = Number(j[at], Item(path, at));
  }
  return v;
}

Eigen::MatrixXd JsonReader::SymmetricMatrix(const Json& j, const std::string& path, long rows,
                                            long cols) const {
  Array(j, path, rows);
  Eigen::MatrixXd m(rows, cols);
  for (long r = 0; r < rows; ++r) {
    m.row(r) = Numbers(j[r], Item(path, r), cols).transpose();
  }
  if (!m.isApprox(m.transpose(), 1e-12)) Fail(path, "expected a symmetric matrix");
  return m;
}

std::pair<double, double> JsonReader::Range(const Json& j, const std::string& path) const {
  const Eigen::VectorXd v = Numbers(j, path, 2);
  if (!(v[0] < v[1])) Fail(path, "expected [min, max] with min < max, got " + Text(v[0], v[1]));
  return {v[0], v[1]};
}

std::pair<long, long> LineColumn(std::string_view text, std::size_t offset) {
  long line = 1, column = 1;
  for (std::size_t i = 0; i < offset && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return {line, column};
}

std::string JsonErrorReason(const std::exception& e) {
  const std::string what = e.what();
  const std::size_t reason = what.find(": ", what.find("column"));
  return Printable(reason == std::string::npos ? what : what.substr(reason + 2), 2 * kQuotedChars);
}

Json ParseJsonText(std::string_view text, const std::string& source) {
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const Json::exception& e) {
    const std::size_t byte = e.id == 101 ? static_cast<const Json::parse_error&>(e).byte : 0;
    const auto [line, column] = LineColumn(text, byte > 0 ? byte - 1 : 0);
    throw Error(Where(source, byte > 0 ? line : 0, byte > 0 ? column : 0) + ": not valid JSON (" +
                JsonErrorReason(e) + ")");
  }
}

}  // namespace cml::io
