// cml stats, cml fit --stats and cml-mpi fit end to end (issue 19): the statistics of
// separate logs, merged, fit the model of the logs together; an input constant in one log
// but not in another is kept; bad statistics are clear errors that write nothing.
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
using cml::testing::ShellQuote;
using cml::testing::WriteFile;

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

std::string Number(double v) {
  char text[32];
  return std::string(text, std::to_chars(text, text + sizeof(text), v).ptr);
}

// One episode of x' = 0.9 x + 0.5 u + 0.2 x y, y' = 0.8 y - 0.3 u^2 + 0.1 v, noise 0.01;
// v held at v_const when given (a robot whose second action does not move).
std::string Log(int steps, int episode, std::uint64_t seed, const double* v_const, bool header) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::string csv = header ? "t,episode,x,y,u,v\n" : "";
  double x = uniform(rng), y = uniform(rng);
  for (int t = 0; t < steps; ++t) {
    const double u = uniform(rng), v = v_const != nullptr ? *v_const : uniform(rng);
    csv += Number(0.04 * t) + "," + std::to_string(episode) + "," + Number(x) + "," + Number(y) +
           "," + Number(u) + "," + Number(v) + "\n";
    const double xn = 0.9 * x + 0.5 * u + 0.2 * x * y + 0.01 * normal(rng);
    y = 0.8 * y - 0.3 * u * u + 0.1 * v + 0.01 * normal(rng);
    x = xn;
  }
  return csv;
}

// The logs a (v constant), b and c, and their concatenation (episodes kept apart).
struct Logs {
  explicit Logs(const ScratchDir& dir) {
    const double zero = 0.0;
    const std::string a = Log(150, 0, 1, &zero, true), b = Log(200, 1, 2, nullptr, true),
                      c = Log(120, 2, 3, nullptr, true);
    WriteFile(dir.File("a.csv"), a);
    WriteFile(dir.File("b.csv"), b);
    WriteFile(dir.File("c.csv"), c);
    WriteFile(dir.File("abc.csv"), a + b.substr(b.find('\n') + 1) + c.substr(c.find('\n') + 1));
  }
};

const std::vector<std::string> kColumns = {"--state", "x,y", "--action", "u,v"};

std::vector<std::string> With(std::vector<std::string> args, const std::vector<std::string>& more) {
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

nlohmann::json Model(const ScratchDir& dir, const std::string& name) {
  return nlohmann::json::parse(ReadFile(dir.File(name)));
}

// Each output's selection and coefficients, bit for bit.
void ExpectSameModel(const nlohmann::json& a, const nlohmann::json& b) {
  ASSERT_EQ(a["outputs"].size(), b["outputs"].size());
  EXPECT_EQ(a["action"], b["action"]);
  for (std::size_t i = 0; i < a["outputs"].size(); ++i) {
    EXPECT_EQ(a["outputs"][i]["selected"], b["outputs"][i]["selected"]) << i;
    EXPECT_EQ(a["outputs"][i]["coefficients"], b["outputs"][i]["coefficients"]) << i;
    EXPECT_EQ(a["outputs"][i]["intercept"], b["outputs"][i]["intercept"]) << i;
  }
  EXPECT_EQ(a["noise_covariance"], b["noise_covariance"]);
}

TEST(StatsCli, MergedStatisticsFitAsTheLogsTogether) {
  const ScratchDir dir;
  const Logs logs(dir);
  for (const char* log : {"a", "b", "c"}) {
    const std::string name = log;
    std::vector<std::string> args = With({"stats", "--data", dir.File(name + ".csv")}, kColumns);
    args.insert(args.end(), {"--out", dir.File(name + ".stats"), "-q"});
    if (name == "c") args.emplace_back("--text");  // version 1 merges with version 2
    const RunResult r = RunCml(dir, args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  // v is constant in a.csv's statistics, and kept.
  const std::string a_stats = ReadFile(dir.File("a.stats"));
  EXPECT_TRUE(a_stats.starts_with("{\"format\":\"cml-statistics\",\"version\":2,")) << a_stats;
  EXPECT_TRUE(Has(a_stats.substr(0, a_stats.find('\n')), "\"action\":[\"u\",\"v\"]"));

  RunResult r = RunCml(dir, {"fit", "--stats", dir.File("a.stats"), dir.File("b.stats"),
                             dir.File("c.stats"), "--out", dir.File("stats.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "3 statistics files: 467 transitions")) << r.out;
  EXPECT_TRUE(Has(r.out, "dropped inputs: none")) << r.out;
  r = RunCml(dir, With({"fit", "--data", dir.File("a.csv"), dir.File("b.csv"), dir.File("c.csv"),
                        "--out", dir.File("logs.json"), "-q"},
                       kColumns));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunCml(dir, With({"fit", "--data", dir.File("abc.csv"), "--out", dir.File("cat.json"), "-q"},
                       kColumns));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // a.csv alone sets v aside; merged, v moves and stays.
  r = RunCml(
      dir, With({"fit", "--data", dir.File("a.csv"), "--out", dir.File("a.json"), "-q"}, kColumns));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Model(dir, "a.json")["action"], nlohmann::json({"u"}));

  // Statistics files and logs: the same per-log statistics merged in the same order, so the
  // same model bit for bit.
  const nlohmann::json stats = Model(dir, "stats.json"), cat = Model(dir, "cat.json");
  ExpectSameModel(stats, Model(dir, "logs.json"));
  EXPECT_EQ(stats["action"], nlohmann::json({"u", "v"}));
  // The concatenated log: the same selection, coefficients to round-off (merging blocks in
  // another order: measured 7.5e-14 relative at most; bound 1e-10).
  for (std::size_t i = 0; i < stats["outputs"].size(); ++i) {
    EXPECT_EQ(stats["outputs"][i]["selected"], cat["outputs"][i]["selected"]);
    const auto& w = stats["outputs"][i]["coefficients"];
    const auto& w_cat = cat["outputs"][i]["coefficients"];
    for (std::size_t j = 0; j < w.size(); ++j) {
      const double a = w[j], b = w_cat[j];
      EXPECT_LE(std::abs(a - b), 1e-10 * std::max(1.0, std::abs(b))) << i << " " << j;
    }
  }

  // Some of the files' inputs: the model of x on x and u only.
  r = RunCml(dir, {"fit", "--stats", dir.File("a.stats"), dir.File("b.stats"), "--state", "x",
                   "--action", "u", "--out", dir.File("x.json"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Model(dir, "x.json")["outputs"].size(), 1u);
}

TEST(StatsCli, StatisticsThatDoNotMergeAreClearErrorsThatWriteNothing) {
  const ScratchDir dir;
  const Logs logs(dir);
  const auto stats = [&](const std::string& log, const std::string& out,
                         std::vector<std::string> more) {
    std::vector<std::string> args = With({"stats", "--data", dir.File(log)}, kColumns);
    args.insert(args.end(), {"--out", dir.File(out), "-q"});
    args.insert(args.end(), more.begin(), more.end());
    const RunResult r = RunCml(dir, args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  };
  stats("a.csv", "a.stats", {});
  stats("b.csv", "b1.stats", {"--degree", "1"});
  stats("b.csv", "bd.stats", {"--target-mode", "delta"});
  const auto fit = [&](const std::vector<std::string>& files) {
    std::vector<std::string> args = {"fit", "--stats"};
    for (const auto& f : files) args.push_back(dir.File(f));
    args.insert(args.end(), {"--out", dir.File("m.json")});
    return RunCml(dir, args);
  };
  RunResult r = fit({"a.stats", "b1.stats"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "b1.stats: basis.spec: expected 'poly:2' (as in " + dir.File("a.stats")))
      << r.err;
  r = fit({"a.stats", "bd.stats"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "bd.stats: target_mode: expected 'next'")) << r.err;
  // Damaged and truncated payloads.
  std::string bytes = ReadFile(dir.File("a.stats"));
  std::string damaged = bytes;
  damaged[damaged.size() - 3] ^= 0x10;
  WriteFile(dir.File("damaged.stats"), damaged);
  r = fit({"damaged.stats"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "damaged.stats: payload: the CRC-32 of the payload is")) << r.err;
  WriteFile(dir.File("short.stats"), bytes.substr(0, bytes.size() - 8));
  r = fit({"short.stats"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "short.stats: payload: expected")) << r.err;
  EXPECT_TRUE(Has(r.err, "(a truncated file?)")) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("m.json")));
  // Flags that do not go with --stats, and both sources.
  r = RunCml(dir,
             {"fit", "--stats", dir.File("a.stats"), "--degree", "3", "--out", dir.File("m.json")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "--degree does not apply to --stats")) << r.err;
  r = RunCml(dir, With({"fit", "--stats", dir.File("a.stats"), "--data", dir.File("a.csv"), "--out",
                        dir.File("m.json")},
                       kColumns));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "--data and --stats: give one of them")) << r.err;
  r = RunCml(dir, With({"fit", "--data", dir.File("nothing-*.csv"), "--out", dir.File("m.json")},
                       kColumns));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "--data: no file matches")) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("m.json")));
}

#ifdef CML_MPI_BINARY
// mpirun as CI runs it: as root, more ranks than cores allowed, no single-copy shared memory
// (containers).
std::string Mpirun(int ranks) {
  return ShellQuote(CML_MPIEXEC) + " --allow-run-as-root --oversubscribe --mca " +
         "btl_vader_single_copy_mechanism none -np " + std::to_string(ranks) + " " +
         ShellQuote(CML_MPI_BINARY) + " ";
}

// RunCml runs CML_BINARY: the MPI runs go through the shell themselves.
RunResult RunMpi(const ScratchDir& dir, int ranks, const std::vector<std::string>& args) {
  std::string command = Mpirun(ranks);
  for (const auto& a : args) command += " " + ShellQuote(a);
  const std::string out = dir.File(".mpi-out"), err = dir.File(".mpi-err");
  const int status = std::system(
      ("sh -c " + ShellQuote(command + " >" + ShellQuote(out) + " 2>" + ShellQuote(err))).c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadFile(out);
  r.err = ReadFile(err);
  return r;
}

TEST(MpiCli, TwoRanksFitTheModelOfOneProcessBitForBit) {
  const ScratchDir dir;
  const Logs logs(dir);
  RunResult r = RunCml(dir, With({"fit", "--data", dir.File("a.csv"), dir.File("b.csv"),
                                  dir.File("c.csv"), "--out", dir.File("one.json"), "-q"},
                                 kColumns));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Three logs on two ranks: rank 0 reads a and c, rank 1 b; a glob in quotes.
  r = RunMpi(
      dir, 2,
      With({"fit", "--data", dir.File("[abc].csv"), "--out", dir.File("mpi.json")}, kColumns));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  EXPECT_TRUE(Has(r.out, "3 logs: 470 rows, 467 transitions")) << r.out;
  EXPECT_TRUE(Has(r.out, "ranks: 2")) << r.out;
  ExpectSameModel(Model(dir, "one.json"), Model(dir, "mpi.json"));

  // A log that fails to read on rank 1: every rank stops, one message naming it, no model.
  WriteFile(dir.File("bad.csv"), "t,episode,x,y,u\n0,0,1,2,3\n");
  r = RunMpi(
      dir, 2,
      With({"fit", "--data", dir.File("a.csv"), dir.File("bad.csv"), "--out", dir.File("bad.json")},
           kColumns));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(Has(r.err, "cml-mpi: error: " + dir.File("bad.csv"))) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("bad.json")));
}
#endif

}  // namespace
}  // namespace cml
