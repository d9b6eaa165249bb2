// plants/ubot5.json, the paper's uBot as a plant, against the committed references of
// tests/data/ubot (README there), which the cml::sim::Robot-based code it replaced wrote: its
// names and rates, both LQR designs, an exploration with both guards at work, trajectories of
// both variants on flat ground and a ramp, every number to the last digit.
#include <gtest/gtest.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cml/sim/paper_plant.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"

namespace cml::sim {
namespace {

const std::string kPlantFile = std::string(CML_SOURCE_DIR) + "/plants/ubot5.json";

// The uBot's sensed state (units: rad, rad/s): the paper's 10, then the locked joints read
// through an encoder model; its actions, the shoulder velocity references (rad/s).
const std::vector<std::string> kStateNames = {"pitch",
                                              "pitch_rate",
                                              "wheel_left_pos",
                                              "wheel_right_pos",
                                              "wheel_left_vel",
                                              "wheel_right_vel",
                                              "shoulder_left_pos",
                                              "shoulder_right_pos",
                                              "shoulder_left_vel",
                                              "shoulder_right_vel",
                                              "trunk_yaw_pos",
                                              "trunk_yaw_vel",
                                              "elbow_left_pos",
                                              "elbow_right_pos",
                                              "elbow_left_vel",
                                              "elbow_right_vel"};
const std::vector<std::string> kActionNames = {"shoulder_left_vel_ref", "shoulder_right_vel_ref"};

TEST(UbotPlant, NamesAndRatesAreThePapers) {
  const Plant plant(kPlantFile);
  EXPECT_EQ(plant.state_names(), kStateNames);
  EXPECT_EQ(plant.action_names(), kActionNames);
  // Physics at 2 ms, the LQR at 250 Hz, actions at 25 Hz.
  EXPECT_EQ(plant.timestep_s(), 0.002);
  EXPECT_EQ(plant.physics_steps_per_sense(), 2);
  EXPECT_EQ(plant.senses_per_action(), 10);
  EXPECT_EQ(plant.action_period_s(), 0.04);
  // The built-in copy is the same plant.
  const Plant built_in(PaperPlantSpec());
  EXPECT_EQ(built_in.state_names(), kStateNames);
  EXPECT_EQ(built_in.action_names(), kActionNames);
  EXPECT_EQ(built_in.action_period_s(), plant.action_period_s());
}

// The committed references (tests/data/ubot/README.md). CML_WRITE_UBOT_REFERENCES=1 writes
// them instead of comparing.
const std::string kReferenceDir = std::string(CML_TEST_DATA_DIR) + "/ubot/";

bool WritingReferences() {
  const char* value = std::getenv("CML_WRITE_UBOT_REFERENCES");
  return value != nullptr && *value != '\0';
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Compares text with the committed file name, or writes it there.
void ExpectReference(const std::string& text, const std::string& name) {
  const std::string path = kReferenceDir + name;
  if (WritingReferences()) {
    std::ofstream(path) << text;
    return;
  }
  EXPECT_EQ(text, ReadText(path)) << path;
}

// The shortest text that reads back to the same double (as the log CSV writes numbers).
std::string Number(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value == 0.0 ? 0.0 : value);
  return std::string(buffer, result.ptr);
}

std::string MatrixJson(const Eigen::MatrixXd& m, const std::string& indent) {
  std::string out = "[";
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    out += i ? ",\n" + indent + " [" : "[";
    for (Eigen::Index j = 0; j < m.cols(); ++j) out += (j ? ", " : "") + Number(m(i, j));
    out += "]";
  }
  return out + "]";
}

// The inner-loop designs as JSON: per variant its states, A, B, Q, R (the reduced model and
// weights), the gain K and the closed loop's spectral radius.
std::string DesignsJson(const Plant& plant) {
  const std::vector<InnerLoopDesign>& designs = plant.inner_loop();
  std::string out = "{\n  \"variants\": [\n";
  for (std::size_t v = 0; v < designs.size(); ++v) {
    const InnerLoopDesign& d = designs[v];
    out += "    {\n      \"name\": \"" + d.name + "\",\n      \"states\": [";
    for (std::size_t i = 0; i < d.states.size(); ++i) {
      out += (i ? ", \"" : "\"") + d.states[i] + "\"";
    }
    out += "],\n      \"spectral_radius\": " + Number(d.lqr.spectral_radius) + ",\n";
    const std::pair<const char*, const Eigen::MatrixXd*> matrices[] = {
        {"a", &d.a}, {"b", &d.b}, {"q", &d.q}, {"r", &d.r}, {"gain", &d.lqr.gain}};
    for (const auto& [key, m] : matrices) {
      const std::string lead = "      \"" + std::string(key) + "\": ";
      out += lead + MatrixJson(*m, std::string(lead.size(), ' '));
      out += std::string(key) == "gain" ? "\n" : ",\n";
    }
    out += v + 1 < designs.size() ? "    },\n" : "    }\n";
  }
  return out + "  ]\n}\n";
}

// Both variants' designs (default, position_holding), bit for bit.
TEST(UbotReference, DesignsAreTheCommittedOnes) {
  const Plant plant(kPlantFile);
  ASSERT_EQ(plant.inner_loop().size(), 2u);
  ExpectReference(DesignsJson(plant), "lqr_designs.json");
}

// The exploration with both guards at work (fast references and a tight safety bound, so
// that the monitor takes over and the arms hit their bounds): 60 s, seed 3, references in [-3, 3]
// rad/s, safety beyond |pitch| 0.1 rad.
constexpr double kGuardSeconds = 60.0;
constexpr std::uint64_t kGuardSeed = 3;
constexpr double kGuardSpeed = 3.0;
constexpr double kGuardPitch = 0.1;
// Every kLogEvery-th row of the log (and its last) is committed.
constexpr std::size_t kLogEvery = 10;

ExplorationLog PlantGuardsLog() {
  PlantSpec spec = PaperPlantSpec();
  for (ExplorationActionSpec& a : spec.exploration.actions) {
    a.min = -kGuardSpeed;
    a.max = kGuardSpeed;
  }
  spec.exploration.safety.max_abs = kGuardPitch;
  const Plant plant(std::move(spec));
  PlantRun run(plant);
  PlantExplorationOptions options;
  options.seconds = kGuardSeconds;
  options.seed = kGuardSeed;
  return ExplorePlant(run, options);
}

// The log's rows 0, k, 2k, ... and its last, as log CSV.
std::string SampledCsv(const ExplorationLog& log) {
  ExplorationLog sampled;
  sampled.columns = log.columns;
  const std::size_t n = log.columns.size();
  for (std::size_t row = 0; row < log.rows(); ++row) {
    if (row % kLogEvery != 0 && row + 1 != log.rows()) continue;
    sampled.values.insert(sampled.values.end(), log.values.begin() + static_cast<long>(row * n),
                          log.values.begin() + static_cast<long>((row + 1) * n));
  }
  return FormatCsv(sampled);
}

// The log's counters as JSON.
std::string CountersJson(const ExplorationLog& log) {
  std::string out = "{\n  \"seconds\": " + Number(kGuardSeconds) +
                    ",\n  \"seed\": " + std::to_string(kGuardSeed) +
                    ",\n  \"rows\": " + std::to_string(log.rows()) +
                    ",\n  \"sampled_every\": " + std::to_string(kLogEvery) +
                    ",\n  \"episodes\": " + std::to_string(log.episodes) +
                    ",\n  \"falls\": " + std::to_string(log.falls) +
                    ",\n  \"safety_steps\": " + std::to_string(log.safety_steps) +
                    ",\n  \"limit_steps\": " + std::to_string(log.limit_steps) +
                    ",\n  \"safety_state_max_abs\": " + Number(log.safety_state_max_abs) +
                    ",\n  \"episode_endings\": [";
  for (std::size_t i = 0; i < log.episode_endings.size(); ++i) {
    out += (i ? ", \"" : "\"") + log.episode_endings[i] + "\"";
  }
  return out + "]\n}\n";
}

// The exploration's sampled rows and its counters, to the last digit.
TEST(UbotReference, GuardsExplorationIsTheCommittedOne) {
  const ExplorationLog log = PlantGuardsLog();
  EXPECT_GT(log.limit_steps, 0);
  EXPECT_GT(log.safety_steps, 0);
  ExpectReference(SampledCsv(log), "exploration_guards.csv");
  ExpectReference(CountersJson(log), "exploration_guards.json");
}

// Trajectories, with portable draws (the top 53 bits of
// mt19937_64): for each variant and slope 0 and 10 deg, 20 s from pitch 0.05 rad (from the
// gravity vertical) and shoulders +-0.3 rad under references in [-1.5, 1.5) rad/s held for 5
// steps; a row every second (25 steps): variant, slope_deg, t, the 16 states.
constexpr double kTrajectorySeconds = 20.0;
constexpr int kTrajectoryEvery = 25;

std::string TrajectoryRow(const std::string& variant, double slope_deg, double t,
                          const Eigen::VectorXd& s) {
  std::string row = variant + "," + Number(slope_deg) + "," + Number(t);
  for (Eigen::Index i = 0; i < s.size(); ++i) row += "," + Number(s[i]);
  return row + "\n";
}

std::string TrajectoryHeader(const std::vector<std::string>& names) {
  std::string header = "variant,slope_deg,t";
  for (const std::string& name : names) header += "," + name;
  return header + "\n";
}

// The shoulder references at step t: a random level in [-1.5, 1.5) rad/s drawn every 5 steps,
// minus 2/s x the shoulder's angle (so that the arms wander about their start, not off to their
// joint limits), clamped to +-1.5 rad/s.
struct References {
  std::mt19937_64 rng{7};
  Eigen::Vector2d level = Eigen::Vector2d::Zero();
  Eigen::Vector2d a;
  const Eigen::Vector2d& At(int t, double shoulder_left, double shoulder_right) {
    auto draw = [&] { return 3.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.5; };
    if (t % 5 == 0) {
      level[0] = draw();
      level[1] = draw();
    }
    a[0] = std::clamp(level[0] - 2.0 * shoulder_left, -1.5, 1.5);
    a[1] = std::clamp(level[1] - 2.0 * shoulder_right, -1.5, 1.5);
    return a;
  }
};

constexpr double kTrajectoryPitch = 0.05, kTrajectoryShoulder = 0.3;

std::string PlantTrajectories() {
  const Plant plant(kPlantFile);
  std::string out = TrajectoryHeader(plant.state_names());
  const int steps = static_cast<int>(std::lround(kTrajectorySeconds / plant.action_period_s()));
  for (const char* variant : {"default", "position_holding"}) {
    for (double slope_deg : {0.0, 10.0}) {
      PlantRun run(plant);
      run.SetKnob("slope_deg", slope_deg);
      run.SetVariant(variant);
      run.Reset(PlantPose()
                    .Set("root", "pitch", kTrajectoryPitch + slope_deg * std::numbers::pi / 180.0)
                    .Set("shoulder_left", kTrajectoryShoulder)
                    .Set("shoulder_right", -kTrajectoryShoulder));
      References references;
      out += TrajectoryRow(variant, slope_deg, run.time_s(), run.state());
      for (int t = 0; t < steps; ++t) {
        const Eigen::Vector2d& a =
            references.At(t, run.state("shoulder_left_pos"), run.state("shoulder_right_pos"));
        EXPECT_EQ(run.Step(a), PlantStatus::kOk) << variant << " " << slope_deg << " " << t;
        if ((t + 1) % kTrajectoryEvery == 0) {
          out += TrajectoryRow(variant, slope_deg, run.time_s(), run.state());
        }
      }
    }
  }
  return out;
}

// Both variants on 0 and 10 deg, a row a second, to the last digit.
TEST(UbotReference, TrajectoriesAreTheCommittedOnes) {
  ExpectReference(PlantTrajectories(), "trajectories.csv");
}

}  // namespace
}  // namespace cml::sim
