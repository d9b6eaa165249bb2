// cml study on a tiny study file (30 s of exploration, a degree-1 model, two 1 s tasks, one
// seed, the learned model and the oracle): the summary's documented layout, the files it
// names; and cml run's bad input against the model it wrote (an unknown variable, an empty
// level, an unknown target: exit 1, nothing written), its --target and per-level report.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "io_test_util.h"
#include "run_cml.h"
#include "tiny_study.h"

namespace cml::testing {
namespace {

TEST(StudyCommand, WritesTheSummaryLayoutAndRunRefusesBadInput) {
  ScratchDir dir;
  WriteFile(dir.File("tiny.json"), kTinyStudy);
  const std::string out = dir.File("out");
  const RunResult r = RunCml(dir, {"study", dir.File("tiny.json"), "--out", out, "--seeds", "1",
                                   "--python", dir.File("no-python"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "");
  const auto summary = nlohmann::json::parse(ReadFile(out + "/summary.json"));
  EXPECT_EQ(summary["format"], "cml-study");
  EXPECT_EQ(summary["version"], 1);
  EXPECT_EQ(summary["command"].get<std::string>().rfind("cml study ", 0), 0u);
  EXPECT_EQ(summary["model"]["features"], 13);
  EXPECT_GT(summary["model"]["fit_s"]["mean"].get<double>(), 0.0);
  EXPECT_EQ(summary["model"]["runs"][0]["selected"].size(), 11u);
  EXPECT_EQ(summary["exploration"]["runs"][0]["samples"], 750);
  EXPECT_TRUE(summary["figures_skipped"].is_string());
  for (const char* task : {"hold", "stack"}) {
    const auto& t = summary["tasks"][task];
    ASSERT_TRUE(t.is_object()) << task;
    for (const char* controller : {"learned", "oracle"}) {
      const auto& run = t[controller]["runs"][0];
      EXPECT_EQ(run["seed"], 1);
      for (const char* key :
           {"success", "final_error", "settle_time_s", "fell", "metrics", "csv"}) {
        EXPECT_TRUE(run.contains(key)) << task << " " << controller << " " << key;
      }
      EXPECT_TRUE(std::filesystem::exists(out + "/" + run["csv"].get<std::string>()));
      const auto& s = t[controller]["summary"];
      for (const char* key : {"runs", "successes", "success_rate", "falls", "mean_final_error",
                              "median_final_error", "max_final_error", "median_settle_time_s"}) {
        EXPECT_TRUE(s.contains(key)) << task << " " << controller << " " << key;
      }
    }
  }
  EXPECT_EQ(summary["controllers"], nlohmann::json::array({"learned", "oracle"}));
  EXPECT_EQ(summary["oracle"]["horizon"], 5);
  EXPECT_EQ(summary["tasks"]["stack"]["metrics"].size(), 2u);
  EXPECT_TRUE(std::filesystem::exists(out + "/summary.md"));
  EXPECT_TRUE(std::filesystem::exists(out + "/model_seed1.json"));
  // Again into the same folder: refused without --force.
  const RunResult again = RunCml(dir, {"study", dir.File("tiny.json"), "--out", out, "-q"});
  EXPECT_EQ(again.exit_code, 1);

  // cml run with that model: bad input is refused before anything is written.
  const std::string model = out + "/model_seed1.json";
  const auto refused = [&](const std::string& objective, const std::string& target,
                           const std::string& expected) {
    const std::string run_out = dir.File("run");
    std::vector<std::string> args = {"run", "--plant",     kWholeBodyPlant, "--model",
                                     model, "--objective", objective,       "--seconds",
                                     "0.2", "--out",       run_out};
    if (!target.empty()) args.insert(args.end(), {"--target", target});
    const RunResult bad = RunCml(dir, args);
    EXPECT_EQ(bad.exit_code, 1) << objective << " " << target;
    EXPECT_NE(bad.err.find(expected), std::string::npos) << bad.err;
    EXPECT_FALSE(std::filesystem::exists(run_out));
  };
  refused("forward_speed=0;wheel=0", "", "unknown variable 'wheel'");
  refused("forward_speed=0;;pitch=0", "", "level 2 is empty");
  refused("forward_speed=0;", "", "is empty");
  refused("forward_speed=0", "nowhere=1,2,3",
          "--target: PlantRun::SetTarget: unknown target 'nowhere'");
  refused("forward_speed=0", "reach=1,2", "expected ',' and coordinate 3");

  // Two levels and a target far away: a warning first, then the run with its levels.
  const RunResult ok =
      RunCml(dir, {"run", "--plant", kWholeBodyPlant, "--model", model, "--objective",
                   "forward_speed=0;reach_left_x=0,reach_left_y=0", "--target", "reach=40,0,0",
                   "--seconds", "0.4", "--out", dir.File("run"), "-q"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(
      ok.err.find("warning: the start is outside the model's training domain in reach_left_x"),
      std::string::npos)
      << ok.err;
  const auto run = nlohmann::json::parse(ReadFile(dir.File("run/run.json")));
  EXPECT_EQ(run["targets"]["reach"], nlohmann::json::array({40.0, 0.0, 0.0}));
  ASSERT_EQ(run["levels"].size(), 2u);
  EXPECT_EQ(run["levels"][1]["spec"], "reach_left_x=0:1,reach_left_y=0:1");
  EXPECT_EQ(run["levels"][0]["status_steps"]["skipped"], 10);  // outside the domain throughout
  EXPECT_EQ(run["controller_status_steps"]["outside_domain"], 10);
}

}  // namespace
}  // namespace cml::testing

namespace cml::testing {
namespace {

// cml study contexts, tiny: 30 s of exploration, 7 s ramp runs with the change at 1 s, two
// contexts, every controller, 4 s learning curves (about 10 s on 2 cores).
TEST(StudyCommand, ContextsWritesEveryControllersRunsAndTheLearningCurve) {
  ScratchDir dir;
  const std::string out = dir.File("contexts");
  const std::vector<std::string> tiny = {"--explore-seconds",
                                         "30",
                                         "--seconds",
                                         "7",
                                         "--change-at",
                                         "1",
                                         "--curve-seconds",
                                         "4",
                                         "--python",
                                         dir.File("no-python"),
                                         "-q"};
  std::vector<std::string> args = {"study",   "contexts", "--out",      out,
                                   "--seeds", "1",        "--contexts", "payload,steeper"};
  args.insert(args.end(), tiny.begin(), tiny.end());
  const RunResult r = RunCml(dir, args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(ReadFile(out + "/summary.json"));
  EXPECT_EQ(summary["format"], "cml-study");
  EXPECT_EQ(summary["version"], 1);
  EXPECT_EQ(summary["study"], "contexts");
  EXPECT_EQ(summary["controllers"],
            nlohmann::json::array({"frozen", "online", "bootstrapped", "oracle"}));
  ASSERT_EQ(summary["contexts"].size(), 2u);
  for (const char* context : {"payload", "steeper"}) {
    const auto& c = summary["contexts"][context];
    for (const char* controller : {"frozen", "online", "bootstrapped", "oracle"}) {
      const auto& run = c[controller]["runs"][0];
      for (const char* key : {"rolled_m", "recovery_s", "fell", "max_slip_after_change_mps",
                              "prediction_error", "refits", "csv"}) {
        EXPECT_TRUE(run.contains(key)) << context << " " << controller << " " << key;
      }
      EXPECT_TRUE(run["rolled_m"].is_number()) << context << " " << controller;
      EXPECT_TRUE(std::filesystem::exists(out + "/" + run["csv"].get<std::string>()));
      for (const char* key :
           {"runs", "falls", "recovered", "median_rolled_m", "median_recovery_s"}) {
        EXPECT_TRUE(c[controller]["summary"].contains(key)) << context << " " << key;
      }
    }
    // The learners refit (2 Hz over 7 s); the frozen model and the oracle do not.
    EXPECT_GT(c["online"]["runs"][0]["refits"].get<int>(), 5);
    EXPECT_EQ(c["frozen"]["runs"][0]["refits"], 0);
    EXPECT_TRUE(c["oracle"]["runs"][0]["prediction_error"].is_null());
    const auto& curve = c["learning_curve"]["runs"][0];
    EXPECT_EQ(curve["samples"].size(), curve["scratch_error"].size());
    EXPECT_GT(curve["reference_error"].get<double>(), 0.0);
    EXPECT_EQ(c["learning_curve"]["summary"]["levels"].size(), 2u);
  }
  EXPECT_TRUE(std::filesystem::exists(out + "/summary.md"));

  // Bad input: an error before anything is written.
  const auto refused = [&](std::vector<std::string> bad, const std::string& expected) {
    const std::string bad_out = dir.File("bad");
    std::vector<std::string> a = {"study", "contexts", "--out", bad_out};
    a.insert(a.end(), bad.begin(), bad.end());
    const RunResult e = RunCml(dir, a);
    EXPECT_EQ(e.exit_code, 1) << expected;
    EXPECT_NE(e.err.find(expected), std::string::npos) << e.err;
    EXPECT_FALSE(std::filesystem::exists(bad_out));
  };
  refused({"--contexts", "icy"}, "--contexts: expected names among");
  refused({"--controllers", "frozen,psychic"}, "--controllers: expected names among");
  refused({"--change-at", "28"}, "change_s: expected a time in");
  refused({"--video"}, "writes no videos");
  refused({"--seeds", "0"}, "--seeds: expected");
}

}  // namespace
}  // namespace cml::testing

namespace cml::testing {
namespace {

// humanoid_push, tiny: 10 s of arm exploration, a ladder of 4 N s steps up to 16 N s, the arms
// held and the frozen and online models (about 5 s on 2 cores; the oracle is left out, it
// costs 36 plant steps a tick). The ladder stops at its first fall, the largest push survived
// is the rung before it, and every seed's result and the summary are where the docs say.
TEST(StudyCommand, HumanoidPushClimbsALadderOfPushesUnderEachController) {
  if (!std::filesystem::exists("/usr/share/mujoco/model/humanoid/humanoid.xml")) {
    GTEST_SKIP() << "libmujoco-samples not installed";
  }
  ScratchDir dir;
  const std::string out = dir.File("push");
  const RunResult r =
      RunCml(dir, {"study", "contexts", "--out", out, "--seeds", "1", "--contexts", "humanoid_push",
                   "--controllers", "none,frozen,online", "--explore-seconds", "10", "--push-step",
                   "4", "--push-max", "16", "--python", dir.File("no-python"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(ReadFile(out + "/summary.json"));
  ASSERT_EQ(summary["contexts"].size(), 1u);
  const auto& push = summary["contexts"]["humanoid_push"];
  EXPECT_EQ(push["controllers"], nlohmann::json::array({"none", "frozen", "online"}));
  EXPECT_EQ(push["push_step_ns"], 4.0);
  for (const char* controller : {"none", "frozen", "online"}) {
    const auto& run = push[controller]["runs"][0];
    const auto& ladder = run["ladder"];
    ASSERT_FALSE(ladder.empty()) << controller;
    // Rungs 0, 4, 8, ...; only the last may be a fall, and the largest survived is the one
    // before it (16 N s topples the humanoid whatever its arms do: it falls at 10-12 N s).
    for (std::size_t i = 0; i < ladder.size(); ++i) {
      EXPECT_EQ(ladder[i]["impulse_ns"], 4.0 * static_cast<double>(i)) << controller;
      EXPECT_EQ(ladder[i]["fell"], i + 1 == ladder.size()) << controller << " " << i;
    }
    EXPECT_EQ(run["first_fall_ns"], ladder.back()["impulse_ns"]) << controller;
    EXPECT_EQ(run["largest_push_survived_ns"], 4.0 * static_cast<double>(ladder.size() - 2))
        << controller;
    EXPECT_TRUE(run["fell"].is_boolean());
    EXPECT_EQ(run["nominal"]["impulse_ns"], 10.0);
    EXPECT_EQ(push[controller]["summary"]["runs"], 1);
    EXPECT_TRUE(push[controller]["summary"].contains("median_largest_push_survived_ns"));
  }
  // The online learner refits during every episode (2 Hz); the frozen model does not.
  EXPECT_GT(push["online"]["runs"][0]["ladder"][0]["refits"].get<int>(), 5);
  EXPECT_EQ(push["frozen"]["runs"][0]["ladder"][0]["refits"], 0);
  EXPECT_TRUE(std::filesystem::exists(out + "/humanoid_model_seed1.json"));
  EXPECT_FALSE(std::filesystem::exists(out + "/model_seed1.json"));  // no uBot context ran
  EXPECT_NE(ReadFile(out + "/summary.md").find("## humanoid_push"), std::string::npos);

  // Bad input: an error before anything is written.
  const std::string bad_out = dir.File("bad");
  const RunResult e = RunCml(dir, {"study", "contexts", "--out", bad_out, "--contexts",
                                   "humanoid_push", "--push-step", "-1"});
  EXPECT_EQ(e.exit_code, 1);
  EXPECT_NE(e.err.find("push_step_ns: expected > 0 N s"), std::string::npos) << e.err;
  EXPECT_FALSE(std::filesystem::exists(bad_out));
}

}  // namespace
}  // namespace cml::testing
