// cml explore: seeded random exploration of a plant's actions (the paper's robot by default:
// random shoulder references under the default LQR, design.md section 6), logged as CSV;
// optional mp4 video and png snapshot.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/render.h"
#include "cml/sim/runner.h"
#include "commands.h"
#include "sim_commands.h"

namespace cml::cli {
namespace {

struct ExploreCommandOptions {
  // The plant file; empty: the paper's robot, built in (plants/ubot5.json).
  std::string plant;
  double seconds = 240.0;
  std::uint64_t seed = 1;
  std::string set, start;
  std::string out;
  bool video = false;
  bool snapshot = false;
  double video_fps = 25.0;
  bool quiet = false;
  // Edits of the plant file, for this run only (unset: the file's).
  std::optional<std::string> mjcf;
  std::optional<double> slope_deg, rate_hz, timestep_s, inner_rate_hz, max_speed;
  std::optional<int> min_hold, max_hold;
  std::optional<double> position_min, position_max;
  // The strategy and the safety filter (docs/exploration.md).
  std::string strategy = "random";
  bool no_safety_filter = false;
  double k_sd = 2.0;
  int horizon = 5;
  std::string band = "gaussian";
  double fallback_scale = 0.25;
  std::string bounds;
  int candidates = 16;
  int stages = 3;
  int model_degree = 1;
  double refit_hz = 1.0;
};

// --bound: "state=min:max,..." (either end may be inf or -inf). Throws cml::Error naming the
// bad item.
std::vector<sim::UserBound> ParseBounds(const std::string& text) {
  std::vector<sim::UserBound> bounds;
  std::size_t begin = 0;
  while (begin < text.size()) {
    std::size_t end = text.find(',', begin);
    if (end == std::string::npos) end = text.size();
    const std::string item = text.substr(begin, end - begin);
    const std::size_t equals = item.find('=');
    const std::size_t colon = item.find(':', equals == std::string::npos ? 0 : equals);
    sim::UserBound b;
    bool ok = equals != std::string::npos && equals > 0 && colon != std::string::npos;
    if (ok) {
      b.state = item.substr(0, equals);
      const std::string low = item.substr(equals + 1, colon - equals - 1);
      const std::string high = item.substr(colon + 1);
      char* stop = nullptr;
      b.min = std::strtod(low.c_str(), &stop);
      ok = !low.empty() && *stop == '\0';
      b.max = std::strtod(high.c_str(), &stop);
      ok = ok && !high.empty() && *stop == '\0' && !std::isnan(b.min) && !std::isnan(b.max);
    }
    if (!ok) {
      throw Error("--bound: expected state=min:max, got " + Quoted(item) + " (item " +
                  std::to_string(bounds.size() + 1) + ")");
    }
    bounds.push_back(b);
    begin = end + 1;
  }
  return bounds;
}

// A progress bar on stderr ("[#####     ]  50%  120/240 s") when it is a terminal, redrawn
// only when it changes.
class ProgressBar {
 public:
  ProgressBar(double seconds, bool enabled)
      : seconds_(seconds), enabled_(enabled && ::isatty(STDERR_FILENO)) {}
  void Update(double fraction) {
    constexpr int kWidth = 30;
    const int percent = static_cast<int>(100.0 * fraction);
    if (!enabled_ || percent == last_percent_) return;
    last_percent_ = percent;
    const int filled = kWidth * percent / 100;
    std::fprintf(stderr, "\rcml explore: [%s%s] %3d%%  %.0f/%.0f s",
                 std::string(filled, '#').c_str(), std::string(kWidth - filled, ' ').c_str(),
                 percent, fraction * seconds_, seconds_);
    if (percent == 100) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  double seconds_;
  bool enabled_;
  int last_percent_ = -1;
};

// The file beside the log with its extension replaced: "run/log.csv" -> "run/log.mp4".
std::string Beside(const std::string& log, const std::string& extension) {
  std::string file = std::filesystem::path(log).replace_extension(extension).string();
  if (file == log) {
    throw Error(Where(log) + ": the log and its " + extension +
                " file would share this name; give the log another extension, such as .csv");
  }
  return file;
}

// The frames of a run (explore's --video and --snapshot): a renderer made on the first
// call, every stride-th call rendered, the last frame kept for the snapshot.
class Frames {
 public:
  Frames(std::string video_path, double action_rate, double fps, sim::RenderOptions options)
      : video_path_(std::move(video_path)),
        action_rate_(action_rate),
        stride_(std::max(1, static_cast<int>(std::lround(action_rate / fps)))),
        options_(options) {}

  void Add(const sim::PlantRun& run) {
    if (!renderer_) {
      renderer_ = std::make_unique<sim::Renderer>(run, options_);
      if (!video_path_.empty()) {
        video_ = std::make_unique<sim::VideoWriter>(video_path_, renderer_->width(),
                                                    renderer_->height(), action_rate_ / stride_);
      }
    }
    if (step_++ % stride_ != 0) return;
    last_frame_ = renderer_->Render(run);
    if (video_) video_->AddFrame(last_frame_);
  }
  // Finishes the video and writes the snapshot, if asked.
  void Finish(const std::string& snapshot_path) {
    if (video_) video_->Close();
    if (!snapshot_path.empty() && renderer_) {
      sim::WritePng(snapshot_path, last_frame_, renderer_->width(), renderer_->height());
    }
  }

 private:
  std::string video_path_;
  double action_rate_;
  int stride_;
  sim::RenderOptions options_;
  long step_ = 0;
  std::unique_ptr<sim::Renderer> renderer_;
  std::unique_ptr<sim::VideoWriter> video_;
  std::vector<unsigned char> last_frame_;
};

// The video and snapshot files beside the log, checked before any work ("" when not asked).
std::pair<std::string, std::string> PictureFiles(const ExploreCommandOptions& o,
                                                 const std::vector<std::string>& inputs) {
  if ((o.video || o.snapshot) && !sim::VideoAvailable()) {
    throw Error(
        "--video/--snapshot: this cml was built without EGL; install libegl-dev and "
        "reconfigure with -DCML_SIM_VIDEO=ON");
  }
  const std::string video_path = o.video ? Beside(o.out, ".mp4") : "";
  const std::string snapshot_path = o.snapshot ? Beside(o.out, ".png") : "";
  for (const std::string& path : {video_path, snapshot_path}) {
    if (!path.empty()) io::CheckOutputPath(path, inputs);
  }
  return {video_path, snapshot_path};
}

std::string Text(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

// --slope: the value of the plant's slope knob.
void SetSlope(sim::PlantRun& run, double degrees) {
  for (const sim::KnobSpec& knob : run.plant().spec().knobs) {
    if (knob.type != sim::KnobType::kSlope) continue;
    try {
      run.SetKnob(knob.name, degrees);
    } catch (const Error& e) {
      throw Error(std::string("--slope: ") + e.what());
    }
    return;
  }
  throw Error("--slope: " + run.plant().source() + " has no knob of type \"slope\"");
}

// The plant file as edited by the command's flags. Throws cml::Error naming the flag.
sim::PlantSpec ExploredPlant(const ExploreCommandOptions& o) {
  sim::PlantSpec spec = sim::ReadPlantFileOrPaper(o.plant);
  if (o.mjcf) {
    spec.model_path = *o.mjcf;
    spec.model_xml.clear();
  }
  if (o.rate_hz) spec.action_rate_hz = *o.rate_hz;
  if (o.timestep_s) spec.timestep_s = *o.timestep_s;
  if (o.inner_rate_hz) {
    if (!spec.inner_loop.enabled) throw Error("--lqr-rate: " + spec.source + " has no inner loop");
    spec.inner_loop.rate_hz = *o.inner_rate_hz;
  }
  for (const auto& [flag, value] : {std::pair{"--rate", o.rate_hz},
                                    {"--timestep", o.timestep_s},
                                    {"--lqr-rate", o.inner_rate_hz},
                                    {"--max-speed", o.max_speed}}) {
    if (value && !(std::isfinite(*value) && *value > 0.0)) {
      throw Error(std::string(flag) + ": expected a positive number, got " + Text(*value));
    }
  }
  // The exploration's edits act on every explored action (a plant file without an
  // "exploration" section gets one with all of its actions over their whole ranges).
  const bool edits_exploration =
      o.max_speed || o.min_hold || o.max_hold || o.position_min || o.position_max;
  if (edits_exploration && !spec.exploration.enabled) {
    spec.exploration.enabled = true;
    spec.exploration.path = "exploration";
    for (const sim::ActionSpec& a : spec.actions) {
      sim::ExplorationActionSpec e;
      e.action = a.name;
      e.min = a.min;
      e.max = a.max;
      e.min_hold_steps = sim::kDefaultMinHoldSteps;
      e.max_hold_steps = sim::kDefaultMaxHoldSteps;
      spec.exploration.actions.push_back(e);
    }
  }
  for (sim::ExplorationActionSpec& e : spec.exploration.actions) {
    if (o.max_speed) {
      e.min = -*o.max_speed;
      e.max = *o.max_speed;
    }
    if (o.min_hold) e.min_hold_steps = *o.min_hold;
    if (o.max_hold) e.max_hold_steps = *o.max_hold;
    if (o.position_min) e.position_min = *o.position_min;
    if (o.position_max) e.position_max = *o.position_max;
    if (e.min_hold_steps < 1 || e.max_hold_steps < e.min_hold_steps) {
      throw Error("--min-hold, --max-hold: expected 1 <= min <= max, got " +
                  std::to_string(e.min_hold_steps) + ", " + std::to_string(e.max_hold_steps));
    }
    if (!e.position_state.empty() && !(e.position_min < e.position_max)) {
      throw Error("--arm-min, --arm-max: expected min < max, got " + Text(e.position_min) + ", " +
                  Text(e.position_max));
    }
  }
  return spec;
}

void RunExplore(const ExploreCommandOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  // Options, plant, knobs, pose and outputs are checked before simulating.
  sim::PlantExplorationOptions options;
  options.seconds = o.seconds;
  options.seed = o.seed;
  options.strategy = o.strategy;
  options.safety_filter = !o.no_safety_filter;
  options.filter.k_sd = o.k_sd;
  options.filter.horizon = o.horizon;
  options.filter.band = ParseFilterBand(o.band);
  options.fallback_scale = o.fallback_scale;
  options.bounds = ParseBounds(o.bounds);
  options.strategy_options.active.candidates = o.candidates;
  options.strategy_options.developmental.stages = o.stages;
  options.model.degree = o.model_degree;
  options.model.refit_hz = o.refit_hz;
  options.Validate();
  options.start = sim::ToPlantPose(sim::ParseNamedValues(o.start, "--start"));
  const std::vector<std::pair<std::string, double>> knobs = sim::ParseNamedValues(o.set, "--set");
  const sim::Plant plant(ExploredPlant(o));
  sim::PlantRun run(plant);
  if (o.slope_deg) SetSlope(run, *o.slope_deg);
  for (const auto& [name, value] : knobs) {
    try {
      run.SetKnob(name, value);
    } catch (const Error& e) {
      throw Error(std::string("--set: ") + e.what());
    }
  }
  try {
    run.Reset(options.start);
  } catch (const Error& e) {
    throw Error(std::string("--start: ") + e.what());
  }
  // The user's bounds name states of this plant.
  try {
    static_cast<void>(sim::ExplorationSafeSet(plant, options.bounds));
  } catch (const Error& e) {
    throw Error(std::string("--bound: ") + e.what());
  }
  std::vector<std::string> inputs;
  if (!o.plant.empty()) inputs.push_back(o.plant);
  if (plant.spec().model_xml.empty()) inputs.push_back(plant.spec().model_path);
  io::CheckOutputPath(o.out, inputs);
  const auto [video_path, snapshot_path] = PictureFiles(o, inputs);

  const double action_rate = plant.spec().action_rate_hz;
  // A plant file's camera looks down more steeply than the uBot's (arm26 moves in a plane).
  sim::RenderOptions view;
  if (!o.plant.empty()) view.camera_elevation_deg = -30.0;
  Frames frames(video_path, action_rate, o.video_fps, view);
  sim::PlantStepCallback on_step;
  if (o.video || o.snapshot) on_step = [&](const sim::PlantRun& r) { frames.Add(r); };
  ProgressBar bar(options.seconds, !o.quiet);
  const sim::ExplorationLog log = sim::ExplorePlant(
      run, options, [&](double fraction) { bar.Update(fraction); }, on_step);
  // The pictures first (ffmpeg may fail), the log last: a failure publishes no new log.
  frames.Finish(snapshot_path);
  io::WriteFileAtomically(o.out, sim::FormatCsv(log));
  if (o.quiet) return;
  std::printf("cml explore: %s at %g Hz (%g s), seed %llu, plant %s, %s, %s\n",
              Plural(static_cast<long>(log.rows()), "row").c_str(), action_rate, options.seconds,
              static_cast<unsigned long long>(options.seed), plant.source().c_str(),
              Plural(log.episodes, "episode").c_str(), Plural(log.falls, "fall").c_str());
  // The first endings; the rest counted.
  constexpr std::size_t kShownEndings = 5;
  for (std::size_t i = 0; i < log.episode_endings.size() && i < kShownEndings; ++i) {
    std::printf("  episode ended: %s\n", log.episode_endings[i].c_str());
  }
  if (log.episode_endings.size() > kShownEndings) {
    std::printf("  ... and %zu more\n", log.episode_endings.size() - kShownEndings);
  }
  const sim::ExplorationSafetySpec& safety = plant.spec().exploration.safety;
  if (!safety.state.empty()) {
    std::printf(
        "max |%s| %.3f; safety monitor active %d steps; %d actions cut at a position bound\n",
        safety.state.c_str(), log.safety_state_max_abs, log.safety_steps, log.limit_steps);
  }
  if (options.safety_filter || options.strategy != "random") {
    std::printf(
        "strategy %s; safety filter %s: %d actions changed (%d with no safe point), %d "
        "fallback steps; %ld model fits\n",
        options.strategy.c_str(), options.safety_filter ? "on" : "off", log.filter_changes,
        log.least_unsafe, log.fallback_steps, log.model_refits);
  }
  if (log.stage_starts.size() > 1) {
    std::printf("developmental stages began at t =");
    for (std::size_t row : log.stage_starts)
      std::printf(" %g", static_cast<double>(row) / action_rate);
    std::printf(" s\n");
  }
  std::printf("wrote %s", o.out.c_str());
  if (o.video) std::printf(", %s", video_path.c_str());
  if (o.snapshot) std::printf(", %s", snapshot_path.c_str());
  std::printf(" in %.2f s\n", SecondsSince(start));
}

}  // namespace

void AddExploreCommand(CLI::App& app) {
  auto o = std::make_shared<ExploreCommandOptions>();
  CLI::App* cmd = app.add_subcommand("explore", std::string(SimCommandDescription("explore")));
  cmd->add_option("--plant", o->plant,
                  "Plant file (plants/*.json); default: the paper's robot, built in "
                  "(plants/ubot5.json)");
  cmd->add_option("--seconds", o->seconds, "Simulated time in s")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Random seed (same seed, same log)")->capture_default_str();
  cmd->add_option("--out", o->out, "Log CSV file to write")->required();
  cmd->add_flag("--video", o->video,
                "Also write an mp4 video of the run beside the log: --out log.csv gives log.mp4 "
                "(needs EGL)");
  cmd->add_option("--video-fps", o->video_fps, "Video frame rate in Hz (at most the action rate)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--snapshot", o->snapshot,
                "Also write a png of the final state beside the log: log.png (needs EGL)");
  cmd->add_option("--set", o->set, "Knobs before the run, knob=value,...");
  cmd->add_option("--start", o->start,
                  "Joint values over the start pose of every episode, joint=value or "
                  "joint.component=value,...");
  // Edits of the plant file for this run; each defaults to the file's value.
  cmd->add_option("--robot", o->mjcf, "MJCF file in place of the plant's");
  cmd->add_option("--slope", o->slope_deg, "Floor slope in degrees (the plant's slope knob)");
  cmd->add_option("--rate", o->rate_hz, "Action and log rate in Hz");
  cmd->add_option("--timestep", o->timestep_s, "Physics step in s");
  cmd->add_option("--lqr-rate", o->inner_rate_hz,
                  "Inner-loop rate in Hz (a whole number of physics steps; a whole multiple of "
                  "--rate)");
  cmd->add_option("--max-speed", o->max_speed,
                  "Explore every explored action over [-V, V] (the uBot's: 1.5 rad/s)");
  cmd->add_option("--min-hold", o->min_hold, "Fewest action steps a value is held (the uBot's: 2)");
  cmd->add_option("--max-hold", o->max_hold, "Most action steps a value is held (the uBot's: 12)");
  cmd->add_option("--arm-min", o->position_min,
                  "Lower position bound of every explored action with one (the uBot's "
                  "shoulders: -1 rad)");
  cmd->add_option("--arm-max", o->position_max,
                  "Upper position bound of every explored action with one (the uBot's: 1 rad)");
  // The strategy and the safety filter (docs/exploration.md).
  cmd->add_option("--strategy", o->strategy,
                  "Who chooses the actions: random (the paper's random walk), active (largest "
                  "predictive variance among safe candidates) or developmental (effectors a few "
                  "at a time)")
      ->capture_default_str();
  cmd->add_flag("--no-safety-filter", o->no_safety_filter,
                "Apply the strategy's actions unchecked (the paper's protocol); by default a "
                "model learned while exploring checks each action a few steps ahead");
  cmd->add_option("--k-sd", o->k_sd,
                  "Standard deviations of the model's noise added per predicted step by the "
                  "filter")
      ->capture_default_str();
  cmd->add_option("--horizon", o->horizon,
                  "Steps the filter predicts ahead (1 to 50): the action, then the safe action")
      ->capture_default_str();
  cmd->add_option("--band", o->band,
                  "The filter's band: gaussian (k standard deviations of the predicted state) or "
                  "interval (a hard bound when each step's error is within k sd)")
      ->capture_default_str();
  cmd->add_option("--fallback-scale", o->fallback_scale,
                  "Before a first model: the fraction of each proposed step from the hold value "
                  "that is applied, (0, 1]")
      ->capture_default_str();
  cmd->add_option("--bound", o->bounds,
                  "Bounds added to the safe set, state=min:max,... (the plant's safe bounds, "
                  "tilt bound, safety monitor and position boxes are always in it)");
  cmd->add_option("--candidates", o->candidates, "active: candidates scored per choice")
      ->capture_default_str();
  cmd->add_option("--stages", o->stages,
                  "developmental: groups the explored actions are introduced in")
      ->capture_default_str();
  cmd->add_option("--model-degree", o->model_degree,
                  "Degree of the model learned while exploring (filter, active, developmental)")
      ->capture_default_str();
  cmd->add_option("--refit-hz", o->refit_hz, "Refits of that model per second of samples")
      ->capture_default_str();
  cmd->add_flag("--quiet,-q", o->quiet, "Print nothing on success (no progress bar)");
  // The options' field names in the messages of the library, and their flags.
  const FlagNames names = {{"PlantExplorationOptions.seconds", "--seconds"},
                           {"PlantExplorationOptions.strategy", "--strategy"},
                           {"PlantExplorationOptions.fallback_scale", "--fallback-scale"},
                           {"PlantExplorationOptions.model.degree", "--model-degree"},
                           {"PlantExplorationOptions.model.refit_hz", "--refit-hz"},
                           {"safety_filter.k_sd", "--k-sd"},
                           {"safety_filter.horizon", "--horizon"},
                           {"safety_filter.band", "--band"},
                           {"active.candidates", "--candidates"},
                           {"developmental.stages", "--stages"}};
  cmd->callback([o, names] { RunInFlagNames(names, [&] { RunExplore(*o); }); });
}

}  // namespace cml::cli
