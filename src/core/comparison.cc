#include "cml/comparison.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "cml/error.h"

namespace cml {
namespace {

int IndexOf(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

std::string Size(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

}  // namespace

void TransitionSet::Validate() const {
  const auto n_s = static_cast<Eigen::Index>(state.size());
  const auto n_z = n_s + static_cast<Eigen::Index>(action.size());
  if (state.empty()) throw Error("transitions: expected at least one state");
  if (Z.cols() != n_z) {
    throw Error("transitions: Z: expected " + std::to_string(n_z) + " columns, got " +
                std::to_string(Z.cols()));
  }
  if (Y.rows() != Z.rows() || Y.cols() != n_s) {
    throw Error("transitions: Y: expected " + Size(Z.rows(), n_s) + ", got " +
                Size(Y.rows(), Y.cols()));
  }
  if (static_cast<Eigen::Index>(continues.size()) != Z.rows()) {
    throw Error("transitions: continues: expected " + std::to_string(Z.rows()) + " flags, got " +
                std::to_string(continues.size()));
  }
  if (!action_kinds.empty() && action_kinds.size() != action.size()) {
    throw Error("transitions: action_kinds: expected " + std::to_string(action.size()) +
                " kinds, got " + std::to_string(action_kinds.size()));
  }
  if (!Z.allFinite() || !Y.allFinite()) throw Error("transitions: a value is not finite");
}

TransitionSet MakeTransitionSet(std::vector<std::string> state, std::vector<std::string> action,
                                Eigen::MatrixXd Z, Eigen::MatrixXd Y) {
  TransitionSet set{std::move(state), std::move(action), std::move(Z), std::move(Y), {}, {}};
  set.continues.assign(static_cast<std::size_t>(set.Z.rows()), 0);
  set.Validate();
  const auto n_s = static_cast<Eigen::Index>(set.state.size());
  // Row i + 1 continues row i when its state is exactly row i's next state.
  for (Eigen::Index i = 0; i + 1 < set.Z.rows(); ++i) {
    set.continues[i] = set.Z.row(i + 1).head(n_s) == set.Y.row(i) ? 1 : 0;
  }
  return set;
}

TransitionSet SliceRows(const TransitionSet& set, long begin, long end) {
  if (begin < 0 || end > set.rows() || begin >= end) {
    throw Error("transitions: rows [" + std::to_string(begin) + ", " + std::to_string(end) +
                ") are not within the " + std::to_string(set.rows()) + " rows");
  }
  TransitionSet part{set.state,
                     set.action,
                     set.Z.middleRows(begin, end - begin),
                     set.Y.middleRows(begin, end - begin),
                     std::vector<char>(set.continues.begin() + begin, set.continues.begin() + end),
                     set.action_kinds};
  part.continues.back() = 0;
  return part;
}

TimeSplit SplitByTime(const TransitionSet& set, double train_fraction) {
  if (!(train_fraction > 0.0 && train_fraction < 1.0)) {
    throw Error("split: expected a train fraction in (0, 1), got " +
                std::to_string(train_fraction));
  }
  const auto train_rows =
      static_cast<long>(std::floor(train_fraction * static_cast<double>(set.rows())));
  if (train_rows < 1 || train_rows >= set.rows()) {
    throw Error("split: " + std::to_string(set.rows()) + " rows leave no train or no test rows");
  }
  return {SliceRows(set, 0, train_rows), SliceRows(set, train_rows, set.rows())};
}

TransitionSet WithoutConstantInputs(const TransitionSet& set, const TransitionSet& on,
                                    double tolerance, std::vector<std::string>* dropped) {
  const int n_s = static_cast<int>(set.state.size());
  std::vector<int> kept;
  TransitionSet out;
  for (int j = 0; j < static_cast<int>(set.Z.cols()); ++j) {
    const double lo = on.Z.col(j).minCoeff(), hi = on.Z.col(j).maxCoeff();
    const bool constant = hi - lo <= tolerance * std::max(std::abs(lo), std::abs(hi));
    const std::string& name = j < n_s ? set.state[j] : set.action[j - n_s];
    if (constant) {
      if (dropped) dropped->push_back(name);
      continue;
    }
    kept.push_back(j);
    (j < n_s ? out.state : out.action).push_back(name);
    if (j >= n_s && !set.action_kinds.empty())
      out.action_kinds.push_back(set.action_kinds[j - n_s]);
  }
  // A state goes with its target: the target columns are the kept state columns.
  std::vector<int> kept_states;
  for (int j : kept) {
    if (j < n_s) kept_states.push_back(j);
  }
  out.Z = set.Z(Eigen::all, kept);
  out.Y = set.Y(Eigen::all, kept_states);
  out.continues = set.continues;
  return out;
}

Eigen::VectorXd NormalizedMse(const Eigen::Ref<const Eigen::MatrixXd>& predicted,
                              const Eigen::Ref<const Eigen::MatrixXd>& target) {
  if (predicted.rows() != target.rows() || predicted.cols() != target.cols()) {
    throw Error("nMSE: predictions are " + Size(predicted.rows(), predicted.cols()) + ", targets " +
                Size(target.rows(), target.cols()));
  }
  if (target.rows() == 0) throw Error("nMSE: no rows");
  const auto n = static_cast<double>(target.rows());
  Eigen::VectorXd nmse(target.cols());
  for (Eigen::Index j = 0; j < target.cols(); ++j) {
    const double variance = (target.col(j).array() - target.col(j).mean()).square().sum() / n;
    const double mse = (predicted.col(j) - target.col(j)).squaredNorm() / n;
    nmse[j] = variance > 0.0 ? mse / variance : std::numeric_limits<double>::quiet_NaN();
  }
  return nmse;
}

ModelColumns FindModelColumns(const ForwardModel& model, const TransitionSet& set) {
  ModelColumns c;
  const int n_s = static_cast<int>(set.state.size());
  for (const std::string& name : model.state_names()) {
    const int j = IndexOf(set.state, name);
    if (j < 0) throw Error("model state '" + name + "' is not a state of the transitions");
    c.state.push_back(j);
    const int from = model.OutputIndex(name);
    if (from < 0) throw Error("model state '" + name + "' is not an output of the model");
    c.state_from.push_back(from);
  }
  for (const std::string& name : model.action_names()) {
    const int j = IndexOf(set.action, name);
    if (j < 0) throw Error("model action '" + name + "' is not an action of the transitions");
    c.action.push_back(n_s + j);
  }
  for (const std::string& name : model.output_names()) {
    const int j = IndexOf(set.state, name);
    if (j < 0) throw Error("model output '" + name + "' is not a target of the transitions");
    c.output.push_back(j);
  }
  return c;
}

Eigen::MatrixXd PredictOneStep(const ForwardModel& model, const TransitionSet& set) {
  const ModelColumns c = FindModelColumns(model, set);
  const auto ws = model.MakeWorkspace();
  Eigen::VectorXd s(model.num_state()), a(model.num_action()), y(model.num_outputs());
  Eigen::MatrixXd predicted(set.rows(), model.num_outputs());
  for (long i = 0; i < set.rows(); ++i) {
    s = set.Z(i, c.state).transpose();
    a = set.Z(i, c.action).transpose();
    model.Predict(s, a, y, *ws);
    predicted.row(i) = y.transpose();
  }
  return predicted;
}

std::vector<long> RolloutStarts(const TransitionSet& set, int horizon, int stride) {
  if (horizon < 1 || stride < 1) {
    throw Error("rollout: expected horizon and stride >= 1, got " + std::to_string(horizon) +
                " and " + std::to_string(stride));
  }
  // How many rows from row i on follow each other.
  std::vector<long> run(static_cast<std::size_t>(set.rows()), 1);
  for (long i = set.rows() - 2; i >= 0; --i) {
    if (set.continues[i]) run[i] = run[i + 1] + 1;
  }
  std::vector<long> starts;
  for (long i = 0; i < set.rows(); i += stride) {
    if (run[i] >= horizon) starts.push_back(i);
  }
  return starts;
}

Rollouts PredictRollouts(const ForwardModel& model, const TransitionSet& set, int horizon,
                         int stride) {
  const ModelColumns c = FindModelColumns(model, set);
  const std::vector<long> starts = RolloutStarts(set, horizon, stride);
  const auto ws = model.MakeWorkspace();
  Eigen::VectorXd s(model.num_state()), a(model.num_action()), y(model.num_outputs());
  Rollouts r{Eigen::MatrixXd(starts.size(), model.num_outputs()),
             Eigen::MatrixXd(starts.size(), model.num_outputs()), starts};
  for (std::size_t w = 0; w < starts.size(); ++w) {
    const long i = starts[w];
    s = set.Z(i, c.state).transpose();
    for (int k = 0; k < horizon; ++k) {
      // The logged action, the model's own state.
      a = set.Z(i + k, c.action).transpose();
      model.Predict(s, a, y, *ws);
      for (int m = 0; m < model.num_state(); ++m) s[m] = y[c.state_from[m]];
    }
    r.predicted.row(static_cast<Eigen::Index>(w)) = y.transpose();
    r.target.row(static_cast<Eigen::Index>(w)) = set.Y(i + horizon - 1, c.output);
  }
  return r;
}

CallTimes MeasureCallTimes(const ForwardModel& model, const TransitionSet& set, int calls) {
  if (calls < 1 || set.rows() < 1) throw Error("timing: expected calls >= 1 and rows");
  const ModelColumns c = FindModelColumns(model, set);
  const auto ws = model.MakeWorkspace();
  Eigen::VectorXd s(model.num_state()), a(model.num_action()), y(model.num_outputs());
  Eigen::MatrixXd J(model.num_outputs(), model.num_action());
  // The inputs of every row first, so that only the model's calls are timed.
  const Eigen::MatrixXd S = set.Z(Eigen::all, c.state), A = set.Z(Eigen::all, c.action);
  volatile double sink = 0.0;  // keeps the calls from being optimized away
  auto time = [&](bool jacobian, int n) {
    const auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) {
      const long i = k % set.rows();
      s = S.row(i).transpose();
      a = A.row(i).transpose();
      model.Predict(s, a, y, *ws);
      if (jacobian) model.JacobianAction(s, a, J, *ws);
      sink = sink + y[0] + (jacobian ? J(0, 0) : 0.0);
    }
    const std::chrono::duration<double, std::micro> spent =
        std::chrono::steady_clock::now() - start;
    return spent.count() / n;
  };
  // A warm-up pass, then the fastest of three passes each (the machine is shared: the minimum
  // is the least disturbed).
  time(true, std::min(calls, 100));
  CallTimes t{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  for (int pass = 0; pass < 3; ++pass) {
    t.predict_us = std::min(t.predict_us, time(false, calls));
    t.predict_jacobian_us = std::min(t.predict_jacobian_us, time(true, calls));
  }
  return t;
}

FittedClass FitModelClass(const ModelClass& model_class, const TransitionSet& train,
                          std::uint64_t seed) {
  train.Validate();
  const auto start = std::chrono::steady_clock::now();
  FittedClass fitted;
  if (model_class.learner == ModelClass::Learner::kFeatures) {
    FitOptions options = model_class.fit;
    options.action_kinds = train.action_kinds;
    ModelBuilder builder(train.state, train.action, train.state, options);
    builder.AddRows(train.Z, train.Y);
    auto model = std::make_unique<FeatureModel>(builder.Fit());
    fitted.parameters = static_cast<int>(model->num_outputs());
    for (const auto& out : model->data().outputs) {
      fitted.parameters += static_cast<int>(out.selected.size());
    }
    fitted.model = std::move(model);
  } else {
    if (model_class.lwpr_epochs < 1) {
      throw Error(model_class.name + ": expected epochs >= 1, got " +
                  std::to_string(model_class.lwpr_epochs));
    }
    LwprOptions options = model_class.lwpr;
    const auto range = [](const Eigen::MatrixXd& X) {
      Eigen::VectorXd r = X.colwise().maxCoeff() - X.colwise().minCoeff();
      return r.unaryExpr([](double v) { return v > 0.0 ? v : 1.0; }).eval();
    };
    if (options.norm_in.size() == 0) options.norm_in = range(train.Z);
    if (options.norm_out.size() == 0) options.norm_out = range(train.Y);
    Lwpr lwpr(static_cast<int>(train.Z.cols()), static_cast<int>(train.Y.cols()), options);
    const LwprFitSummary summary = lwpr.Fit(train.Z, train.Y, model_class.lwpr_epochs, seed);
    fitted.updates = summary.updates;
    fitted.parameters = lwpr.num_fields();
    ModelDescription description{train.state, train.action, train.action_kinds, train.state, {}, {},
                                 {}};
    fitted.model = std::make_unique<LwprModel>(
        MakeLwprModel(std::move(description), std::move(lwpr), train.Z, train.Y));
  }
  fitted.fit_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return fitted;
}

}  // namespace cml
