// Statistics files (include/cml/io/statistics_file.h): a round trip that holds the statistics
// bit for bit and refits the same model, and every check of a bad file or a mismatched prior.
#include "cml/io/statistics_file.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <string>

#include "cml/fit.h"
#include "cml/online_learner.h"
#include "test_util.h"

namespace cml::io {
namespace {

using cml::testing::ErrorOf;

// A builder on a planted sparse model x0' = 0.5 x0 + u, x1' = x1 - 0.2 x0 u, with noise.
ModelBuilder PlantedBuilder(int rows, std::uint64_t seed) {
  ModelBuilder builder({"x0", "x1"}, {"u"}, {"x0", "x1"});
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd Z(rows, 3), Y(rows, 2);
  for (int i = 0; i < rows; ++i) {
    Z.row(i) << normal(rng), normal(rng), normal(rng);
    Y(i, 0) = 0.5 * Z(i, 0) + Z(i, 2) + 0.01 * normal(rng);
    Y(i, 1) = Z(i, 1) - 0.2 * Z(i, 0) * Z(i, 2) + 0.01 * normal(rng);
  }
  builder.AddRows(Z, Y);
  return builder;
}

TEST(StatisticsFile, ARoundTripHoldsTheStatisticsBitForBitAndRefitsTheSameModel) {
  const ModelBuilder builder = PlantedBuilder(200, 1);
  const StatisticsFile file = StatisticsOf(builder, "log.csv");
  const StatisticsFile back = StatisticsFromJson(StatisticsToJson(file), "s.json");
  EXPECT_EQ(back.state, file.state);
  EXPECT_EQ(back.action, file.action);
  EXPECT_EQ(back.targets, file.targets);
  EXPECT_EQ(back.basis, "poly:2");
  EXPECT_EQ(back.features.size(), 9u);
  EXPECT_EQ(back.data, "log.csv");
  const SufficientStatistics& a = file.statistics;
  const SufficientStatistics& b = back.statistics;
  EXPECT_EQ(b.count(), 200);
  EXPECT_EQ(b.weight(), a.weight());
  // Exact equality: numbers are written in the shortest form that reads back the same.
  EXPECT_EQ(b.mean_x(), a.mean_x());
  EXPECT_EQ(b.mean_y(), a.mean_y());
  EXPECT_EQ(b.sxx(), a.sxx());
  EXPECT_EQ(b.sxy(), a.sxy());
  EXPECT_EQ(b.syy(), a.syy());
  EXPECT_EQ(back.input_min, file.input_min);
  EXPECT_EQ(back.input_max, file.input_max);

  ModelBuilder refit({"x0", "x1"}, {"u"}, {"x0", "x1"});
  refit.SetStatistics(back.statistics, back.input_min, back.input_max);
  const FeatureModel m1 = builder.Fit(), m2 = refit.Fit();
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(m2.data().outputs[i].selected, m1.data().outputs[i].selected);
    EXPECT_EQ(m2.data().outputs[i].coefficients, m1.data().outputs[i].coefficients);
  }
}

// The statistics of some inputs are a sub-block: the same as a builder given only those.
TEST(StatisticsFile, RestrictedStatisticsAreThoseOfTheKeptInputs) {
  const ModelBuilder builder = PlantedBuilder(100, 5);
  const StatisticsFile part = Restrict(StatisticsOf(builder), {"x0"}, {"u"}, {"x0"});
  EXPECT_EQ(part.basis, "poly:2");
  EXPECT_EQ(part.features, (std::vector<std::string>{"x0", "u", "x0^2", "x0*u", "u^2"}));
  // The same rows given to a builder of x0 and u only.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd Z(100, 2), Y(100, 1);
  for (int i = 0; i < 100; ++i) {
    const double x0 = normal(rng), x1 = normal(rng), u = normal(rng);
    (void)x1;
    Z.row(i) << x0, u;
    Y(i, 0) = 0.5 * x0 + u + 0.01 * normal(rng);
    (void)normal(rng);
  }
  ModelBuilder small({"x0"}, {"u"}, {"x0"});
  small.AddRows(Z, Y);
  EXPECT_TRUE(cml::testing::MatrixNear(part.statistics.sxx(), small.statistics().sxx(), 1e-9));
  EXPECT_TRUE(cml::testing::MatrixNear(part.statistics.sxy(), small.statistics().sxy(), 1e-9));
  EXPECT_TRUE(
      cml::testing::MatrixNear(part.statistics.mean_x(), small.statistics().mean_x(), 1e-12));
  EXPECT_EQ(part.input_min, small.input_min());
  EXPECT_NE(ErrorOf([&] {
              Restrict(StatisticsOf(builder), {"x9"}, {"u"}, {"x0"});
            }).find("state input 'x9' is not in the file's x0, x1"),
            std::string::npos);
}

TEST(StatisticsFile, BadFilesAreClearErrorsNamingTheFileAndTheField) {
  const std::string good = StatisticsToJson(StatisticsOf(PlantedBuilder(50, 2)));
  const auto edited = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return text.replace(at, from.size(), to);
  };
  const auto error = [](const std::string& text) {
    return ErrorOf([&] { StatisticsFromJson(text, "p.json"); });
  };
  EXPECT_NE(
      error(edited("\"cml-statistics\"", "\"cml-forward-model\""))
          .find(
              "p.json: format: expected 'cml-statistics', got 'cml-forward-model' (a model "
              "file holds no statistics: write them with cml stats or cml fit --save-stats FILE)"),
      std::string::npos);
  EXPECT_NE(error(edited("\"version\": 1", "\"version\": 2")).find("p.json: version: expected 1"),
            std::string::npos);
  EXPECT_NE(error(edited("\"target_mode\": \"next\"", "\"target_mode\": \"sideways\""))
                .find("p.json: target_mode:"),
            std::string::npos);
  EXPECT_NE(error(edited("\"spec\": \"poly:2\"", "\"spec\": \"poly:1\""))
                .find("p.json: basis.features: expected the 3 features of 'poly:1'"),
            std::string::npos);
  EXPECT_NE(error(edited("\"count\": 50", "\"count\": 0"))
                .find("p.json: count: expected an integer >= 1, got 0"),
            std::string::npos);
  // A non-finite value is written by JSON writers as null.
  const std::string nan_mean = [&] {
    std::string text = good;
    const auto at = text.find("\"mean_targets\": [") + std::string("\"mean_targets\": [").size();
    const auto end = text.find(',', at);
    return text.replace(at, end - at, "null");
  }();
  EXPECT_NE(error(nan_mean).find("p.json: mean_targets[0]: expected a number, got null"),
            std::string::npos)
      << error(nan_mean);
  // sxy with a row too short.
  const std::string short_sxy = [&] {
    std::string text = good;
    const auto at = text.find("\"sxy\": [");
    const auto row = text.find('[', at + 8);
    const auto comma = text.find(',', row);
    return text.erase(row + 1, comma - row);
  }();
  EXPECT_NE(error(short_sxy).find("p.json: sxy[0]: expected"), std::string::npos)
      << error(short_sxy);
  EXPECT_NE(error("{").find("p.json:1:"), std::string::npos);
  EXPECT_NE(error(edited("\"data\"", "\"date\"")).find("p.json: date:"), std::string::npos)
      << error(edited("\"data\"", "\"date\""));
}

// Version 2: a header line of JSON, then the doubles: bit for bit, a third of the text's size.
TEST(StatisticsFile, TheBinaryVersionHoldsTheStatisticsBitForBit) {
  const StatisticsFile file = StatisticsOf(PlantedBuilder(200, 1), "log.csv");
  const std::string binary = StatisticsToBinary(file);
  EXPECT_TRUE(binary.starts_with(R"({"format":"cml-statistics","version":2,)"));
  // 9 features, 2 targets: 9 + 2 + 81 + 18 + 4 doubles after the header line.
  EXPECT_EQ(binary.size() - binary.find('\n') - 1, 114u * sizeof(double));
  EXPECT_LT(binary.size(), StatisticsToJson(file).size());
  for (const std::string& text : {binary, StatisticsToJson(file)}) {
    const StatisticsFile back = StatisticsFromText(text, "s.stats");
    EXPECT_EQ(back.features, file.features);
    EXPECT_EQ(back.data, "log.csv");
    EXPECT_EQ(back.statistics.count(), 200);
    EXPECT_EQ(back.statistics.weight(), file.statistics.weight());
    EXPECT_EQ(back.statistics.mean_x(), file.statistics.mean_x());
    EXPECT_EQ(back.statistics.mean_y(), file.statistics.mean_y());
    EXPECT_EQ(back.statistics.sxx(), file.statistics.sxx());
    EXPECT_EQ(back.statistics.sxy(), file.statistics.sxy());
    EXPECT_EQ(back.statistics.syy(), file.statistics.syy());
    EXPECT_EQ(back.input_min, file.input_min);
    EXPECT_EQ(back.input_max, file.input_max);
  }
  const auto error = [](const std::string& text) {
    return ErrorOf([&] { StatisticsFromText(text, "p.stats"); });
  };
  EXPECT_NE(error(binary.substr(0, binary.size() - 1)).find("p.stats: payload: expected 912 bytes"),
            std::string::npos);
  std::string damaged = binary;
  damaged[damaged.size() - 1] ^= 1;
  EXPECT_NE(error(damaged).find("p.stats: payload: the CRC-32"), std::string::npos);
  std::string other = binary;
  other.replace(other.find("\"version\":2"), 11, "\"version\":3");
  EXPECT_NE(error(other).find("p.stats:"), std::string::npos);
}

// Rows split between two files merge into the statistics of all of them; an input constant
// in one part only is kept, and the fit of the merge keeps it.
TEST(StatisticsFile, MergedPartsFitAsTheirRowsTogether) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal;
  const auto rows = [&](int n, bool u_constant) {
    Eigen::MatrixXd Z(n, 3), Y(n, 2);
    for (int i = 0; i < n; ++i) {
      Z.row(i) << normal(rng), normal(rng), u_constant ? 0.25 : normal(rng);
      Y(i, 0) = 0.5 * Z(i, 0) + Z(i, 2) + 0.01 * normal(rng);
      Y(i, 1) = Z(i, 1) - 0.2 * Z(i, 0) * Z(i, 2) + 0.01 * normal(rng);
    }
    return std::pair{Z, Y};
  };
  const auto [Za, Ya] = rows(80, true);
  const auto [Zb, Yb] = rows(120, false);
  ModelBuilder a({"x0", "x1"}, {"u"}, {"x0", "x1"}), b = a, all = a;
  a.AddRows(Za, Ya);
  b.AddRows(Zb, Yb);
  all.AddRows(Za, Ya);
  all.AddRows(Zb, Yb);
  StatisticsFile merged = StatisticsOf(a, "a.csv");
  MergeStatistics(merged, "a.stats", StatisticsOf(b, "b.csv"), "b.stats");
  EXPECT_EQ(merged.data, "a.csv + b.csv");
  EXPECT_EQ(merged.statistics.count(), 200);
  const FeatureModel m = BuilderOf(merged, FitOptions{}).Fit(), m_all = all.Fit();
  EXPECT_EQ(m.action_names(), std::vector<std::string>{"u"});
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(m.data().outputs[i].selected, m_all.data().outputs[i].selected);
    EXPECT_TRUE(
        m.data().outputs[i].coefficients.isApprox(m_all.data().outputs[i].coefficients, 1e-10));
  }
  // The part alone sets u aside (constant there).
  EXPECT_TRUE(a.Fit().action_names().empty());

  // Statistics of other things do not merge.
  ModelBuilder other({"x0", "x1"}, {"w"}, {"x0", "x1"});
  other.AddRows(Zb, Yb);
  EXPECT_NE(ErrorOf([&] {
              MergeStatistics(merged, "a.stats", StatisticsOf(other), "w.stats");
            }).find("w.stats: action: expected u (as in a.stats), got w"),
            std::string::npos);
  FitOptions cubic;
  cubic.degree = 3;
  ModelBuilder deeper({"x0", "x1"}, {"u"}, {"x0", "x1"}, cubic);
  deeper.AddRows(Zb, Yb);
  EXPECT_NE(ErrorOf([&] {
              MergeStatistics(merged, "a.stats", StatisticsOf(deeper), "c.stats");
            }).find("c.stats: basis.spec: expected 'poly:2' (as in a.stats), got 'poly:3'"),
            std::string::npos);
}

TEST(StatisticsFile, APriorOfOtherNamesOrAnotherLibraryIsRefused) {
  const StatisticsFile file = StatisticsOf(PlantedBuilder(50, 3));
  const FitOptions fit;
  EXPECT_NO_THROW(PriorFromStatistics(file, "p.json", {"x0", "x1"}, {"u"}, {"x0", "x1"}, fit));
  EXPECT_EQ(
      ErrorOf([&] {
        PriorFromStatistics(file, "p.json", {"x1", "x0"}, {"u"}, {"x0", "x1"}, fit);
      }),
      "p.json: state: expected the learner's state inputs x1, x0 (in this order), got x0, x1");
  EXPECT_NE(ErrorOf([&] {
              PriorFromStatistics(file, "p.json", {"x0", "x1"}, {"v"}, {"x0", "x1"}, fit);
            }).find("p.json: action: expected the learner's actions v"),
            std::string::npos);
  FitOptions cubic;
  cubic.degree = 3;
  EXPECT_NE(ErrorOf([&] {
              PriorFromStatistics(file, "p.json", {"x0", "x1"}, {"u"}, {"x0", "x1"}, cubic);
            })
                .find("p.json: basis.spec: expected the learner's library 'poly:3' (19 features), "
                      "got 'poly:2' (9)"),
            std::string::npos);
  FitOptions delta;
  delta.target_mode = TargetMode::kDelta;
  EXPECT_NE(ErrorOf([&] {
              PriorFromStatistics(file, "p.json", {"x0", "x1"}, {"u"}, {"x0", "x1"}, delta);
            }).find("target_mode: expected 'delta'"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              PriorFromStatistics(file, "p.json", {"x0", "x1"}, {"u"}, {"x0", "x1"}, fit, -1.0);
            }).find("prior weight: expected a finite number of samples > 0"),
            std::string::npos);
}

// The prior as an online learner's: its first refit, before any sample, is the batch fit.
TEST(StatisticsFile, APriorFromAFileStartsALearnerAtTheBatchFit) {
  const ModelBuilder builder = PlantedBuilder(200, 4);
  const StatisticsFile file = StatisticsFromJson(StatisticsToJson(StatisticsOf(builder)), "p");
  OnlineLearnerOptions options;
  options.threaded = false;
  options.memory = {MemoryKind::kForgetting, 0.04, 20.0};
  const OnlinePrior prior =
      PriorFromStatistics(file, "p", {"x0", "x1"}, {"u"}, {"x0", "x1"}, options.fit);
  OnlineLearner learner({"x0", "x1"}, {"u"}, {"x0", "x1"}, options, &prior);
  const RefitRecord record = learner.RefitNow();
  ASSERT_TRUE(record.ok) << record.reason;
  learner.Update();
  FitOptions keep;
  keep.keep_constant_inputs = true;
  ModelBuilder batch({"x0", "x1"}, {"u"}, {"x0", "x1"}, keep);
  batch.SetStatistics(builder.statistics(), builder.input_min(), builder.input_max());
  const FeatureModel expected = batch.Fit();
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(learner.model()->data().outputs[i].selected, expected.data().outputs[i].selected);
    EXPECT_TRUE(cml::testing::MatrixNear(learner.model()->data().outputs[i].coefficients,
                                         expected.data().outputs[i].coefficients, 1e-12));
  }
}

}  // namespace
}  // namespace cml::io
