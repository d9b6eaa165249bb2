// The plant commands end to end: cml plant (describe, check, --init), cml explore --plant,
// cml run (explore, cml fit, run to an objective; the files and the refusals).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "io_test_util.h"
#include "plant_test_util.h"
#include "run_cml.h"

namespace cml {
namespace {

using cml::testing::ReadFile;
using cml::testing::ScratchDir;
using cml::testing::WriteFile;

const std::string kUbotPlant = std::string(CML_SOURCE_DIR) + "/plants/ubot5.json";

using cml::testing::RunCml;
using cml::testing::RunResult;

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// The tests' cart-pole (an LQR-balanced pole; the action moves the cart's set-point).
std::string CartPole(const ScratchDir& dir) {
  WriteFile(dir.File("cartpole.xml"), sim::fixtures::kCartPoleXml);
  WriteFile(dir.File("cartpole.json"), sim::fixtures::kCartPoleJson);
  return dir.File("cartpole.json");
}

TEST(PlantCommand, DescribesAndChecksAPlantFile) {
  ScratchDir dir;
  const RunResult r = RunCml(dir, {"plant", kUbotPlant});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* part :
       {"states (16), value at the start pose:", "pitch", "shoulder_left_vel_ref",
        "actuators of the model (6):", "wheel_left_motor", "driven by the inner loop",
        "driven by action shoulder_left_vel_ref", "inner loop: LQR at 250 Hz",
        "variant default (the start's): spectral radius", "variant position_holding",
        "K (u = u0 - K (x - x_ref)), rows wheel_left_motor, wheel_right_motor",
        "knobs (8):", "hand_left_payload  payload of forearm_left at [0, 0, -0.2], loaded 0",
        "slope_deg  slope, loaded 0", "shoulder_left_vel_ref in [-1.5, 1.5], held 2 to 12 steps",
        "(16 states, 2 actions, 2 inner-loop variants)"}) {
    EXPECT_TRUE(Has(r.out, part)) << part << "\n" << r.out;
  }
  // --plant names the same file; -q only checks it.
  EXPECT_EQ(RunCml(dir, {"plant", "--plant", kUbotPlant}).out, r.out);
  const RunResult quiet = RunCml(dir, {"plant", "-q", kUbotPlant});
  EXPECT_EQ(quiet.exit_code, 0);
  EXPECT_EQ(quiet.out, "");
}

TEST(PlantCommand, ABadPlantFileIsAnErrorNamingTheFieldAndTheKnownNames) {
  ScratchDir dir;
  WriteFile(dir.File("cartpole.xml"), sim::fixtures::kCartPoleXml);
  WriteFile(dir.File("bad.json"),
            sim::fixtures::Replace(sim::fixtures::kCartPoleJson, "\"joint\": \"slider\"}",
                                   "\"joint\": \"slidr\"}"));
  const RunResult r = RunCml(dir, {"plant", dir.File("bad.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "cml: error: " + dir.File("bad.json") +
                             ": states[0].joint: the model has no joint named 'slidr'; its "
                             "joints are slider, hinge, spin"))
      << r.err;
  EXPECT_EQ(r.out, "");
}

// Without a plant file the commands take the paper's robot, built in.
TEST(PlantCommand, WithoutAFileTheBuiltInPaperPlantIsUsed) {
  ScratchDir dir;
  const RunResult described = RunCml(dir, {"plant"});
  ASSERT_EQ(described.exit_code, 0) << described.err;
  EXPECT_TRUE(Has(described.out,
                  "ok: plants/ubot5.json (built in) loads (16 states, 2 actions, "
                  "2 inner-loop variants)"))
      << described.out;
  const RunResult ran = RunCml(dir, {"run", "--seconds", "1", "--out", dir.File("run")});
  ASSERT_EQ(ran.exit_code, 0) << ran.err;
  EXPECT_TRUE(Has(ran.out, "cml run: plants/ubot5.json (built in), 1 s at 25 Hz: ok")) << ran.out;
  const std::string csv = ReadFile(dir.File("run") + "/run.csv");
  EXPECT_EQ(csv.substr(0, csv.find(',', 2)), "t,pitch");
}

TEST(PlantCommand, InitPrintsAStarterFileThatLoads) {
  ScratchDir dir;
  std::vector<std::string> models = {std::string(CML_SOURCE_DIR) + "/models/ubot5.xml"};
  for (const char* sample : {"/usr/share/mujoco/model/tendon_arm/arm26.xml",
                             "/usr/share/mujoco/model/humanoid/humanoid.xml"}) {
    if (std::filesystem::exists(sample)) models.push_back(sample);
  }
  for (const std::string& model : models) {
    const RunResult init = RunCml(dir, {"plant", "--init", model});
    ASSERT_EQ(init.exit_code, 0) << model << ": " << init.err;
    EXPECT_TRUE(Has(init.err, "cml plant: note: action rate")) << init.err;
    const nlohmann::json starter = nlohmann::json::parse(init.out);
    EXPECT_EQ(starter["format"], "cml-plant");
    WriteFile(dir.File("starter.json"), init.out);
    const RunResult check = RunCml(dir, {"plant", dir.File("starter.json")});
    EXPECT_EQ(check.exit_code, 0) << model << ": " << check.err;
    EXPECT_TRUE(Has(check.out, "ok: ")) << check.out;
    // Every actuator is an action.
    EXPECT_FALSE(Has(check.out, "driven by nothing")) << model;
  }
  const RunResult missing = RunCml(dir, {"plant", "--init", dir.File("none.xml")});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_TRUE(Has(missing.err, "none.xml: cannot open the MJCF file")) << missing.err;
}

TEST(ExplorePlantCommand, LogsThePlantsStatesAndActions) {
  ScratchDir dir;
  const std::string plant = CartPole(dir);
  const RunResult r = RunCml(dir, {"explore", "--plant", plant, "--seconds", "5", "--seed", "3",
                                   "--out", dir.File("log.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "100 rows at 20 Hz (5 s), seed 3")) << r.out;
  const std::string log = ReadFile(dir.File("log.csv"));
  EXPECT_EQ(log.substr(0, log.find('\n')),
            "t,episode,cart_x,angle,cart_v,angle_rate,cart_target,strategy,filter");
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 101);
  // The same seed gives the same bytes.
  ASSERT_EQ(RunCml(dir, {"explore", "--plant", plant, "--seconds", "5", "--seed", "3", "-q",
                         "--out", dir.File("again.csv")})
                .exit_code,
            0);
  EXPECT_EQ(ReadFile(dir.File("again.csv")), log);
  // The flags that edit the plant file act on any plant.
  const RunResult edited =
      RunCml(dir, {"explore", "--plant", plant, "--rate", "50", "--seconds", "5", "--max-speed",
                   "0.5", "--min-hold", "4", "--max-hold", "4", "--no-safety-filter", "--out",
                   dir.File("edited.csv")});
  ASSERT_EQ(edited.exit_code, 0) << edited.err;
  EXPECT_TRUE(Has(edited.out, "250 rows at 50 Hz (5 s)")) << edited.out;
  const std::string edited_log = ReadFile(dir.File("edited.csv"));
  // The action is the last numeric column, before strategy and filter.
  const std::string first_row = edited_log.substr(edited_log.find('\n') + 1);
  std::size_t end = first_row.find('\n');
  for (int text_columns = 0; text_columns < 2; ++text_columns) end = first_row.rfind(',', end - 1);
  const std::size_t begin = first_row.rfind(',', end - 1) + 1;
  const double first_action = std::stod(first_row.substr(begin, end - begin));
  EXPECT_LE(std::abs(first_action), 0.5) << first_row;
  const RunResult no_slope =
      RunCml(dir, {"explore", "--plant", plant, "--slope", "5", "--out", dir.File("x.csv")});
  EXPECT_EQ(no_slope.exit_code, 1);
  EXPECT_TRUE(Has(no_slope.err, "--slope: " + plant + " has no knob of type \"slope\""))
      << no_slope.err;
  const RunResult holds = RunCml(dir, {"explore", "--plant", plant, "--min-hold", "5", "--max-hold",
                                       "2", "--out", dir.File("x.csv")});
  EXPECT_EQ(holds.exit_code, 1);
  EXPECT_TRUE(Has(holds.err, "--min-hold, --max-hold: expected 1 <= min <= max")) << holds.err;
  // Knobs and poses are checked, for the built-in robot too.
  const RunResult builtin_knob =
      RunCml(dir, {"explore", "--set", "a=1", "--out", dir.File("x.csv")});
  EXPECT_EQ(builtin_knob.exit_code, 1);
  EXPECT_TRUE(Has(builtin_knob.err, "unknown knob 'a'")) << builtin_knob.err;
  const RunResult knob =
      RunCml(dir, {"explore", "--plant", plant, "--set", "wind=1", "--out", dir.File("x.csv")});
  EXPECT_EQ(knob.exit_code, 1);
  EXPECT_TRUE(Has(knob.err, "cml: error: --set: unknown knob 'wind'")) << knob.err;
  const RunResult pose = RunCml(
      dir, {"explore", "--plant", plant, "--start", "hinge=0.9", "--out", dir.File("x.csv")});
  EXPECT_EQ(pose.exit_code, 1);
  EXPECT_TRUE(Has(pose.err, "the pose is already a failure")) << pose.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.csv")));
}

TEST(RunCommand, ExploreFitRunToAnObjective) {
  ScratchDir dir;
  const std::string plant = CartPole(dir);
  ASSERT_EQ(RunCml(dir, {"explore", "--plant", plant, "--seconds", "60", "-q", "--out",
                         dir.File("log.csv")})
                .exit_code,
            0);
  const std::vector<std::string> fit = {"fit",
                                        "--data",
                                        dir.File("log.csv"),
                                        "--state",
                                        "cart_x,angle,cart_v,angle_rate",
                                        "--action",
                                        "cart_target",
                                        "-q"};
  std::vector<std::string> torque = fit;
  torque.insert(torque.end(), {"--action-kinds", "torque", "--out", dir.File("model.json")});
  ASSERT_EQ(RunCml(dir, torque).exit_code, 0);
  const std::vector<std::string> run = {
      "run",        "--plant",   plant, "--model", dir.File("model.json"), "--objective",
      "cart_x=0.4", "--seconds", "8",   "--out",   dir.File("run")};
  const RunResult r = RunCml(dir, run);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "8 s at 20 Hz: ok")) << r.out;
  EXPECT_TRUE(Has(r.out, "wrote " + dir.File("run") + "/{run.json, run.csv}")) << r.out;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir.File("run/run.json")));
  EXPECT_EQ(j["format"], "cml-run");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["plant"], plant);
  EXPECT_EQ(j["fell"], false);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["final"].size(), 4u);
  EXPECT_NEAR(j["final"]["cart_x"].get<double>(), 0.4, 0.01);
  EXPECT_DOUBLE_EQ(j["objective"]["start"].get<double>(), 0.08);
  EXPECT_LT(j["objective"]["end"].get<double>(), 1e-4);
  EXPECT_GT(j["settle_time_s"].get<double>(), 0.0);
  EXPECT_EQ(j["final_error"], j["objective"]["end"]);
  const std::string csv = ReadFile(dir.File("run/run.csv"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "t,cart_x,angle,cart_v,angle_rate,cart_target,status");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 161);
  // Earlier results stay without --force.
  const RunResult again = RunCml(dir, run);
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_TRUE(Has(again.err, "already holds results (run.json); pass --force")) << again.err;
  std::vector<std::string> forced = run;
  forced.push_back("--force");
  forced.push_back("-q");
  EXPECT_EQ(RunCml(dir, forced).exit_code, 0);

  // A model fitted without the plant's action kinds is refused, naming the model file.
  std::vector<std::string> velocity = fit;
  velocity.insert(velocity.end(), {"--out", dir.File("velocity.json")});
  ASSERT_EQ(RunCml(dir, velocity).exit_code, 0);
  std::vector<std::string> wrong = run;
  wrong[4] = dir.File("velocity.json");
  wrong[10] = dir.File("run2");
  const RunResult kinds = RunCml(dir, wrong);
  EXPECT_EQ(kinds.exit_code, 1);
  EXPECT_TRUE(Has(kinds.err, "cml: error: " + dir.File("velocity.json") +
                                 ": action 'cart_target' is of kind velocity to the controller"))
      << kinds.err;
  EXPECT_TRUE(Has(kinds.err, "(cml fit --action-kinds)")) << kinds.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("run2")));
  // Bad knobs and start poses name their flag.
  std::vector<std::string> start = run;
  start[10] = dir.File("run3");
  start.insert(start.end(), {"--start", "hing=0.1"});
  const RunResult bad_start = RunCml(dir, start);
  EXPECT_EQ(bad_start.exit_code, 1);
  EXPECT_TRUE(Has(bad_start.err,
                  "cml: error: --start: PlantRun::Reset: PlantPose.joints[0]: the "
                  "model has no joint named 'hing'"))
      << bad_start.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("run3")));
  // A model needs an objective.
  std::vector<std::string> no_objective = {
      "run", "--plant", plant, "--model", dir.File("model.json"), "--out", dir.File("run4")};
  const RunResult needs = RunCml(dir, no_objective);
  EXPECT_EQ(needs.exit_code, 1);
  EXPECT_TRUE(Has(needs.err, "--objective: the controller needs an objective")) << needs.err;
}

// Learning while acting: cml run --adapt from a prior written by cml fit --save-stats records
// the model's version per row, the prediction error and every refit; without a prior the
// first refits fail (too few samples), are recorded, and the model is kept; bad input is an
// error before the run.
TEST(RunCommand, AdaptLearnsWhileActingAndRecordsItsRefits) {
  ScratchDir dir;
  const std::string plant = CartPole(dir);
  ASSERT_EQ(RunCml(dir, {"explore", "--plant", plant, "--seconds", "30", "-q", "--out",
                         dir.File("log.csv")})
                .exit_code,
            0);
  const RunResult fit = RunCml(
      dir, {"fit", "--data", dir.File("log.csv"), "--state", "cart_x,angle,cart_v,angle_rate",
            "--action", "cart_target", "--action-kinds", "torque", "--out", dir.File("model.json"),
            "--save-stats", dir.File("stats.json")});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  EXPECT_TRUE(Has(fit.out, "wrote " + dir.File("stats.json"))) << fit.out;
  const std::vector<std::string> run = {
      "run",        "--plant",   plant, "--model", dir.File("model.json"), "--objective",
      "cart_x=0.4", "--seconds", "4",   "--out",   dir.File("run"),        "-q"};
  std::vector<std::string> boot = run;
  boot.insert(boot.end(),
              {"--adapt", "forgetting=10", "--refit-hz", "2", "--prior", dir.File("stats.json")});
  const RunResult r = RunCml(dir, boot);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir.File("run/run.json")));
  const nlohmann::json& adapt = j["adapt"];
  EXPECT_EQ(adapt["memory"], "forgetting");
  EXPECT_EQ(adapt["seconds"], 10.0);
  EXPECT_EQ(adapt["prior_weight"], 1.0 / (1.0 - std::exp(-0.05 / 10.0)));  // T / dt + 1/2
  // A refit every 10 samples of 80: at 0.5, 1, ..., 4 s (the last with the end row's sample
  // is not taken: the episode ends first), all from the prior's rows and the new ones.
  ASSERT_EQ(adapt["refits"].size(), 7u) << adapt.dump();
  EXPECT_EQ(adapt["failed_refits"], 0);
  EXPECT_DOUBLE_EQ(adapt["refits"][0]["t_s"].get<double>(), 0.5);
  EXPECT_EQ(adapt["refits"][6]["version"], 7);
  const std::string csv = ReadFile(dir.File("run/run.csv"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t,cart_x,angle,cart_v,angle_rate,cart_target,model_version,prediction_error,status");
  // Row 11 (t = 0.55 s) is stepped by version 1, made from the samples up to t = 0.5 s.
  const auto row = [&](int i) {
    std::size_t at = 0;
    for (int n = 0; n <= i; ++n) at = csv.find('\n', at) + 1;
    return csv.substr(at, csv.find('\n', at) - at);
  };
  EXPECT_TRUE(Has(row(9), ",0,")) << row(9);
  EXPECT_TRUE(Has(row(10), ",1,")) << row(10);

  // Without a prior the first refits have too few samples: recorded, the model kept.
  std::vector<std::string> online = run;
  online[10] = dir.File("online");
  online.insert(online.end(), {"--adapt", "window=4", "--refit-hz", "5"});
  ASSERT_EQ(RunCml(dir, online).exit_code, 0);
  const nlohmann::json o = nlohmann::json::parse(ReadFile(dir.File("online/run.json")));
  EXPECT_GT(o["adapt"]["failed_refits"].get<int>(), 0);
  EXPECT_EQ(o["adapt"]["refits"][0]["ok"], false);
  EXPECT_TRUE(Has(o["adapt"]["refits"][0]["reason"].get<std::string>(), "too few")) << o.dump();
  EXPECT_EQ(o["adapt"]["prior"], nullptr);

  // Bad input: an error before the run, no folder.
  const auto fails = [&](std::vector<std::string> extra, const std::string& message) {
    std::vector<std::string> args = run;
    args[10] = dir.File("bad");
    args.insert(args.end(), extra.begin(), extra.end());
    const RunResult bad = RunCml(dir, args);
    EXPECT_EQ(bad.exit_code, 1) << message;
    EXPECT_TRUE(Has(bad.err, message)) << bad.err;
    EXPECT_FALSE(std::filesystem::exists(dir.File("bad")));
  };
  fails({"--adapt", "forgetting=0.2"}, "--adapt: memory.forgetting_s: a memory of 0.2 s");
  fails({"--adapt", "sideways=3"}, "expected forgetting=SECONDS or window=SECONDS[,blocks=B]");
  fails({"--prior", dir.File("stats.json")}, "--prior: applies to --adapt only");
  fails({"--adapt", "forgetting=10", "--refit-hz", "100"}, "--refit-hz: refit_hz: expected");
  fails({"--adapt", "forgetting=10", "--prior", dir.File("model.json")},
        "format: expected 'cml-statistics', got 'cml-forward-model'");
  fails({"--set-at", "9:cart_x=1"}, "--set-at '9:cart_x=1': expected SECONDS:knob=value");
  // A prior of other inputs.
  ASSERT_EQ(RunCml(dir, {"fit", "--data", dir.File("log.csv"), "--state", "angle,cart_x",
                         "--action", "cart_target", "--action-kinds", "torque", "-q", "--out",
                         dir.File("m2.json"), "--save-stats", dir.File("s2.json")})
                .exit_code,
            0);
  fails({"--adapt", "forgetting=10", "--prior", dir.File("s2.json")},
        "state: expected the learner's state inputs cart_x, angle, cart_v, angle_rate (in this "
        "order), got angle, cart_x");
}

// Ridge and LWPR models drive the same controller: explore, cml fit --method, cml run.
// LWPR with fixed metrics of init_D 4 (12 fields); init_D 1 ends at 0.28, 25 at 0.14
// (the sweep in docs/cli.md, "cml fit").
TEST(RunCommand, RidgeAndLwprModelsRunToTheObjective) {
  ScratchDir dir;
  const std::string plant = CartPole(dir);
  ASSERT_EQ(RunCml(dir, {"explore", "--plant", plant, "--seconds", "60", "-q", "--out",
                         dir.File("log.csv")})
                .exit_code,
            0);
  for (const std::vector<std::string>& method :
       {std::vector<std::string>{"--method", "ridge"},
        std::vector<std::string>{"--method", "lwpr", "--lwpr", "init_D=4,update_D=0"}}) {
    SCOPED_TRACE(method[1]);
    std::vector<std::string> fit = {"fit",
                                    "--data",
                                    dir.File("log.csv"),
                                    "--state",
                                    "cart_x,angle,cart_v,angle_rate",
                                    "--action",
                                    "cart_target",
                                    "--action-kinds",
                                    "torque",
                                    "-q",
                                    "--out",
                                    dir.File(method[1] + ".json")};
    fit.insert(fit.end(), method.begin(), method.end());
    const RunResult fitted = RunCml(dir, fit);
    ASSERT_EQ(fitted.exit_code, 0) << fitted.err;
    const RunResult r = RunCml(
        dir, {"run", "--plant", plant, "--model", dir.File(method[1] + ".json"), "--objective",
              "cart_x=0.4", "--seconds", "8", "--out", dir.File("run_" + method[1])});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json j =
        nlohmann::json::parse(ReadFile(dir.File("run_" + method[1] + "/run.json")));
    EXPECT_EQ(j["fell"], false);
    EXPECT_NEAR(j["final"]["cart_x"].get<double>(), 0.4, 0.02);
  }
}

TEST(RunCommand, WithoutAModelTheActionsHold) {
  ScratchDir dir;
  const std::string plant = CartPole(dir);
  const RunResult r =
      RunCml(dir, {"run", "--plant", plant, "--seconds", "2", "--start", "hinge=0.05",
                   "--objective", "angle=0", "--out", dir.File("run")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(Has(r.out, "controller")) << r.out;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir.File("run/run.json")));
  EXPECT_TRUE(j["model"].is_null());
  EXPECT_TRUE(j["controller"].is_null());
  EXPECT_EQ(j["start"]["hinge"], 0.05);
  // The LQR brings the pole up.
  EXPECT_DOUBLE_EQ(j["objective"]["start"].get<double>(), 0.5 * 0.05 * 0.05);
  EXPECT_LT(j["objective"]["end"].get<double>(), 1e-5);
  const std::string csv = ReadFile(dir.File("run/run.csv"));
  EXPECT_TRUE(Has(csv, ",0,none\n")) << csv.substr(0, 200);
}

// cml explore --strategy and the safety filter: the log's strategy and filter columns, which
// cml fit reads past (they are not inputs unless named, and naming them is refused); bad
// strategies, k and bounds refused before any work, nothing written.
TEST(ExploreStrategyCli, FitReadsALogWithTheNewColumns) {
  ScratchDir dir;
  const std::string log = dir.File("log.csv");
  const RunResult r = RunCml(
      dir, {"explore", "--strategy", "active", "--seconds", "6", "--seed", "2", "--out", log});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "strategy active; safety filter on: ")) << r.out;
  const std::string text = ReadFile(log);
  const std::string header = text.substr(0, text.find('\n'));
  EXPECT_TRUE(header.ends_with(",shoulder_left_vel_ref,shoulder_right_vel_ref,strategy,filter"))
      << header;
  EXPECT_TRUE(Has(text, ",random,fallback\n")) << "the first rows: the walk and the fallback";
  EXPECT_TRUE(Has(text, ",active,")) << "after the first model";
  const std::string model = dir.File("model.json");
  const RunResult fit = RunCml(
      dir, {"fit", "--data", log, "--state", "pitch,pitch_rate,wheel_left_vel,wheel_right_vel",
            "--action", "shoulder_left_vel_ref,shoulder_right_vel_ref", "--degree", "1", "-q",
            "--out", model});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json m = nlohmann::json::parse(ReadFile(model));
  EXPECT_EQ(m["basis"]["features"].size(), 6u);
  EXPECT_FALSE(Has(m.dump(), "\"filter\"")) << "no input named filter";
  const RunResult named = RunCml(dir, {"fit", "--data", log, "--state", "pitch", "--action",
                                       "filter", "-q", "--out", dir.File("bad.json")});
  EXPECT_EQ(named.exit_code, 1);
  EXPECT_TRUE(Has(named.err, "filter")) << named.err;
  // Refusals before any work: nothing written.
  const std::string none = dir.File("none.csv");
  for (const auto& [flags, message] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"--strategy", "greedy"},
            "cml: error: --strategy: expected one of random, active, developmental, got 'greedy'"},
           {{"--k-sd", "-1"}, "cml: error: --k-sd: expected a finite number"},
           {{"--horizon", "0"}, "cml: error: --horizon: expected 1 to 50 steps, got 0"},
           {{"--band", "box"}, "cml: error: --band: expected gaussian or interval, got 'box'"},
           {{"--bound", "pitch=0.3"}, "cml: error: --bound: expected state=min:max"},
           {{"--bound", "pich=-1:1"}, "cml: error: --bound: bound on 'pich': unknown state"}}) {
    std::vector<std::string> args = {"explore", "--out", none};
    args.insert(args.end(), flags.begin(), flags.end());
    const RunResult bad = RunCml(dir, args);
    EXPECT_EQ(bad.exit_code, 1) << flags[0];
    EXPECT_EQ(bad.err.rfind(message, 0), 0u) << bad.err;
    EXPECT_FALSE(std::filesystem::exists(none)) << flags[0];
  }
}

}  // namespace
}  // namespace cml
