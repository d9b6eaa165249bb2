// cml fit --basis and --grow end to end on a pendulum's log (q+ = q + dt w+, w+ = w + dt
// (-9.81 sin q - 0.5 w + 2 u)): the library in the model file, what cml inspect, predict and
// path make of it, the growth rounds, and the errors that write nothing.
#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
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

// 20 episodes of 40 steps from random starts, random torques, the angle up to +-3 rad.
std::string PendulumLog() {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::string csv = "t,episode,q,w,u\n";
  const double dt = 0.02;
  for (int e = 0; e < 20; ++e) {
    double q = 3.0 * uniform(rng), w = 3.0 * uniform(rng);
    for (int t = 0; t < 40; ++t) {
      const double u = 3.0 * uniform(rng);
      csv += Number(dt * t) + "," + std::to_string(e) + "," + Number(q) + "," + Number(w) + "," +
             Number(u) + "\n";
      w += dt * (-9.81 * std::sin(q) - 0.5 * w + 2.0 * u);
      q += dt * w;
    }
  }
  return csv;
}

std::vector<std::string> Fit(const ScratchDir& dir, const std::string& out,
                             std::vector<std::string> extra) {
  std::vector<std::string> args = {"fit",     "--data", dir.File("log.csv"),
                                   "--state", "q,w",    "--action",
                                   "u",       "--out",  dir.File(out)};
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

TEST(BasisCli, FitWritesTheLibraryAndInspectAndPredictReadIt) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PendulumLog());
  const RunResult r = RunCml(dir, Fit(dir, "trig.json", {"--basis", "poly:1 + trig(q):1", "-q"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir.File("trig.json")));
  EXPECT_EQ(j["basis"]["kind"], "library");
  EXPECT_EQ(j["basis"]["spec"], "poly:1 + trig(q):1");
  EXPECT_EQ(j["basis"]["features"], nlohmann::json::array({"q", "w", "u", "sin(q)", "cos(q)"}));
  const RunResult inspect = RunCml(dir, {"inspect", dir.File("trig.json")});
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  EXPECT_TRUE(Has(inspect.out, "basis: library 'poly:1 + trig(q):1', 5 features")) << inspect.out;
  EXPECT_TRUE(Has(inspect.out, "sin(q)")) << inspect.out;
  const RunResult predict = RunCml(dir, {"predict", "--model", dir.File("trig.json"), "--data",
                                         dir.File("log.csv"), "--out", dir.File("p.csv")});
  ASSERT_EQ(predict.exit_code, 0) << predict.err;
  // The default is the polynomial library as before, and prints its degree.
  const RunResult poly = RunCml(dir, Fit(dir, "poly.json", {}));
  ASSERT_EQ(poly.exit_code, 0) << poly.err;
  EXPECT_TRUE(Has(poly.out, "inputs: 2 state, 1 action; degree 2: 9 features")) << poly.out;
  EXPECT_EQ(nlohmann::json::parse(ReadFile(dir.File("poly.json")))["basis"]["kind"], "polynomial");
  // cml path takes the same libraries.
  const RunResult path =
      RunCml(dir, {"path", "--data", dir.File("log.csv"), "--features", "q,w,u", "--target", "w",
                   "--basis", "poly:1 + trig(q):1", "--out", dir.File("path.json")});
  ASSERT_EQ(path.exit_code, 0) << path.err;
  EXPECT_TRUE(Has(path.out, "basis 'poly:1 + trig(q):1': 5 features")) << path.out;
}

TEST(BasisCli, GrowPrintsItsRoundsAndRecordsThem) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PendulumLog());
  const RunResult r = RunCml(dir, Fit(dir, "grown.json", {"--basis", "poly:1", "--grow"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "grown in ")) << r.out;
  EXPECT_TRUE(Has(r.out, " round  features  candidates  added          criterion  kept")) << r.out;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir.File("grown.json")));
  const nlohmann::json& growth = j["fit"]["growth"];
  ASSERT_GE(growth["rounds"].size(), 2u);
  EXPECT_EQ(growth["rounds"][0]["features"], 3);
  EXPECT_GT(growth["rounds"][1]["added"].get<int>(), 0);
  EXPECT_TRUE(j["basis"]["spec"].get<std::string>().rfind("poly:1 + ", 0) == 0) << j["basis"];
  const RunResult inspect = RunCml(dir, {"inspect", "-q", dir.File("grown.json")});
  EXPECT_EQ(inspect.exit_code, 0) << inspect.err;
}

TEST(BasisCli, BadLibrariesAndFlagsAreErrorsThatWriteNothing) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PendulumLog());
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--basis", "poly:2 + trig(q9):1"},
       "cml: error: basis 'poly:2 + trig(q9):1', column 15: unknown variable 'q9' (the inputs "
       "are q, w, u)"},
      {{"--basis", "poly:2 + trig(q):0"},
       "cml: error: basis 'poly:2 + trig(q):0', column 18: a frequency out of range: expected 1 "
       "to 32, got 0"},
      {{"--basis", "poly:2 +* q"},
       "cml: error: basis 'poly:2 +* q', column 9: expected poly, trig, a variable"},
      {{"--basis", "poly:2", "--degree", "3"},
       "cml: error: --basis and --degree: give one of them (--degree D is --basis poly:D)"},
      {{"--method", "lwpr", "--basis", "poly:2"},
       "cml: error: --basis applies to --method lasso and ridge only, not to --method lwpr"},
      {{"--method", "ridge", "--grow"},
       "cml: error: --grow applies to --method lasso only, not to --method ridge"},
      {{"--grow-rounds", "3"}, "cml: error: --grow-rounds applies to --grow only"},
      {{"--grow", "--grow-rounds", "0"},
       "cml: error: basis growth: expected max_rounds >= 1, got 0"},
  };
  for (const auto& [extra, message] : cases) {
    SCOPED_TRACE(message);
    const RunResult r = RunCml(dir, Fit(dir, "model.json", extra));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_TRUE(Has(r.err, message)) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.File("model.json")));
  }
  // A model file of a library this cml does not know.
  WriteFile(dir.File("log.csv"), PendulumLog());
  ASSERT_EQ(RunCml(dir, Fit(dir, "m.json", {"--basis", "poly:1 + trig(q):1", "-q"})).exit_code, 0);
  std::string text = ReadFile(dir.File("m.json"));
  text.replace(text.find("\"library\""), 9, "\"wavelet\"");
  WriteFile(dir.File("m.json"), text);
  const RunResult inspect = RunCml(dir, {"inspect", dir.File("m.json")});
  EXPECT_EQ(inspect.exit_code, 1);
  EXPECT_TRUE(Has(inspect.err, "basis.kind: unknown feature library kind \"wavelet\""))
      << inspect.err;
}

}  // namespace
}  // namespace cml
