// cml inspect: a readable summary of a model file.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/forward_model.h"
#include "cml/io/model_json.h"
#include "commands.h"

namespace cml::cli {
namespace {

struct InspectCommandOptions {
  std::string positional;
  std::string model;
  bool quiet = false;
};

// The width of a name column: the longest name, and never less than minimum.
int ColumnWidth(const std::vector<std::string>& names, std::size_t minimum) {
  std::size_t width = minimum;
  for (const auto& name : names) width = std::max(width, name.size());
  return static_cast<int>(width);
}

void RunInspect(const std::string& file, bool quiet) {
  const ForwardModel model = io::LoadModel(file);
  if (quiet) return;
  const ForwardModelData& d = model.data();
  const std::vector<std::string> features = model.basis().feature_names();

  // What the model maps from and to.
  std::printf("%s: cml forward model, format version %d\n", file.c_str(), io::kModelVersion);
  std::printf("state (%d): %s\n", model.num_state(), JoinNames(d.state).c_str());
  std::printf("action (%d): %s\n", model.num_action(), JoinNames(d.action).c_str());
  std::vector<std::string> dropped;
  for (const auto& in : d.dropped) dropped.push_back(in.name + " (" + in.reason + ")");
  std::printf("dropped inputs: %s\n", JoinNames(dropped).c_str());
  std::printf("basis: polynomial of degree %d, %d features; %s; criterion %s; target mode %s\n",
              d.degree, model.num_features(), d.standardize ? "standardized" : "not standardized",
              ToString(d.criterion), ToString(d.target_mode));

  // Training set and domain of every input.
  std::printf("training: %ld samples\n", d.samples);
  const std::vector<std::string>& inputs = model.basis().input_names();
  const int input_width = ColumnWidth(inputs, 24);
  for (std::size_t j = 0; j < inputs.size(); ++j) {
    std::printf("  %-*s [%.6g, %.6g]\n", input_width, inputs[j].c_str(),
                d.input_min[static_cast<Eigen::Index>(j)],
                d.input_max[static_cast<Eigen::Index>(j)]);
  }

  // Coefficients line up after the longest feature name, one blank and a sign column on.
  const int feature_width = ColumnWidth(features, 32);

  // Per output: fit quality, noise, then the selected terms.
  for (int i = 0; i < model.num_outputs(); ++i) {
    const OutputModel& out = d.outputs[i];
    const double noise_sd = std::sqrt(std::max(d.noise_covariance(i, i), 0.0));
    std::printf("\noutput %s%s: %zu of %d features, criterion %.6g, R^2 %.6f, noise sd %.6g\n",
                out.target.c_str(), d.target_mode == TargetMode::kDelta ? " (delta)" : "",
                out.selected.size(), model.num_features(), out.criterion_value, out.r2, noise_sd);
    std::printf("  %-*s % .10g\n", feature_width, "(intercept)", out.intercept);
    for (int m : out.selected) {
      std::printf("  %-*s % .10g\n", feature_width, features[m].c_str(), out.coefficients[m]);
    }
  }
}

}  // namespace

void AddInspectCommand(CLI::App& app) {
  auto o = std::make_shared<InspectCommandOptions>();
  CLI::App* cmd = app.add_subcommand("inspect", "Print a readable summary of a model file");
  CLI::Option* positional =
      cmd->add_option("file", o->positional, "Model JSON file written by cml fit (or --model)");
  cmd->add_option("--model", o->model, "Model JSON file written by cml fit")->excludes(positional);
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing: only check the file (exit 0 if valid)");
  cmd->callback([o] {
    if (o->positional.empty() && o->model.empty()) throw CLI::RequiredError("a model file");
    RunInspect(o->model.empty() ? o->positional : o->model, o->quiet);
  });
}

}  // namespace cml::cli
