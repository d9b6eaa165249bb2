// Sufficient statistics that forget, for a model refitted while the robot acts
// (docs/learning.md, "Online learning"). Each sample is one row (z, psi(z), y) of one
// sample period dt, and the memory says which rows the statistics hold and how much
// each weighs:
//   - kAll: every row, weight 1 (a growing log);
//   - kForgetting: every row, a row t seconds old weighing exp(-t / T): the factor per
//     sample is lambda = exp(-dt / T), applied by scaling the statistics before each new row;
//   - kWindow: the newest rows, unweighted, kept as a ring of B block statistics of L rows
//     each and merged on demand (removing old rows from centred moments by subtraction
//     would cancel): the window holds the block being filled and the B - 1 complete blocks
//     before it.
// Every form is a set of weighted rows, and its statistics equal, to round-off, those a
// batch pass over the same rows with the same weights gives (tests/core/online_test.cc).
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cml/statistics.h"

namespace cml {

enum class MemoryKind {
  kAll,         // every row, weight 1
  kForgetting,  // exponential forgetting, time constant forgetting_s
  kWindow,      // a sliding window of window_s, in window_blocks blocks
};
const char* ToString(MemoryKind kind);              // "all", "forgetting", "window"
MemoryKind ParseMemoryKind(std::string_view name);  // throws cml::Error naming the kinds
std::vector<std::string> MemoryKindNames();

struct MemoryOptions {
  MemoryKind kind = MemoryKind::kForgetting;
  double sample_period = 0.04;  // dt, s between samples (> 0); the paper's 25 Hz
  // kForgetting: the time constant T of the memory, s (> 0). A sample t s old weighs
  // exp(-t / T), whatever dt: lambda = exp(-dt / T) per sample, the mean age of the
  // weighted samples lambda / (1 - lambda) dt ~ T, their weight 1 / (1 - lambda) ~ T / dt + 1/2.
  double forgetting_s = 20.0;
  // kWindow: the window's length W, s, kept in window_blocks (B >= 2) blocks of
  // L = round(W / (B dt)) >= 1 samples; the window holds between (B - 1) L + 1 and B L
  // samples (B L dt = W when W / (B dt) is whole).
  double window_s = 20.0;
  int window_blocks = 10;

  // Throws cml::Error naming the field ("memory.forgetting_s: ...").
  void Validate() const;
  double forgetting_factor() const;  // lambda (kForgetting), 1 otherwise
  int block_rows() const;            // L (kWindow), 0 otherwise
  // The weight the statistics settle at, in samples: 1 / (1 - lambda) (kForgetting), the
  // fewest rows the window holds once full, (B - 1) L + 1 (kWindow); infinity for kAll.
  double SettledWeight() const;
};

// Statistics to start from instead of nothing (an earlier model's, say): rows that came
// before the first sample. With forgetting they fade like any old row (weight * lambda^t
// after t samples); in a window they stay until the window first drops a block (it is then
// full of new rows); with kAll they stay.
struct OnlinePrior {
  SufficientStatistics statistics{0, 0};  // of the learner's k features and n_y targets
  Eigen::VectorXd input_min, input_max;   // the training box of their inputs (n_z each)
  // Their total weight in samples: unset, their own (statistics.weight()); set (> 0), the
  // rows are scaled to it (to trust an earlier context less or more than its row count).
  std::optional<double> weight;
};

class OnlineStatistics {
 public:
  // Statistics of k features and n_y targets over n_z inputs. Throws cml::Error for bad
  // options (MemoryOptions::Validate) or a prior of the wrong shape or with non-finite values.
  OnlineStatistics(int num_inputs, int num_features, int num_outputs, const MemoryOptions& memory,
                   const OnlinePrior* prior = nullptr);

  // One sample: its input z (n_z, for the training box), features psi (k), targets y (n_y)
  // and frequency weight (finite, >= 0; a sample of weight 0 only lets time pass). Sizes and
  // finiteness are checked by assertions only (the learner checks them). Allocates nothing.
  void Add(const Eigen::Ref<const Eigen::VectorXd>& z, const Eigen::Ref<const Eigen::VectorXd>& psi,
           const Eigen::Ref<const Eigen::VectorXd>& y, double weight = 1.0);

  // The statistics of the rows the memory holds now, and their training box (+inf and -inf
  // where there is none): a copy (kAll, kForgetting) or the merge of the window's blocks,
  // oldest first (kWindow). Allocates nothing for a copy into statistics of the same size.
  void Snapshot(SufficientStatistics& statistics, Eigen::VectorXd& input_min,
                Eigen::VectorXd& input_max) const;

  const MemoryOptions& memory() const { return memory_; }
  int num_inputs() const { return static_cast<int>(min_.size()); }
  int num_features() const { return stats_.num_features(); }
  int num_outputs() const { return stats_.num_outputs(); }
  long samples() const { return samples_; }  // samples added (Add calls)
  // Samples the memory holds now: every one (kAll, kForgetting; rows of weight 0 too), or
  // the window's, min(samples, (B - 1) L + 1 + (samples - 1) mod L) once it is full.
  long samples_held() const;

 private:
  // A block of the window: its statistics, its box and the samples it took.
  struct Block {
    SufficientStatistics stats;
    Eigen::VectorXd min, max;
    int samples = 0;
    void Clear();
    void Add(const Eigen::Ref<const Eigen::VectorXd>& z,
             const Eigen::Ref<const Eigen::VectorXd>& psi,
             const Eigen::Ref<const Eigen::VectorXd>& y, double weight);
  };

  MemoryOptions memory_;
  double lambda_ = 1.0;
  int block_rows_ = 0;
  long samples_ = 0;
  // kAll and kForgetting: every row so far and the prior
  SufficientStatistics stats_;
  Eigen::VectorXd min_, max_;
  // kWindow: the ring, the block being filled, and the prior until the first block leaves
  std::vector<Block> blocks_;
  int current_ = 0;
  bool has_prior_block_ = false;
  std::optional<Block> prior_block_;
};

}  // namespace cml
