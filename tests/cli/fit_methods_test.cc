// cml fit --method lasso|ridge|lwpr end to end: the model files each method writes, what
// cml predict and cml inspect make of them, and the flags that belong to another method.
#include <gtest/gtest.h>

#include <charconv>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "io_test_util.h"
#include "run_cml.h"

namespace cml {
namespace {

using cml::testing::ReadFile;
using cml::testing::RunCml;
using cml::testing::RunResult;
using cml::testing::ScratchDir;
using cml::testing::WriteFile;

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

std::string Number(double v) {
  char text[32];
  return std::string(text, std::to_chars(text, text + sizeof(text), v).ptr);
}

// 10 episodes of 40 steps of x' = 0.9 x + 0.5 u + 0.2 x y, y' = 0.8 y - 0.3 u^2, noise 0.01.
std::string Log() {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::string csv = "t,episode,x,y,u\n";
  for (int e = 0; e < 10; ++e) {
    double x = uniform(rng), y = uniform(rng);
    for (int t = 0; t < 40; ++t) {
      const double u = uniform(rng);
      csv += Number(0.04 * t) + "," + std::to_string(e) + "," + Number(x) + "," + Number(y) + "," +
             Number(u) + "\n";
      const double nx = 0.9 * x + 0.5 * u + 0.2 * x * y + 0.01 * normal(rng);
      const double ny = 0.8 * y - 0.3 * u * u + 0.01 * normal(rng);
      x = nx, y = ny;
    }
  }
  return csv;
}

std::vector<std::string> Fit(const ScratchDir& dir, const std::string& out,
                             std::vector<std::string> extra) {
  std::vector<std::string> args = {"fit",     "--data", dir.File("log.csv"),
                                   "--state", "x,y",    "--action",
                                   "u",       "--out",  dir.File(out)};
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

nlohmann::json Json(const ScratchDir& dir, const std::string& file) {
  return nlohmann::json::parse(ReadFile(dir.File(file)));
}

TEST(FitMethods, RidgeWritesEveryFeatureWithItsPenaltyAndPredicts) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), Log());
  const RunResult r = RunCml(dir, Fit(dir, "ridge.json", {"--method", "ridge"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "ridge, penalty by GCV")) << r.out;
  const nlohmann::json j = Json(dir, "ridge.json");
  EXPECT_EQ(j["kind"], "linear-features");
  EXPECT_EQ(j["fit"]["method"], "ridge");
  EXPECT_EQ(j["fit"]["criterion"], "gcv");
  ASSERT_EQ(j["outputs"].size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const nlohmann::json& fit = j["fit"]["outputs"][i];
    EXPECT_GT(fit["alpha"].get<double>(), 0.0);
    EXPECT_GT(fit["df"].get<double>(), 0.0);
    EXPECT_LT(fit["df"].get<double>(), 9.0);  // 9 features over x, y, u
    EXPECT_FALSE(fit.contains("knots"));
    EXPECT_EQ(j["outputs"][i]["selected"].size(), 9u);
  }
  // x' = 0.9 x + 0.5 u + 0.2 x y: the planted terms, shrunk by little.
  const nlohmann::json& x = j["outputs"][0]["coefficients"];
  EXPECT_NEAR(x[0].get<double>(), 0.9, 0.01);
  EXPECT_NEAR(x[2].get<double>(), 0.5, 0.01);
  // x*y: least squares on this log gives 0.2109 too, with a standard error of 0.005.
  EXPECT_NEAR(x[4].get<double>(), 0.2, 0.015);

  const RunResult inspect = RunCml(dir, {"inspect", dir.File("ridge.json")});
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  EXPECT_TRUE(Has(inspect.out, "fit: method ridge, penalty by GCV, standardized, 390 samples"))
      << inspect.out;
  EXPECT_TRUE(Has(inspect.out, "output x: 9 of 9 features, alpha ")) << inspect.out;
  const RunResult predict = RunCml(dir, {"predict", "--model", dir.File("ridge.json"), "--data",
                                         dir.File("log.csv"), "--out", dir.File("p.csv")});
  ASSERT_EQ(predict.exit_code, 0) << predict.err;
  EXPECT_TRUE(Has(ReadFile(dir.File("p.csv")), "t,episode,x_pred,y_pred\n"));

  // The lasso stays the default: --method lasso writes the file the plain fit writes.
  ASSERT_EQ(RunCml(dir, Fit(dir, "a.json", {})).exit_code, 0);
  ASSERT_EQ(RunCml(dir, Fit(dir, "b.json", {"--method", "lasso"})).exit_code, 0);
  nlohmann::json a = Json(dir, "a.json"), b = Json(dir, "b.json");
  a["fit"].erase("timing_s");
  b["fit"].erase("timing_s");
  EXPECT_EQ(a, b);
  EXPECT_FALSE(a["fit"].contains("method"));
}

TEST(FitMethods, LwprTakesItsParametersAndSeed) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), Log());
  const std::vector<std::string> lwpr = {"--method", "lwpr", "--lwpr",
                                         "init_D=4,w_gen=0.2,update_D=0,epochs=2"};
  std::vector<std::string> seeded = lwpr;
  seeded.insert(seeded.end(), {"--seed", "5"});
  const RunResult r = RunCml(dir, Fit(dir, "l1.json", seeded));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "lwpr: 3 inputs, 2 outputs; 2 epochs (seed 5), 780 updates")) << r.out;
  ASSERT_EQ(RunCml(dir, Fit(dir, "l2.json", seeded)).exit_code, 0);
  ASSERT_EQ(RunCml(dir, Fit(dir, "l3.json", lwpr)).exit_code, 0);
  EXPECT_EQ(ReadFile(dir.File("l1.json")), ReadFile(dir.File("l2.json")));
  EXPECT_NE(ReadFile(dir.File("l1.json")), ReadFile(dir.File("l3.json")));
  const nlohmann::json j = Json(dir, "l1.json");
  EXPECT_EQ(j["kind"], "lwpr");
  EXPECT_EQ(j["parameters"]["init_D"][1][1], 4.0);
  EXPECT_EQ(j["parameters"]["w_gen"], 0.2);
  EXPECT_EQ(j["parameters"]["update_D"], false);
  // norm_in: each input's range in the log.
  for (const auto& scale : j["parameters"]["norm_in"]) EXPECT_GT(scale.get<double>(), 0.5);

  const RunResult inspect = RunCml(dir, {"inspect", dir.File("l1.json")});
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  EXPECT_TRUE(Has(inspect.out, "cml forward model of kind lwpr")) << inspect.out;
  EXPECT_TRUE(Has(inspect.out, "w_gen 0.2, w_prune 0.9, update_D 0")) << inspect.out;
  EXPECT_TRUE(Has(inspect.out, "output x: ")) << inspect.out;
  EXPECT_TRUE(Has(inspect.out, " receptive fields (")) << inspect.out;
  const RunResult predict = RunCml(dir, {"predict", "--model", dir.File("l1.json"), "--data",
                                         dir.File("log.csv"), "--out", dir.File("p.csv")});
  ASSERT_EQ(predict.exit_code, 0) << predict.err;
}

TEST(FitMethods, FlagsOfAnotherMethodAndBadParametersAreErrorsThatWriteNothing) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), Log());
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--method", "ridge", "--criterion", "aic"},
       "cml: error: --criterion applies to --method lasso only, not to --method ridge"},
      {{"--method", "lwpr", "--criterion", "bic"},
       "cml: error: --criterion applies to --method lasso only, not to --method lwpr"},
      {{"--lwpr", "w_gen=0.2"},
       "cml: error: --lwpr applies to --method lwpr only, not to "
       "--method lasso"},
      {{"--method", "ridge", "--seed", "2"},
       "cml: error: --seed applies to --method lwpr only, not to --method ridge"},
      {{"--method", "lwpr", "--degree", "3"},
       "cml: error: --degree applies to --method lasso and ridge only, not to --method lwpr"},
      {{"--method", "lwpr", "--lwpr", "init_d=25"},
       "cml: error: --lwpr: unknown parameter 'init_d'; known: init_D, init_alpha, penalty, "
       "w_gen, w_prune, prune_wider, init_lambda, final_lambda, tau_lambda, init_S2, "
       "add_threshold, update_D, diag_only, meta, meta_rate, cutoff, max_fields, norm_in, epochs"},
      {{"--method", "lwpr", "--lwpr", "w_gen=1.5"},
       "cml: error: --lwpr: w_gen: expected a number in (0, 1), got 1.5"},
      {{"--method", "lwpr", "--lwpr", "init_D=-25"},
       "cml: error: --lwpr: init_D: expected a positive definite matrix"},
      {{"--method", "lwpr", "--lwpr", "meta=2"},
       "cml: error: --lwpr: meta: expected 0 or 1, got '2'"},
      {{"--method", "lwpr", "--lwpr", "epochs=0.5"},
       "cml: error: --lwpr: epochs: expected a whole number >= 1, got '0.5'"},
      {{"--method", "lwpr", "--lwpr", "max_fields=0"},
       "cml: error: --lwpr: max_fields: expected a whole number >= 1, got '0'"},
      {{"--method", "lwpr", "--lwpr", "w_gen"},
       "cml: error: --lwpr: expected name=value, got 'w_gen'"},
      {{"--method", "lwpr", "--lwpr", "w_gen=abc"},
       "cml: error: --lwpr: w_gen: expected a number, got 'abc'"},
  };
  for (const auto& [extra, message] : cases) {
    SCOPED_TRACE(message);
    const RunResult r = RunCml(dir, Fit(dir, "model.json", extra));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_TRUE(Has(r.err, message)) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.File("model.json")));
  }
  const RunResult unknown = RunCml(dir, Fit(dir, "model.json", {"--method", "elastic-net"}));
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_TRUE(Has(unknown.err, "lasso,ridge,lwpr")) << unknown.err;
}

}  // namespace
}  // namespace cml
