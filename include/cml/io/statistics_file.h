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
//
// Two encodings of the same fields: version 1, one JSON document (small libraries, readable);
// version 2, the header fields as one line of JSON, then the means and centred products as
// little-endian doubles with their byte count and CRC-32 in the header (a 4,185-feature Gram is
// 140 MB of doubles against about 390 MB of JSON text). Both are read everywhere.
//
// Statistics of disjoint logs merge (MergeStatistics, the pairwise update of statistics.h)
// into the statistics of their union: `cml stats` writes one log's, `cml fit --stats` fits
// from any number of them, and the MPI driver (src/mpi) reduces the ranks' this way.
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cml/feature_model.h"
#include "cml/fit.h"
#include "cml/io/transitions.h"
#include "cml/online_statistics.h"
#include "cml/statistics.h"

namespace cml::io {

inline constexpr const char* kStatisticsFormat = "cml-statistics";
inline constexpr int kStatisticsVersion = 1;        // JSON text
inline constexpr int kStatisticsBinaryVersion = 2;  // a JSON header line, then doubles

// How SaveStatistics encodes a file: version 1 or version 2 (docs/file-formats.md).
enum class StatisticsEncoding { kJson, kBinary };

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
// Version 2: the header as one line of JSON ending in a newline, then the payload: the means
// of the features (k) and targets (n_y), Sxx (k x k), Sxy (k x n_y), Syy (n_y x n_y), each
// row-major, as little-endian doubles (bit for bit the statistics held).
std::string StatisticsToBinary(const StatisticsFile& file);
// Parses and validates either version (the encoding is told by the first line); source names
// it in messages. Throws cml::Error naming the field, or the payload's size or checksum.
StatisticsFile StatisticsFromText(std::string_view text, const std::string& source);
// Writes atomically in the encoding given; reads and validates either version. Throw
// cml::Error naming the file.
void SaveStatistics(const StatisticsFile& file, const std::string& path,
                    StatisticsEncoding encoding = StatisticsEncoding::kJson);
StatisticsFile LoadStatistics(const std::string& path);

// Merges the statistics of part (rows disjoint from into's) into into: the pairwise update
// (SufficientStatistics::Merge), the union of the boxes, the sources joined in `data`. The
// two must be statistics of the same thing; otherwise throws cml::Error naming part_source,
// the field and both values ("b.stats: state: expected x, v (as in a.stats), got x, w"): the
// state, action and target names and order, the target mode, the library.
void MergeStatistics(StatisticsFile& into, const std::string& into_source,
                     const StatisticsFile& part, const std::string& part_source);

// One log's statistics, as `cml stats` writes them: every input of spec (constant ones
// included, so that logs in which different inputs are constant merge), the library and
// target mode of options, and what reading found and took.
struct LogStatistics {
  StatisticsFile file;
  TransitionStats read;
  FitTiming timing;  // read (the pass less the rest), features, gram (s)
};
// Reads the log at path (its transitions as spec says) into statistics. Throws cml::Error as
// AddTransitions does; a log too short to fit is not an error here (its statistics merge).
LogStatistics ReadLogStatistics(const std::string& path, const TransitionSpec& spec,
                                const FitOptions& options, const ProgressCallback& progress = {});

// A builder that holds the file's statistics, ready to Fit: the file's inputs, targets,
// library and target mode, with options' method, criterion, standardization, constant-input
// rule and action kinds (its degree, basis and target mode replaced by the file's). The fit
// then sets aside the inputs constant over all of the file's rows.
ModelBuilder BuilderOf(const StatisticsFile& file, FitOptions options);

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
