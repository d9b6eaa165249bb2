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

#include "cml/controller.h"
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
// or from the exploration's statistics (bootstrapped); the oracle (ramp.h RampArms); none
// (the arms held at their references: humanoid_push's baseline only).
enum class ContextArms { kFrozen, kOnline, kBootstrapped, kOracle, kNone };
inline constexpr ContextArms kAllContextArms[] = {ContextArms::kFrozen, ContextArms::kOnline,
                                                  ContextArms::kBootstrapped, ContextArms::kOracle};
// "frozen", "online", "bootstrapped", "oracle", "none".
std::string_view ToString(ContextArms arms);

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
  // Both explorations of the learning curve lose the last fall_margin_s before each fall (an
  // episode ended by a failure): on the slippery ramp the wheels lose their grip there and spin
  // up to 140-210 rad/s within 0.2 s of the fall, which no model of the rolling robot predicts
  // and which dominated the held-out error (docs/contexts.md). 0: keep them.
  double fall_margin_s = 1.0;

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
// 2000 + seed), each without the last fall_margin_s before each of its falls. Two learners of the
// model's shape and memory kAll (every sample, weight 1) take the stream sample by sample: from
// scratch, and bootstrapped from the model's prior at the study's prior weight. error: RMS over the
// held-out transitions and the ramp objective's variables of y - f(z) (rad/s); reference_error that
// of a batch fit on the whole stream, frozen_error that of the seed's frozen model.
struct LearningCurve {
  std::vector<long> samples;                  // samples taken at each refit
  std::vector<double> scratch, bootstrapped;  // held-out error after it (NaN: no model yet)
  double reference_error = 0.0, frozen_error = 0.0;
  long stream_samples = 0, heldout_samples = 0;
  // Falls in each exploration, and the rows dropped before them (fall_margin_s).
  int stream_falls = 0, heldout_falls = 0;
  long stream_dropped_rows = 0, heldout_dropped_rows = 0;
};
LearningCurve MeasureLearningCurve(const Plant& plant, const StudyModel& model,
                                   const RampContext& context, const ContextStudyOptions& options,
                                   std::uint64_t seed);

// The fewest samples after which error <= level at a refit (-1: never).
long SamplesToReach(const std::vector<long>& samples, const std::vector<double>& error,
                    double level);

// --- humanoid_push: the paper's opening example on plants/humanoid.json ---
//
// The humanoid stands under its whole-body LQR; at change_s its floor turns slippery (the
// friction knob to slippery_friction), at push_s its torso is pushed (an impulse knob: a force
// of impulse / duration for the knob's duration), and the episode runs to `seconds`. The arms
// (the six arm joints' references) are held (none), or driven by the controller descending
// `objective` through a model of the arms' effect fitted on an exploration of the arms on a
// normal floor (frozen), refitted while acting from nothing (online) or from that fit's
// statistics (bootstrapped), or through the simulator's own dynamics (oracle). A ladder of
// pushes, 0, push_step_ns, 2 push_step_ns, ... up to push_max_ns, one fresh episode each,
// stops at the first fall: the largest push survived is the rung before it. `fell` is the
// episode of the nominal push (push_ns), run on its own.
struct HumanoidPushOptions {
  double explore_seconds = 60.0;  // the arms explored on a normal floor, per seed
  int degree = 1;                 // the model's library (docs/contexts.md says why 1)
  // The model's state inputs (outputs the same); its actions are the plant's six.
  std::vector<std::string> state = {"torso_roll",
                                    "torso_pitch",
                                    "root_vx",
                                    "root_vy",
                                    "root_vrx",
                                    "root_vry",
                                    "right_shoulder1",
                                    "right_shoulder2",
                                    "right_elbow",
                                    "left_shoulder1",
                                    "left_shoulder2",
                                    "left_elbow",
                                    "right_shoulder1_vel",
                                    "right_shoulder2_vel",
                                    "right_elbow_vel",
                                    "left_shoulder1_vel",
                                    "left_shoulder2_vel",
                                    "left_elbow_vel"};
  std::string objective = "torso_pitch=0,torso_roll=0,root_vrx=0,root_vry=0";
  // The controller (its defaults, horizon 3 as for the humanoid's reaching, no domain check:
  // a push takes the torso far beyond the explored box, where the controller would otherwise
  // hold the arms, docs/contexts.md); its action limits the training range. The oracle looks
  // this far ahead at controller horizon 1.
  ControllerOptions controller = [] {
    ControllerOptions c;
    c.horizon = 3;
    c.check_domain = false;
    return c;
  }();
  std::string friction_knob = "floor_friction";
  double slippery_friction = 0.1;
  double change_s = 1.0;
  std::string push_knob = "push_x";
  double push_s = 2.0;
  double seconds = 8.0;  // each episode
  double push_step_ns = 0.5, push_max_ns = 30.0;
  // The nominal push: the largest the LQR alone survives on the normal floor is 9 N s (it
  // falls at 10 N s, docs/contexts.md).
  double push_ns = 10.0;
  // The learner of online and bootstrapped (ContextStudyOptions' defaults).
  MemoryOptions memory;
  double refit_hz = 2.0;
  double prior_weight = 0.0;  // samples; 0: the memory's settled weight

  // Throws cml::Error naming the first bad field.
  void Validate() const;
};

// The study spec ExploreAndFit takes for humanoid_push's model.
StudySpec HumanoidPushModelSpec(const Plant& plant, const HumanoidPushOptions& options);

// Checks the plant's knobs and names for humanoid_push and the options. Throws cml::Error.
void CheckHumanoidPush(const Plant& plant, const HumanoidPushOptions& options);

// One episode of the ladder.
struct PushEpisode {
  double impulse_ns = 0.0;
  bool fell = false;
  std::string end_status;     // StatusName
  double seconds = 0.0;       // simulated (the fall's time when it fell)
  double max_tilt_rad = 0.0;  // the torso's largest tilt from upright, torso_roll and pitch
  long refits = 0, failed_refits = 0;
};
struct HumanoidPushResult {
  // The largest impulse of the ladder survived below the first fall (N s); -1 when it fell
  // with no push at all (the slippery floor alone).
  double largest_push_survived_ns = 0.0;
  double first_fall_ns = 0.0;         // the rung it fell at; NaN: it survived the whole ladder
  bool fell = false;                  // it fell under the nominal push
  PushEpisode nominal;                // that episode
  std::vector<PushEpisode> episodes;  // the ladder in order, the last one the fall
};

// The ladder under one controller; model may be null for kNone only.
HumanoidPushResult RunHumanoidPush(const Plant& plant, const StudyModel* model, ContextArms arms,
                                   const HumanoidPushOptions& options);
// One episode of it with the given push.
PushEpisode RunPushEpisode(const Plant& plant, const StudyModel* model, ContextArms arms,
                           const HumanoidPushOptions& options, double impulse_ns);

// A context run's series as CSV: t, ground_position_m, ground_speed_mps, slip_mps, pitch,
// wheel_left_vel, wheel_right_vel, shoulder_left_pos, shoulder_right_pos, prediction_error
// (empty for the oracle), model_version (0 frozen), controller_status.
std::string FormatContextCsv(const RampSeries& series);

}  // namespace cml::sim
