// Changing contexts on the paper's uBot (contexts.h): the ramp experiment with a mid-run change
// under four arm controllers, and the learning curve of a new context.
#include "cml/sim/contexts.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>

#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/online_learner.h"
#include "cml/sim/plant_exploration.h"

namespace cml::sim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kSlopeKnob = "slope_deg";

void Require(bool ok, const std::string& message) {
  if (!ok) throw Error("ContextStudyOptions." + message);
}

std::string Text(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return {buffer, result.ptr};
}

// The memory with the plant's sample period.
MemoryOptions MemoryFor(const Plant& plant, MemoryOptions memory) {
  memory.sample_period = plant.action_period_s();
  return memory;
}

// The options' ramp with the context's changes at the change time.
RampOptions ContextRamp(const RampContext& context, const ContextStudyOptions& options) {
  RampOptions ramp = options.ramp;
  ramp.changes = context.changes;
  for (RampChange& c : ramp.changes) c.t_s = options.change_s;
  return ramp;
}

// The prior's weight: the options', or the memory's settled weight.
double PriorWeight(const MemoryOptions& memory, const ContextStudyOptions& options) {
  return options.prior_weight > 0.0 ? options.prior_weight : memory.SettledWeight();
}

std::unique_ptr<OnlineLearner> MakeLearner(const FeatureModel& model, const MemoryOptions& memory,
                                           double refit_hz, const OnlinePrior* prior) {
  return std::make_unique<OnlineLearner>(model.state_names(), model.action_names(),
                                         model.output_names(),
                                         LearnerOptionsFor(model, memory, refit_hz, false), prior);
}

// Transitions of an exploration over the model's inputs and outputs.
struct Transitions {
  Eigen::MatrixXd z, y;
};
Transitions ModelTransitions(const ExplorationLog& log, const Plant& plant,
                             const ForwardModel& model) {
  const TransitionSet in = LogTransitions(log, plant, model.state_names(), model.action_names());
  const TransitionSet out = LogTransitions(log, plant, model.output_names(), model.action_names());
  return {in.Z, out.Y};
}

// An exploration of the context's final knobs on the ramp, from the ramp's start.
ExplorationLog ExploreContext(const Plant& plant, const RampContext& context,
                              const ContextStudyOptions& options, double seconds,
                              std::uint64_t seed) {
  PlantRun run(plant);
  run.SetKnob(kSlopeKnob, options.ramp.slope_deg);
  for (const RampChange& c : context.changes) run.SetKnob(c.knob, c.value);
  PlantExplorationOptions exploration;
  exploration.seconds = seconds;
  exploration.seed = seed;
  exploration.start = RampStartPose(plant, options.ramp);
  return ExplorePlant(run, exploration);
}

// RMS over the rows and the given outputs of y - f(z).
double HeldOutError(const ForwardModel& model, const Transitions& heldout,
                    const std::vector<int>& outputs) {
  const std::unique_ptr<ModelWorkspace> ws = model.MakeWorkspace();
  const int n_s = model.num_state();
  Eigen::VectorXd s(n_s), a(model.num_action()), y(model.num_outputs());
  double sum = 0.0;
  for (Eigen::Index i = 0; i < heldout.z.rows(); ++i) {
    s = heldout.z.row(i).head(n_s).transpose();
    a = heldout.z.row(i).tail(model.num_action()).transpose();
    model.Predict(s, a, y, *ws);
    for (int o : outputs) {
      const double e = heldout.y(i, o) - y[o];
      sum += e * e;
    }
  }
  const auto count = static_cast<double>(heldout.z.rows()) * static_cast<double>(outputs.size());
  return std::sqrt(sum / count);
}

}  // namespace

std::vector<RampContext> UbotContexts(double change_s) {
  return {
      {"payload",
       "1 kg at the end of each forearm",
       {{change_s, "hand_left_payload", 1.0}, {change_s, "hand_right_payload", 1.0}}},
      {"slippery",
       "the floor's (wheel contacts') friction from 1 to 1/3",
       {{change_s, "floor_friction", 1.0 / 3.0}}},
      {"steeper", "the slope from 10 to 15 deg", {{change_s, kSlopeKnob, 15.0}}},
      {"weak_motor",
       "the left wheel motor at 60 % strength",
       {{change_s, "wheel_left_strength", 0.6}}},
  };
}

std::string_view ToString(ContextArms arms) {
  switch (arms) {
    case ContextArms::kFrozen:
      return "frozen";
    case ContextArms::kOnline:
      return "online";
    case ContextArms::kBootstrapped:
      return "bootstrapped";
    case ContextArms::kOracle:
      return "oracle";
  }
  return "unknown";
}

void ContextStudyOptions::Validate() const {
  Require(std::isfinite(explore_seconds) && explore_seconds > 0.0 && explore_seconds <= 1e5,
          "explore_seconds: expected (0, 1e5] s, got " + Text(explore_seconds));
  ramp.Validate();
  Require(
      std::isfinite(change_s) && change_s > 0.0 && change_s < ramp.seconds - ramp.final_window_s,
      "change_s: expected a time in (0, ramp.seconds - ramp.final_window_s = " +
          Text(ramp.seconds - ramp.final_window_s) + ") s, got " + Text(change_s));
  memory.Validate();
  Require(std::isfinite(refit_hz) && refit_hz > 0.0,
          "refit_hz: expected > 0 Hz, got " + Text(refit_hz));
  Require(std::isfinite(prior_weight) && prior_weight >= 0.0,
          "prior_weight: expected samples >= 0 (0: the memory's settled weight), got " +
              Text(prior_weight));
  Require(std::isfinite(curve_seconds) && curve_seconds > 0.0 && curve_seconds <= 1e5,
          "curve_seconds: expected (0, 1e5] s, got " + Text(curve_seconds));
  Require(std::isfinite(heldout_seconds) && heldout_seconds > 0.0 && heldout_seconds <= 1e5,
          "heldout_seconds: expected (0, 1e5] s, got " + Text(heldout_seconds));
  Require(std::isfinite(curve_refit_hz) && curve_refit_hz > 0.0,
          "curve_refit_hz: expected > 0 Hz, got " + Text(curve_refit_hz));
}

StudySpec PaperModelSpec(const Plant& plant, double explore_seconds) {
  StudySpec spec;
  spec.name = "paper_model";
  spec.plant = plant.source();
  spec.explore_seconds = explore_seconds;
  spec.degree = 2;
  for (const std::string& name : plant.state_names()) {
    if (name != "wheel_left_pos" && name != "wheel_right_pos") spec.state.push_back(name);
  }
  spec.action = {"shoulder_left_vel_ref", "shoulder_right_vel_ref"};
  return spec;
}

void CheckContexts(const Plant& plant, const std::vector<RampContext>& contexts,
                   const ContextStudyOptions& options) {
  options.Validate();
  MemoryFor(plant, options.memory).Validate();
  for (const RampContext& context : contexts) {
    try {
      CheckRampPlant(plant, ContextRamp(context, options));
    } catch (const Error& e) {
      throw Error("context " + Quoted(context.name) + ": " + e.what());
    }
  }
}

RampRun RunContext(const Plant& plant, const StudyModel& model, const RampContext& context,
                   ContextArms arms, const ContextStudyOptions& options) {
  const RampOptions ramp = ContextRamp(context, options);
  const MemoryOptions memory = MemoryFor(plant, options.memory);
  std::optional<OnlinePrior> prior;
  if (arms == ContextArms::kBootstrapped) {
    prior = model.prior;
    prior->weight = PriorWeight(memory, options);
  }
  std::unique_ptr<OnlineLearner> learner;
  if (arms == ContextArms::kOnline || arms == ContextArms::kBootstrapped) {
    learner = MakeLearner(*model.model, memory, options.refit_hz, prior ? &*prior : nullptr);
  }
  RampArms driven;
  driven.learner = learner.get();
  driven.oracle = arms == ContextArms::kOracle;
  return RunRampCondition(plant, *model.model, ramp, RampCondition::kLearnedArms, driven);
}

LearningCurve MeasureLearningCurve(const Plant& plant, const StudyModel& model,
                                   const RampContext& context, const ContextStudyOptions& options,
                                   std::uint64_t seed) {
  const FeatureModel& frozen = *model.model;
  const Transitions stream = ModelTransitions(
      ExploreContext(plant, context, options, options.curve_seconds, 1000 + seed), plant, frozen);
  const Transitions heldout = ModelTransitions(
      ExploreContext(plant, context, options, options.heldout_seconds, 2000 + seed), plant, frozen);
  // The error is measured on the ramp objective's variables.
  std::vector<int> outputs;
  for (const ObjectiveTerm& term : options.ramp.objective.terms) {
    const int o = frozen.OutputIndex(term.variable);
    if (o < 0)
      throw Error("MeasureLearningCurve: the model has no output " + Quoted(term.variable));
    outputs.push_back(o);
  }
  MemoryOptions memory;
  memory.kind = MemoryKind::kAll;
  memory.sample_period = plant.action_period_s();
  OnlinePrior prior = model.prior;
  prior.weight = PriorWeight(MemoryFor(plant, options.memory), options);
  const std::unique_ptr<OnlineLearner> scratch =
      MakeLearner(frozen, memory, options.curve_refit_hz, nullptr);
  const std::unique_ptr<OnlineLearner> bootstrapped =
      MakeLearner(frozen, memory, options.curve_refit_hz, &prior);

  LearningCurve curve;
  curve.stream_samples = stream.z.rows();
  curve.heldout_samples = heldout.z.rows();
  curve.frozen_error = HeldOutError(frozen, heldout, outputs);
  const auto error_of = [&](OnlineLearner& learner) {
    learner.Update();
    const auto m = learner.model();
    return m ? HeldOutError(*m, heldout, outputs) : kNaN;
  };
  const int period = scratch->refit_period_samples();
  for (Eigen::Index i = 0; i < stream.z.rows(); ++i) {
    scratch->AddSample(stream.z.row(i).transpose(), stream.y.row(i).transpose());
    bootstrapped->AddSample(stream.z.row(i).transpose(), stream.y.row(i).transpose());
    if ((i + 1) % period != 0) continue;
    curve.samples.push_back(static_cast<long>(i + 1));
    curve.scratch.push_back(error_of(*scratch));
    curve.bootstrapped.push_back(error_of(*bootstrapped));
  }
  // The reference: one batch fit on the whole stream, the model's library and options.
  OnlineLearnerOptions fit = LearnerOptionsFor(frozen, memory, options.curve_refit_hz, false);
  ModelBuilder builder(frozen.state_names(), frozen.action_names(), frozen.output_names(), fit.fit);
  builder.AddRows(stream.z, stream.y);
  curve.reference_error = HeldOutError(builder.Fit(), heldout, outputs);
  return curve;
}

long SamplesToReach(const std::vector<long>& samples, const std::vector<double>& error,
                    double level) {
  for (std::size_t i = 0; i < samples.size() && i < error.size(); ++i) {
    if (error[i] <= level) return samples[i];
  }
  return -1;
}

std::string FormatContextCsv(const RampSeries& series) {
  std::string out =
      "t,ground_position_m,ground_speed_mps,slip_mps,pitch,wheel_left_vel,wheel_right_vel,"
      "shoulder_left_pos,shoulder_right_pos,prediction_error,model_version,controller_status\n";
  const auto number = [&out](double value) {
    if (std::isfinite(value)) out += Text(value);
    out += ',';
  };
  for (std::size_t i = 0; i < series.size(); ++i) {
    for (double value :
         {series.t[i], series.ground_position_m[i], series.ground_speed_mps[i], series.slip_mps[i],
          series.pitch_rad[i], series.wheel_left_vel[i], series.wheel_right_vel[i],
          series.shoulder_left_pos[i], series.shoulder_right_pos[i]}) {
      number(value);
    }
    number(i < series.prediction_error.size() ? series.prediction_error[i] : kNaN);
    number(i < series.model_version.size() ? series.model_version[i] : 0.0);
    out += series.controller_status[i].empty() ? "none" : series.controller_status[i];
    out += '\n';
  }
  return out;
}

}  // namespace cml::sim
