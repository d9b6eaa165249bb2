// cml compare end to end, shortened: on the uBot (30 s exploration, 1 seed, one LWPR class of
// one epoch, an 8 s ramp) the layout of compare.json; with a tiny study every class on every
// task, the study's own class exactly as cml study drives it; on a log of a known linear system
// the exact model's nMSE and the saved models; bad input refused before any work, nothing
// written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io_test_util.h"
#include "run_cml.h"
#include "tiny_study.h"

namespace cml::testing {
namespace {

namespace fs = std::filesystem;

nlohmann::json ReadJson(const std::string& path) { return nlohmann::json::parse(ReadFile(path)); }

TEST(CompareCli, OnThePlantWritesEveryClassWithItsMeasuresAndTheRamp) {
  ScratchDir dir;
  const std::string out = dir.File("cmp");
  const RunResult r = RunCml(dir, {"compare", "--out", out, "--seeds", "1", "--explore-seconds",
                                   "30", "--lwpr-init-d", "25", "--ramp-seconds", "8", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_TRUE(fs::exists(out + "/compare.md"));
  const nlohmann::json j = ReadJson(out + "/compare.json");
  EXPECT_EQ(j["format"], "cml-compare");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["source"]["kind"], "plant");
  EXPECT_EQ(j["rollout"]["horizon"], 25);
  EXPECT_EQ(j["split"]["train_fraction"], 0.7);
  ASSERT_EQ(j["seeds"].size(), 1u);
  const auto& seed = j["seeds"][0];
  EXPECT_EQ(seed["train_rows"].get<long>() + seed["test_rows"].get<long>(), seed["rows"]);
  EXPECT_TRUE(seed.contains("default_lqr"));
  ASSERT_FALSE(j["control"].is_null());
  std::vector<std::string> names;
  for (const auto& c : j["classes"]) names.push_back(c["name"]);
  EXPECT_EQ(names,
            (std::vector<std::string>{"lasso-bic", "ols", "linear", "ridge-gcv", "lwpr-D25"}));
  for (const auto& c : j["classes"]) {
    ASSERT_EQ(c["runs"].size(), 1u) << c["name"];
    const auto& run = c["runs"][0];
    EXPECT_EQ(run["seed"], 1);
    for (const char* key : {"one_step_nmse", "rollout_nmse"}) {
      EXPECT_EQ(run[key].size(), j["state"].size()) << c["name"] << " " << key;
      EXPECT_TRUE(run[key].contains("wheel_left_vel"));
    }
    EXPECT_GT(run["rollout_windows"].get<long>(), 0);
    EXPECT_GT(run["fit_s"].get<double>(), 0.0);
    EXPECT_GT(run["predict_jacobian_us"].get<double>(), 0.0);
    EXPECT_GT(run["model_bytes"].get<long>(), 0);
    ASSERT_TRUE(run["control"].is_object()) << c["name"];
    EXPECT_TRUE(run["control"].contains("rolled_m"));
    EXPECT_TRUE(run["control"].contains("fell"));
  }
  EXPECT_EQ(j["classes"][3]["method"], "ridge");
  EXPECT_EQ(j["classes"][3]["criterion"], "gcv");
  EXPECT_EQ(j["classes"][4]["init_D"], 25.0);
  EXPECT_GT(j["classes"][4]["runs"][0]["updates"].get<long>(), 0);
}

// The tiny study's model is degree 1, lasso + BIC: compare's "linear" class, refitted on every
// transition for control, is then cml study's learned model, and its task results are the
// study's to the last digit.
TEST(CompareCli, WithAStudyEveryClassDrivesEveryTaskAsTheStudyDoes) {
  ScratchDir dir;
  WriteFile(dir.File("tiny.json"), kTinyStudy);
  const std::string out = dir.File("cmp"), study = dir.File("study");
  const RunResult r =
      RunCml(dir, {"compare", "--study", dir.File("tiny.json"), "--out", out, "--seeds", "1",
                   "--lwpr-init-d", "1", "--python", dir.File("no-python"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const RunResult s = RunCml(dir, {"study", dir.File("tiny.json"), "--out", study, "--seeds", "1",
                                   "--python", dir.File("no-python"), "-q"});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const nlohmann::json j = ReadJson(out + "/compare.json");
  const nlohmann::json summary = ReadJson(study + "/summary.json");
  EXPECT_EQ(j["source"]["explore_seconds"], 30.0);
  EXPECT_EQ(j["control"]["experiment"], "study tasks");
  EXPECT_EQ(j["control"]["study"], "tiny");
  EXPECT_EQ(j["control"]["tasks"], nlohmann::json::array({"hold", "stack"}));
  EXPECT_EQ(j["control"]["controller"]["horizon"], 5);
  EXPECT_EQ(j["state"].size(), 11u);
  EXPECT_EQ(j["classes"].size(), 5u);
  for (const auto& c : j["classes"]) {
    const auto& control = c["runs"][0]["control"];
    for (const char* task : {"hold", "stack"}) {
      ASSERT_TRUE(control.contains(task)) << c["name"] << " " << task;
      for (const char* key : {"success", "final_error", "settle_time_s", "fell", "metrics"}) {
        EXPECT_TRUE(control[task].contains(key)) << c["name"] << " " << task << " " << key;
      }
    }
    if (c["name"] != "linear") continue;
    for (const char* task : {"hold", "stack"}) {
      const auto& learned = summary["tasks"][task]["learned"]["runs"][0];
      EXPECT_EQ(control[task]["final_error"], learned["final_error"]) << task;
      EXPECT_EQ(control[task]["success"], learned["success"]) << task;
      EXPECT_EQ(control[task]["metrics"], learned["metrics"]) << task;
    }
  }
  EXPECT_NE(ReadFile(out + "/compare.md").find("## Control: the tasks of study tiny"),
            std::string::npos);
}

TEST(CompareCli, OnALogOfALinearSystemTheLinearModelIsExact) {
  ScratchDir dir;
  // x_{t+1} = 0.5 x_t + u_t, two episodes.
  std::ofstream log(dir.File("log.csv"));
  log << std::setprecision(17);
  log << "t,episode,x,u\n";
  for (int e = 0; e < 2; ++e) {
    double x = 0.1 * (e + 1);
    for (int i = 0; i < 150; ++i) {
      const double u = std::sin(0.37 * i + e);
      log << (e * 150 + i) * 0.04 << "," << e << "," << x << "," << u << "\n";
      x = 0.5 * x + u;
    }
  }
  log.close();
  const std::string out = dir.File("cmp");
  const RunResult r = RunCml(dir, {"compare", "--data", dir.File("log.csv"), "--state", "x",
                                   "--action", "u", "--lwpr-init-d", "5", "--out", out, "-q",
                                   "--python", dir.File("no-python"), "--save-models"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = ReadJson(out + "/compare.json");
  EXPECT_EQ(j["source"]["kind"], "log");
  EXPECT_TRUE(j["control"].is_null());
  EXPECT_TRUE(j["control_skipped"].is_string());
  const auto& linear = j["classes"][2];
  ASSERT_EQ(linear["name"], "linear");
  EXPECT_LT(linear["runs"][0]["one_step_nmse"]["x"].get<double>(), 1e-12);
  EXPECT_LT(linear["runs"][0]["rollout_nmse"]["x"].get<double>(), 1e-12);
  EXPECT_TRUE(linear["runs"][0]["control"].is_null());
  for (const char* name : {"lasso-bic", "ols", "linear", "ridge-gcv", "lwpr-D5"}) {
    EXPECT_TRUE(fs::exists(out + "/model-" + name + "-seed1.json")) << name;
  }
}

TEST(CompareCli, BadInputIsRefusedBeforeAnyWork) {
  ScratchDir dir;
  const std::string out = dir.File("cmp");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--data", dir.File("missing.csv"), "--state", "x"}, "missing.csv"},
      {{"--data", dir.File("missing.csv")}, "--state"},
      {{"--data", "a.csv", "--plant", "b.json", "--state", "x"}, "--plant"},
      {{"--lwpr-init-d", "-1"}, "--lwpr-init-d"},
      {{"--lwpr-epochs", "0"}, "epochs"},
      {{"--train-fraction", "1.5"}, "--train-fraction"},
      {{"--horizon", "0"}, "--horizon"},
      {{"--seeds", "0"}, "--seeds"},
      {{"--state", "pitch,no_such_state"}, "no_such_state"},
      {{"--study", "no_such_study"}, "no_such_study"},
      {{"--study", "wholebody", "--plant", "b.json"}, "--study"},
      {{"--study", "wholebody", "--state", "pitch"}, "--state"},
  };
  for (const auto& [args, expected] : cases) {
    std::vector<std::string> command = {"compare", "--out", out};
    command.insert(command.end(), args.begin(), args.end());
    const RunResult r = RunCml(dir, command);
    EXPECT_NE(r.exit_code, 0) << expected;
    EXPECT_NE(r.err.find(expected), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << expected;
  }
}

}  // namespace
}  // namespace cml::testing
