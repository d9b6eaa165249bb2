// Bindings of the learning side: the polynomial basis, fits from arrays or logs (the GIL
// released while they run), the fitted model, and lasso paths with their criterion values.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "cml/basis.h"
#include "cml/basis_growth.h"
#include "cml/criterion.h"
#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/fit.h"
#include "cml/forward_model.h"
#include "cml/io/model_json.h"
#include "cml/io/transitions.h"
#include "cml/lars.h"
#include "cml/statistics.h"
#include "moments.h"

namespace cml::python {
namespace {

using namespace pybind11::literals;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Rows copied from the caller's arrays into each block a fit streams (bounded memory).
constexpr Eigen::Index kBlockRows = 4096;

// A fit summary for Python: None when there is none (a file without `fit`).
py::object SummaryOrNone(FitSummary summary) {
  if (summary.outputs.empty()) return py::none();
  return py::cast(std::move(summary));
}

// Fits from arrays S (n x n_s), A (n x n_a), Y (n x n_y): read in place, streamed in blocks.
py::tuple FitArrays(const DoubleArray& S, const DoubleArray& A, const DoubleArray& Y,
                    const std::vector<std::string>& state, const std::vector<std::string>& action,
                    const std::vector<std::string>& targets, const FitOptions& options,
                    bool with_paths) {
  const StridedMatrix s = MatrixView(S, "fit: S");
  const StridedMatrix a = MatrixView(A, "fit: A");
  const StridedMatrix y = MatrixView(Y, "fit: Y");
  RequireColumns(s, static_cast<Eigen::Index>(state.size()), "fit: S", "one per state name");
  RequireColumns(a, static_cast<Eigen::Index>(action.size()), "fit: A", "one per action name");
  RequireColumns(y, static_cast<Eigen::Index>(targets.size()), "fit: Y", "one per target name");
  RequireSameRows(s, a, "fit: S and A");
  RequireSameRows(s, y, "fit: S and Y");
  ModelBuilder builder(state, action, targets, options);

  std::optional<FeatureModel> model;
  FitSummary summary;
  std::vector<OutputPath> paths;
  {
    py::gil_scoped_release release;
    // Blocks of z = [s, a] and y, copied from the caller's arrays, into the statistics.
    const Eigen::Index n = s.rows();
    const Eigen::Index n_s = s.cols();
    const Eigen::Index n_a = a.cols();
    const Eigen::Index block = std::max<Eigen::Index>(1, std::min(kBlockRows, n));
    Eigen::MatrixXd z(block, n_s + n_a);
    Eigen::MatrixXd yb(block, y.cols());
    for (Eigen::Index begin = 0; begin < n; begin += block) {
      const Eigen::Index rows = std::min(block, n - begin);
      z.topLeftCorner(rows, n_s) = s.middleRows(begin, rows);
      z.block(0, n_s, rows, n_a) = a.middleRows(begin, rows);
      yb.topRows(rows) = y.middleRows(begin, rows);
      builder.AddRows(z.topRows(rows), yb.topRows(rows));
    }
    // The fit and, optionally, every output's whole path from the same LARS runs.
    model.emplace(builder.Fit(&summary, with_paths ? &paths : nullptr));
  }
  return py::make_tuple(std::move(*model), std::move(summary), std::move(paths));
}

// Fits from a CSV log through the same reader as `cml fit`.
py::tuple FitLog(const std::string& path, const std::vector<std::string>& state,
                 const std::vector<std::string>& action, const std::vector<std::string>& targets,
                 const FitOptions& options, bool with_paths, double gap_ratio) {
  const io::TransitionSpec spec{state, action, targets, gap_ratio};
  const std::vector<std::string> names = spec.TargetNames();
  ModelBuilder builder(spec.state, spec.action, names, options);
  io::TransitionStats stats;
  std::optional<FeatureModel> model;
  FitSummary summary;
  std::vector<OutputPath> paths;
  {
    py::gil_scoped_release release;
    stats = io::AddTransitions(path, spec, builder);
    model.emplace(builder.Fit(&summary, with_paths ? &paths : nullptr));
  }
  const io::TimeSteps& t = stats.time;
  py::dict time("measured"_a = t.measured, "nominal"_a = t.nominal, "min"_a = t.min,
                "max"_a = t.max, "mean"_a = t.mean, "sd"_a = t.sd, "gaps"_a = t.gaps,
                "longest_gap"_a = t.longest_gap, "first_gap_line"_a = t.first_gap_line);
  py::dict info("rows"_a = stats.rows, "transitions"_a = stats.transitions,
                "episodes"_a = stats.episodes, "next_columns"_a = stats.next_columns,
                "time_steps"_a = time);
  return py::make_tuple(std::move(*model), std::move(summary), std::move(paths), info);
}

// Grows the library (basis_growth.h) on arrays S, A, Y, copied once into z = [s, a] rows.
py::tuple GrowArrays(const DoubleArray& S, const DoubleArray& A, const DoubleArray& Y,
                     const std::vector<std::string>& state, const std::vector<std::string>& action,
                     const std::vector<std::string>& targets, const FitOptions& options,
                     const GrowthOptions& growth) {
  const StridedMatrix s = MatrixView(S, "fit: S");
  const StridedMatrix a = MatrixView(A, "fit: A");
  const StridedMatrix y = MatrixView(Y, "fit: Y");
  RequireColumns(s, static_cast<Eigen::Index>(state.size()), "fit: S", "one per state name");
  RequireColumns(a, static_cast<Eigen::Index>(action.size()), "fit: A", "one per action name");
  RequireColumns(y, static_cast<Eigen::Index>(targets.size()), "fit: Y", "one per target name");
  RequireSameRows(s, a, "fit: S and A");
  RequireSameRows(s, y, "fit: S and Y");
  std::optional<GrowthResult> result;
  {
    py::gil_scoped_release release;
    Eigen::MatrixXd z(s.rows(), s.cols() + a.cols());
    z << s, a;
    const Eigen::MatrixXd yy = y;
    result.emplace(GrowBasis(state, action, targets, z, yy, options, growth));
  }
  return py::make_tuple(std::move(result->model), std::move(result->summary));
}

// Grows the library on a CSV log's transitions (read into memory: each round reads them).
py::tuple GrowLog(const std::string& path, const std::vector<std::string>& state,
                  const std::vector<std::string>& action, const std::vector<std::string>& targets,
                  const FitOptions& options, const GrowthOptions& growth, double gap_ratio) {
  const io::TransitionSpec spec{state, action, targets, gap_ratio};
  const std::vector<std::string> names = spec.TargetNames();
  std::optional<GrowthResult> result;
  io::TransitionStats stats;
  {
    py::gil_scoped_release release;
    Eigen::MatrixXd Z(0, static_cast<Eigen::Index>(state.size() + action.size()));
    Eigen::MatrixXd Yall(0, static_cast<Eigen::Index>(names.size()));
    stats = io::ReadTransitions(path, spec,
                                [&](const Eigen::Ref<const Eigen::MatrixXd>& z,
                                    const Eigen::Ref<const Eigen::MatrixXd>& yb) {
                                  const Eigen::Index rows = Z.rows();
                                  Z.conservativeResize(rows + z.rows(), Eigen::NoChange);
                                  Yall.conservativeResize(rows + yb.rows(), Eigen::NoChange);
                                  Z.bottomRows(z.rows()) = z;
                                  Yall.bottomRows(yb.rows()) = yb;
                                });
    result.emplace(GrowBasis(spec.state, spec.action, names, Z, Yall, options, growth));
  }
  py::dict info("rows"_a = stats.rows, "transitions"_a = stats.transitions,
                "episodes"_a = stats.episodes, "next_columns"_a = stats.next_columns);
  return py::make_tuple(std::move(result->model), std::move(result->summary), info);
}

// Row r of S and A into s and a; throws cml::Error when a value is not finite.
void GatherRow(const StridedMatrix& S, const StridedMatrix& A, Eigen::Index r, const char* what,
               Eigen::VectorXd& s, Eigen::VectorXd& a) {
  s = S.row(r).transpose();
  a = A.row(r).transpose();
  if (!s.allFinite() || !a.allFinite()) {
    throw Error(std::string(what) + ": row " + std::to_string(r) +
                " of S or A is not finite (NaN or Inf)");
  }
}

// Views of S (n x n_s) and A (n x n_a) checked against the model.
std::pair<StridedMatrix, StridedMatrix> InputViews(const ForwardModel& model, const DoubleArray& S,
                                                   const DoubleArray& A, const std::string& what) {
  const StridedMatrix s = MatrixView(S, what + ": S");
  const StridedMatrix a = MatrixView(A, what + ": A");
  RequireColumns(s, model.num_state(), what + ": S", "the model's state inputs");
  RequireColumns(a, model.num_action(), what + ": A", "the model's action inputs");
  RequireSameRows(s, a, what + ": S and A");
  return {s, a};
}

// Predictions (n x n_y, C order) for every row of S and A.
py::array_t<double> PredictRows(const ForwardModel& model, const DoubleArray& S,
                                const DoubleArray& A) {
  const auto [s, a] = InputViews(model, S, A, "predict");
  const Eigen::Index n = s.rows();
  const int n_y = model.num_outputs();
  py::array_t<double> out({n, static_cast<Eigen::Index>(n_y)});
  Eigen::Map<RowMatrixXd> y_out(out.mutable_data(), n, n_y);
  {
    py::gil_scoped_release release;
    const std::unique_ptr<ModelWorkspace> ws = model.MakeWorkspace();
    Eigen::VectorXd s_row(model.num_state()), a_row(model.num_action()), y(n_y);
    for (Eigen::Index r = 0; r < n; ++r) {
      GatherRow(s, a, r, "predict", s_row, a_row);
      model.Predict(s_row, a_row, y, *ws);
      y_out.row(r) = y.transpose();
    }
  }
  return out;
}

// Jacobians (n x n_y x cols, C order) for every row: d y / d a or d y / d s.
py::array_t<double> JacobianRows(const ForwardModel& model, const DoubleArray& S,
                                 const DoubleArray& A, bool action) {
  const char* what = action ? "jacobian_action" : "jacobian_state";
  const auto [s, a] = InputViews(model, S, A, what);
  const Eigen::Index n = s.rows();
  const int n_y = model.num_outputs();
  const int cols = action ? model.num_action() : model.num_state();
  py::array_t<double> out({n, static_cast<Eigen::Index>(n_y), static_cast<Eigen::Index>(cols)});
  double* data = out.mutable_data();
  {
    py::gil_scoped_release release;
    const std::unique_ptr<ModelWorkspace> ws = model.MakeWorkspace();
    Eigen::VectorXd s_row(model.num_state()), a_row(model.num_action());
    Eigen::MatrixXd J(n_y, cols);
    for (Eigen::Index r = 0; r < n; ++r) {
      GatherRow(s, a, r, what, s_row, a_row);
      if (action) {
        model.JacobianAction(s_row, a_row, J, *ws);
      } else {
        model.JacobianState(s_row, a_row, J, *ws);
      }
      Eigen::Map<RowMatrixXd>(data + r * n_y * cols, n_y, cols) = J;
    }
  }
  return out;
}

// Whether every row lies in the training domain (widened by margin times each range).
py::array_t<bool> InDomainRows(const ForwardModel& model, const DoubleArray& S,
                               const DoubleArray& A, double margin) {
  const auto [s, a] = InputViews(model, S, A, "in_training_domain");
  py::array_t<bool> out(s.rows());
  bool* flags = out.mutable_data();
  const std::unique_ptr<ModelWorkspace> ws = model.MakeWorkspace();
  Eigen::VectorXd s_row(model.num_state()), a_row(model.num_action());
  for (Eigen::Index r = 0; r < s.rows(); ++r) {
    s_row = s.row(r).transpose();
    a_row = a.row(r).transpose();
    flags[r] = model.Trusts(s_row, a_row, margin, *ws);
  }
  return out;
}

// The lasso path of one target y (n) on the columns of X (n x k) as given (as
// scikit-learn's lars_path), or on centred columns and target (fit_intercept).
LarsPath LassoPathArrays(const DoubleArray& X, const DoubleArray& Y, bool fit_intercept,
                         int max_steps) {
  const StridedMatrix x = MatrixView(X, "lars_path: X");
  const StridedVector y = VectorView(Y, "lars_path: y");
  if (x.rows() != y.size()) {
    throw Error("lars_path: expected y with one value per row of X (" + std::to_string(x.rows()) +
                "), got " + std::to_string(y.size()));
  }
  if (x.rows() == 0 || x.cols() == 0) throw Error("lars_path: X is empty");
  if (!x.allFinite() || !y.allFinite())
    throw Error("lars_path: X and y must be finite (no NaN or Inf)");
  LarsOptions options;
  options.centred = fit_intercept;
  options.max_steps = max_steps;
  options.Validate();
  // y as an (n x 1) view, for the moments of any number of targets.
  const StridedMatrix y_column(
      y.data(), y.size(), 1,
      Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(y.size() * y.innerStride(), y.innerStride()));
  py::gil_scoped_release release;
  const Moments m = MomentsOf(x, y_column, fit_intercept);
  return LassoPath(m.gram, m.xty.col(0), m.yty[0], static_cast<long>(x.rows()), options);
}

// The lasso path from precomputed moments (scikit-learn's lars_path_gram); centred says
// that they are of centred columns and target, which allows one feature fewer.
LarsPath LassoPathGram(const Eigen::Ref<const Eigen::VectorXd>& xty,
                       const Eigen::Ref<const Eigen::MatrixXd>& gram, long num_samples, double yty,
                       bool centred, int max_steps) {
  LarsOptions options;
  options.centred = centred;
  options.max_steps = max_steps;
  options.Validate();
  py::gil_scoped_release release;
  return LassoPath(gram, xty, yty, num_samples, options);
}

// Per-knot quantities of a path as numpy arrays.
py::array_t<double> Alphas(const LarsPath& p) {
  py::array_t<double> out(static_cast<py::ssize_t>(p.knots.size()));
  for (size_t i = 0; i < p.knots.size(); ++i) out.mutable_at(i) = p.knots[i].alpha;
  return out;
}

Eigen::MatrixXd Coefs(const LarsPath& p) {
  const Eigen::Index k = p.knots.empty() ? 0 : p.knots.front().coefficients.size();
  Eigen::MatrixXd coefs(k, static_cast<Eigen::Index>(p.knots.size()));
  for (size_t i = 0; i < p.knots.size(); ++i)
    coefs.col(static_cast<Eigen::Index>(i)) = p.knots[i].coefficients;
  return coefs;
}

std::vector<std::vector<int>> Active(const LarsPath& p) {
  std::vector<std::vector<int>> active;
  for (const LarsKnot& knot : p.knots) active.push_back(knot.active);
  return active;
}

std::vector<double> Rss(const LarsPath& p) {
  std::vector<double> rss;
  for (const LarsKnot& knot : p.knots) rss.push_back(knot.rss);
  return rss;
}

std::vector<int> Df(const LarsPath& p) {
  std::vector<int> df;
  for (const LarsKnot& knot : p.knots) df.push_back(knot.df);
  return df;
}

py::list Events(const LarsPath& p) {
  py::list events;
  for (const LarsEvent& e : p.events) {
    events.append(
        py::make_tuple(e.knot, e.kind == LarsEvent::Kind::kAdd ? "add" : "drop", e.feature));
  }
  return events;
}

py::list SetAside(const LarsPath& p) {
  py::list out;
  for (const SetAsideFeature& f : p.set_aside) out.append(py::make_tuple(f.feature, f.reason));
  return out;
}

py::dict TimingDict(const FitTiming& t) {
  return py::dict("read"_a = t.read, "features"_a = t.features, "gram"_a = t.gram,
                  "paths"_a = t.paths, "total"_a = t.total);
}

void BindPaths(py::module_& m) {
  py::class_<LarsPath>(m, "LarsPath", "A LARS-lasso path: every knot, event and set-aside feature")
      .def_property_readonly("alphas", &Alphas, "alpha at every knot (n_knots), max |c_j| / N")
      .def_property_readonly("coefs", &Coefs, "coefficients (n_features x n_knots)")
      .def_property_readonly("active", &Active, "active features after each knot, in entry order")
      .def_property_readonly("rss", &Rss, "residual sum of squares at every knot")
      .def_property_readonly("df", &Df, "nonzero coefficients at every knot")
      .def_property_readonly("events", &Events, "(knot, 'add' or 'drop', feature) in path order")
      .def_property_readonly("set_aside", &SetAside, "(feature, reason) never entered")
      .def_property_readonly("termination",
                             [](const LarsPath& p) { return std::string(ToString(p.termination)); })
      .def_property_readonly("steps", [](const LarsPath& p) { return p.steps; })
      .def("__len__", [](const LarsPath& p) { return p.knots.size(); })
      .def("__repr__", [](const LarsPath& p) {
        return "<cml.LarsPath: " + std::to_string(p.knots.size()) + " knots, ended " +
               ToString(p.termination) + ">";
      });

  py::class_<OutputPath>(
      m, "OutputPath",
      "The lasso path of one output of a fit, in original units, with the criterion")
      .def_readonly("target", &OutputPath::target)
      .def_readonly("features", &OutputPath::features)
      .def_readonly("lars", &OutputPath::path)
      .def_property_readonly("alphas", [](const OutputPath& r) { return Alphas(r.path); })
      .def_property_readonly("coefs", [](const OutputPath& r) { return Coefs(r.path); })
      .def_property_readonly("active", [](const OutputPath& r) { return Active(r.path); })
      .def_property_readonly("rss", [](const OutputPath& r) { return Rss(r.path); })
      .def_property_readonly("df", [](const OutputPath& r) { return Df(r.path); })
      .def_property_readonly("events", [](const OutputPath& r) { return Events(r.path); })
      .def_readonly("intercepts", &OutputPath::intercepts)
      .def_readonly("criterion", &OutputPath::criterion,
                    "criterion value at every knot (empty for 'ols')")
      .def_readonly("chosen", &OutputPath::chosen,
                    "index of the knot the criterion chose (-1 for 'ols')")
      .def("__repr__", [](const OutputPath& r) {
        return "<cml.OutputPath " + r.target + ": " + std::to_string(r.path.knots.size()) +
               " knots, chosen " + std::to_string(r.chosen) + ">";
      });

  m.def("lars_path", &LassoPathArrays, "X"_a, "y"_a, "fit_intercept"_a = false, "max_steps"_a = 0,
        "The LARS-lasso path of y on the columns of X");
  m.def("lars_path_gram", &LassoPathGram, "Xy"_a, "Gram"_a, "n_samples"_a, "yty"_a,
        "centred"_a = false, "max_steps"_a = 0,
        "The LARS-lasso path from X^T y, X^T X, N and y^T y");
}

py::list DroppedList(const std::vector<DroppedInput>& dropped) {
  py::list out;
  for (const DroppedInput& d : dropped) out.append(py::make_tuple(d.name, d.reason));
  return out;
}

// (model, fit summary or None) of a model file or text.
py::tuple ModelAndSummary(std::unique_ptr<ForwardModel> model, FitSummary fit) {
  return py::make_tuple(std::move(model), SummaryOrNone(std::move(fit)));
}

void BindForwardModel(py::module_& m) {
  py::class_<OutputFit>(m, "OutputFit", "How one output's model was chosen")
      .def_readonly("target", &OutputFit::target)
      .def_readonly("criterion_value", &OutputFit::criterion_value)
      .def_readonly("alpha", &OutputFit::alpha)
      .def_readonly("df", &OutputFit::df, "ridge: effective degrees of freedom (NaN: lasso)")
      .def_readonly("rss", &OutputFit::rss)
      .def_readonly("r2", &OutputFit::r2)
      .def_readonly("knots", &OutputFit::knots);

  py::class_<FitSummary>(m, "FitSummary", "What a fit chose and measured (its provenance)")
      .def_property_readonly("method",
                             [](const FitSummary& f) { return std::string(ToString(f.method)); })
      .def_property_readonly("criterion",
                             [](const FitSummary& f) {
                               return f.method == FitMethod::kRidge
                                          ? std::string("gcv")
                                          : std::string(ToString(f.criterion));
                             })
      .def_readonly("standardize", &FitSummary::standardize)
      .def_property_readonly("dropped", [](const FitSummary& f) { return DroppedList(f.dropped); })
      .def_readonly("samples", &FitSummary::samples)
      .def_readonly("outputs", &FitSummary::outputs)
      .def_property_readonly("timing", [](const FitSummary& f) { return TimingDict(f.timing); })
      .def_readonly("growth", &FitSummary::growth,
                    "a grown library's rounds (basis_growth.h); empty for a given library")
      .def_readonly("growth_stop", &FitSummary::growth_stop, "why growing stopped, or ''");

  py::class_<GrowthRound>(m, "GrowthRound", "One round of growing the library")
      .def_readonly("features", &GrowthRound::features)
      .def_readonly("candidates", &GrowthRound::candidates)
      .def_readonly("added", &GrowthRound::added)
      .def_readonly("criterion", &GrowthRound::criterion, "summed over the outputs")
      .def_readonly("accepted", &GrowthRound::accepted)
      .def_readonly("seconds", &GrowthRound::seconds)
      .def_readonly("added_features", &GrowthRound::added_features)
      .def("__repr__", [](const GrowthRound& g) {
        return "<cml.GrowthRound: " + std::to_string(g.features) + " features, " +
               std::to_string(g.added) + " added, criterion " + std::to_string(g.criterion) +
               (g.accepted ? "" : ", not kept") + ">";
      });

  py::class_<GrowthOptions>(m, "GrowthOptions", "Bounds of growing the library (basis_growth.h)")
      .def(py::init<>())
      .def_readwrite("max_rounds", &GrowthOptions::max_rounds)
      .def_readwrite("features_per_round", &GrowthOptions::features_per_round,
                     "0: 4 per output, at least 8")
      .def_readwrite("max_features", &GrowthOptions::max_features)
      .def_readwrite("max_candidates", &GrowthOptions::max_candidates)
      .def_readwrite("min_improvement", &GrowthOptions::min_improvement)
      .def("validate", &GrowthOptions::Validate);

  py::class_<ForwardModel>(m, "Model",
                           "A learned forward model y = f(s, a) + eps of any kind (constant)")
      .def_property_readonly("kind", &ForwardModel::kind)
      .def_property_readonly("state", &ForwardModel::state_names)
      .def_property_readonly("action", &ForwardModel::action_names)
      .def_property_readonly("action_kinds",
                             [](const ForwardModel& mo) { return ToStrings(mo.action_kinds()); })
      .def_property_readonly("output_names", &ForwardModel::output_names)
      .def_property_readonly("noise_covariance", &ForwardModel::noise_covariance)
      .def_property_readonly("input_min", &ForwardModel::input_min)
      .def_property_readonly("input_max", &ForwardModel::input_max)
      .def("predict", &PredictRows, "S"_a, "A"_a,
           "Predicted next values (n x n_y) for rows of S, A")
      .def(
          "jacobian_action",
          [](const ForwardModel& mo, const DoubleArray& S, const DoubleArray& A) {
            return JacobianRows(mo, S, A, true);
          },
          "S"_a, "A"_a, "d y / d a (n x n_y x n_a) for rows of S, A")
      .def(
          "jacobian_state",
          [](const ForwardModel& mo, const DoubleArray& S, const DoubleArray& A) {
            return JacobianRows(mo, S, A, false);
          },
          "S"_a, "A"_a, "d y / d s (n x n_y x n_s) for rows of S, A")
      .def("in_training_domain", &InDomainRows, "S"_a, "A"_a, "margin"_a = 0.0,
           "Whether the model trusts each row (the training box widened by margin)")
      .def(
          "save",
          [](const ForwardModel& mo, const std::filesystem::path& path) {
            io::SaveModel(mo, path.string());
          },
          "path"_a, "Writes the model file (atomically), of any kind; cml.load reads it")
      .def(
          "to_json", [](const ForwardModel& mo) { return io::ModelToJson(mo); },
          "The model file's text")
      .def("__repr__", [](const ForwardModel& mo) {
        return "<cml.Model " + std::string(mo.kind()) + ": " + std::to_string(mo.num_state()) +
               " state, " + std::to_string(mo.num_action()) + " action, " +
               std::to_string(mo.num_outputs()) + " outputs>";
      });

  py::class_<OutputModel>(m, "OutputModel", "One output's row of a feature model")
      .def_readonly("target", &OutputModel::target)
      .def_readonly("intercept", &OutputModel::intercept)
      .def_readonly("coefficients", &OutputModel::coefficients)
      .def_readonly("selected", &OutputModel::selected);

  py::class_<FeatureModel, ForwardModel>(m, "FeatureModel",
                                         "A model linear in features, y = W psi(s, a) + b")
      .def_property_readonly("outputs", [](const FeatureModel& mo) { return mo.data().outputs; })
      .def_property_readonly(
          "target_mode",
          [](const FeatureModel& mo) { return std::string(ToString(mo.data().target_mode)); })
      .def_property_readonly(
          "degree",
          [](const FeatureModel& mo) -> py::object {
            if (mo.data().degree == 0) return py::none();
            return py::int_(mo.data().degree);
          },
          "the polynomial library's degree; None for another library")
      .def_property_readonly(
          "basis", [](const FeatureModel& mo) { return mo.basis().ToString(); },
          "the feature library's specification (canonical: cml.Basis reads it back)")
      .def_property_readonly(
          "library", [](const FeatureModel& mo) { return mo.basis(); },
          "the feature library (a cml.Basis, a copy)")
      .def_property_readonly("num_features", &FeatureModel::num_features)
      .def_property_readonly("feature_names",
                             [](const FeatureModel& mo) { return mo.basis().feature_names(); })
      .def_property_readonly("powers", [](const FeatureModel& mo) { return mo.basis().powers(); })
      .def_property_readonly("W", &FeatureModel::W, py::return_value_policy::reference_internal,
                             "coefficients (n_y x k), original units: a read-only view, no copy")
      .def_property_readonly("b", &FeatureModel::b, py::return_value_policy::reference_internal,
                             "intercepts (n_y): a read-only view, no copy")
      .def("__repr__", [](const FeatureModel& mo) {
        return "<cml.FeatureModel: " + std::to_string(mo.num_state()) + " state, " +
               std::to_string(mo.num_action()) + " action, " + std::to_string(mo.num_features()) +
               " features, " + std::to_string(mo.num_outputs()) + " outputs>";
      });

  m.def(
      "load_model",
      [](const std::string& path) {
        FitSummary fit;
        std::unique_ptr<ForwardModel> model = io::LoadModel(path, &fit);
        return ModelAndSummary(std::move(model), std::move(fit));
      },
      "path"_a, "Reads and validates a model file: (Model, FitSummary or None)");
  m.def(
      "model_from_json",
      [](const std::string& text, const std::string& source) {
        FitSummary fit;
        std::unique_ptr<ForwardModel> model = io::ModelFromJson(text, source, &fit);
        return ModelAndSummary(std::move(model), std::move(fit));
      },
      "text"_a, "source"_a = "<string>", "Model JSON text: (Model, FitSummary or None)");
  m.def(
      "model_to_json",
      [](const ForwardModel& model, const FitSummary* fit) { return io::ModelToJson(model, fit); },
      "model"_a, "fit"_a = nullptr, "The model file's text");
  m.def(
      "save_model",
      [](const ForwardModel& model, const std::string& path, const FitSummary* fit) {
        io::SaveModel(model, path, fit);
      },
      "model"_a, "path"_a, "fit"_a = nullptr, "Writes a model file atomically");

  py::class_<FitOptions>(m, "FitOptions", "Options of a fit (see fit.h)")
      .def(py::init<>())
      .def_readwrite("degree", &FitOptions::degree)
      .def_readwrite("basis", &FitOptions::basis,
                     "the feature library's specification; '': poly:<degree>")
      .def_property(
          "method", [](const FitOptions& o) { return std::string(ToString(o.method)); },
          [](FitOptions& o, const std::string& s) { o.method = ParseFitMethod(s); },
          "lasso (the paper's) or ridge (penalty by GCV)")
      .def_property(
          "criterion", [](const FitOptions& o) { return std::string(ToString(o.criterion)); },
          [](FitOptions& o, const std::string& s) { o.criterion = ParseCriterion(s); })
      .def_readwrite("standardize", &FitOptions::standardize)
      .def_property(
          "target_mode", [](const FitOptions& o) { return std::string(ToString(o.target_mode)); },
          [](FitOptions& o, const std::string& s) { o.target_mode = ParseTargetMode(s); })
      .def_readwrite("constant_tolerance", &FitOptions::constant_tolerance)
      .def_readwrite("keep_constant_inputs", &FitOptions::keep_constant_inputs)
      .def_property(
          "action_kinds", [](const FitOptions& o) { return ToStrings(o.action_kinds); },
          [](FitOptions& o, const std::vector<std::string>& kinds) {
            o.action_kinds = ParseActionKinds(kinds);
          },
          "per action given to the fit: velocity or torque (empty: every action velocity)")
      .def_property(
          "max_steps", [](const FitOptions& o) { return o.lars.max_steps; },
          [](FitOptions& o, int steps) { o.lars.max_steps = steps; },
          "upper bound on LARS steps per output; 0: 8 k")
      .def_property(
          "path_stop", [](const FitOptions& o) { return std::string(ToString(o.path_stop)); },
          [](FitOptions& o, const std::string& s) { o.path_stop = ParsePathStop(s); },
          "where each lasso path ends: auto (default), capped, bound or full (criterion.h)")
      .def_readwrite(
          "threads", &FitOptions::threads,
          "outputs solved at once; 0: one per core from 256 features on, one below (the model "
          "does not depend on it)")
      .def("validate", &FitOptions::Validate, "Raises ValueError naming the first bad option")
      .def("__repr__", [](const FitOptions& o) {
        return "<cml.FitOptions basis " + o.BasisSpec() + ", criterion " + ToString(o.criterion) +
               ", target mode " + ToString(o.target_mode) + ">";
      });

  m.def("fit", &FitArrays, "S"_a, "A"_a, "Y"_a, "state"_a, "action"_a, "targets"_a,
        "options"_a = FitOptions{}, "with_paths"_a = true,
        "Fits a model from arrays; returns (FeatureModel, FitSummary, [OutputPath]); paths "
        "are the lasso's (with_paths must be False for ridge)");
  m.def("grow_basis", &GrowArrays, "S"_a, "A"_a, "Y"_a, "state"_a, "action"_a, "targets"_a,
        "options"_a = FitOptions{}, "growth"_a = GrowthOptions{},
        "Grows the library from options.basis on arrays; returns (FeatureModel, FitSummary) "
        "with the rounds in FitSummary.growth");
  m.def("grow_basis_log", &GrowLog, "path"_a, "state"_a, "action"_a,
        "targets"_a = std::vector<std::string>{}, "options"_a = FitOptions{},
        "growth"_a = GrowthOptions{}, "gap_ratio"_a = 1.5,
        "Grows the library on a CSV log's transitions (as cml fit --grow); returns "
        "(FeatureModel, FitSummary, read statistics)");
  m.def("fit_log", &FitLog, "path"_a, "state"_a, "action"_a,
        "targets"_a = std::vector<std::string>{}, "options"_a = FitOptions{}, "with_paths"_a = true,
        "gap_ratio"_a = 1.5,
        "Fits a model from a CSV log (as `cml fit`); returns (FeatureModel, FitSummary, "
        "[OutputPath], read statistics)");
}

void BindBasis(py::module_& m) {
  py::class_<Basis> basis(
      m, "Basis",
      "A feature library over named inputs: Basis(names, 2) is poly:2, Basis(names, "
      "\"poly:2 + trig(q1):1 * poly:1\") any library (docs/learning.md)");
  basis.def(py::init<std::vector<std::string>, int>(), "input_names"_a, "degree"_a)
      .def(py::init<std::vector<std::string>, std::string_view>(), "input_names"_a, "spec"_a)
      .def_property_readonly("spec", &Basis::ToString,
                             "canonical specification (reads back to the same features)")
      .def_property_readonly(
          "degree",
          [](const Basis& b) -> py::object {
            if (b.degree() == 0) return py::none();
            return py::int_(b.degree());
          },
          "D for poly:D, None for another library")
      .def_property_readonly("num_inputs", &Basis::num_inputs)
      .def_property_readonly("num_features", &Basis::num_features)
      .def_property_readonly("input_names", &Basis::input_names)
      .def_property_readonly("powers", &Basis::powers, py::return_value_policy::reference_internal,
                             "exponents of the power factors (k x n_z)")
      .def_property_readonly("feature_names", &Basis::feature_names)
      .def(
          "evaluate",
          [](const Basis& b, const DoubleArray& Z) {
            const StridedMatrix z = MatrixView(Z, "evaluate: Z");
            RequireColumns(z, b.num_inputs(), "evaluate: Z", "one per input");
            // Written in place into a Fortran-ordered result.
            py::array_t<double, py::array::f_style> psi(
                {z.rows(), static_cast<Eigen::Index>(b.num_features())});
            Eigen::Map<Eigen::MatrixXd> out(psi.mutable_data(), z.rows(), b.num_features());
            b.EvaluateRows(z, out);
            return psi;
          },
          "Z"_a, "Features psi (n x k, Fortran order) of the rows of Z")
      .def(
          "jacobian",
          [](const Basis& b, const DoubleArray& z) {
            const StridedVector zv = VectorView(z, "jacobian: z");
            if (zv.size() != b.num_inputs()) {
              throw Error("jacobian: expected " + std::to_string(b.num_inputs()) + " inputs, got " +
                          std::to_string(zv.size()));
            }
            Eigen::MatrixXd J(b.num_features(), b.num_inputs());
            b.Jacobian(Eigen::VectorXd(zv), J);
            return J;
          },
          "z"_a, "d psi / d z (k x n_z) at z")
      .def("__repr__", [](const Basis& b) {
        return "<cml.Basis '" + b.ToString() + "': " + std::to_string(b.num_features()) +
               " features over " + std::to_string(b.num_inputs()) + " inputs>";
      });
  // The name of the class when it held monomials only: the same class.
  m.attr("PolynomialBasis") = basis;
}

}  // namespace

void BindModel(py::module_& m) {
  // The accepted names of the fit's options (the C++ name tables).
  m.attr("CRITERIA") = CriterionNames();
  m.attr("FIT_METHODS") = FitMethodNames();
  m.attr("TARGET_MODES") = TargetModeNames();
  m.attr("ACTION_KINDS") = ActionKindNames();
  BindBasis(m);
  BindPaths(m);
  BindForwardModel(m);
}

}  // namespace cml::python
