// Exploration of any plant (plant.h): every explored action follows its own seeded random
// reference, held for a random number of action steps, and every action step is logged in
// the log CSV format (docs/file-formats.md, "Log CSV"): t, episode, every state and every
// action by name.
//
// Scheme (docs/plants.md, "Exploration"): each explored action independently draws a value
// uniform in [min, max] and holds it for a whole number of action steps uniform in
// [min_hold_steps, max_hold_steps]. Then, in the plant's action order, the optional guards
// of the plant file edit the drawn values before they are applied (the log holds the applied
// ones):
// - safety: while |safety state| > max_abs, every explored action with a position is set to
//   return_gain x (middle of its box - position), clamped into [min, max], and the others to
//   their hold values (log.safety_steps counts these steps);
// - otherwise, a velocity that would carry its position out of its box within one action
//   period is cut to reach the box's edge, and that action's hold ends, so that a new value
//   is drawn at the next step (log.limit_steps counts the cut actions). For an action with a
//   rate limit (max_rate, per second: its applied value changes by at most
//   step = max_rate x period a step) "within one action period" becomes "before it can stop":
//   the velocity v must leave room for one period at v and then for braking by step a period
//   (v - step, v - 2 step, ..., 0), period x ((m + 1) v - step m (m + 1) / 2) in all with m
//   whole braking steps (m step <= v < (m + 1) step), about v^2 / (2 max_rate) + v period / 2;
//   a faster v is cut to the fastest that does. Without a rate limit this is the one-period
//   cut above, exactly.
// The uBot's shoulders are explored so: plants/ubot5.json gives the paper's scheme. The explored
// actions and their bounds are the plant file's `exploration.actions`; a plant file without an
// `exploration` section explores every action over its whole range, held for kDefaultHoldSteps.
// Actions that an `exploration` section leaves out are held at their hold value (0 clamped into the
// range). Draws come from std::mt19937_64 seeded with seed, mapped to doubles by bit operations (no
// library distributions, whose algorithms differ between standard libraries), so a seed gives the
// same log on every platform.
//
// Failures: a step that ends in a failure (PlantStatus other than ok) ends the episode; its
// last logged row is the one whose action led to the failure (so the failed state itself,
// which may not be finite, is never logged and no transition spans the failure). The run is
// then reset to the same start pose, the holds restart, and the next row starts episode + 1.
// t runs on across episodes (t = row / action rate).
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "cml/comparison.h"
#include "cml/exploration.h"
#include "cml/sim/exploration_strategy.h"
#include "cml/sim/plant.h"

namespace cml::sim {

// One row per action step, row-major: t (s, since the start of the run), episode (from 0),
// every state, every action (the plant's orders). Row t's action is applied from t to t + 1
// action period.
struct ExplorationLog {
  std::vector<std::string> columns;
  std::vector<double> values;  // rows() x columns.size()
  int episodes = 1;
  int falls = 0;                             // episodes that ended in a failure
  int safety_steps = 0;                      // action steps where the safety monitor took over
  int limit_steps = 0;                       // actions cut at a position bound
  std::vector<std::string> episode_endings;  // status name and message of each failed episode
  double safety_state_max_abs = 0.0;         // largest |safety state| logged (0 without one)

  // Per row, who chose the action and what the safety filter did (FormatCsv's columns
  // `strategy` and `filter`, docs/file-formats.md): indices into choosers and into
  // kFilterColumnValues. Empty in a log made otherwise (then FormatCsv writes neither column).
  std::vector<std::string> choosers;  // "random", "active", "developmental"
  std::vector<std::uint8_t> row_chooser, row_filter;
  // The safety filter's counts (ExplorePlant with safety_filter on).
  int filter_changes = 0;  // actions it changed (every outcome but kept)
  int least_unsafe = 0;    // of them, with nothing predicted safe (uncertified, least_unsafe)
  int fallback_steps = 0;  // steps before a first model (the fallback's small steps)
  long model_refits = 0;   // models the exploration fitted (with a filter or a strategy that
                           // uses one)
  std::vector<std::size_t> stage_starts;  // developmental: the row where each stage began

  std::size_t rows() const { return columns.empty() ? 0 : values.size() / columns.size(); }
  double at(std::size_t row, std::size_t column) const {
    return values[row * columns.size() + column];
  }
};

// Called with the fraction done (0 to 1) about every percent.
using ProgressCallback = std::function<void(double fraction)>;

// Hold steps of an action explored without an `exploration` section: the paper's [2, 12].
inline constexpr int kDefaultMinHoldSteps = 2;
inline constexpr int kDefaultMaxHoldSteps = 12;

// One explored action, resolved against the plant.
struct ExploredAction {
  int action = 0;  // index in the plant's action order
  double min = 0.0, max = 0.0;
  int min_hold_steps = kDefaultMinHoldSteps, max_hold_steps = kDefaultMaxHoldSteps;
  int position = -1;  // index of the state kept in [position_min, position_max]; -1: none
  double position_min = 0.0, position_max = 0.0;
  double max_rate = std::numeric_limits<double>::infinity();  // the action's, per second
};

// The fastest speed (>= 0) toward a box's edge room away (in the position's units) from which
// an action of this rate limit, held one action period, can still brake to 0 inside the box
// (the scheme above); for room <= 0, room / period (back to the edge in one period); without
// a rate limit (max_rate infinite), room / period.
double BrakingSpeed(double room, double period, double max_rate);

// The explored actions of a plant, in its action order, as the scheme above says.
std::vector<ExploredAction> ExplorationPlan(const Plant& plant);

// The filter column's values, by the index in ExplorationLog::row_filter: off (no filter),
// then the FilterOutcome names (kept, shrunk, safe_action, box_end, uncertified, least_unsafe),
// then fallback (before
// a first model: the small steps) and monitor (the plant file's safety monitor had taken over;
// the filter leaves its return action alone).
inline constexpr const char* kFilterColumnValues[] = {"off",          "kept",     "shrunk",
                                                      "safe_action",  "box_end",  "uncertified",
                                                      "least_unsafe", "fallback", "monitor"};

// A bound the user adds to the safe set: a state by name and its [min, max].
struct UserBound {
  std::string state;
  double min = 0.0, max = 0.0;
};

// The model an exploration refits from its own samples when the filter or the strategy needs
// one: an OnlineLearner (online_learner.h) on one thread, every plant state and action as
// input, the next states as outputs, lasso + BIC on the polynomial library of `degree`,
// memory kAll (every sample so far).
struct ExplorationModelOptions {
  int degree = 1;         // 1 to 3
  double refit_hz = 1.0;  // refits per second of samples, (0, action rate]
};

struct PlantExplorationOptions {
  double seconds = 60.0;  // simulated time, (0, 1e6] s
  std::uint64_t seed = 1;
  PlantPose start;  // joint values over the plant's start pose, for every episode

  // The strategy by name (ExplorationStrategyNames: random, active, developmental).
  std::string strategy = "random";
  StrategyOptions strategy_options;
  // The safety filter (exploration.h; docs/exploration.md). Off by default in the library, so
  // that its callers (reproduce, study, compare) keep the paper's protocol; `cml explore` turns
  // it on by default.
  bool safety_filter = false;
  SafetyFilterOptions filter;
  // Before a first model the filter's fallback: doublets about the hold values, each explored
  // action at this fraction (0, 1] of its proposed offset from its hold value for one step, then
  // at the opposite offset for the next, so that nothing the plant integrates drifts.
  double fallback_scale = 0.25;
  std::vector<UserBound> bounds;  // added to the plant's safe set
  ExplorationModelOptions model;

  // Throws cml::Error naming the first bad field.
  void Validate() const;
};

// Called after each reset and after every action step (for video frames).
using PlantStepCallback = std::function<void(const PlantRun& run)>;

// The safe set the filter checks predictions against: every state's safe bounds (with
// failure.safe_bounds), the tilt bound on its tilt states, the safety monitor's
// |state| <= max_abs, then the user's bounds. The explored actions' position boxes (the plant
// file's joint limits for exploration) are not in it: the guards enforce them exactly and without
// a model (the braking distance of a velocity reference is known), and a joint may rest on its
// box's edge, where any band would leave it (a --bound on the joint adds a model-based check).
// Indices are plant state indices. Throws cml::Error naming an unknown state or a bad bound of
// the user's.
std::vector<SafeBound> ExplorationSafeSet(const Plant& plant, const std::vector<UserBound>& user);

// Explores with run (its knobs and inner-loop variant as the caller set them): resets it to
// options.start, then logs rows of the plant's action period for options.seconds. Each row:
// the strategy proposes, the fallback scales (filter on, no model yet), the plant file's
// guards edit, the filter checks (filter on, a model), the plant steps; a model, when the
// filter or the strategy needs one, learns from every transition. Throws cml::Error on bad
// options, bounds or start pose (before simulating); a failure is counted in falls, not thrown.
ExplorationLog ExplorePlant(PlantRun& run, const PlantExplorationOptions& options,
                            const ProgressCallback& progress = {},
                            const PlantStepCallback& on_step = {});

// The log as CSV: a header line of column names, then one line per row; numbers in the
// shortest form that reads back to the same double (negative zero as 0), episode as an integer.
std::string FormatCsv(const ExplorationLog& log);

// The transitions of a plant's log, (s_t, a_t) -> s_{t+1} between consecutive rows of one
// episode, over the given state and action columns, with the plant's action kinds. Throws
// cml::Error naming a column the log does not have.
TransitionSet LogTransitions(const ExplorationLog& log, const Plant& plant,
                             const std::vector<std::string>& state,
                             const std::vector<std::string>& action);

}  // namespace cml::sim
