#include "cml/io/transitions.h"

#include <algorithm>
#include <set>

#include "cml/error.h"
#include "cml/io/csv_log.h"

namespace cml::io {
namespace {

// Where each target value comes from.
struct TargetSource {
  int slot = 0;            // position among the parsed values
  bool next_row = false;   // read from the next row of the same episode
};

}  // namespace

std::vector<std::string> TransitionSpec::TargetNames() const {
  return targets.empty() ? state : targets;
}

TransitionStats ReadTransitions(const std::string& path, const TransitionSpec& spec,
                                const TransitionSink& sink, const ProgressCallback& progress,
                                int block_rows) {
  if (spec.state.empty()) throw Error("no state variables given; name at least one column");
  if (block_rows < 1) throw Error("block_rows must be at least 1");
  CsvReader reader(path);

  // Parse the inputs first, then any target columns, then the episode.
  std::vector<int> parse;
  std::set<std::string> used;
  auto add = [&](const std::string& name) {
    if (!used.insert(name).second) {
      throw Error(Where(path, 1) + ": column '" + name +
                  "' is used twice (as an input and again as an input or target)");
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
      sources.push_back({it != parse.end() ? static_cast<int>(it - parse.begin()) : add(name), false});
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
  const int episode_col = reader.FindColumn("episode");
  int episode_slot = -1;
  if (episode_col >= 0 && needs_next_row) {
    const auto it = std::find(parse.begin(), parse.end(), episode_col);
    episode_slot = it != parse.end() ? static_cast<int>(it - parse.begin()) : add("episode");
  }
  reader.Select(parse);

  // Stream rows; a transition needs the previous row when a target is in the next row.
  Eigen::MatrixXd Z(block_rows, n_z), Y(block_rows, n_y);
  int filled = 0;
  auto flush = [&] {
    if (filled > 0) sink(Z.topRows(filled), Y.topRows(filled));
    filled = 0;
    if (progress) progress(reader.bytes_read(), reader.file_size());
  };
  std::vector<double> row(parse.size()), previous(parse.size());
  bool have_previous = false;
  double previous_episode = 0.0;
  stats.episodes = needs_next_row && episode_slot < 0 ? 1 : 0;
  while (reader.ReadRow(row.data())) {
    ++stats.rows;
    if (!needs_next_row) {
      // Every row is a transition on its own.
      for (int j = 0; j < n_z; ++j) Z(filled, j) = row[j];
      for (int i = 0; i < n_y; ++i) Y(filled, i) = row[sources[i].slot];
    } else {
      // A new episode starts without a transition from the previous row.
      const double episode = episode_slot >= 0 ? row[episode_slot] : 0.0;
      const bool same_episode = have_previous && episode == previous_episode;
      if (episode_slot >= 0 && !same_episode) ++stats.episodes;
      previous_episode = episode;
      if (!same_episode) {
        previous.swap(row);
        have_previous = true;
        continue;
      }
      for (int j = 0; j < n_z; ++j) Z(filled, j) = previous[j];
      for (int i = 0; i < n_y; ++i) {
        Y(filled, i) = sources[i].next_row ? row[sources[i].slot] : previous[sources[i].slot];
      }
      previous.swap(row);
    }
    ++stats.transitions;
    if (++filled == block_rows) flush();
  }
  flush();

  // A header alone, or episodes of one row each, give nothing to learn from.
  if (stats.rows == 0) {
    throw Error(Where(path, 2) + ": the log has a header but no data rows");
  }
  if (stats.transitions == 0) {
    throw Error(Where(path) + ": no transitions: every episode has a single row (" +
                std::to_string(stats.rows) + (stats.rows == 1 ? " row" : " rows") +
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

}  // namespace cml::io
