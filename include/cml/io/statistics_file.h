// Statistics files: the sufficient statistics of a fit (statistics.h) with everything that
// says what they are statistics of (format "cml-statistics", docs/file-formats.md
// "Statistics files"), so that a later fit or online learner can start from them
// (bootstrapping, docs/contexts.md) and statistics of several logs can be merged.
//
// A file holds: the model's state and action inputs and targets (names, in order), the
// target mode, the feature library (its specification as Basis::ToString writes it, and the
// feature names), the rows (count) and their weight (the criterion's N), the means of the
// features and targets, the centred products Sxx, Sxy, Syy, and the training box of the
// inputs. Loading checks everything: format, version, the presence and type of every field,
// sizes against the names and the library, finiteness, symmetry of Sxx and Syy; errors name
// the file and the JSON path ("prior.json: sxy[3]: expected an array of 10 numbers, got 9").
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cml/feature_model.h"
#include "cml/fit.h"
#include "cml/online_statistics.h"
#include "cml/statistics.h"

namespace cml::io {

inline constexpr const char* kStatisticsFormat = "cml-statistics";
inline constexpr int kStatisticsVersion = 1;

struct StatisticsFile {
  std::vector<std::string> state, action, targets;
  TargetMode target_mode = TargetMode::kNext;
  std::string basis;                  // the library's specification (Basis::ToString)
  std::vector<std::string> features;  // its k feature names, in order
  SufficientStatistics statistics{0, 0};
  Eigen::VectorXd input_min, input_max;  // (n_z each): the box of the rows' inputs
  std::string data;                      // where the rows came from (a log), for people; "" none

  int num_inputs() const { return static_cast<int>(state.size() + action.size()); }
};

// What a builder holds: its names, library, target mode, statistics and box. data names the
// rows' source. Throws cml::Error when the builder has no rows.
StatisticsFile StatisticsOf(const ModelBuilder& builder, std::string data = "");

// The statistics of some of the file's inputs and targets (names in the file's order; the
// state inputs among its state inputs, and so on): the library restricted to those inputs
// (Basis::Restrict), its features' blocks of the means and centred products, the targets'
// blocks, the inputs' box. Exact: a sub-block of the statistics is the statistics of the
// sub-library. `cml fit --save-stats` writes the model's own inputs and outputs this way (the
// inputs the fit set aside as constant left out, as in the model). Throws cml::Error naming a
// name the file does not have.
StatisticsFile Restrict(const StatisticsFile& file, const std::vector<std::string>& state,
                        const std::vector<std::string>& action,
                        const std::vector<std::string>& targets);

// The file as JSON text, indented, ending in a newline; numbers in the shortest form that
// reads back to the same double (a saved and loaded file holds the same statistics bit for
// bit).
std::string StatisticsToJson(const StatisticsFile& file);
// Parses and validates statistics JSON; source names it in messages. Throws cml::Error.
StatisticsFile StatisticsFromJson(std::string_view text, const std::string& source);
// Writes atomically; reads and validates. Throw cml::Error naming the file.
void SaveStatistics(const StatisticsFile& file, const std::string& path);
StatisticsFile LoadStatistics(const std::string& path);

// The statistics as the prior of an online learner (online_statistics.h) of these inputs,
// targets and fit options, with weight in samples (unset: the file's own weight). Throws
// cml::Error "<source>: <field>: expected ..., got ..." when the file's names, order, target
// mode or library are not the learner's, or the weight is not finite and > 0.
OnlinePrior PriorFromStatistics(const StatisticsFile& file, const std::string& source,
                                const std::vector<std::string>& state,
                                const std::vector<std::string>& action,
                                const std::vector<std::string>& targets, const FitOptions& fit,
                                std::optional<double> weight = std::nullopt);

}  // namespace cml::io
