// Statistics files (statistics_file.h, docs/file-formats.md "Statistics files").
#include "cml/io/statistics_file.h"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <utility>

#include "cml/basis.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "json_reader.h"

namespace cml::io {
namespace {

Json Vector(const Eigen::VectorXd& v) {
  Json a = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

Json Matrix(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) rows.push_back(Vector(m.row(r).transpose()));
  return rows;
}

// A rows x cols matrix as an array of rows arrays of numbers.
Eigen::MatrixXd ReadMatrix(const JsonReader& r, const Json& j, const std::string& path, long rows,
                           long cols) {
  const Json& a = r.Array(j, path, rows);
  Eigen::MatrixXd m(rows, cols);
  for (long i = 0; i < rows; ++i) {
    m.row(i) = r.Numbers(a[static_cast<std::size_t>(i)], JsonReader::Item(path, i), cols);
  }
  return m;
}

// Names that must be the learner's: "expected a, b, got c, d".
void RequireNames(const std::string& source, const char* field,
                  const std::vector<std::string>& have, const std::vector<std::string>& want,
                  const char* whose) {
  if (have == want) return;
  throw Error(source + ": " + field + ": expected " + whose + " " + JoinNames(want) +
              " (in this order), got " + JoinNames(have));
}

// CRC-32 of the payload (the polynomial of zlib, gzip and PNG: Python's zlib.crc32).
std::uint32_t Crc32(std::string_view bytes) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int b = 0; b < 8; ++b) c = (c & 1U) != 0 ? 0xEDB88320U ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFU;
  for (const char ch : bytes) {
    c = table[(c ^ static_cast<unsigned char>(ch)) & 0xFFU] ^ (c >> 8);
  }
  return c ^ 0xFFFFFFFFU;
}

// n doubles appended as little-endian bytes, and read back.
void AppendDoubles(std::string& out, const double* v, std::size_t n) {
  const std::size_t at = out.size();
  out.resize(at + n * sizeof(double));
  std::memcpy(out.data() + at, v, n * sizeof(double));
  if constexpr (std::endian::native == std::endian::big) {
    for (std::size_t i = 0; i < n; ++i) {
      std::reverse(out.data() + at + i * sizeof(double),
                   out.data() + at + (i + 1) * sizeof(double));
    }
  }
}
void ReadDoubles(std::string_view in, std::size_t offset, double* v, std::size_t n) {
  std::memcpy(v, in.data() + offset, n * sizeof(double));
  if constexpr (std::endian::native == std::endian::big) {
    auto* bytes = reinterpret_cast<unsigned char*>(v);  // NOLINT: reading the bytes of doubles
    for (std::size_t i = 0; i < n; ++i) {
      std::reverse(bytes + i * sizeof(double), bytes + (i + 1) * sizeof(double));
    }
  }
}

// A row-major rows x cols matrix (Eigen's are column-major).
void AppendRowMajor(std::string& out, const Eigen::MatrixXd& m) {
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  AppendDoubles(out, r.data(), static_cast<std::size_t>(r.size()));
}

// The first entry that is not a finite number, as "name[i][j]: expected a finite number, got
// nan", or "".
std::string NonFinite(const Eigen::MatrixXd& m, const char* name, bool vector) {
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      if (std::isfinite(m(i, j))) continue;
      const std::string where = vector ? "[" + std::to_string(i) + "]"
                                       : "[" + std::to_string(i) + "][" + std::to_string(j) + "]";
      return std::string(name) + where + ": expected a finite number, got " +
             JsonReader::Text(m(i, j));
    }
  }
  return "";
}

// The header fields, every one but the moments (the same in both versions).
Json Header(const StatisticsFile& f, int version) {
  Json min = Json::object(), max = Json::object();
  std::vector<std::string> inputs = f.state;
  inputs.insert(inputs.end(), f.action.begin(), f.action.end());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const auto e = static_cast<Eigen::Index>(i);
    min[inputs[i]] = f.input_min[e];
    max[inputs[i]] = f.input_max[e];
  }
  return {
      {"format", kStatisticsFormat},
      {"version", version},
      {"data", f.data},
      {"state", f.state},
      {"action", f.action},
      {"targets", f.targets},
      {"target_mode", ToString(f.target_mode)},
      {"basis", {{"spec", f.basis}, {"features", f.features}}},
      {"count", f.statistics.count()},
      {"weight", f.statistics.weight()},
      {"training", {{"min", min}, {"max", max}}},
  };
}

// What the header says of the moments to come: their sizes and the rows' count and weight.
struct HeaderSizes {
  long k = 0, n_y = 0;
  long count = 0;
  double weight = 0.0;
};

// Reads and checks the header fields of either version into f (all but the statistics).
HeaderSizes ReadHeader(const JsonReader& r, const Json& top, StatisticsFile& f,
                       const std::string& source) {
  if (const Json* data = r.Optional(top, "data")) f.data = r.String(*data, "data");
  f.state = r.Strings(r.Required(top, "", "state"), "state");
  f.action = r.Strings(r.Required(top, "", "action"), "action");
  f.targets = r.Strings(r.Required(top, "", "targets"), "targets");
  const std::string mode =
      r.Word(r.Required(top, "", "target_mode"), "target_mode", {"next", "delta"});
  f.target_mode = ParseTargetMode(mode);
  const Json& basis = r.Object(r.Required(top, "", "basis"), "basis", {"spec", "features"});
  f.basis = r.String(r.Required(basis, "basis", "spec"), "basis.spec");
  f.features = r.Strings(r.Required(basis, "basis", "features"), "basis.features");
  // The library rebuilt from the inputs and its specification must name the same features.
  std::vector<std::string> inputs = f.state;
  inputs.insert(inputs.end(), f.action.begin(), f.action.end());
  try {
    const Basis rebuilt(inputs, f.basis);
    if (rebuilt.feature_names() != f.features) {
      r.Fail("basis.features", "expected the " + std::to_string(rebuilt.num_features()) +
                                   " features of " + Quoted(f.basis) + " over the inputs, got " +
                                   std::to_string(f.features.size()) + " others");
    }
  } catch (const Error& e) {
    if (std::string_view(e.what()).starts_with(source)) throw;
    r.Fail("basis.spec", e.what());
  }
  HeaderSizes h;
  h.k = static_cast<long>(f.features.size());
  h.n_y = static_cast<long>(f.targets.size());
  const long n_z = static_cast<long>(inputs.size());
  h.count = r.Integer(r.Required(top, "", "count"), "count", 1);
  h.weight = r.Positive(r.Required(top, "", "weight"), "weight");
  const Json& training = r.Object(r.Required(top, "", "training"), "training", {"min", "max"});
  f.input_min.resize(n_z);
  f.input_max.resize(n_z);
  // The box by input name (every input, no other).
  for (const char* side : {"min", "max"}) {
    const std::string path = JsonReader::Child("training", side);
    const Json& box = r.Field(training, "training", side);
    if (!box.is_object()) r.Fail(path, "expected an object");
    if (static_cast<long>(box.size()) != n_z) {
      r.Fail(path, "expected a value for each of the " + std::to_string(n_z) + " inputs, got " +
                       std::to_string(box.size()));
    }
    for (long i = 0; i < n_z; ++i) {
      const std::string& name = inputs[static_cast<std::size_t>(i)];
      const double v = r.Number(r.Required(box, path, name.c_str()), JsonReader::Child(path, name));
      (std::string_view(side) == "min" ? f.input_min : f.input_max)[i] = v;
    }
  }
  for (long i = 0; i < n_z; ++i) {
    if (f.input_min[i] > f.input_max[i]) {
      r.Fail("training", "expected min <= max for " + Quoted(inputs[static_cast<std::size_t>(i)]) +
                             ", got " + JsonReader::Text(f.input_min[i], f.input_max[i]));
    }
  }
  return h;
}

// The format and version fields, checked first: another file (a model file, say) is named as
// such, not by its fields.
long ReadFormatAndVersion(const JsonReader& r, const Json& doc) {
  if (!doc.is_object()) r.Fail("", "expected an object");
  const std::string format = r.String(r.Required(doc, "", "format"), "format");
  if (format != kStatisticsFormat) {
    r.Fail("format", "expected " + Quoted(kStatisticsFormat) + ", got " + Quoted(format) +
                         (format == "cml-forward-model"
                              ? " (a model file holds no statistics: write them with cml stats "
                                "or cml fit --save-stats FILE)"
                              : ""));
  }
  const long version = r.Integer(r.Required(doc, "", "version"), "version", 1);
  if (version != kStatisticsVersion && version != kStatisticsBinaryVersion) {
    r.Fail("version", "expected " + std::to_string(kStatisticsVersion) + " or " +
                          std::to_string(kStatisticsBinaryVersion) +
                          " (this cml reads both), got " + std::to_string(version));
  }
  return version;
}

// Version 2 from its header line (parsed) and the payload after it.
StatisticsFile FromBinary(const Json& doc, std::string_view payload, const std::string& source) {
  const JsonReader r(source);
  const Json& top = r.Object(doc, "",
                             {"format", "version", "data", "state", "action", "targets",
                              "target_mode", "basis", "count", "weight", "training", "payload"});
  StatisticsFile f;
  const HeaderSizes h = ReadHeader(r, top, f, source);
  const Json& p =
      r.Object(r.Required(top, "", "payload"), "payload", {"encoding", "arrays", "bytes", "crc32"});
  r.Word(r.Required(p, "payload", "encoding"), "payload.encoding", {"float64-le"});
  const auto k = static_cast<std::size_t>(h.k), n_y = static_cast<std::size_t>(h.n_y);
  const std::size_t doubles = k + n_y + k * k + k * n_y + n_y * n_y;
  const long bytes = r.Integer(r.Required(p, "payload", "bytes"), "payload.bytes", 0);
  if (static_cast<std::size_t>(bytes) != doubles * sizeof(double)) {
    r.Fail("payload.bytes", "expected " + std::to_string(doubles * sizeof(double)) + " (" +
                                std::to_string(doubles) + " doubles for " + std::to_string(k) +
                                " features and " + std::to_string(n_y) + " targets), got " +
                                std::to_string(bytes));
  }
  if (payload.size() != static_cast<std::size_t>(bytes)) {
    r.Fail("payload",
           "expected " + std::to_string(bytes) + " bytes after the header line, got " +
               std::to_string(payload.size()) +
               (payload.size() < static_cast<std::size_t>(bytes) ? " (a truncated file?)" : ""));
  }
  const long crc = r.Integer(r.Required(p, "payload", "crc32"), "payload.crc32", 0, 0xFFFFFFFFL);
  if (const std::uint32_t have = Crc32(payload); have != static_cast<std::uint32_t>(crc)) {
    r.Fail("payload", "the CRC-32 of the payload is " + std::to_string(have) +
                          ", the header says " + std::to_string(crc) + " (the file is damaged)");
  }
  // The arrays, in order, each row-major.
  std::size_t at = 0;
  const auto take = [&](Eigen::Index rows, Eigen::Index cols) {
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(rows, cols);
    ReadDoubles(payload, at, m.data(), static_cast<std::size_t>(m.size()));
    at += static_cast<std::size_t>(m.size()) * sizeof(double);
    return Eigen::MatrixXd(m);
  };
  const auto ki = static_cast<Eigen::Index>(k), ni = static_cast<Eigen::Index>(n_y);
  const Eigen::VectorXd mean_x = take(ki, 1);
  const Eigen::VectorXd mean_y = take(ni, 1);
  const Eigen::MatrixXd sxx = take(ki, ki);
  const Eigen::MatrixXd sxy = take(ki, ni);
  const Eigen::MatrixXd syy = take(ni, ni);
  const auto finite = [&](const Eigen::MatrixXd& m, const char* name, bool vector) {
    if (const std::string bad = NonFinite(m, name, vector); !bad.empty()) r.FailFile(bad);
  };
  finite(mean_x, "mean_features", true);
  finite(mean_y, "mean_targets", true);
  finite(sxx, "sxx", false);
  finite(sxy, "sxy", false);
  finite(syy, "syy", false);
  if (!sxx.isApprox(sxx.transpose(), 1e-12)) r.Fail("sxx", "expected a symmetric matrix");
  if (!syy.isApprox(syy.transpose(), 1e-12)) r.Fail("syy", "expected a symmetric matrix");
  try {
    f.statistics =
        SufficientStatistics::FromMoments(h.count, h.weight, mean_x, mean_y, sxx, sxy, syy);
  } catch (const Error& e) {
    r.FailFile(e.what());
  }
  return f;
}

// "expected <want> (as in <into>), got <have>" when a field differs.
void RequireSame(const std::string& part_source, const std::string& into_source, const char* field,
                 const std::string& have, const std::string& want) {
  if (have == want) return;
  throw Error(part_source + ": " + field + ": expected " + want + " (as in " + into_source +
              "), got " + have + ": statistics of different models do not merge");
}

}  // namespace

StatisticsFile StatisticsOf(const ModelBuilder& builder, std::string data) {
  if (builder.count() == 0) throw Error("statistics: the builder has no rows");
  StatisticsFile f;
  f.state = builder.state_names();
  f.action = builder.action_names();
  f.targets = builder.target_names();
  f.target_mode = builder.options().target_mode;
  f.basis = builder.basis().ToString();
  f.features = builder.basis().feature_names();
  f.statistics = builder.statistics();
  f.input_min = builder.input_min();
  f.input_max = builder.input_max();
  f.data = std::move(data);
  return f;
}

StatisticsFile Restrict(const StatisticsFile& file, const std::vector<std::string>& state,
                        const std::vector<std::string>& action,
                        const std::vector<std::string>& targets) {
  std::vector<std::string> inputs = file.state;
  inputs.insert(inputs.end(), file.action.begin(), file.action.end());
  // Indices of the kept names in the file's lists, ascending.
  const auto indices = [](const std::vector<std::string>& all, const std::vector<std::string>& kept,
                          const char* what, int offset) {
    std::vector<int> index;
    for (const std::string& name : kept) {
      const auto it = std::find(all.begin(), all.end(), name);
      if (it == all.end()) {
        throw Error(std::string("statistics: ") + what + " " + Quoted(name) +
                    " is not in the file's " + JoinNames(all));
      }
      const int i = static_cast<int>(it - all.begin()) + offset;
      if (!index.empty() && i <= index.back()) {
        throw Error(std::string("statistics: ") + what + "s must keep the file's order");
      }
      index.push_back(i);
    }
    return index;
  };
  std::vector<int> kept = indices(file.state, state, "state input", 0);
  const std::vector<int> kept_actions =
      indices(file.action, action, "action", static_cast<int>(file.state.size()));
  kept.insert(kept.end(), kept_actions.begin(), kept_actions.end());
  const std::vector<int> kept_targets = indices(file.targets, targets, "target", 0);
  const Basis full(inputs, file.basis);
  std::vector<int> feature;
  const Basis part = full.Restrict(kept, &feature);
  const SufficientStatistics& s = file.statistics;
  const auto k = static_cast<Eigen::Index>(feature.size());
  const auto n_y = static_cast<Eigen::Index>(kept_targets.size());
  Eigen::VectorXd mean_x(k), mean_y(n_y);
  Eigen::MatrixXd sxx(k, k), sxy(k, n_y), syy(n_y, n_y);
  for (Eigen::Index i = 0; i < k; ++i) {
    mean_x[i] = s.mean_x()[feature[i]];
    for (Eigen::Index j = 0; j < k; ++j) sxx(i, j) = s.sxx()(feature[i], feature[j]);
    for (Eigen::Index j = 0; j < n_y; ++j) sxy(i, j) = s.sxy()(feature[i], kept_targets[j]);
  }
  for (Eigen::Index i = 0; i < n_y; ++i) {
    mean_y[i] = s.mean_y()[kept_targets[i]];
    for (Eigen::Index j = 0; j < n_y; ++j) syy(i, j) = s.syy()(kept_targets[i], kept_targets[j]);
  }
  StatisticsFile r;
  r.state = state;
  r.action = action;
  r.targets = targets;
  r.target_mode = file.target_mode;
  r.basis = part.ToString();
  r.features = part.feature_names();
  r.statistics =
      SufficientStatistics::FromMoments(s.count(), s.weight(), mean_x, mean_y, sxx, sxy, syy);
  r.input_min.resize(static_cast<Eigen::Index>(kept.size()));
  r.input_max.resize(static_cast<Eigen::Index>(kept.size()));
  for (std::size_t i = 0; i < kept.size(); ++i) {
    r.input_min[static_cast<Eigen::Index>(i)] = file.input_min[kept[i]];
    r.input_max[static_cast<Eigen::Index>(i)] = file.input_max[kept[i]];
  }
  r.data = file.data;
  return r;
}

std::string StatisticsToJson(const StatisticsFile& f) {
  const SufficientStatistics& s = f.statistics;
  Json doc = Header(f, kStatisticsVersion);
  doc["mean_features"] = Vector(s.mean_x());
  doc["mean_targets"] = Vector(s.mean_y());
  doc["sxx"] = Matrix(s.sxx());
  doc["sxy"] = Matrix(s.sxy());
  doc["syy"] = Matrix(s.syy());
  return doc.dump(1) + "\n";
}

std::string StatisticsToBinary(const StatisticsFile& f) {
  const SufficientStatistics& s = f.statistics;
  std::string payload;
  const auto k = static_cast<std::size_t>(s.num_features());
  const auto n_y = static_cast<std::size_t>(s.num_outputs());
  payload.reserve((k + n_y + k * k + k * n_y + n_y * n_y) * sizeof(double));
  AppendDoubles(payload, s.mean_x().data(), k);
  AppendDoubles(payload, s.mean_y().data(), n_y);
  AppendRowMajor(payload, s.sxx());
  AppendRowMajor(payload, s.sxy());
  AppendRowMajor(payload, s.syy());
  Json doc = Header(f, kStatisticsBinaryVersion);
  doc["payload"] = {{"encoding", "float64-le"},
                    {"arrays", {"mean_features", "mean_targets", "sxx", "sxy", "syy"}},
                    {"bytes", payload.size()},
                    {"crc32", Crc32(payload)}};
  // One line: JSON escapes every newline inside a string.
  std::string out = doc.dump() + "\n";
  out += payload;
  return out;
}

StatisticsFile StatisticsFromJson(std::string_view text, const std::string& source) {
  const Json doc = ParseJsonText(text, source);
  const JsonReader r(source);
  if (ReadFormatAndVersion(r, doc) != kStatisticsVersion) {
    r.Fail("version", "expected " + std::to_string(kStatisticsVersion) +
                          " (statistics as JSON text), got " +
                          std::to_string(kStatisticsBinaryVersion) +
                          " in a single JSON document (version 2 is a header line and doubles)");
  }
  const Json& top = r.Object(
      doc, "",
      {"format", "version", "data", "state", "action", "targets", "target_mode", "basis", "count",
       "weight", "training", "mean_features", "mean_targets", "sxx", "sxy", "syy"});
  StatisticsFile f;
  const HeaderSizes h = ReadHeader(r, top, f, source);
  const long k = h.k, n_y = h.n_y;
  const Eigen::VectorXd mean_x =
      r.Numbers(r.Required(top, "", "mean_features"), "mean_features", k);
  const Eigen::VectorXd mean_y =
      r.Numbers(r.Required(top, "", "mean_targets"), "mean_targets", n_y);
  const Eigen::MatrixXd sxx = r.SymmetricMatrix(r.Required(top, "", "sxx"), "sxx", k, k);
  const Eigen::MatrixXd sxy = ReadMatrix(r, r.Required(top, "", "sxy"), "sxy", k, n_y);
  const Eigen::MatrixXd syy = r.SymmetricMatrix(r.Required(top, "", "syy"), "syy", n_y, n_y);
  try {
    f.statistics =
        SufficientStatistics::FromMoments(h.count, h.weight, mean_x, mean_y, sxx, sxy, syy);
  } catch (const Error& e) {
    r.FailFile(e.what());
  }
  return f;
}

StatisticsFile StatisticsFromText(std::string_view text, const std::string& source) {
  // Version 2 starts with a line that is a whole JSON object of that version; version 1's
  // first line is "{" (or the whole document).
  const std::size_t line_end = text.find('\n');
  if (line_end != std::string_view::npos) {
    const Json header = Json::parse(text.substr(0, line_end), nullptr, false);
    if (header.is_object() && header.contains("version") && header["version"] == 2) {
      const JsonReader r(source);
      ReadFormatAndVersion(r, header);
      return FromBinary(header, text.substr(line_end + 1), source);
    }
  }
  return StatisticsFromJson(text, source);
}

void SaveStatistics(const StatisticsFile& file, const std::string& path,
                    StatisticsEncoding encoding) {
  WriteFileAtomically(path, encoding == StatisticsEncoding::kBinary ? StatisticsToBinary(file)
                                                                    : StatisticsToJson(file));
}

StatisticsFile LoadStatistics(const std::string& path) {
  return StatisticsFromText(ReadTextFile(path), path);
}

void MergeStatistics(StatisticsFile& into, const std::string& into_source,
                     const StatisticsFile& part, const std::string& part_source) {
  RequireSame(part_source, into_source, "state", JoinNames(part.state), JoinNames(into.state));
  RequireSame(part_source, into_source, "action", JoinNames(part.action), JoinNames(into.action));
  RequireSame(part_source, into_source, "targets", JoinNames(part.targets),
              JoinNames(into.targets));
  RequireSame(part_source, into_source, "target_mode", Quoted(ToString(part.target_mode)),
              Quoted(ToString(into.target_mode)));
  RequireSame(part_source, into_source, "basis.spec", Quoted(part.basis), Quoted(into.basis));
  RequireSame(part_source, into_source, "basis.features",
              std::to_string(part.features.size()) + " features",
              std::to_string(into.features.size()) + " features");
  if (part.features != into.features) {
    throw Error(part_source + ": basis.features: expected the features of " + into_source +
                ", got others of the same library");
  }
  into.statistics.Merge(part.statistics);
  into.input_min = into.input_min.cwiseMin(part.input_min);
  into.input_max = into.input_max.cwiseMax(part.input_max);
  if (!part.data.empty()) into.data += (into.data.empty() ? "" : " + ") + part.data;
}

LogStatistics ReadLogStatistics(const std::string& path, const TransitionSpec& spec,
                                const FitOptions& options, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  ModelBuilder builder(spec.state, spec.action, spec.TargetNames(), options);
  LogStatistics out;
  out.read = AddTransitions(path, spec, builder, progress);
  out.file = StatisticsOf(builder, path);
  out.timing = builder.timing();
  const double pass =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.timing.read = std::max(0.0, pass - out.timing.features - out.timing.gram);
  out.timing.total = pass;
  return out;
}

ModelBuilder BuilderOf(const StatisticsFile& file, FitOptions options) {
  options.basis = file.basis;
  options.target_mode = file.target_mode;
  ModelBuilder builder(file.state, file.action, file.targets, options);
  if (builder.basis().feature_names() != file.features) {
    throw Error("statistics: the library " + Quoted(file.basis) +
                " does not rebuild the file's features");
  }
  builder.SetStatistics(file.statistics, file.input_min, file.input_max);
  return builder;
}

OnlinePrior PriorFromStatistics(const StatisticsFile& file, const std::string& source,
                                const std::vector<std::string>& state,
                                const std::vector<std::string>& action,
                                const std::vector<std::string>& targets, const FitOptions& fit,
                                std::optional<double> weight) {
  RequireNames(source, "state", file.state, state, "the learner's state inputs");
  RequireNames(source, "action", file.action, action, "the learner's actions");
  RequireNames(source, "targets", file.targets, targets, "the learner's targets");
  if (file.target_mode != fit.target_mode) {
    throw Error(source + ": target_mode: expected " + Quoted(ToString(fit.target_mode)) +
                " (the learner's), got " + Quoted(ToString(file.target_mode)));
  }
  std::vector<std::string> inputs = state;
  inputs.insert(inputs.end(), action.begin(), action.end());
  const Basis basis(inputs, fit.BasisSpec());
  if (basis.ToString() != file.basis || basis.feature_names() != file.features) {
    throw Error(source + ": basis.spec: expected the learner's library " +
                Quoted(basis.ToString()) + " (" + std::to_string(basis.num_features()) +
                " features), got " + Quoted(file.basis) + " (" +
                std::to_string(file.features.size()) + ")");
  }
  if (weight && !(std::isfinite(*weight) && *weight > 0.0)) {
    throw Error("prior weight: expected a finite number of samples > 0, got " +
                std::to_string(*weight));
  }
  OnlinePrior prior;
  prior.statistics = file.statistics;
  prior.input_min = file.input_min;
  prior.input_max = file.input_max;
  prior.weight = weight;
  return prior;
}

}  // namespace cml::io
