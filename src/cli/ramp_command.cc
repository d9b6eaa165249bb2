// cml ramp: the paper's ramp experiment with a learned model (three conditions from the
// same start at the top of the ramp); time series, metrics table, ramp.json, videos.
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/sim/ramp.h"
#include "cml/sim/runner.h"
#include "commands.h"
#include "ramp_report.h"
#include "sim_commands.h"

namespace cml::cli {
namespace {

struct RampCommandOptions {
  std::string model;
  std::string out;
  RampFlags flags;
  std::vector<std::string> set_at;  // --set-at SECONDS:knob=value,...
  bool force = false;
  bool video = false;
  bool quiet = false;
};

void RunRamp(const RampCommandOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  // Everything is checked before the folder is touched: options, plant, model, names, folder.
  sim::RampOptions ramp = o.flags.Resolve();
  for (const auto& [at, knob, value] : sim::ParseKnobChanges(o.set_at, ramp.seconds, "--set-at")) {
    ramp.changes.push_back({at, knob, value});
  }
  const sim::Plant plant = o.flags.LoadPlant(ramp);
  const std::unique_ptr<ForwardModel> model = io::LoadModel(o.model);
  try {
    sim::MakeRampController(plant, *model, ramp);
  } catch (const Error& e) {
    throw Error(Where(o.model) + ": " + e.what());
  }
  CheckOutputFolder(o.out, RampResultFiles(), o.force, {o.model, o.flags.robot});
  std::optional<RampVideo> video;
  if (o.video) video.emplace();

  // Run the three conditions into a staging folder, then publish the files together.
  CreateOutputFolder(o.out);
  io::StagedFolder staged(o.out);
  const sim::RampResult result = sim::RunRampExperiment(
      plant, *model, ramp, video ? video->Callback(staged.path()) : sim::RampStepCallback{});
  if (video) video->Close();
  WriteRampFiles(result, ramp, staged.path());
  staged.Commit(RampResultFiles());
  if (o.quiet) return;
  PrintRampTable(result);
  std::printf(
      "wrote %s",
      InFolder(o.out, "{ramp.json, default_lqr.csv, learned_arms.csv, position_lqr.csv}").c_str());
  if (video) {
    std::printf(" and %s", Plural(static_cast<long>(video->files().size()), "video").c_str());
  }
  std::printf(" in %.2f s\n", SecondsSince(start));
}

}  // namespace

void AddRampCommand(CLI::App& app) {
  auto o = std::make_shared<RampCommandOptions>();
  CLI::App* cmd = app.add_subcommand("ramp", std::string(SimCommandDescription("ramp")));
  cmd->add_option("--model", o->model, "Model JSON fitted on a `cml explore` log")->required();
  cmd->add_option("--out", o->out, "Output folder (created if missing; its parent must exist)")
      ->required();
  o->flags.Register(*cmd, "--seconds");
  cmd->add_option("--set-at", o->set_at,
                  "SECONDS:knob=value,...: plant knobs changed at that time of every condition's "
                  "run (repeatable; as cml run --set-at)");
  cmd->add_flag("--force", o->force, "Replace the results of an earlier run in --out");
  cmd->add_flag("--video", o->video, "Also write one mp4 per condition (needs EGL)");
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  cmd->callback([o] {
    FlagNames names = o->flags.Names();
    names.emplace_back("RampOptions.changes", "--set-at");
    RunInFlagNames(names, [&] { RunRamp(*o); });
  });
}

}  // namespace cml::cli
