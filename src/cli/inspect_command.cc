// cml inspect: a readable summary of a model file.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/io/model_json.h"
#include "cml/lwpr.h"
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

// Each action with its kind: "tau (torque)".
std::vector<std::string> ActionsWithKinds(const ForwardModel& model) {
  std::vector<std::string> actions;
  actions.reserve(model.num_action());
  for (int j = 0; j < model.num_action(); ++j) {
    actions.push_back(model.action_names()[j] + " (" + ToString(model.action_kinds()[j]) + ")");
  }
  return actions;
}

void RunInspect(const std::string& file, bool quiet) {
  FitSummary fit;
  const std::unique_ptr<ForwardModel> loaded = io::LoadModel(file, &fit);
  if (quiet) return;
  const ForwardModel& model = *loaded;
  const bool fitted = !fit.outputs.empty();

  // What the model maps from and to.
  std::printf("%s: cml forward model of kind %s\n", file.c_str(), model.kind());
  std::printf("state (%d): %s\n", model.num_state(), JoinNames(model.state_names()).c_str());
  std::printf("action (%d): %s\n", model.num_action(), JoinNames(ActionsWithKinds(model)).c_str());
  if (fitted) {
    std::vector<std::string> dropped;
    for (const auto& in : fit.dropped) dropped.push_back(in.name + " (" + in.reason + ")");
    std::printf("dropped inputs: %s\n", JoinNames(dropped).c_str());
    const std::string chosen_by = fit.method == FitMethod::kRidge
                                      ? std::string("method ridge, penalty by GCV")
                                      : std::string("criterion ") + ToString(fit.criterion);
    std::printf("fit: %s, %s, %ld samples\n", chosen_by.c_str(),
                fit.standardize ? "standardized" : "not standardized", fit.samples);
  }
  const auto* features = dynamic_cast<const FeatureModel*>(&model);
  if (features != nullptr) {
    const FeatureModelData& d = features->data();
    const std::string library = d.degree > 0 ? "polynomial of degree " + std::to_string(d.degree)
                                             : "library '" + Printable(d.basis, 0) + "'";
    std::printf("basis: %s, %d features; target mode %s\n", library.c_str(),
                features->num_features(), ToString(d.target_mode));
  }
  const auto* lwpr = dynamic_cast<const LwprModel*>(&model);
  if (lwpr != nullptr) {
    const LwprOptions& p = lwpr->lwpr().options();
    std::printf(
        "lwpr: %d receptive fields; init_D %s (first %.6g), w_gen %.6g, w_prune %.6g, "
        "update_D %d, diag_only %d, meta %d\n",
        lwpr->lwpr().num_fields(), p.init_D.isDiagonal() ? "diagonal" : "full", p.init_D(0, 0),
        p.w_gen, p.w_prune, p.update_D ? 1 : 0, p.diag_only ? 1 : 0, p.meta ? 1 : 0);
  }

  // Training box of every input.
  std::vector<std::string> inputs = model.state_names();
  inputs.insert(inputs.end(), model.action_names().begin(), model.action_names().end());
  const int input_width = ColumnWidth(inputs, 24);
  std::printf("training box:\n");
  for (int j = 0; j < model.num_inputs(); ++j) {
    std::printf("  %-*s [%.6g, %.6g]\n", input_width, inputs[j].c_str(), model.input_min()[j],
                model.input_max()[j]);
  }

  // Per output: fit quality, noise, then (a feature model's) selected terms, lined up after
  // the longest feature name, one blank and a sign column on.
  const std::vector<std::string> names =
      features != nullptr ? features->basis().feature_names() : std::vector<std::string>{};
  const int feature_width = ColumnWidth(names, 32);
  for (int i = 0; i < model.num_outputs(); ++i) {
    const double noise_sd = std::sqrt(std::max(model.noise_covariance()(i, i), 0.0));
    std::printf("\noutput %s: ", model.output_names()[i].c_str());
    if (features != nullptr) {
      const OutputModel& out = features->data().outputs[i];
      std::printf("%zu of %d features, ", out.selected.size(), features->num_features());
    }
    if (lwpr != nullptr) {
      const std::vector<LwprReceptiveField>& fields = lwpr->lwpr().fields(i);
      const auto trusted = std::count_if(fields.begin(), fields.end(),
                                         [](const LwprReceptiveField& f) { return f.trustworthy; });
      std::printf("%zu receptive fields (%ld trustworthy), ", fields.size(),
                  static_cast<long>(trusted));
    }
    if (fitted && fit.method == FitMethod::kRidge) {
      std::printf("alpha %.6g, df %.6g, GCV %.6g, R^2 %.6f, ", fit.outputs[i].alpha,
                  fit.outputs[i].df, fit.outputs[i].criterion_value, fit.outputs[i].r2);
    } else if (fitted) {
      std::printf("criterion %.6g, R^2 %.6f, ", fit.outputs[i].criterion_value, fit.outputs[i].r2);
    }
    std::printf("noise sd %.6g\n", noise_sd);
    if (features != nullptr) {
      const OutputModel& out = features->data().outputs[i];
      std::printf("  %-*s % .10g\n", feature_width, "(intercept)", out.intercept);
      for (int m : out.selected) {
        std::printf("  %-*s % .10g\n", feature_width, names[m].c_str(), out.coefficients[m]);
      }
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
