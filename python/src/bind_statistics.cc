// Bindings of statistics files (include/cml/io/statistics_file.h): read, write and merge the
// files `cml stats` and `cml fit --save-stats` write (either version), make them from a log,
// and fit from them, as `cml fit --stats` does.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bindings.h"
#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/fit.h"
#include "cml/io/statistics_file.h"
#include "cml/io/transitions.h"

namespace cml::python {
namespace {

namespace py = pybind11;
using namespace pybind11::literals;

// The statistics of several files, merged in the order given; sources name them in messages.
io::StatisticsFile Merge(const std::vector<io::StatisticsFile>& parts,
                         std::vector<std::string> sources) {
  if (parts.empty()) throw Error("merge_statistics: expected at least one statistics file, got 0");
  if (sources.empty()) {
    for (std::size_t i = 0; i < parts.size(); ++i) {
      sources.push_back(parts[i].data.empty() ? "statistics[" + std::to_string(i) + "]"
                                              : parts[i].data);
    }
  }
  if (sources.size() != parts.size()) {
    throw Error("merge_statistics: expected one source name per file (" +
                std::to_string(parts.size()) + "), got " + std::to_string(sources.size()));
  }
  io::StatisticsFile merged = parts.front();
  for (std::size_t i = 1; i < parts.size(); ++i) {
    io::MergeStatistics(merged, sources.front(), parts[i], sources[i]);
  }
  return merged;
}

}  // namespace

void BindStatistics(py::module_& m) {
  py::class_<io::StatisticsFile>(
      m, "Statistics",
      "The sufficient statistics of a fit with what they are statistics of (a statistics file, "
      "docs/file-formats.md); read_statistics, write_statistics, merge_statistics")
      .def_readonly("state", &io::StatisticsFile::state)
      .def_readonly("action", &io::StatisticsFile::action)
      .def_readonly("targets", &io::StatisticsFile::targets)
      .def_property_readonly("target_mode",
                             [](const io::StatisticsFile& f) { return ToString(f.target_mode); })
      .def_readonly("basis", &io::StatisticsFile::basis, "the library's specification")
      .def_readonly("features", &io::StatisticsFile::features)
      .def_readonly("data", &io::StatisticsFile::data, "where the rows came from")
      .def_property_readonly("count",
                             [](const io::StatisticsFile& f) { return f.statistics.count(); })
      .def_property_readonly("weight",
                             [](const io::StatisticsFile& f) { return f.statistics.weight(); })
      .def_property_readonly("mean_features",
                             [](const io::StatisticsFile& f) { return f.statistics.mean_x(); })
      .def_property_readonly("mean_targets",
                             [](const io::StatisticsFile& f) { return f.statistics.mean_y(); })
      .def_property_readonly(
          "sxx", [](const io::StatisticsFile& f) { return f.statistics.sxx(); }, "(k x k)")
      .def_property_readonly(
          "sxy", [](const io::StatisticsFile& f) { return f.statistics.sxy(); }, "(k x n_y)")
      .def_property_readonly(
          "syy", [](const io::StatisticsFile& f) { return f.statistics.syy(); }, "(n_y x n_y)")
      .def_readonly("input_min", &io::StatisticsFile::input_min)
      .def_readonly("input_max", &io::StatisticsFile::input_max)
      .def("__repr__", [](const io::StatisticsFile& f) {
        return "<cml.Statistics of " + std::to_string(f.statistics.count()) + " rows, " +
               std::to_string(f.features.size()) + " features (" + f.basis + "), " +
               std::to_string(f.targets.size()) + " targets>";
      });

  m.def(
      "read_statistics",
      [](const std::filesystem::path& path) { return io::LoadStatistics(path.string()); }, "path"_a,
      "Reads and checks a statistics file (version 1 or 2)");
  m.def(
      "write_statistics",
      [](const io::StatisticsFile& f, const std::filesystem::path& path, bool binary) {
        io::SaveStatistics(
            f, path.string(),
            binary ? io::StatisticsEncoding::kBinary : io::StatisticsEncoding::kJson);
      },
      "statistics"_a, "path"_a, "binary"_a = true,
      "Writes a statistics file atomically: version 2 (binary=True: a JSON header line and "
      "little-endian doubles) or version 1 (JSON text)");
  m.def("merge_statistics", &Merge, "statistics"_a, "sources"_a = std::vector<std::string>{},
        "Merges statistics of disjoint rows, in order (the pairwise update); raises ValueError "
        "naming the difference when they are statistics of different things");
  m.def(
      "statistics_of_log",
      [](const std::filesystem::path& path, const std::vector<std::string>& state,
         const std::vector<std::string>& action, const std::vector<std::string>& targets,
         const FitOptions& options, double gap_ratio) {
        const io::TransitionSpec spec{state, action, targets, gap_ratio};
        py::gil_scoped_release release;
        return io::ReadLogStatistics(path.string(), spec, options).file;
      },
      "path"_a, "state"_a, "action"_a, "targets"_a = std::vector<std::string>{},
      "options"_a = FitOptions{}, "gap_ratio"_a = 1.5,
      "One log's statistics, every input kept, as cml stats writes them (the library and "
      "target mode of options)");
  m.def(
      "fit_statistics",
      [](const io::StatisticsFile& f, const FitOptions& options) {
        std::optional<FeatureModel> model;
        FitSummary summary;
        {
          py::gil_scoped_release release;
          model.emplace(io::BuilderOf(f, options).Fit(&summary));
        }
        return py::make_tuple(std::move(*model), std::move(summary));
      },
      "statistics"_a, "options"_a = FitOptions{},
      "Fits from statistics as cml fit --stats does (the library and target mode are the "
      "file's); returns (FeatureModel, FitSummary)");
}

}  // namespace cml::python
