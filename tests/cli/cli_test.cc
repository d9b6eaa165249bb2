// End-to-end tests of the cml binary: exit codes, messages on stderr, output files.
#include <gtest/gtest.h>

#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "io_test_util.h"
#include "run_cml.h"

namespace cml {
namespace {

using cml::testing::CountEntries;
using cml::testing::ReadFile;
using cml::testing::ScratchDir;
using cml::testing::WriteFile;

using cml::testing::RunCml;
using cml::testing::RunResult;

std::string Number(double v) {
  char text[32];
  return std::string(text, std::to_chars(text, text + sizeof(text), v).ptr);
}

// A log of a planted sparse system: 40 episodes of 50 steps, states x1..x3 and a constant
// "mode", actions u1, u2 uniform in [-1, 1]:
//   x1' = 0.9 x1 + 0.5 u1,  x2' = 0.8 x2 + 0.4 x1 u2,  x3' = 0.7 x3 - 0.3 x1^2,
// plus Gaussian noise of standard deviation kNoise.
constexpr double kNoise = 0.01;
std::string PlantedLog(int episodes = 40, int steps = 50, const std::string& eol = "\n") {
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::string csv = "t,episode,x1,x2,x3,mode,u1,u2" + eol;
  for (int e = 0; e < episodes; ++e) {
    double x1 = normal(rng), x2 = normal(rng), x3 = normal(rng);
    for (int t = 0; t < steps; ++t) {
      const double u1 = uniform(rng), u2 = uniform(rng);
      csv += Number(0.04 * t) + "," + std::to_string(e) + "," + Number(x1) + "," + Number(x2) +
             "," + Number(x3) + ",2," + Number(u1) + "," + Number(u2) + eol;
      const double n1 = 0.9 * x1 + 0.5 * u1 + kNoise * normal(rng);
      const double n2 = 0.8 * x2 + 0.4 * x1 * u2 + kNoise * normal(rng);
      const double n3 = 0.7 * x3 - 0.3 * x1 * x1 + kNoise * normal(rng);
      x1 = n1, x2 = n2, x3 = n3;
    }
  }
  return csv;
}

const std::vector<std::string> kFitArgs = {"--state", "x1,x2,x3,mode", "--action", "u1,u2"};

std::vector<std::string> FitArgs(const std::string& data, const std::string& out) {
  std::vector<std::string> args = {"fit", "--data", data, "--out", out};
  args.insert(args.end(), kFitArgs.begin(), kFitArgs.end());
  return args;
}

// A model file without its timing, which differs from run to run.
nlohmann::json ModelApartFromTiming(const std::string& path) {
  nlohmann::json model = nlohmann::json::parse(ReadFile(path));
  model["fit"].erase("timing_s");
  return model;
}

// Names of the selected features of every output.
std::vector<std::vector<std::string>> SelectedNames(const nlohmann::json& model) {
  std::vector<std::vector<std::string>> names;
  for (const auto& out : model["outputs"]) {
    names.emplace_back();
    for (int m : out["selected"]) names.back().push_back(model["basis"]["features"][m]);
  }
  return names;
}

TEST(CliTest, FitSplitsAnEpisodeAtADroppedSample) {
  ScratchDir dir;
  // Drop the row of step 25 of episode 0 (line 27 of the file): t jumps by two steps.
  std::string log = PlantedLog();
  size_t begin = 0;
  for (int line = 1; line < 27; ++line) begin = log.find('\n', begin) + 1;
  log.erase(begin, log.find('\n', begin) + 1 - begin);
  WriteFile(dir.File("log.csv"), log);
  RunResult r = RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Episode 0 gives 23 + 24 transitions instead of 48 across the gap.
  EXPECT_NE(r.out.find("1999 rows, 1958 transitions in 41 episodes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("time step 0.04 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("gaps in t: 1, each splits its episode (longest 0.08 s, the first ends on "
                       "line 27)"),
            std::string::npos)
      << r.out;
  std::vector<std::string> args = FitArgs(dir.File("log.csv"), dir.File("model.json"));
  args.insert(args.end(), {"--gap-ratio", "0"});
  r = RunCml(dir, args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("1999 rows, 1959 transitions in 40 episodes"), std::string::npos) << r.out;
  args.back() = "1";
  EXPECT_EQ(RunCml(dir, args).exit_code, 2);
}

TEST(CliTest, FitRecoversThePlantedModel) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  const RunResult r = RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("2000 rows, 1960 transitions in 40 episodes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("dropped inputs: mode (constant)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2 / 20"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("timing (s): read"), std::string::npos) << r.out;
  const nlohmann::json model = nlohmann::json::parse(ReadFile(dir.File("model.json")));
  EXPECT_EQ(model["outputs"].size(), 3u);
  const std::vector<std::vector<std::string>> expected = {
      {"x1", "u1"}, {"x2", "x1*u2"}, {"x3", "x1^2"}};
  EXPECT_EQ(SelectedNames(model), expected);
  // Coefficients within a few noise-derived standard errors of the planted ones.
  constexpr double kCoefficientTolerance = 0.01;
  EXPECT_NEAR(model["outputs"][0]["coefficients"][0].get<double>(), 0.9, kCoefficientTolerance);
  EXPECT_NEAR(model["outputs"][1]["coefficients"][1].get<double>(), 0.8, kCoefficientTolerance);
  EXPECT_GT(model["fit"]["timing_s"]["total"].get<double>(), 0.0);
  EXPECT_EQ(model["fit"]["samples"], 1960);
}

TEST(CliTest, CrlfAndByteOrderMarkFitIdentically) {
  ScratchDir dir;
  WriteFile(dir.File("plain.csv"), PlantedLog());
  WriteFile(dir.File("dos.csv"), "\xEF\xBB\xBF" + PlantedLog(40, 50, "\r\n"));
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("plain.csv"), dir.File("a.json"))).exit_code, 0);
  const RunResult r = RunCml(dir, FitArgs(dir.File("dos.csv"), dir.File("b.json")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(ModelApartFromTiming(dir.File("a.json")), ModelApartFromTiming(dir.File("b.json")));
}

TEST(CliTest, FewerTransitionsThanFeaturesSaysHowManyAreNeeded) {
  ScratchDir dir;
  WriteFile(dir.File("short.csv"), PlantedLog(1, 11));
  const RunResult r = RunCml(dir, FitArgs(dir.File("short.csv"), dir.File("model.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("cml: error: ", 0), 0u) << r.err;
  EXPECT_NE(
      r.err.find("short.csv: fit: 10 samples are too few for 20 features: at least 21 are needed"),
      std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("model.json")));
}

// Degree 16 of the six inputs: 74612 features, whose fit would need about 178 GB; refused
// against the machine's memory before anything of that size is allocated or the log read.
TEST(CliTest, AFitLargerThanTheMachinesMemoryIsRefusedBeforeReading) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog(2, 10));
  std::vector<std::string> args = FitArgs(dir.File("log.csv"), dir.File("model.json"));
  args.insert(args.end(), {"--basis", "poly:16"});
  const RunResult r = RunCml(dir, args);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cml: error: fit: a fit of 74612 features and 4 outputs needs at least "
                       "178.1 GB, more than the memory limit of "),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("model.json")));
}

TEST(CliTest, AllInputsConstant) {
  ScratchDir dir;
  WriteFile(dir.File("flat.csv"), "x,u\n1,2\n1,2\n1,2\n1,2\n");
  const RunResult r = RunCml(dir, {"fit", "--data", dir.File("flat.csv"), "--state", "x",
                                   "--action", "u", "--out", dir.File("model.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("flat.csv: fit: every state input is constant"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("model.json")));
}

TEST(CliTest, MissingOutputFolderFailsBeforeReading) {
  ScratchDir dir;
  // The log does not exist either: the output folder is checked first.
  const std::string out = dir.File("no/such/folder/model.json");
  const RunResult r = RunCml(dir, FitArgs(dir.File("missing.csv"), out));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cml: error: " + out + ": output folder"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
}

TEST(CliTest, MissingLogFile) {
  ScratchDir dir;
  const RunResult r = RunCml(dir, FitArgs(dir.File("missing.csv"), dir.File("model.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.csv: cannot open"), std::string::npos) << r.err;
}

TEST(CliTest, EarlierOutputIsIntactAfterAFailingRun) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json"))).exit_code, 0);
  const std::string before = ReadFile(dir.File("model.json"));
  // Line 5 of this log holds a word where a number belongs.
  std::string bad = PlantedLog();
  std::size_t line5 = 0;
  for (int i = 0; i < 4; ++i) line5 = bad.find('\n', line5) + 1;
  bad.replace(bad.find(',', line5) + 1, 1, "zero");
  WriteFile(dir.File("bad.csv"), bad);
  const int entries = CountEntries(dir.path());
  const RunResult r = RunCml(dir, FitArgs(dir.File("bad.csv"), dir.File("model.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.csv:5:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("in column 'episode' is not a number"), std::string::npos) << r.err;
  EXPECT_EQ(ReadFile(dir.File("model.json")), before);
  EXPECT_EQ(CountEntries(dir.path()), entries);
}

TEST(CliTest, UsageErrorsExitWithTwoAndHelpWithZero) {
  ScratchDir dir;
  const RunResult missing = RunCml(dir, {"fit", "--data", "x.csv", "--state", "a"});
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("--out is required"), std::string::npos) << missing.err;
  EXPECT_EQ(RunCml(dir, {"fit", "--data", "x.csv", "--state", "a", "--out", "m.json", "--criterion",
                         "cp"})
                .exit_code,
            2);
  EXPECT_EQ(RunCml(dir, {"frobnicate"}).exit_code, 2);
  EXPECT_EQ(RunCml(dir, {}).exit_code, 2);
  for (const char* command : {"fit", "path", "inspect", "predict"}) {
    const RunResult help = RunCml(dir, {command, "--help"});
    EXPECT_EQ(help.exit_code, 0) << command;
    EXPECT_NE(help.out.find("Usage:"), std::string::npos) << command << ": " << help.out;
  }
}

TEST(CliTest, InspectSummarizesTheModel) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json"))).exit_code, 0);
  const RunResult r = RunCml(dir, {"inspect", dir.File("model.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("dropped inputs: mode (constant)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("output x3: 2 of 20 features"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("noise sd 0.01"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("x1^2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fit: criterion bic, standardized, 1960 samples"), std::string::npos)
      << r.out;
}

TEST(CliTest, DamagedModelFilesGiveClearErrors) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json"))).exit_code, 0);
  const std::string text = ReadFile(dir.File("model.json"));
  // Truncated: a location, line and column.
  WriteFile(dir.File("cut.json"), text.substr(0, text.size() / 3));
  RunResult r = RunCml(dir, {"inspect", dir.File("cut.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cut.json:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not valid JSON"), std::string::npos) << r.err;
  // Another version.
  nlohmann::json j = nlohmann::json::parse(text);
  j["version"] = 7;
  WriteFile(dir.File("v7.json"), j.dump());
  r = RunCml(dir, {"inspect", dir.File("v7.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("model file version 7 is not supported; this cml reads versions 1 to 2"),
            std::string::npos)
      << r.err;
}

TEST(CliTest, PredictWritesOneStepPredictions) {
  ScratchDir dir;
  const std::string log = PlantedLog();
  WriteFile(dir.File("log.csv"), log);
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json"))).exit_code, 0);
  const RunResult r = RunCml(dir, {"predict", "--model", dir.File("model.json"), "--data",
                                   dir.File("log.csv"), "--out", dir.File("pred.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Header, then one line per row; each prediction close to the next row of its episode.
  std::istringstream pred(ReadFile(dir.File("pred.csv")));
  std::istringstream data(log);
  std::string pline, dline;
  std::getline(pred, pline);
  EXPECT_EQ(pline, "t,episode,x1_pred,x2_pred,x3_pred");
  std::getline(data, dline);
  std::vector<std::vector<double>> p, d;
  auto parse = [](const std::string& line) {
    std::vector<double> v;
    std::istringstream s(line);
    std::string f;
    while (std::getline(s, f, ',')) v.push_back(std::stod(f));
    return v;
  };
  while (std::getline(pred, pline)) p.push_back(parse(pline));
  while (std::getline(data, dline)) d.push_back(parse(dline));
  ASSERT_EQ(p.size(), d.size());
  // Ten noise standard deviations: a wrong coefficient would exceed it.
  constexpr double kPredictionTolerance = 10 * kNoise;
  for (std::size_t row = 0; row + 1 < d.size(); ++row) {
    if (d[row][1] != d[row + 1][1]) continue;
    ASSERT_EQ(p[row][0], d[row][0]);
    for (int i = 0; i < 3; ++i) {
      ASSERT_NEAR(p[row][2 + i], d[row + 1][2 + i], kPredictionTolerance)
          << "row " << row << " output " << i;
    }
  }
}

TEST(CliTest, PredictNamesAMissingModelVariable) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json"))).exit_code, 0);
  WriteFile(dir.File("partial.csv"), "x1,x2,x3,u1\n1,2,3,4\n");
  const RunResult r = RunCml(dir, {"predict", "--model", dir.File("model.json"), "--data",
                                   dir.File("partial.csv"), "--out", dir.File("pred.csv")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("partial.csv:1: the model"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("needs column 'u2'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("pred.csv")));
}

// The file size limit makes the write fail half way; the earlier predictions survive.
TEST(CliTest, WriteFailureHalfWayKeepsTheEarlierOutput) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("model.json"))).exit_code, 0);
  WriteFile(dir.File("pred.csv"), "earlier predictions\n");
  // 8 blocks of 512 bytes: far less than the predictions of 2000 rows.
  const RunResult r = RunCml(dir,
                             {"predict", "--model", dir.File("model.json"), "--data",
                              dir.File("log.csv"), "--out", dir.File("pred.csv")},
                             "trap '' XFSZ; ulimit -f 8; exec ");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("pred.csv: cannot write"), std::string::npos) << r.err;
  EXPECT_EQ(ReadFile(dir.File("pred.csv")), "earlier predictions\n");
}

// Item 1 of issue 12: an output that is one of the command's inputs, by any name, is
// refused before anything is written; the input stays as it was.
TEST(CliTest, OutputThatIsAnInputIsRefusedByAnyName) {
  ScratchDir dir;
  const std::string log = dir.File("log.csv");
  WriteFile(log, PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(log, dir.File("model.json"))).exit_code, 0);
  std::filesystem::create_symlink(log, dir.File("link.csv"));
  std::filesystem::create_hard_link(log, dir.File("hard.csv"));
  const std::string model = ReadFile(dir.File("model.json"));
  const int entries = CountEntries(dir.path());
  const std::vector<std::vector<std::string>> runs = {
      FitArgs(log, log),
      FitArgs(log, dir.path() + "/./log.csv"),
      FitArgs(log, dir.File("link.csv")),
      FitArgs(log, dir.File("hard.csv")),
      {"predict", "--model", dir.File("model.json"), "--data", log, "--out", log},
      {"predict", "--model", dir.File("model.json"), "--data", log, "--out",
       dir.File("model.json")},
      {"path", "--data", log, "--features", "x1", "--target", "x2", "--out", dir.File("hard.csv")},
  };
  for (const auto& args : runs) {
    const RunResult r = RunCml(dir, args);
    EXPECT_EQ(r.exit_code, 1) << args[0] << " " << args.back();
    EXPECT_NE(r.err.find("is the same file as the input"), std::string::npos) << r.err;
    EXPECT_EQ(r.out, "");
  }
  EXPECT_EQ(ReadFile(log), PlantedLog());
  EXPECT_EQ(ReadFile(dir.File("model.json")), model);
  EXPECT_EQ(CountEntries(dir.path()), entries);
}

// Item 3: every command takes -q; without it, each that writes says what it wrote.
TEST(CliTest, EveryCommandTakesQuietAndSaysWhatItWrote) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  const std::string model = dir.File("model.json");
  const std::vector<std::pair<std::vector<std::string>, std::string>> runs = {
      {FitArgs(dir.File("log.csv"), model), model},
      {{"path", "--data", dir.File("log.csv"), "--features", "x1,u1", "--target", "x2", "--out",
        dir.File("path.json")},
       dir.File("path.json")},
      {{"predict", "--model", model, "--data", dir.File("log.csv"), "--out", dir.File("pred.csv")},
       dir.File("pred.csv")},
  };
  for (const auto& [args, out] : runs) {
    RunResult r = RunCml(dir, args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("wrote " + out), std::string::npos) << args[0] << ": " << r.out;
    std::vector<std::string> quiet = args;
    quiet.push_back("-q");
    r = RunCml(dir, quiet);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.out, "") << args[0];
  }
  // inspect: the file positionally or by --model; -q only checks it.
  const RunResult positional = RunCml(dir, {"inspect", model});
  ASSERT_EQ(positional.exit_code, 0) << positional.err;
  const RunResult flag = RunCml(dir, {"inspect", "--model", model});
  ASSERT_EQ(flag.exit_code, 0) << flag.err;
  EXPECT_EQ(flag.out, positional.out);
  const RunResult quiet = RunCml(dir, {"inspect", "-q", model});
  EXPECT_EQ(quiet.exit_code, 0);
  EXPECT_EQ(quiet.out, "");
  EXPECT_EQ(RunCml(dir, {"inspect", "-q", dir.File("log.csv")}).exit_code, 1);
  EXPECT_EQ(RunCml(dir, {"inspect"}).exit_code, 2);
}

// Item 3: blanks around the items of a comma list are not part of the names.
// Item 3, the contract of every command listed by `cml --help`, present and later: each
// takes -q/--quiet, and a --video it has is a switch (no value).
TEST(CliTest, EveryListedCommandFollowsTheContract) {
  ScratchDir dir;
  const RunResult top = RunCml(dir, {"--help"});
  ASSERT_EQ(top.exit_code, 0);
  std::istringstream lines(top.out.substr(top.out.find("Subcommands:")));
  std::string line;
  std::getline(lines, line);
  int commands = 0;
  while (std::getline(lines, line)) {
    std::istringstream words(line);
    std::string command;
    if (!(words >> command)) continue;
    ++commands;
    const RunResult help = RunCml(dir, {command, "--help"});
    ASSERT_EQ(help.exit_code, 0) << command;
    EXPECT_NE(help.out.find("-q,--quiet"), std::string::npos) << command << ": " << help.out;
    const std::size_t video = help.out.find("  --video ");
    if (video != std::string::npos) {
      const std::string rest = help.out.substr(video + 10, help.out.find('\n', video) - video - 10);
      EXPECT_EQ(rest.find("TEXT"), std::string::npos) << command << ": " << rest;
    }
  }
  EXPECT_GE(commands, 4);
}

TEST(CliTest, CommaListsAreTrimmed) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  ASSERT_EQ(RunCml(dir, FitArgs(dir.File("log.csv"), dir.File("a.json"))).exit_code, 0);
  const RunResult r =
      RunCml(dir, {"fit", "--data", dir.File("log.csv"), "--state", " x1, x2 ,x3, mode", "--action",
                   "u1, u2", "--out", dir.File("b.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(ModelApartFromTiming(dir.File("a.json")), ModelApartFromTiming(dir.File("b.json")));
}

// Item 4: a file that is not JSON at all is called what it is, not a damaged model.
TEST(CliTest, InspectOnACsvSaysItIsNotAModelFile) {
  ScratchDir dir;
  WriteFile(dir.File("log.csv"), PlantedLog());
  const RunResult r = RunCml(dir, {"inspect", dir.File("log.csv")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("log.csv: is not a cml model file"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("starts with 't,episode,x1,x2,x3,mode,u1,u2'"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("damaged"), std::string::npos) << r.err;
}

// Item 7: counts of one read in the singular.
TEST(CliTest, CountsOfOneAreSingular) {
  ScratchDir dir;
  WriteFile(dir.File("one.csv"), PlantedLog(1, 50));
  RunResult r = RunCml(dir, FitArgs(dir.File("one.csv"), dir.File("model.json")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("50 rows, 49 transitions in 1 episode\n"), std::string::npos) << r.out;
  WriteFile(dir.File("row.csv"), "x1,x2,x3,mode,u1,u2\n1,2,3,4,5,6\n");
  r = RunCml(dir, FitArgs(dir.File("row.csv"), dir.File("model.json")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("(1 row)"), std::string::npos) << r.err;
}

// Item 7: with feature names longer than the usual column, the coefficients of an output
// still form one column (their sign column is the same on every line).
TEST(CliTest, InspectAlignsCoefficientsAfterLongFeatureNames) {
  ScratchDir dir;
  const std::string name(40, 'a');
  std::string log = PlantedLog();
  log.replace(log.find("x1"), 2, name);
  WriteFile(dir.File("log.csv"), log);
  ASSERT_EQ(RunCml(dir, {"fit", "--data", dir.File("log.csv"), "--state", name + ",x2,x3,mode",
                         "--action", "u1,u2", "--out", dir.File("model.json")})
                .exit_code,
            0);
  const RunResult r = RunCml(dir, {"inspect", dir.File("model.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The terms of x3' = 0.7 x3 - 0.3 x1^2, the intercept first.
  std::istringstream out(r.out.substr(r.out.find("output x3:")));
  std::string line;
  std::getline(out, line);
  std::vector<std::size_t> sign_columns;
  while (std::getline(out, line) && !line.empty()) {
    const std::size_t value = line.find_first_not_of(' ', line.find(' ', 2));
    sign_columns.push_back(line[value] == '-' ? value : value - 1);
  }
  ASSERT_EQ(sign_columns.size(), 3u) << r.out;
  EXPECT_EQ(sign_columns[1], sign_columns[0]) << r.out;
  EXPECT_EQ(sign_columns[2], sign_columns[0]) << r.out;
  EXPECT_NE(r.out.find("  " + name + "^2 "), std::string::npos) << r.out;
}

TEST(CliTest, PathWritesTheWholePath) {
  ScratchDir dir;
  // A regression table: y = 3 a - 2 b c + noise.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  std::string csv = "a,b,c,y\n";
  for (int r = 0; r < 300; ++r) {
    const double a = normal(rng), b = normal(rng), c = normal(rng);
    csv += Number(a) + "," + Number(b) + "," + Number(c) + "," +
           Number(3 * a - 2 * b * c + 0.1 * normal(rng)) + "\n";
  }
  WriteFile(dir.File("table.csv"), csv);
  const RunResult r = RunCml(dir, {"path", "--data", dir.File("table.csv"), "--features", "a,b,c",
                                   "--target", "y", "--out", dir.File("path.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json path = nlohmann::json::parse(ReadFile(dir.File("path.json")));
  EXPECT_EQ(path["target"], "y");
  EXPECT_EQ(path["features"].size(), 9u);
  EXPECT_GE(path["knots"].size(), 3u);
  EXPECT_EQ(path["events"][0]["feature"], "a");
  EXPECT_EQ(path["events"][1]["feature"], "b*c");
  EXPECT_NE(r.out.find("knots"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace cml
