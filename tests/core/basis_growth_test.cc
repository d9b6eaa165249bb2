// Growing the library from the data (basis_growth.h) on the systems of systems.h.
#include "cml/basis_growth.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "cml/error.h"
#include "cml/io/model_json.h"
#include "systems.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::ErrorOf;
using ::cml::testing::SystemData;

Eigen::MatrixXd Inputs(const SystemData& d) {
  Eigen::MatrixXd Z(d.S.rows(), d.S.cols() + d.A.cols());
  Z << d.S, d.A;
  return Z;
}

GrowthResult Grow(const SystemData& d, const std::string& spec, const GrowthOptions& growth = {}) {
  FitOptions options;
  options.basis = spec;
  return GrowBasis(d.state, d.action, d.state, Inputs(d), d.Y, options, growth);
}

double HeldOutNmse(const FeatureModel& model, const SystemData& d) {
  const auto ws = model.MakeWorkspace();
  Eigen::MatrixXd out(d.S.rows(), model.num_outputs());
  Eigen::VectorXd y(model.num_outputs());
  for (Eigen::Index r = 0; r < d.S.rows(); ++r) {
    model.Predict(d.S.row(r).transpose(), d.A.row(r).transpose(), y, *ws);
    out.row(r) = y.transpose();
  }
  return testing::Nmse(out, d.Y);
}

bool Has(const FeatureModel& model, const char* feature) {
  return model.basis().FindFeature(std::string_view(feature)) >= 0;
}

TEST(BasisGrowth, GearedArmFindsTheProductsOfItsAngles) {
  const SystemData train = testing::GearedArm(2000, 3), test = testing::GearedArm(500, 9);
  const GrowthResult grown = Grow(train, "poly:1 + trig(q1,q2):1");
  const FitSummary& fit = grown.summary;
  // cos(q1 + q2) = cos q1 cos q2 - sin q1 sin q2, both products proposed and added.
  EXPECT_TRUE(Has(grown.model, "cos(q1)*cos(q2)")) << grown.model.data().basis;
  EXPECT_TRUE(Has(grown.model, "sin(q1)*sin(q2)")) << grown.model.data().basis;
  // Round 0 is the starting library; every kept round lowered the summed criterion.
  ASSERT_GE(fit.growth.size(), 2u);
  EXPECT_EQ(fit.growth[0].features, 10);
  EXPECT_EQ(fit.growth[0].added, 0);
  for (std::size_t r = 1; r < fit.growth.size(); ++r) {
    const GrowthRound& g = fit.growth[r];
    EXPECT_LE(g.added, 16);  // 4 per output
    EXPECT_EQ(g.added, static_cast<int>(g.added_features.size()));
    EXPECT_EQ(g.features, fit.growth[r - 1].features + g.added);
    if (g.accepted) {
      EXPECT_LT(g.criterion, fit.growth[r - 1].criterion);
    }
  }
  EXPECT_FALSE(fit.growth_stop.empty());
  // The model is that of the last kept round, and predicts as the exact library does.
  const auto last_kept = std::find_if(fit.growth.rbegin(), fit.growth.rend(),
                                      [](const GrowthRound& g) { return g.accepted; });
  EXPECT_EQ(grown.model.num_features(), last_kept->features);
  FitOptions exact;
  exact.basis = "poly:1 + trig(q1,q2):1 + trig(q1):1 * trig(q2):1";
  ModelBuilder builder(train.state, train.action, train.state, exact);
  builder.AddRows(Inputs(train), train.Y);
  const double nmse_exact = HeldOutNmse(builder.Fit(), test);
  const double nmse_start =
      HeldOutNmse(Grow(train, "poly:1 + trig(q1,q2):1", {1, 0, 10}).model, test);
  EXPECT_LT(HeldOutNmse(grown.model, test), 2 * nmse_exact);
  EXPECT_GT(nmse_start, 100 * nmse_exact);  // max_features 10: nothing added
}

TEST(BasisGrowth, IsDeterministicAndItsModelFileReadsBack) {
  const SystemData train = testing::GearedArm(1000, 4);
  const GrowthResult a = Grow(train, "poly:1 + trig(q1,q2):1");
  const GrowthResult b = Grow(train, "poly:1 + trig(q1,q2):1");
  EXPECT_EQ(a.model.data().basis, b.model.data().basis);
  EXPECT_TRUE((a.model.W().array() == b.model.W().array()).all());
  // The grown library is a specification like any other: the starting one and each feature.
  EXPECT_EQ(a.model.data().basis.rfind("poly:1 + trig(q1,q2):1 + ", 0), 0u) << a.model.data().basis;
  const std::string text = io::ModelToJson(a.model, &a.summary);
  FitSummary fit;
  const auto loaded = io::ModelFromJson(text, "grown.json", &fit);
  const auto& model = dynamic_cast<const FeatureModel&>(*loaded);
  EXPECT_EQ(model.basis().feature_names(), a.model.basis().feature_names());
  EXPECT_TRUE((model.W().array() == a.model.W().array()).all());
  ASSERT_EQ(fit.growth.size(), a.summary.growth.size());
  EXPECT_EQ(fit.growth_stop, a.summary.growth_stop);
  EXPECT_EQ(fit.growth.back().added_features, a.summary.growth.back().added_features);
  EXPECT_EQ(io::ModelToJson(model, &fit), text);
}

TEST(BasisGrowth, TheTrueLibraryHasNothingToAdd) {
  // The pendulum's map is in poly:1 + trig(q):1: no product earns its BIC cost, so the
  // model is the plain fit's, bit for bit.
  const SystemData train = testing::Pendulum(1500, 1);
  const GrowthResult grown = Grow(train, "poly:1 + trig(q):1");
  EXPECT_EQ(grown.model.data().basis, "poly:1 + trig(q):1");
  EXPECT_EQ(grown.summary.growth_stop, kGrowthNoCandidates);
  FitOptions plain;
  plain.basis = "poly:1 + trig(q):1";
  ModelBuilder builder(train.state, train.action, train.state, plain);
  builder.AddRows(Inputs(train), train.Y);
  EXPECT_TRUE((builder.Fit().W().array() == grown.model.W().array()).all());
}

TEST(BasisGrowth, StaysWithinItsBounds) {
  const SystemData train = testing::DoublePendulum(1000, 5);
  GrowthOptions growth;
  growth.max_rounds = 2;
  growth.features_per_round = 3;
  const GrowthResult rounds = Grow(train, "poly:1", growth);
  EXPECT_LE(rounds.summary.growth.size(), 3u);
  for (const GrowthRound& g : rounds.summary.growth) EXPECT_LE(g.added, 3);
  growth = {};
  growth.max_features = 12;
  const GrowthResult capped = Grow(train, "poly:1", growth);
  EXPECT_EQ(capped.model.num_features(), 12);  // 5 to start, 7 added in round 1
  EXPECT_EQ(capped.summary.growth_stop, kGrowthMaxFeatures);
}

TEST(BasisGrowth, NeedsASelectionAndValidOptions) {
  const SystemData train = testing::Pendulum(200, 2);
  FitOptions ridge;
  ridge.method = FitMethod::kRidge;
  EXPECT_NE(ErrorOf([&] {
              GrowBasis(train.state, train.action, train.state, Inputs(train), train.Y, ridge);
            }).find("needs a selection"),
            std::string::npos);
  FitOptions ols;
  ols.criterion = Criterion::kOls;
  EXPECT_THROW(GrowBasis(train.state, train.action, train.state, Inputs(train), train.Y, ols),
               Error);
  GrowthOptions bad;
  bad.max_rounds = 0;
  EXPECT_NE(ErrorOf([&] { Grow(train, "poly:1", bad); }).find("max_rounds >= 1"),
            std::string::npos);
  bad = {};
  bad.min_improvement = -1;
  EXPECT_THROW(Grow(train, "poly:1", bad), Error);
  EXPECT_THROW(GrowBasis(train.state, train.action, train.state, Inputs(train).leftCols(2), train.Y,
                         FitOptions{}),
               Error);
}

}  // namespace
}  // namespace cml
