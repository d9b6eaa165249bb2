// Changing contexts on the paper's uBot (contexts.h): the ramp experiment with a mid-run change
// under four arm controllers, and the learning curve of a new context.
#include "cml/sim/contexts.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>

#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/online_learner.h"
#include "cml/sim/oracle.h"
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

// The log without the last `rows` rows of every episode that ended in a failure (every
// episode but the last, and the last too when all of them failed): a fall's lead-up, where
// the wheels of a slipping robot spin up (docs/contexts.md). Counts what it dropped.
ExplorationLog WithoutFallLeadUps(const ExplorationLog& log, long rows, long& dropped) {
  dropped = 0;
  if (log.falls == 0 || rows <= 0) return log;
  const std::size_t width = log.columns.size();
  const std::size_t episode = static_cast<std::size_t>(
      std::find(log.columns.begin(), log.columns.end(), "episode") - log.columns.begin());
  const std::size_t n = log.rows();
  const double last_episode = n > 0 ? log.at(n - 1, episode) : 0.0;
  const bool last_failed = log.falls >= log.episodes;
  ExplorationLog out = log;
  out.values.clear();
  for (std::size_t begin = 0; begin < n;) {
    std::size_t end = begin;
    while (end < n && log.at(end, episode) == log.at(begin, episode)) ++end;
    const bool failed = log.at(begin, episode) != last_episode || last_failed;
    const std::size_t keep =
        failed ? (end - begin > static_cast<std::size_t>(rows) ? end - begin - rows : 0)
               : end - begin;
    out.values.insert(out.values.end(),
                      log.values.begin() + static_cast<std::ptrdiff_t>(begin * width),
                      log.values.begin() + static_cast<std::ptrdiff_t>((begin + keep) * width));
    dropped += static_cast<long>(end - begin - keep);
    begin = end;
  }
  return out;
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
    case ContextArms::kNone:
      return "none";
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
  Require(std::isfinite(fall_margin_s) && fall_margin_s >= 0.0 && fall_margin_s <= 60.0,
          "fall_margin_s: expected [0, 60] s, got " + Text(fall_margin_s));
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
  if (arms == ContextArms::kNone) {
    throw Error("RunContext: the ramp's contexts have no controller 'none' (humanoid_push's)");
  }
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
  // Both explorations without the last fall_margin_s before each fall.
  const long margin = std::lround(options.fall_margin_s / plant.action_period_s());
  LearningCurve curve;
  const ExplorationLog stream_log =
      ExploreContext(plant, context, options, options.curve_seconds, 1000 + seed);
  const ExplorationLog heldout_log =
      ExploreContext(plant, context, options, options.heldout_seconds, 2000 + seed);
  curve.stream_falls = stream_log.falls;
  curve.heldout_falls = heldout_log.falls;
  const Transitions stream = ModelTransitions(
      WithoutFallLeadUps(stream_log, margin, curve.stream_dropped_rows), plant, frozen);
  const Transitions heldout = ModelTransitions(
      WithoutFallLeadUps(heldout_log, margin, curve.heldout_dropped_rows), plant, frozen);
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

// --- humanoid_push ---

void HumanoidPushOptions::Validate() const {
  const auto require = [](bool ok, const std::string& message) {
    if (!ok) throw Error("HumanoidPushOptions." + message);
  };
  require(std::isfinite(explore_seconds) && explore_seconds > 0.0 && explore_seconds <= 1e5,
          "explore_seconds: expected (0, 1e5] s, got " + Text(explore_seconds));
  require(degree >= 1 && degree <= 3, "degree: expected 1 to 3, got " + std::to_string(degree));
  require(!state.empty(), "state: expected at least one state input");
  require(std::isfinite(seconds) && seconds > 0.0 && seconds <= 1e4,
          "seconds: expected (0, 1e4] s, got " + Text(seconds));
  require(std::isfinite(change_s) && change_s >= 0.0 && change_s < seconds,
          "change_s: expected a time in [0, seconds) s, got " + Text(change_s));
  require(std::isfinite(push_s) && push_s >= 0.0 && push_s < seconds,
          "push_s: expected a time in [0, seconds) s, got " + Text(push_s));
  require(std::isfinite(slippery_friction) && slippery_friction >= 0.0,
          "slippery_friction: expected >= 0, got " + Text(slippery_friction));
  require(std::isfinite(push_step_ns) && push_step_ns > 0.0,
          "push_step_ns: expected > 0 N s, got " + Text(push_step_ns));
  require(std::isfinite(push_ns) && push_ns >= 0.0,
          "push_ns: expected an impulse >= 0 N s, got " + Text(push_ns));
  require(std::isfinite(push_max_ns) && push_max_ns >= push_step_ns &&
              push_max_ns / push_step_ns <= 1000.0,
          "push_max_ns: expected from push_step_ns to 1000 push_step_ns, got " + Text(push_max_ns));
  memory.Validate();
  require(std::isfinite(refit_hz) && refit_hz > 0.0,
          "refit_hz: expected > 0 Hz, got " + Text(refit_hz));
  require(std::isfinite(prior_weight) && prior_weight >= 0.0,
          "prior_weight: expected samples >= 0 (0: the memory's settled weight), got " +
              Text(prior_weight));
  ParseObjectiveSpec(objective);
}

StudySpec HumanoidPushModelSpec(const Plant& plant, const HumanoidPushOptions& options) {
  StudySpec spec;
  spec.name = "humanoid_push_model";
  spec.plant = plant.source();
  spec.explore_seconds = options.explore_seconds;
  spec.degree = options.degree;
  spec.state = options.state;
  spec.action = plant.action_names();
  return spec;
}

void CheckHumanoidPush(const Plant& plant, const HumanoidPushOptions& options) {
  options.Validate();
  MemoryOptions memory = options.memory;
  memory.sample_period = plant.action_period_s();
  memory.Validate();
  const std::vector<std::string>& knobs = plant.knob_names();
  for (const std::string& knob : {options.friction_knob, options.push_knob}) {
    if (std::find(knobs.begin(), knobs.end(), knob) == knobs.end()) {
      throw Error("humanoid_push: the plant " + Quoted(plant.source()) + " has no knob " +
                  Quoted(knob));
    }
  }
  if (plant.spec()
          .knobs[static_cast<std::size_t>(std::find(knobs.begin(), knobs.end(), options.push_knob) -
                                          knobs.begin())]
          .type != KnobType::kImpulse) {
    throw Error("humanoid_push: knob " + Quoted(options.push_knob) + " is not an impulse knob");
  }
  for (const std::string& name : options.state) plant.state_index(name);
  for (const ObjectiveTerm& term : ParseObjectiveSpec(options.objective).terms) {
    if (std::find(options.state.begin(), options.state.end(), term.variable) ==
        options.state.end()) {
      throw Error("humanoid_push: objective variable " + Quoted(term.variable) +
                  " is not a model state");
    }
  }
}

PushEpisode RunPushEpisode(const Plant& plant, const StudyModel* model, ContextArms arms,
                           const HumanoidPushOptions& options, double impulse_ns) {
  if (!model && arms != ContextArms::kNone) {
    throw Error("RunPushEpisode: controller " + Quoted(std::string(ToString(arms))) +
                " needs a model");
  }
  const ObjectiveSpec objective = ParseObjectiveSpec(options.objective);
  const MemoryOptions memory = [&] {
    MemoryOptions m = options.memory;
    m.sample_period = plant.action_period_s();
    return m;
  }();
  // The controller: the model's, or the oracle's at horizon 1 looking the model's ahead.
  std::unique_ptr<OracleModel> oracle;
  std::unique_ptr<OnlineLearner> learner;
  std::optional<OnlinePrior> prior;
  std::optional<Controller> controller;
  if (arms != ContextArms::kNone) {
    const FeatureModel& learned = *model->model;
    ControllerOptions c = options.controller;
    const int n_s = learned.num_state();
    c.action_min = learned.input_min().segment(n_s, learned.num_action());
    c.action_max = learned.input_max().segment(n_s, learned.num_action());
    if (arms == ContextArms::kOracle) {
      oracle = std::make_unique<OracleModel>(plant, learned.description(),
                                             OracleModel::kDefaultRelativeStep,
                                             std::max(1, options.controller.horizon));
      c.horizon = 1;
      c.estimate_disturbance = false;
      controller.emplace(*oracle, objective, c);
    } else {
      controller.emplace(learned, objective, c);
    }
    if (arms == ContextArms::kBootstrapped) {
      prior = model->prior;
      prior->weight = options.prior_weight > 0.0 ? options.prior_weight : memory.SettledWeight();
    }
    if (arms == ContextArms::kOnline || arms == ContextArms::kBootstrapped) {
      learner = MakeLearner(learned, memory, options.refit_hz, prior ? &*prior : nullptr);
    }
  }
  EpisodeOptions episode;
  episode.seconds = options.seconds;
  episode.objective = objective;
  episode.learner = learner.get();
  const double rate = plant.spec().action_rate_hz;
  const auto period_of = [rate](double t) { return std::lround(t * rate); };
  episode.before_step = [&options, impulse_ns, change = period_of(options.change_s),
                         push = period_of(options.push_s)](PlantRun& r, long k) {
    if (k == change) r.SetKnob(options.friction_knob, options.slippery_friction);
    if (k == push && impulse_ns > 0.0) r.SetKnob(options.push_knob, impulse_ns);
  };
  if (oracle) episode = WithOracle(std::move(episode), *oracle);
  PlantRun run(plant);
  run.Reset();
  const EpisodeResult e = RunEpisode(run, episode, controller ? &*controller : nullptr);

  PushEpisode out;
  out.impulse_ns = impulse_ns;
  out.fell = e.metrics.fell;
  out.end_status = std::string(StatusName(e.metrics.status));
  out.seconds = e.metrics.seconds;
  const int roll = plant.state_index("torso_roll"), pitch = plant.state_index("torso_pitch");
  const std::size_t states_at = 1;  // record columns: t, then the states
  for (std::size_t i = 0; i < e.record.rows(); ++i) {
    const double r = e.record.at(i, states_at + static_cast<std::size_t>(roll));
    const double p = e.record.at(i, states_at + static_cast<std::size_t>(pitch));
    if (std::isfinite(r) && std::isfinite(p)) {
      out.max_tilt_rad = std::max(out.max_tilt_rad, std::hypot(r, p));
    }
  }
  out.refits = static_cast<long>(e.refits.size());
  for (const EpisodeRefit& refit : e.refits) out.failed_refits += refit.record.ok ? 0 : 1;
  return out;
}

HumanoidPushResult RunHumanoidPush(const Plant& plant, const StudyModel* model, ContextArms arms,
                                   const HumanoidPushOptions& options) {
  CheckHumanoidPush(plant, options);
  HumanoidPushResult result;
  result.largest_push_survived_ns = -1.0;
  result.first_fall_ns = kNaN;
  result.nominal = RunPushEpisode(plant, model, arms, options, options.push_ns);
  result.fell = result.nominal.fell;
  const auto rungs =
      static_cast<long>(std::floor(options.push_max_ns / options.push_step_ns + 1e-9));
  for (long i = 0; i <= rungs; ++i) {
    const double impulse = static_cast<double>(i) * options.push_step_ns;
    result.episodes.push_back(RunPushEpisode(plant, model, arms, options, impulse));
    if (result.episodes.back().fell) {
      result.first_fall_ns = impulse;
      break;
    }
    result.largest_push_survived_ns = impulse;
  }
  return result;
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
