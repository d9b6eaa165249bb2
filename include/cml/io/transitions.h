// Turning a log into training pairs (z, y) for a ModelBuilder, in one streaming pass.
//
// Inputs z = [state; action] of row t. Targets y:
//  - with explicit targets (a table that already pairs inputs with outputs): those columns
//    of the same row;
//  - otherwise the next values of the state variables: the column "<name>_next" of row t
//    where the log has one, else <name> in the next row of the same episode (the column
//    "episode"; without it the whole file is one episode). The last row of an episode then
//    has no transition. A log from a real robot may drop samples: where it has a time
//    column "t", a step that does not advance the time, or that is longer than gap_ratio
//    times the log's nominal step (the median of its first 32 steps), is a gap, and the
//    rows on its two sides belong to different episodes.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "cml/comparison.h"
#include "cml/fit.h"

namespace cml::io {

struct TransitionSpec {
  std::vector<std::string> state;    // n_s, at least one
  std::vector<std::string> action;   // n_a, may be empty
  std::vector<std::string> targets;  // empty: the next values of the state variables
  // A step of t longer than gap_ratio times the nominal step splits the episode; 0 turns
  // the split off (the steps are still measured). 1.5 catches one dropped sample (a step
  // of 2) and lets through jitter of up to 50 % of the step.
  double gap_ratio = 1.5;

  // Names of the outputs: targets, or the state names in next-state mode.
  std::vector<std::string> TargetNames() const;
};

// The time steps of a log whose targets come from the next row, from its column t.
struct TimeSteps {
  bool measured = false;  // the log has a column t and a step within an episode
  double nominal = 0.0;   // median of the first 32 steps within episodes (s)
  double min = 0.0;       // shortest, longest, mean and standard deviation of the steps
  double max = 0.0;       // that are not gaps (s)
  double mean = 0.0;
  double sd = 0.0;
  long gaps = 0;             // steps that split an episode
  double longest_gap = 0.0;  // the longest of them (s; a gap may also be a step <= 0)
  long first_gap_line = 0;   // line of the file where the first gap ends; 0: none
};

struct TransitionStats {
  long rows = 0;         // data rows read
  long transitions = 0;  // (z, y) pairs produced
  long episodes = 0;     // episodes when targets come from the next row (after gap splits), else 0
  std::vector<std::string> next_columns;  // "<name>_next" columns used, if any
  TimeSteps time;
};

// Receives a block of transitions: Z (rows x n_z), Y (rows x n_y).
using TransitionSink = std::function<void(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                                          const Eigen::Ref<const Eigen::MatrixXd>& Y)>;
// Called after every block with the bytes read so far and the file size.
using ProgressCallback = std::function<void(std::uint64_t bytes_read, std::uint64_t file_size)>;

// Reads the log at path and passes its transitions to sink in blocks of at most block_rows.
// Throws cml::Error on bad input (the CSV errors, unknown columns, a column used twice,
// a header without data rows, a log without any transition).
TransitionStats ReadTransitions(const std::string& path, const TransitionSpec& spec,
                                const TransitionSink& sink, const ProgressCallback& progress = {},
                                int block_rows = 1024);

// The same, feeding builder.AddRows(). The builder's inputs and targets must match spec.
TransitionStats AddTransitions(const std::string& path, const TransitionSpec& spec,
                               ModelBuilder& builder, const ProgressCallback& progress = {});

// The whole log as a TransitionSet (comparison.h) in next-state mode (spec.targets empty),
// row i + 1 continuing row i where its state is row i's next state. Throws cml::Error as
// ReadTransitions does, and for explicit targets.
TransitionSet ReadTransitionSet(const std::string& path, const TransitionSpec& spec,
                                TransitionStats* stats = nullptr);

}  // namespace cml::io
