// The core of cml.LassoLarsIC (python/cml/_lasso_lars_ic.py): the LARS-lasso path of every
// column of Y on the columns of X from one shared Gram matrix, and the knot an information
// criterion chooses on each, with the GIL released while they run.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "cml/criterion.h"
#include "cml/error.h"
#include "cml/lars.h"
#include "moments.h"

namespace cml::python {
namespace {

using namespace pybind11::literals;

// What the criterion chose on one output's path.
struct OutputChoice {
  LarsPath path;
  Selection selection;
};

// The path of every output and its chosen knot. criterion: cml's name; noise_variance: the
// fixed-variance criteria's s2 when known; max_iter: LARS steps (0: the empty model only).
py::dict LassoLarsIc(const DoubleArray& X, const DoubleArray& Y, bool fit_intercept,
                     const std::string& criterion_name, std::optional<double> noise_variance,
                     int max_iter) {
  const StridedMatrix x = MatrixView(X, "LassoLarsIC: X");
  const StridedMatrix y = MatrixView(Y, "LassoLarsIC: y");
  RequireSameRows(x, y, "LassoLarsIC: X and y");
  if (x.rows() == 0 || x.cols() == 0 || y.cols() == 0) throw Error("LassoLarsIC: X or y is empty");
  if (!x.allFinite() || !y.allFinite()) {
    throw Error("LassoLarsIC: X and y must be finite (no NaN or Inf)");
  }
  if (max_iter < 0) {
    throw Error("LassoLarsIC: expected max_iter >= 0, got " + std::to_string(max_iter));
  }
  const Criterion criterion = ParseCriterion(criterion_name);
  if (criterion == Criterion::kOls) throw Error("LassoLarsIC: 'ols' selects no knot");
  const bool fixed_variance =
      criterion == Criterion::kBicFixedVariance || criterion == Criterion::kAicFixedVariance;
  LarsOptions lars;
  lars.centred = fit_intercept;
  lars.max_steps = std::max(max_iter, 1);  // the core's 0 means its default; cut below
  lars.Validate();
  const KnotCriterionOptions options{.intercept = fit_intercept, .noise_variance = noise_variance};
  const long n = static_cast<long>(x.rows());

  Moments m;
  std::vector<OutputChoice> choices;
  {
    py::gil_scoped_release release;
    m = MomentsOf(x, y, fit_intercept);
    // s2 from the least-squares fit on the Gram's rank (only when it is to be estimated);
    // RSS by the quadratic form, whose error is second order in the solve's.
    std::optional<Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>> ols;
    if (fixed_variance && !noise_variance) ols.emplace(m.gram);
    for (Eigen::Index i = 0; i < y.cols(); ++i) {
      const Eigen::VectorXd xty = m.xty.col(i);
      double ols_rss = 0.0;
      int rank = 0;
      if (ols) {
        const Eigen::VectorXd beta = ols->solve(xty);
        ols_rss = std::max(m.yty[i] - 2.0 * beta.dot(xty) + beta.dot(m.gram * beta), 0.0);
        rank = static_cast<int>(ols->rank());
      }
      OutputChoice choice{LassoPath(m.gram, xty, m.yty[i], n, lars), {}};
      if (max_iter == 0) choice.path.knots.resize(1);
      choice.selection = SelectKnot(choice.path, criterion, static_cast<double>(n), m.yty[i],
                                    ols_rss, rank, options);
      choices.push_back(std::move(choice));
    }
  }

  // Per output: the knots' alphas, criterion values, the chosen knot and its coefficients.
  py::list outputs;
  for (const OutputChoice& c : choices) {
    const std::vector<LarsKnot>& knots = c.path.knots;
    Eigen::VectorXd alphas(static_cast<Eigen::Index>(knots.size()));
    for (size_t t = 0; t < knots.size(); ++t) alphas[static_cast<Eigen::Index>(t)] = knots[t].alpha;
    const LarsKnot& chosen = knots[c.selection.knot];
    outputs.append(py::dict("alphas"_a = alphas, "criterion"_a = c.selection.values,
                            "knot"_a = c.selection.knot, "coef"_a = chosen.coefficients,
                            "noise_variance"_a = c.selection.noise_variance,
                            "steps"_a = std::min(c.path.steps, max_iter),
                            "termination"_a = std::string(ToString(c.path.termination))));
  }
  return py::dict("mean_x"_a = m.mean_x, "mean_y"_a = m.mean_y, "outputs"_a = outputs);
}

}  // namespace

void BindLassoLarsIc(py::module_& m) {
  m.def("lasso_lars_ic", &LassoLarsIc, "X"_a, "Y"_a, "fit_intercept"_a, "criterion"_a,
        "noise_variance"_a, "max_iter"_a,
        "Lasso paths of every column of Y from one Gram matrix, and each one's chosen knot");
}

}  // namespace cml::python
