// Statistics files (statistics_file.h, docs/file-formats.md "Statistics files").
#include "cml/io/statistics_file.h"

#include <algorithm>
#include <cmath>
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
  Json training = Json::object();
  Json min = Json::object(), max = Json::object();
  std::vector<std::string> inputs = f.state;
  inputs.insert(inputs.end(), f.action.begin(), f.action.end());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const auto e = static_cast<Eigen::Index>(i);
    min[inputs[i]] = f.input_min[e];
    max[inputs[i]] = f.input_max[e];
  }
  const Json doc = {
      {"format", kStatisticsFormat},
      {"version", kStatisticsVersion},
      {"data", f.data},
      {"state", f.state},
      {"action", f.action},
      {"targets", f.targets},
      {"target_mode", ToString(f.target_mode)},
      {"basis", {{"spec", f.basis}, {"features", f.features}}},
      {"count", s.count()},
      {"weight", s.weight()},
      {"training", {{"min", min}, {"max", max}}},
      {"mean_features", Vector(s.mean_x())},
      {"mean_targets", Vector(s.mean_y())},
      {"sxx", Matrix(s.sxx())},
      {"sxy", Matrix(s.sxy())},
      {"syy", Matrix(s.syy())},
  };
  return doc.dump(1) + "\n";
}

StatisticsFile StatisticsFromJson(std::string_view text, const std::string& source) {
  const Json doc = ParseJsonText(text, source);
  const JsonReader r(source);
  // The format first: another file (a model file, say) is named as such, not by its fields.
  if (!doc.is_object()) r.Fail("", "expected an object");
  const std::string format = r.String(r.Required(doc, "", "format"), "format");
  if (format != kStatisticsFormat) {
    r.Fail("format", "expected " + Quoted(kStatisticsFormat) + ", got " + Quoted(format) +
                         (format == "cml-forward-model"
                              ? " (a model file holds no statistics: write them with cml fit "
                                "--save-stats FILE)"
                              : ""));
  }
  const Json& top = r.Object(
      doc, "",
      {"format", "version", "data", "state", "action", "targets", "target_mode", "basis", "count",
       "weight", "training", "mean_features", "mean_targets", "sxx", "sxy", "syy"});
  const long version = r.Integer(r.Required(top, "", "version"), "version", 1);
  if (version != kStatisticsVersion) {
    r.Fail("version", "expected " + std::to_string(kStatisticsVersion) + " (this cml reads " +
                          std::to_string(kStatisticsVersion) + "), got " + std::to_string(version));
  }
  StatisticsFile f;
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
  const long k = static_cast<long>(f.features.size());
  const long n_y = static_cast<long>(f.targets.size());
  const long n_z = static_cast<long>(inputs.size());
  const long count = r.Integer(r.Required(top, "", "count"), "count", 1);
  const double weight = r.Positive(r.Required(top, "", "weight"), "weight");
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
  const Eigen::VectorXd mean_x =
      r.Numbers(r.Required(top, "", "mean_features"), "mean_features", k);
  const Eigen::VectorXd mean_y =
      r.Numbers(r.Required(top, "", "mean_targets"), "mean_targets", n_y);
  const Eigen::MatrixXd sxx = r.SymmetricMatrix(r.Required(top, "", "sxx"), "sxx", k, k);
  const Eigen::MatrixXd sxy = ReadMatrix(r, r.Required(top, "", "sxy"), "sxy", k, n_y);
  const Eigen::MatrixXd syy = r.SymmetricMatrix(r.Required(top, "", "syy"), "syy", n_y, n_y);
  try {
    f.statistics = SufficientStatistics::FromMoments(count, weight, mean_x, mean_y, sxx, sxy, syy);
  } catch (const Error& e) {
    r.FailFile(e.what());
  }
  return f;
}

void SaveStatistics(const StatisticsFile& file, const std::string& path) {
  WriteFileAtomically(path, StatisticsToJson(file));
}

StatisticsFile LoadStatistics(const std::string& path) {
  return StatisticsFromJson(ReadTextFile(path), path);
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
