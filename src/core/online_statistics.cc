// Statistics that forget (see include/cml/online_statistics.h).
#include "cml/online_statistics.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <sstream>

#include "cml/error.h"
#include "cml/names.h"

namespace cml {
namespace {

constexpr Named<MemoryKind> kMemoryKindNames[] = {
    {MemoryKind::kAll, "all"},
    {MemoryKind::kForgetting, "forgetting"},
    {MemoryKind::kWindow, "window"},
};

constexpr double kInfinity = std::numeric_limits<double>::infinity();

std::string Number(double x) {
  std::ostringstream os;
  os << x;
  return os.str();
}

}  // namespace

const char* ToString(MemoryKind kind) { return NameIn(kMemoryKindNames, kind); }
MemoryKind ParseMemoryKind(std::string_view name) {
  return ParseIn(kMemoryKindNames, name, "memory kind");
}
std::vector<std::string> MemoryKindNames() { return NamesIn(kMemoryKindNames); }

void MemoryOptions::Validate() const {
  if (!(std::isfinite(sample_period) && sample_period > 0.0)) {
    throw Error("memory.sample_period: expected a finite period > 0 s, got " +
                Number(sample_period));
  }
  if (kind == MemoryKind::kForgetting) {
    if (!(std::isfinite(forgetting_s) && forgetting_s > 0.0)) {
      throw Error("memory.forgetting_s: expected a finite time constant > 0 s, got " +
                  Number(forgetting_s));
    }
    // lambda = exp(-dt / T) must lie strictly between 0 and 1 in double precision.
    const double lambda = forgetting_factor();
    if (!(lambda > 0.0 && lambda < 1.0)) {
      throw Error(
          "memory.forgetting_s: the forgetting factor exp(-sample_period / forgetting_s) = " +
          Number(lambda) + " for forgetting_s " + Number(forgetting_s) + " s and sample_period " +
          Number(sample_period) + " s is not inside (0, 1): " +
          (lambda >= 1.0 ? "the memory is too long to forget (use kind all)"
                         : "the memory is shorter than a sample"));
    }
  }
  if (kind == MemoryKind::kWindow) {
    if (window_blocks < 2) {
      throw Error("memory.window_blocks: expected at least 2 blocks, got " +
                  std::to_string(window_blocks));
    }
    if (!(std::isfinite(window_s) && window_s > 0.0)) {
      throw Error("memory.window_s: expected a finite window > 0 s, got " + Number(window_s));
    }
    // At least one sample per block.
    if (window_s / sample_period < window_blocks) {
      throw Error("memory.window_s: a window of " + Number(window_s) + " s holds " +
                  Number(window_s / sample_period) + " samples of " + Number(sample_period) +
                  " s, fewer than its " + std::to_string(window_blocks) +
                  " blocks (memory.window_blocks): at least " +
                  Number(window_blocks * sample_period) + " s");
    }
    if (window_s / sample_period > 1e9) {
      throw Error("memory.window_s: a window of " + Number(window_s / sample_period) +
                  " samples is too long (at most 1e9)");
    }
  }
}

double MemoryOptions::forgetting_factor() const {
  return kind == MemoryKind::kForgetting ? std::exp(-sample_period / forgetting_s) : 1.0;
}

int MemoryOptions::block_rows() const {
  if (kind != MemoryKind::kWindow) return 0;
  return std::max(1, static_cast<int>(std::lround(window_s / (window_blocks * sample_period))));
}

double MemoryOptions::SettledWeight() const {
  switch (kind) {
    case MemoryKind::kForgetting:
      return 1.0 / (1.0 - forgetting_factor());
    case MemoryKind::kWindow:
      return static_cast<double>(window_blocks - 1) * block_rows() + 1.0;
    case MemoryKind::kAll:
      break;
  }
  return kInfinity;
}

void OnlineStatistics::Block::Clear() {
  stats.Clear();
  min.setConstant(kInfinity);
  max.setConstant(-kInfinity);
  samples = 0;
}

void OnlineStatistics::Block::Add(const Eigen::Ref<const Eigen::VectorXd>& z,
                                  const Eigen::Ref<const Eigen::VectorXd>& psi,
                                  const Eigen::Ref<const Eigen::VectorXd>& y, double weight) {
  stats.AddRow(psi, y, weight);
  if (weight > 0.0) {
    min = min.cwiseMin(z);
    max = max.cwiseMax(z);
  }
  ++samples;
}

OnlineStatistics::OnlineStatistics(int num_inputs, int num_features, int num_outputs,
                                   const MemoryOptions& memory, const OnlinePrior* prior)
    : memory_((memory.Validate(), memory)),
      lambda_(memory.forgetting_factor()),
      block_rows_(memory.block_rows()),
      stats_(num_features, num_outputs),
      min_(Eigen::VectorXd::Constant(num_inputs, kInfinity)),
      max_(Eigen::VectorXd::Constant(num_inputs, -kInfinity)) {
  if (num_inputs < 1 || num_features < 1 || num_outputs < 1) {
    throw Error("online statistics: expected at least one input, feature and output, got " +
                std::to_string(num_inputs) + ", " + std::to_string(num_features) + " and " +
                std::to_string(num_outputs));
  }
  // The prior: the same features, targets and inputs, finite, scaled to its weight.
  std::optional<Block> start;
  if (prior != nullptr) {
    const SufficientStatistics& s = prior->statistics;
    if (s.num_features() != num_features || s.num_outputs() != num_outputs) {
      throw Error("prior.statistics: expected statistics of " + std::to_string(num_features) +
                  " features and " + std::to_string(num_outputs) +
                  " targets (the learner's), got " + std::to_string(s.num_features()) + " and " +
                  std::to_string(s.num_outputs()));
    }
    if (prior->input_min.size() != num_inputs || prior->input_max.size() != num_inputs) {
      throw Error("prior.input_min, prior.input_max: expected a box of " +
                  std::to_string(num_inputs) + " inputs (the learner's), got " +
                  std::to_string(prior->input_min.size()) + " and " +
                  std::to_string(prior->input_max.size()));
    }
    if (!(s.mean_x().allFinite() && s.mean_y().allFinite() && s.sxx().allFinite() &&
          s.sxy().allFinite() && s.syy().allFinite() && std::isfinite(s.weight()))) {
      throw Error("prior.statistics: expected finite statistics");
    }
    if (s.count() > 0 && !((prior->input_min.array() <= prior->input_max.array()).all() &&
                           prior->input_min.allFinite() && prior->input_max.allFinite())) {
      throw Error("prior.input_min, prior.input_max: expected a finite box, min <= max");
    }
    start.emplace(Block{s, prior->input_min, prior->input_max, 0});
    if (prior->weight) {
      const double w = *prior->weight;
      if (!(std::isfinite(w) && w > 0.0)) {
        throw Error("prior.weight: expected a finite weight > 0 samples, got " + Number(w));
      }
      if (!(s.weight() > 0.0)) {
        throw Error("prior.weight: the prior's statistics hold no rows to weigh");
      }
      start->stats.Scale(w / s.weight());
    }
  }

  if (memory_.kind == MemoryKind::kWindow) {
    blocks_.reserve(memory_.window_blocks);
    for (int b = 0; b < memory_.window_blocks; ++b) {
      blocks_.push_back(Block{SufficientStatistics(num_features, num_outputs), min_, max_, 0});
    }
    if (start && start->stats.count() > 0) {
      prior_block_ = std::move(start);
      has_prior_block_ = true;
    }
  } else if (start) {
    stats_ = start->stats;
    min_ = start->min;
    max_ = start->max;
  }
}

void OnlineStatistics::Add(const Eigen::Ref<const Eigen::VectorXd>& z,
                           const Eigen::Ref<const Eigen::VectorXd>& psi,
                           const Eigen::Ref<const Eigen::VectorXd>& y, double weight) {
  assert(z.size() == num_inputs() && psi.size() == num_features() && y.size() == num_outputs());
  assert(std::isfinite(weight) && weight >= 0.0);
  ++samples_;
  if (memory_.kind == MemoryKind::kWindow) {
    // A full block is left as it is and the next slot of the ring starts afresh, dropping
    // the oldest block (and the prior, the first time one is dropped).
    if (blocks_[current_].samples == block_rows_) {
      current_ = (current_ + 1) % static_cast<int>(blocks_.size());
      if (blocks_[current_].samples > 0) has_prior_block_ = false;
      blocks_[current_].Clear();
    }
    blocks_[current_].Add(z, psi, y, weight);
    return;
  }
  // Every earlier row fades by lambda, then the new row enters with its weight.
  if (memory_.kind == MemoryKind::kForgetting && stats_.weight() > 0.0) stats_.Scale(lambda_);
  stats_.AddRow(psi, y, weight);
  if (weight > 0.0) {
    min_ = min_.cwiseMin(z);
    max_ = max_.cwiseMax(z);
  }
}

void OnlineStatistics::Snapshot(SufficientStatistics& statistics, Eigen::VectorXd& input_min,
                                Eigen::VectorXd& input_max) const {
  if (memory_.kind != MemoryKind::kWindow) {
    statistics = stats_;
    input_min = min_;
    input_max = max_;
    return;
  }
  // The prior, then the blocks from the oldest (the slot after the current one) to the
  // block being filled.
  if (statistics.num_features() == num_features() && statistics.num_outputs() == num_outputs()) {
    statistics.Clear();
  } else {
    statistics = SufficientStatistics(num_features(), num_outputs());
  }
  input_min.setConstant(num_inputs(), kInfinity);
  input_max.setConstant(num_inputs(), -kInfinity);
  const auto merge = [&](const Block& block) {
    statistics.Merge(block.stats);
    input_min = input_min.cwiseMin(block.min);
    input_max = input_max.cwiseMax(block.max);
  };
  if (has_prior_block_) merge(*prior_block_);
  const int b = static_cast<int>(blocks_.size());
  for (int i = 1; i <= b; ++i) {
    const Block& block = blocks_[(current_ + i) % b];
    if (block.samples > 0) merge(block);
  }
}

long OnlineStatistics::samples_held() const {
  if (memory_.kind != MemoryKind::kWindow || samples_ == 0) return samples_;
  const long b = static_cast<long>(blocks_.size());
  const long l = block_rows_;
  return std::min(samples_, (b - 1) * l + 1 + (samples_ - 1) % l);
}

}  // namespace cml
