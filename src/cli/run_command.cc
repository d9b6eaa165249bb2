// cml run: one episode of a plant under the learned-model controller, to an objective (or
// with its actions held, without a model);
// run.csv (every state and action, the controller's status), run.json (metrics), run.mp4.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/controller.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/model_json.h"
#include "cml/io/statistics_file.h"
#include "cml/online_learner.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/render.h"
#include "cml/sim/runner.h"
#include "commands.h"
#include "ramp_report.h"
#include "sim_commands.h"

namespace cml::cli {
namespace {

struct RunCommandOptions {
  std::string plant, model, objective, out;
  std::string start, set, variant;
  std::vector<std::string> targets;
  sim::EpisodeOptions episode;
  ControllerOptions controller;
  std::string scheme = ToString(controller.scheme);
  std::string evaluate_at = ToString(controller.evaluate_at);
  bool no_domain_check = false;
  // Knobs during the run, "SECONDS:knob=value,..." each; learning while acting.
  std::vector<std::string> set_at;
  std::string adapt, prior;
  double refit_hz = 2.0;
  double prior_weight = 0.0;  // samples; 0: the memory's settled weight
  bool adapt_thread = false;
  bool force = false;
  bool video = false;
  bool quiet = false;
};

const std::vector<std::string>& RunResultFiles() {
  static const std::vector<std::string> files = {"run.json", "run.csv", "run.mp4"};
  return files;
}

std::string Value(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", v);
  return text;
}

void RunRun(RunCommandOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  // Everything is checked before the folder is touched: flags, plant, model, names, folder.
  if (!o.objective.empty()) o.episode.objective = ParseObjectiveSpec(o.objective);
  if (!o.model.empty() && o.objective.empty()) {
    throw Error("--objective: the controller needs an objective over the model's outputs");
  }
  o.controller.scheme = ParseActionScheme(o.scheme);
  o.controller.evaluate_at = ParseObjectivePoint(o.evaluate_at);
  if (o.no_domain_check) o.controller.check_domain = false;
  o.episode.Validate();
  o.controller.Validate();
  const auto knobs = sim::ParseNamedValues(o.set, "--set");
  const auto pose = sim::ParseNamedValues(o.start, "--start");
  std::vector<std::pair<std::string, Eigen::Vector3d>> targets;
  for (const std::string& text : o.targets) {
    for (auto& target : sim::ParseTargets(text, "--target")) targets.push_back(std::move(target));
  }
  const auto changes = sim::ParseKnobChanges(o.set_at, o.episode.seconds, "--set-at");
  if (o.adapt.empty()) {
    if (!o.prior.empty()) throw Error("--prior: applies to --adapt only");
    if (o.prior_weight != 0.0) throw Error("--prior-weight: applies to --adapt --prior only");
  } else if (o.model.empty()) {
    throw Error("--adapt: expected --model, the model the controller starts with");
  }
  if (o.prior.empty() && o.prior_weight != 0.0) {
    throw Error("--prior-weight: applies to --prior only");
  }
  const sim::Plant plant(sim::ReadPlantFileOrPaper(o.plant));
  const double period = 1.0 / plant.spec().action_rate_hz;
  const std::optional<MemoryOptions> memory =
      o.adapt.empty() ? std::nullopt
                      : std::optional(sim::ParseMemorySpec(o.adapt, period, "--adapt"));
  sim::PlantRun run(plant);
  try {
    for (const auto& [name, value] : knobs) run.SetKnob(name, value);
  } catch (const Error& e) {
    throw Error(std::string("--set: ") + e.what());
  }
  // The changes' knobs and values, tried on a run of their own.
  {
    sim::PlantRun scratch(plant);
    for (const auto& [at, name, value] : changes) {
      try {
        scratch.SetKnob(name, value);
      } catch (const Error& e) {
        throw Error(std::string("--set-at: ") + e.what());
      }
    }
  }
  try {
    for (const auto& [name, position] : targets) run.SetTarget(name, position);
  } catch (const Error& e) {
    throw Error(std::string("--target: ") + e.what());
  }
  try {
    if (!o.variant.empty()) run.SetVariant(o.variant);
  } catch (const Error& e) {
    throw Error(std::string("--variant: ") + e.what());
  }
  try {
    run.Reset(sim::ToPlantPose(pose));
  } catch (const Error& e) {
    throw Error(std::string("--start: ") + e.what());
  }
  // Without a model the actions hold their start values.
  std::unique_ptr<ForwardModel> model;
  std::unique_ptr<Controller> controller;
  std::unique_ptr<OnlineLearner> learner;
  double prior_weight = 0.0;
  if (o.model.empty()) {
    sim::CheckEpisode(plant, o.episode);
  } else {
    model = io::LoadModel(o.model);
    if (memory) {
      // The learner refits models of the frozen one's shape, from the prior's rows, if any.
      const auto* features = dynamic_cast<const FeatureModel*>(model.get());
      if (!features) {
        throw Error("--adapt: " + Where(o.model) + ": expected a model of kind \"" +
                    FeatureModel::kKind + "\" (refitted by the lasso), got \"" + model->kind() +
                    "\"");
      }
      OnlineLearnerOptions options =
          LearnerOptionsFor(*features, *memory, o.refit_hz, o.adapt_thread);
      try {
        options.Validate();
      } catch (const Error& e) {
        throw Error(std::string(std::string_view(e.what()).starts_with("refit_hz") ? "--refit-hz: "
                                                                                   : "--adapt: ") +
                    e.what());
      }
      std::optional<OnlinePrior> prior;
      if (!o.prior.empty()) {
        if (o.prior_weight < 0.0 || !std::isfinite(o.prior_weight)) {
          throw Error("--prior-weight: expected a number of samples > 0 (0: the memory's), got " +
                      Value(o.prior_weight));
        }
        prior_weight = o.prior_weight > 0.0 ? o.prior_weight : memory->SettledWeight();
        if (!std::isfinite(prior_weight)) {
          throw Error("--prior-weight: a memory of every sample has no settled weight: give one");
        }
        prior = io::PriorFromStatistics(io::LoadStatistics(o.prior), o.prior, model->state_names(),
                                        model->action_names(), model->output_names(), options.fit,
                                        prior_weight);
      }
      try {
        learner = std::make_unique<OnlineLearner>(model->state_names(), model->action_names(),
                                                  model->output_names(), options,
                                                  prior ? &*prior : nullptr);
      } catch (const Error& e) {
        throw Error("--adapt: " + std::string(e.what()));
      }
      o.episode.learner = learner.get();
    }
    if (memory || !changes.empty()) o.episode.record_prediction_error = true;
    try {
      controller = std::make_unique<Controller>(*model, o.episode.objective, o.controller);
      sim::CheckEpisode(plant, o.episode, controller.get());
    } catch (const Error& e) {
      throw Error(Where(o.model) + ": " + e.what());
    }
  }
  // The changes at their periods, in order.
  if (!changes.empty()) {
    const double rate = plant.spec().action_rate_hz;
    o.episode.before_step = [&changes, rate, next = std::size_t{0}](sim::PlantRun& r,
                                                                    long k) mutable {
      while (next < changes.size() &&
             static_cast<double>(k) / rate >= std::get<0>(changes[next]) - 1e-9) {
        r.SetKnob(std::get<1>(changes[next]), std::get<2>(changes[next]));
        ++next;
      }
    };
  }
  if (controller) {
    for (const std::string& warning : sim::DomainWarnings(run, *controller)) {
      std::fprintf(stderr, "cml run: warning: %s\n", warning.c_str());
    }
  }
  CheckOutputFolder(o.out, RunResultFiles(), o.force,
                    {o.plant, o.model, o.prior, plant.spec().model_path});
  if (o.video && !sim::VideoAvailable()) {
    throw Error(
        "--video: this cml was built without EGL; install libegl-dev and reconfigure "
        "with -DCML_SIM_VIDEO=ON");
  }

  // The episode into a staging folder, then the files published together.
  CreateOutputFolder(o.out);
  io::StagedFolder staged(o.out);
  std::unique_ptr<sim::Renderer> renderer;
  std::unique_ptr<sim::VideoWriter> video;
  sim::EpisodeStepCallback on_step;
  if (o.video) {
    sim::RenderOptions render;
    render.camera_elevation_deg = -30.0;
    renderer = std::make_unique<sim::Renderer>(run, render);
    video =
        std::make_unique<sim::VideoWriter>(InFolder(staged.path(), "run.mp4"), renderer->width(),
                                           renderer->height(), plant.spec().action_rate_hz);
    on_step = [&](const sim::PlantRun& r) { video->AddFrame(renderer->Render(r)); };
  }
  const sim::EpisodeResult result = sim::RunEpisode(run, o.episode, controller.get(), on_step);
  if (video) video->Close();
  sim::RunDescription description;
  description.model = o.model;
  description.objective = ToString(o.episode.objective);
  description.controller = controller.get();
  description.knobs = knobs;
  description.targets = targets;
  description.start = pose;
  description.changes = changes;
  description.learner = learner.get();
  description.prior = o.prior;
  description.prior_weight = prior_weight;
  io::WriteFileAtomically(InFolder(staged.path(), "run.csv"), sim::FormatEpisodeCsv(result));
  io::WriteFileAtomically(InFolder(staged.path(), "run.json"),
                          sim::FormatRunJson(result, description));
  staged.Commit(RunResultFiles());
  if (o.quiet) return;

  const sim::EpisodeMetrics& m = result.metrics;
  std::printf("cml run: %s, %g s at %g Hz: %s%s%s\n", plant.source().c_str(), m.seconds,
              plant.spec().action_rate_hz, std::string(sim::StatusName(m.status)).c_str(),
              m.fell ? ": " : "", m.status_message.c_str());
  if (!o.episode.objective.terms.empty()) {
    const std::string settled = std::isnan(m.settle_time_s)
                                    ? "never settled"
                                    : "settled at " + Value(m.settle_time_s) + " s";
    std::printf("objective %s -> %s (settle threshold %s), %s, final error %s\n",
                Value(m.objective_start).c_str(), Value(m.objective_end).c_str(),
                Value(m.settle_threshold).c_str(), settled.c_str(), Value(m.final_error).c_str());
  }
  const auto counts = [](const auto& status_steps) {
    std::string text;
    for (const auto& [status, count] : status_steps) {
      text +=
          (text.empty() ? "" : ", ") + std::string(ToString(status)) + " " + std::to_string(count);
    }
    return text;
  };
  if (controller) {
    std::printf("controller (horizon %d steps) steps: %s\n", controller->horizon(),
                counts(m.controller_status_steps).c_str());
  }
  if (learner) {
    long ok = 0;
    std::string failure;
    for (const sim::EpisodeRefit& r : result.refits) {
      ok += r.record.ok ? 1 : 0;
      if (!r.record.ok && failure.empty()) failure = r.record.reason;
    }
    std::printf("learner: %s refits, %ld made a model (version %ld at the end)%s%s\n",
                std::to_string(result.refits.size()).c_str(), ok, learner->version(),
                failure.empty() ? "" : "; first failure: ", failure.c_str());
  }
  if (m.levels.size() > 1) {
    for (std::size_t l = 0; l < m.levels.size(); ++l) {
      std::printf("  level %zu: %s; last objective %s\n", l + 1,
                  counts(m.levels[l].status_steps).c_str(),
                  Value(m.levels[l].last_objective).c_str());
    }
  }
  std::printf(
      "wrote %s in %.2f s\n",
      InFolder(o.out, o.video ? "{run.json, run.csv, run.mp4}" : "{run.json, run.csv}").c_str(),
      SecondsSince(start));
}

}  // namespace

void AddRunCommand(CLI::App& app) {
  auto o = std::make_shared<RunCommandOptions>();
  CLI::App* cmd = app.add_subcommand("run", std::string(SimCommandDescription("run")));
  cmd->add_option("--plant", o->plant,
                  "Plant file (plants/*.json); default: the paper's robot, built in "
                  "(plants/ubot5.json)");
  cmd->add_option("--model", o->model,
                  "Model JSON fitted on a log of this plant (without one the actions hold)");
  cmd->add_option("--objective", o->objective,
                  "Objective over plant states the model predicts, name=target[:weight],...; "
                  "priority levels separated by ';' (without --model: only measured)");
  cmd->add_option("--seconds", o->episode.seconds, "Simulated time in s")->capture_default_str();
  cmd->add_option("--out", o->out, "Output folder (created if missing; its parent must exist)")
      ->required();
  cmd->add_option("--start", o->start,
                  "Joint values over the plant's start pose, joint=value or "
                  "joint.component=value,...");
  cmd->add_option("--set", o->set, "Knobs before the run, knob=value,...");
  cmd->add_option("--target", o->targets,
                  "The plant's point targets (world, m) before the run, name=x,y,z; repeat it or "
                  "separate targets with ';'");
  cmd->add_option("--variant", o->variant, "Inner-loop variant (default: the plant file's)");
  cmd->add_option("--scheme", o->scheme,
                  "How a step becomes the action: auto, proportional or incremental")
      ->capture_default_str()
      ->check(CLI::IsMember(ActionSchemeNames()));
  cmd->add_option("--evaluate-at", o->evaluate_at,
                  "Where the objective's gradient is taken: predicted or current")
      ->capture_default_str()
      ->check(CLI::IsMember(ObjectivePointNames()));
  cmd->add_option("--gain", o->controller.gain, "Controller gain eta in (0, 1]")
      ->capture_default_str();
  cmd->add_option("--horizon", o->controller.horizon,
                  "Controller prediction horizon in steps (0: the model's settling time)")
      ->capture_default_str();
  cmd->add_option(
         "--domain-margin", o->controller.domain_margin,
         "Widen the model's training domain by this fraction of each input's range per side")
      ->capture_default_str();
  cmd->add_flag("--no-domain-check", o->no_domain_check,
                "Let the controller act outside the model's training domain");
  cmd->add_option("--settle-fraction", o->episode.settle_fraction,
                  "Settled: objective at most this fraction of its start value (or "
                  "--settle-tolerance)")
      ->capture_default_str();
  cmd->add_option("--settle-tolerance", o->episode.settle_tolerance,
                  "Settled: objective at most this value (or --settle-fraction of the start)")
      ->capture_default_str();
  cmd->add_option("--set-at", o->set_at,
                  "Knobs during the run, SECONDS:knob=value,... (from the first action period at "
                  "or after SECONDS); repeat it for several times");
  cmd->add_option("--adapt", o->adapt,
                  "Learn while acting: forgetting=SECONDS (exponential memory) or "
                  "window=SECONDS[,blocks=B]; the controller starts on --model and takes each "
                  "refit (docs/contexts.md)");
  cmd->add_option("--refit-hz", o->refit_hz, "Refits per second of samples (--adapt)")
      ->capture_default_str();
  cmd->add_option("--prior", o->prior,
                  "Statistics file (cml fit --save-stats) the learner starts from (--adapt)");
  cmd->add_option("--prior-weight", o->prior_weight,
                  "The prior's weight in samples (default: the memory's settled weight, "
                  "T / dt + 1/2 for forgetting)");
  cmd->add_flag("--adapt-thread", o->adapt_thread,
                "Refit on a worker thread (default: within the tick, in sample time, "
                "reproducible)");
  cmd->add_flag("--force", o->force, "Replace the results of an earlier run in --out");
  cmd->add_flag("--video", o->video, "Also write run.mp4 (needs EGL)");
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success");
  const FlagNames names = {{"EpisodeOptions.seconds", "--seconds"},
                           {"EpisodeOptions.settle_fraction", "--settle-fraction"},
                           {"EpisodeOptions.settle_tolerance", "--settle-tolerance"},
                           {"controller options.gain", "--gain"},
                           {"controller options.horizon", "--horizon"},
                           {"controller options.domain_margin", "--domain-margin"}};
  cmd->callback([o, names] { RunInFlagNames(names, [&] { RunRun(*o); }); });
}

}  // namespace cml::cli
