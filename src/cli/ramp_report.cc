#include "ramp_report.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/render.h"

namespace cml::cli {
namespace {

// The folder that holds folder ("." for a relative name without one; a trailing slash
// names the same folder).
std::string ParentOf(const std::string& folder) {
  std::filesystem::path path(folder);
  if (!path.has_filename()) path = path.parent_path();
  const std::filesystem::path parent = path.parent_path();
  return parent.empty() ? "." : parent.string();
}

// A number for JSON: null where it is not finite.
nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

}  // namespace

void RampFlags::Register(CLI::App& cmd, const std::string& seconds_flag_name) {
  seconds_flag = seconds_flag_name;
  cmd.add_option("--slope", ramp.slope_deg, "Ramp slope in degrees, (0, 20]")
      ->capture_default_str();
  cmd.add_option(seconds_flag, ramp.seconds, "Simulated time per ramp condition in s")
      ->capture_default_str();
  cmd.add_option("--objective", objective, "Objective over model outputs, name=target[:weight],...")
      ->capture_default_str();
  cmd.add_option("--scheme", scheme,
                 "How a step becomes the action: auto, proportional or incremental")
      ->capture_default_str()
      ->check(CLI::IsMember(ActionSchemeNames()));
  cmd.add_option("--evaluate-at", evaluate_at,
                 "Where the objective's gradient is taken: predicted or current")
      ->capture_default_str()
      ->check(CLI::IsMember(ObjectivePointNames()));
  cmd.add_option("--gain", ramp.controller.gain, "Controller gain eta in (0, 1]")
      ->capture_default_str();
  cmd.add_option("--horizon", ramp.controller.horizon,
                 "Controller prediction horizon in steps (0: the model's settling time)")
      ->capture_default_str();
  cmd.add_option(
         "--domain-margin", ramp.controller.domain_margin,
         "Widen the model's training domain by this fraction of each input's range per side")
      ->capture_default_str();
  cmd.add_flag("--no-domain-check", no_domain_check,
               "Let the controller act outside the model's training domain");
  cmd.add_option("--robot", robot,
                 "MJCF file of the robot (default: the built-in copy of models/ubot5.xml)");
  cmd.add_option("--start-pitch", start_pitch_rad, "Start pitch in rad")->capture_default_str();
  cmd.add_option("--start-arms", start_arms_rad, "Start angle of both shoulders in rad")
      ->capture_default_str();
}

FlagNames RampFlags::Names() const {
  return {{"RampOptions.seconds", seconds_flag},
          {"final_window_s", "the final window"},
          {"RampOptions.slope_deg", "--slope"},
          {"RampOptions.start", "--start-pitch, --start-arms"},
          {"controller options.gain", "--gain"},
          {"controller options.horizon", "--horizon"},
          {"controller options.domain_margin", "--domain-margin"}};
}

sim::RampOptions RampFlags::Resolve() const {
  sim::RampOptions options = ramp;
  options.objective = ParseObjectiveSpec(objective);
  options.controller.scheme = ParseActionScheme(scheme);
  options.controller.evaluate_at = ParseObjectivePoint(evaluate_at);
  options.start = sim::PlantPose()
                      .Set("root", "pitch", start_pitch_rad)
                      .Set("shoulder_left", start_arms_rad)
                      .Set("shoulder_right", start_arms_rad);
  if (no_domain_check) options.controller.check_domain = false;
  options.Validate();
  return options;
}

sim::Plant RampFlags::LoadPlant(const sim::RampOptions& options) const {
  sim::PlantSpec spec = sim::PaperPlantSpec();
  if (!robot.empty()) {
    spec.model_path = robot;
    spec.model_xml.clear();
  }
  sim::Plant plant(std::move(spec));
  sim::CheckRampPlant(plant, options);
  return plant;
}

std::string InFolder(const std::string& folder, const std::string& name) {
  if (folder.empty()) return name;
  return folder.back() == '/' ? folder + name : folder + "/" + name;
}

void CheckOutputFolder(const std::string& folder, const std::vector<std::string>& result_files,
                       bool force, const std::vector<std::string>& inputs) {
  if (folder.empty()) throw Error("--out: the output folder name is empty");
  // Queries that fail (a folder that cannot be searched) count as "no".
  namespace fs = std::filesystem;
  std::error_code no;
  if (fs::exists(folder, no) && !fs::is_directory(folder, no)) {
    throw Error(Where(folder) + ": exists and is not a folder; give a folder name for --out");
  }
  if (!fs::is_directory(folder, no)) {
    const std::string parent = ParentOf(folder);
    if (!fs::is_directory(parent, no)) {
      throw Error(Where(folder) + ": its parent folder '" + parent +
                  "' does not exist; create it first");
    }
    return;
  }
  // An existing folder: never replace an input, nor earlier results without --force.
  for (const auto& name : result_files) io::CheckNotAnInput(InFolder(folder, name), inputs);
  for (const auto& name : result_files) {
    if (!force && fs::exists(InFolder(folder, name), no)) {
      throw Error(Where(folder) + ": already holds results (" + name +
                  "); pass --force to replace them, or choose another --out");
    }
  }
  io::CheckOutputPath(InFolder(folder, result_files.front()));
}

void CreateOutputFolder(const std::string& folder) {
  std::error_code error;
  std::filesystem::create_directory(folder, error);
  if (error) throw Error(Where(folder) + ": cannot create the folder: " + error.message());
}

std::vector<std::string> RampResultFiles() {
  std::vector<std::string> files = {"ramp.json"};
  for (int c = 0; c < sim::kNumRampConditions; ++c) {
    const std::string condition(sim::ToString(static_cast<sim::RampCondition>(c)));
    files.push_back(condition + ".csv");
    files.push_back(condition + ".mp4");
  }
  return files;
}

nlohmann::json RampToJson(const sim::RampResult& result, const sim::RampOptions& options) {
  nlohmann::json conditions = nlohmann::json::object();
  for (const auto& run : result.runs) {
    const sim::RampMetrics& m = run.metrics;
    nlohmann::json entry = {
        {"final_speed_mps", Number(m.final_speed_mps)},
        {"rolled_m", Number(m.rolled_m)},
        {"max_rolled_m", Number(m.max_rolled_m)},
        {"settle_time_s", m.settle_time_s < 0 ? nlohmann::json(nullptr) : Number(m.settle_time_s)},
        {"fell", m.fell},
        {"end_status", m.end_status},
        {"final_shoulder_rad",
         {Number(m.final_shoulder_left_rad), Number(m.final_shoulder_right_rad)}},
        {"samples", run.series.size()},
    };
    if (!m.controller_status_counts.empty()) {
      nlohmann::json counts = nlohmann::json::object();
      for (const auto& [name, count] : m.controller_status_counts) counts[name] = count;
      entry["controller_status_steps"] = counts;
    }
    conditions[std::string(sim::ToString(run.condition))] = entry;
  }
  const ControllerOptions& c = options.controller;
  nlohmann::json out = {
      {"slope_deg", result.slope_deg},
      {"seconds", result.seconds},
      {"rate_hz", result.rate_hz},
      {"settle_speed_mps", options.settle_speed_mps},
      {"final_window_s", options.final_window_s},
      {"start",
       {{"pitch_rad", result.start.pitch_rad},
        {"shoulder_left_rad", result.start.shoulder_left_rad},
        {"shoulder_right_rad", result.start.shoulder_right_rad},
        {"ground_position_m", result.start.ground_position_m}}},
      {"objective", ToString(options.objective)},
      {"controller",
       {{"scheme", ToString(c.scheme)},
        {"evaluate_at", ToString(c.evaluate_at)},
        {"gain", c.gain},
        {"horizon", c.horizon},
        {"check_domain", c.check_domain},
        {"domain_margin", c.domain_margin}}},
      {"conditions", conditions},
  };
  // cml ramp --set-at: the knobs changed during every condition's run.
  if (!options.changes.empty()) {
    nlohmann::json changes = nlohmann::json::array();
    for (const sim::RampChange& change : options.changes) {
      changes.push_back({{"t_s", change.t_s}, {"knob", change.knob}, {"value", change.value}});
    }
    out["changes"] = changes;
  }
  return out;
}

void WriteRampFiles(const sim::RampResult& result, const sim::RampOptions& options,
                    const std::string& folder) {
  for (const auto& run : result.runs) {
    io::WriteFileAtomically(InFolder(folder, std::string(sim::ToString(run.condition)) + ".csv"),
                            sim::FormatRampCsv(run.series));
  }
  io::WriteFileAtomically(InFolder(folder, "ramp.json"),
                          RampToJson(result, options).dump(2) + "\n");
}

void PrintRampTable(const sim::RampResult& result) {
  std::printf("ramp %.3g deg, %.3g s at %.3g Hz\n", result.slope_deg, result.seconds,
              result.rate_hz);
  std::printf("%-14s %16s %10s %14s %10s %6s %20s\n", "condition", "final |v| (m/s)", "rolled (m)",
              "max rolled (m)", "settle (s)", "fell", "final arms (rad)");
  for (const auto& run : result.runs) {
    const sim::RampMetrics& m = run.metrics;
    char settle[32];
    if (m.settle_time_s < 0) {
      std::snprintf(settle, sizeof settle, "never");
    } else {
      std::snprintf(settle, sizeof settle, "%.2f", m.settle_time_s);
    }
    std::printf("%-14s %16.4f %10.3f %14.3f %10s %6s %9.3f %9.3f\n",
                std::string(sim::ToString(run.condition)).c_str(), m.final_speed_mps, m.rolled_m,
                m.max_rolled_m, settle, m.fell ? "yes" : "no", m.final_shoulder_left_rad,
                m.final_shoulder_right_rad);
  }
}

struct RampVideo::Impl {
  std::string folder;
  std::unique_ptr<sim::Renderer> renderer;
  std::unique_ptr<sim::VideoWriter> writer;
  int condition = -1;
};

RampVideo::RampVideo() : impl_(std::make_unique<Impl>()) {
  if (!sim::VideoAvailable()) {
    throw Error(
        "--video: this cml was built without EGL; install libegl-dev and reconfigure "
        "with -DCML_SIM_VIDEO=ON");
  }
}

RampVideo::~RampVideo() = default;

sim::RampStepCallback RampVideo::Callback(const std::string& folder) {
  impl_->folder = folder;
  return [this](sim::RampCondition condition, const sim::PlantRun& run) {
    Impl& v = *impl_;
    if (!v.renderer) v.renderer = std::make_unique<sim::Renderer>(run);
    // A new condition closes the previous video and opens its own.
    if (static_cast<int>(condition) != v.condition) {
      if (v.writer) v.writer->Close();
      v.condition = static_cast<int>(condition);
      const std::string name = std::string(sim::ToString(condition)) + ".mp4";
      v.writer = std::make_unique<sim::VideoWriter>(InFolder(v.folder, name), v.renderer->width(),
                                                    v.renderer->height(),
                                                    run.plant().spec().action_rate_hz);
      files_.push_back(name);
    }
    v.writer->AddFrame(v.renderer->Render(run));
  };
}

void RampVideo::Close() {
  if (impl_->writer) impl_->writer->Close();
  impl_->writer.reset();
}

}  // namespace cml::cli
