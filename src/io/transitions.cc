#include "cml/io/transitions.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "cml/comparison.h"
#include "cml/error.h"
#include "cml/io/csv_log.h"

namespace cml::io {
namespace {

// Where each target value comes from.
struct TargetSource {
  int slot = 0;           // position among the parsed values
  bool next_row = false;  // read from the next row of the same episode
};

// Steps within episodes that set the nominal step (their median); rows are held back
// until they have been read.
constexpr int kNominalSteps = 32;

// Running moments of the steps that are not gaps (Welford): count, min, max, mean, and the
// sum of squared deviations from the mean.
void AddStep(TimeSteps& time, long count, double& sum_squares, double step) {
  if (count == 1) time.min = time.max = step;
  time.min = std::min(time.min, step);
  time.max = std::max(time.max, step);
  const double delta = step - time.mean;
  time.mean += delta / static_cast<double>(count);
  sum_squares += delta * (step - time.mean);
}

}  // namespace

std::vector<std::string> TransitionSpec::TargetNames() const {
  return targets.empty() ? state : targets;
}

TransitionStats ReadTransitions(const std::string& path, const TransitionSpec& spec,
                                const TransitionSink& sink, const ProgressCallback& progress,
                                int block_rows) {
  if (spec.state.empty()) throw Error("no state variables given; name at least one column");
  if (block_rows < 1) throw Error("block_rows must be at least 1");
  if (!(spec.gap_ratio == 0.0 || (spec.gap_ratio > 1.0 && std::isfinite(spec.gap_ratio)))) {
    throw Error("TransitionSpec.gap_ratio: expected 0 (no split) or a finite ratio > 1, got " +
                std::to_string(spec.gap_ratio));
  }
  CsvReader reader(path);

  // Parse the inputs first, then any target columns, then the episode.
  std::vector<int> parse;
  std::set<std::string> used;
  auto add = [&](const std::string& name) {
    if (!used.insert(name).second) {
      throw Error(Where(path, 1) + ": column " + Quoted(name) +
                  " is used twice (as an input and again as an input or target)");
    }
    parse.push_back(reader.RequireColumn(name));
    return static_cast<int>(parse.size()) - 1;
  };
  for (const auto& name : spec.state) add(name);
  for (const auto& name : spec.action) add(name);
  const int n_z = static_cast<int>(parse.size());

  // Resolve each target: a column of the same row, or the state of the next row.
  TransitionStats stats;
  std::vector<TargetSource> sources;
  if (!spec.targets.empty()) {
    for (const auto& name : spec.targets) {
      const int col = reader.RequireColumn(name);
      const auto it = std::find(parse.begin(), parse.end(), col);
      sources.push_back(
          {it != parse.end() ? static_cast<int>(it - parse.begin()) : add(name), false});
    }
  } else {
    for (int i = 0; i < static_cast<int>(spec.state.size()); ++i) {
      const std::string next = spec.state[i] + "_next";
      if (reader.FindColumn(next) >= 0) {
        sources.push_back({add(next), false});
        stats.next_columns.push_back(next);
      } else {
        sources.push_back({i, true});
      }
    }
  }
  const int n_y = static_cast<int>(sources.size());
  bool needs_next_row = false;
  for (const auto& s : sources) needs_next_row = needs_next_row || s.next_row;
  // The episode and time columns matter only where targets come from the next row.
  auto slot_of = [&](const char* name) {
    const int col = needs_next_row ? reader.FindColumn(name) : -1;
    if (col < 0) return -1;
    const auto it = std::find(parse.begin(), parse.end(), col);
    return it != parse.end() ? static_cast<int>(it - parse.begin()) : add(name);
  };
  const int episode_slot = slot_of("episode");
  const int time_slot = slot_of("t");
  reader.Select(parse);

  // Stream rows; a transition needs the previous row when a target is in the next row.
  Eigen::MatrixXd Z(block_rows, n_z), Y(block_rows, n_y);
  int filled = 0;
  auto flush = [&] {
    if (filled > 0) sink(Z.topRows(filled), Y.topRows(filled));
    filled = 0;
    if (progress) progress(reader.bytes_read(), reader.file_size());
  };
  std::vector<double> previous(parse.size());
  bool have_previous = false;
  TimeSteps& time = stats.time;
  long steps = 0;            // steps within episodes that are not gaps
  double sum_squares = 0.0;  // of their deviations from their mean
  auto consume = [&](const double* row, long line) {
    if (!needs_next_row) {
      // Every row is a transition on its own.
      for (int j = 0; j < n_z; ++j) Z(filled, j) = row[j];
      for (int i = 0; i < n_y; ++i) Y(filled, i) = row[sources[i].slot];
    } else {
      // A new episode, or a gap in time, starts without a transition from the previous row.
      bool same_episode =
          have_previous && (episode_slot < 0 || row[episode_slot] == previous[episode_slot]);
      if (same_episode && time_slot >= 0) {
        const double step = row[time_slot] - previous[time_slot];
        const bool gap =
            spec.gap_ratio > 0.0 && (!(step > 0.0) || step > spec.gap_ratio * time.nominal);
        if (gap) {
          time.longest_gap = time.gaps == 0 ? step : std::max(time.longest_gap, step);
          if (time.gaps++ == 0) time.first_gap_line = line;
          same_episode = false;
        } else {
          AddStep(time, ++steps, sum_squares, step);
        }
      }
      if (!same_episode) ++stats.episodes;
      if (same_episode) {
        for (int j = 0; j < n_z; ++j) Z(filled, j) = previous[j];
        for (int i = 0; i < n_y; ++i) {
          Y(filled, i) = sources[i].next_row ? row[sources[i].slot] : previous[sources[i].slot];
        }
      }
      std::copy(row, row + previous.size(), previous.begin());
      have_previous = true;
      if (!same_episode) return;
    }
    ++stats.transitions;
    if (++filled == block_rows) flush();
  };

  // With a time column, the first rows are held back until the nominal step is known.
  std::vector<double> row(parse.size());
  std::vector<double> held, held_steps;
  std::vector<long> held_lines;
  const bool hold = time_slot >= 0 && spec.gap_ratio > 0.0;
  auto release = [&] {
    if (!held_steps.empty()) {
      auto middle = held_steps.begin() + static_cast<long>(held_steps.size() / 2);
      std::nth_element(held_steps.begin(), middle, held_steps.end());
      time.nominal = *middle;
    }
    for (size_t r = 0; r < held_lines.size(); ++r) {
      consume(held.data() + r * row.size(), held_lines[r]);
    }
    held.clear();
    held_lines.clear();
  };
  while (reader.ReadRow(row.data())) {
    ++stats.rows;
    if (!hold || held_steps.size() >= kNominalSteps) {
      consume(row.data(), reader.line());
      continue;
    }
    // A positive step within an episode counts towards the nominal step.
    if (!held_lines.empty()) {
      const double* last = held.data() + held.size() - row.size();
      const double step = row[time_slot] - last[time_slot];
      const bool same = episode_slot < 0 || row[episode_slot] == last[episode_slot];
      if (same && step > 0.0) held_steps.push_back(step);
    }
    held.insert(held.end(), row.begin(), row.end());
    held_lines.push_back(reader.line());
    if (held_steps.size() == kNominalSteps) release();
  }
  release();
  flush();
  if (steps > 0) {
    time.measured = true;
    time.sd = steps > 1 ? std::sqrt(sum_squares / static_cast<double>(steps - 1)) : 0.0;
    if (!hold) time.nominal = time.mean;
  }

  // A header alone, or episodes of one row each, give nothing to learn from.
  if (stats.rows == 0) {
    throw Error(Where(path, 2) + ": the log has a header but no data rows");
  }
  if (stats.transitions == 0) {
    throw Error(Where(path) + ": no transitions: every episode has a single row (" +
                std::to_string(stats.rows) + (stats.rows == 1 ? " row" : " rows") +
                (time.gaps > 0 ? ", " + std::to_string(time.gaps) + " gaps in t" : "") +
                "); a transition pairs a row with the next row of the same episode");
  }
  return stats;
}

TransitionStats AddTransitions(const std::string& path, const TransitionSpec& spec,
                               ModelBuilder& builder, const ProgressCallback& progress) {
  const int n_z = static_cast<int>(spec.state.size() + spec.action.size());
  const int n_y = static_cast<int>(spec.TargetNames().size());
  if (builder.num_inputs() != n_z || builder.num_targets() != n_y) {
    throw Error("AddTransitions: the builder expects " + std::to_string(builder.num_inputs()) +
                " inputs and " + std::to_string(builder.num_targets()) + " targets, the spec has " +
                std::to_string(n_z) + " and " + std::to_string(n_y));
  }
  return ReadTransitions(
      path, spec,
      [&](const Eigen::Ref<const Eigen::MatrixXd>& Z, const Eigen::Ref<const Eigen::MatrixXd>& Y) {
        builder.AddRows(Z, Y);
      },
      progress);
}

TransitionSet ReadTransitionSet(const std::string& path, const TransitionSpec& spec,
                                TransitionStats* stats) {
  if (!spec.targets.empty()) {
    throw Error("ReadTransitionSet: the targets are the next values of the states, got " +
                JoinNames(spec.targets));
  }
  // Blocks are appended to row-major buffers, then shaped once.
  std::vector<double> z, y;
  const TransitionStats read = ReadTransitions(
      path, spec,
      [&](const Eigen::Ref<const Eigen::MatrixXd>& Z, const Eigen::Ref<const Eigen::MatrixXd>& Y) {
        for (Eigen::Index i = 0; i < Z.rows(); ++i) {
          for (Eigen::Index j = 0; j < Z.cols(); ++j) z.push_back(Z(i, j));
          for (Eigen::Index j = 0; j < Y.cols(); ++j) y.push_back(Y(i, j));
        }
      });
  if (stats) *stats = read;
  const auto rows = static_cast<Eigen::Index>(read.transitions);
  const auto n_z = static_cast<Eigen::Index>(spec.state.size() + spec.action.size());
  const auto n_y = static_cast<Eigen::Index>(spec.state.size());
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  return MakeTransitionSet(spec.state, spec.action, Eigen::Map<RowMajor>(z.data(), rows, n_z),
                           Eigen::Map<RowMajor>(y.data(), rows, n_y));
}

}  // namespace cml::io
