// Changing contexts on the paper's uBot (issue 18, docs/contexts.md): the ramp experiment
// (ramp.h) with a knob changed mid-run, its learned arms driven by a frozen model, a model
// refitted while acting (from nothing, or bootstrapped from the exploration's statistics), or
// the oracle; and how many samples of a new context a learner needs to predict it well, from
// scratch against bootstrapped.
//
// A seed's model is the paper's (ExploreAndFit on PaperModelSpec): degree 2 over the uBot's
// sensed states less the wheel angles and the two shoulder actions, explored on flat ground.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "cml/online_statistics.h"
#include "cml/sim/plant.h"
#include "cml/sim/ramp.h"
#include "cml/sim/study.h"

namespace cml::sim {

// A context: the knobs that change at the change time (RampChange.t_s is replaced by it).
struct RampContext {
  std::string name, description;
  std::vector<RampChange> changes;
};

// The uBot contexts, in this order: payload (1 kg at the end of each forearm),
// slippery (the wheels' contact friction to a third), steeper (the slope from 10 to 15 deg),
// weak_motor (the left wheel motor at 60 % strength); every change at change_s.
std::vector<RampContext> UbotContexts(double change_s);

// What drives the arms: the seed's model frozen; refitted while acting from nothing (online)
// or from the exploration's statistics (bootstrapped); the oracle (ramp.h RampArms).
enum class ContextArms { kFrozen, kOnline, kBootstrapped, kOracle };
inline constexpr ContextArms kAllContextArms[] = {ContextArms::kFrozen, ContextArms::kOnline,
                                                  ContextArms::kBootstrapped, ContextArms::kOracle};
std::string_view ToString(ContextArms arms);  // "frozen", "online", "bootstrapped", "oracle"

struct ContextStudyOptions {
  double explore_seconds = 240.0;  // the paper's 4 minutes, per seed
  double change_s = 10.0;          // in (0, ramp.seconds - ramp.final_window_s)
  // The ramp experiment (the paper's: 10 deg, its controller); 30 s; changes set per context.
  RampOptions ramp = [] {
    RampOptions r;
    r.seconds = 30.0;
    return r;
  }();
  // The learner of online and bootstrapped: forgetting with T = 10 s (sample_period: the
  // plant's action period, set by the study), refits at 2 Hz within the tick (deterministic).
  MemoryOptions memory;
  double refit_hz = 2.0;
  // The prior's weight in samples; 0: the memory's settled weight (docs/contexts.md).
  double prior_weight = 0.0;
  // The learning curve (MeasureLearningCurve): a training stream and a held-out log, each an
  // exploration of the new context on the ramp, of these lengths; refits at curve_refit_hz.
  double curve_seconds = 60.0, heldout_seconds = 60.0;
  double curve_refit_hz = 1.0;

  // Throws cml::Error naming the first bad field.
  void Validate() const;
};

// The study spec ExploreAndFit takes for the paper's model on the uBot plant.
StudySpec PaperModelSpec(const Plant& plant, double explore_seconds);

// Checks the plant for the ramp and every context's knobs and values, and the options.
// Throws cml::Error naming the context.
void CheckContexts(const Plant& plant, const std::vector<RampContext>& contexts,
                   const ContextStudyOptions& options);

// One context under one controller: the learned-arms condition of the ramp experiment with the
// context's changes at options.change_s. Online and bootstrapped make their learner here.
RampRun RunContext(const Plant& plant, const StudyModel& model, const RampContext& context,
                   ContextArms arms, const ContextStudyOptions& options);

// Held-out one-step error of learners fed a new context's samples, after each refit.
// The context's knobs are set from the start (the change's values) on the ramp's slope; the
// training stream and the held-out log are two explorations of it (the plant's own scheme:
// random shoulder actions, the default LQR, from the ramp's start; seeds 1000 + seed and
// 2000 + seed). Two learners of the model's shape and memory kAll (every sample, weight 1)
// take the stream sample by sample: from scratch, and bootstrapped from the model's prior at
// the study's prior weight. error: RMS over the held-out transitions and the ramp objective's
// variables of y - f(z) (rad/s); reference_error that of a batch fit on the whole stream,
// frozen_error that of the seed's frozen model.
struct LearningCurve {
  std::vector<long> samples;                  // samples taken at each refit
  std::vector<double> scratch, bootstrapped;  // held-out error after it (NaN: no model yet)
  double reference_error = 0.0, frozen_error = 0.0;
  long stream_samples = 0, heldout_samples = 0;
};
LearningCurve MeasureLearningCurve(const Plant& plant, const StudyModel& model,
                                   const RampContext& context, const ContextStudyOptions& options,
                                   std::uint64_t seed);

// The fewest samples after which error <= level at a refit (-1: never).
long SamplesToReach(const std::vector<long>& samples, const std::vector<double>& error,
                    double level);

// A context run's series as CSV: t, ground_position_m, ground_speed_mps, slip_mps, pitch,
// wheel_left_vel, wheel_right_vel, shoulder_left_pos, shoulder_right_pos, prediction_error
// (empty for the oracle), model_version (0 frozen), controller_status.
std::string FormatContextCsv(const RampSeries& series);

}  // namespace cml::sim
