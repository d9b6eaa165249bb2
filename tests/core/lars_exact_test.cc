// The LARS-lasso path against paths computed in exact rational arithmetic, on designs
// with as many or more features than samples, with and without an intercept (the files
// scripts/make_exact_lars_reference.py writes into tests/data/lars_exact; one of them is
// scikit-learn's comparison with R's lars). Every knot must match: the active set in
// entry order, the add and drop events, alpha, the coefficients, RSS and df.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cml/lars.h"
#include "reference_data.h"
#include "test_util.h"

namespace cml {
namespace {

using nlohmann::json;
using testing::ToVector;

constexpr double kEps = std::numeric_limits<double>::epsilon();
// The floating-point path differs from the exact one by the rounding of its linear solves,
// amplified by the conditioning of the active Gram: |delta b| <= kSafety eps cond(G_AA)
// max |b| (first-order perturbation bound of a solve), with kSafety for the rounding that
// accumulates over the steps of a path.
constexpr double kSafety = 100.0;
// RSS = y^T y - b^T (X^T y + c) from the moments carries a rounding error of a few k eps
// y^T y (k <= 30 here).
constexpr double kRssTolerance = 1e-12;

struct Reference {
  json data;
  Eigen::MatrixXd gram;
  Eigen::VectorXd xty;
  double yty = 0.0;
  long n = 0;
};

Reference Load(const std::string& name) {
  Reference r;
  r.data = testing::ReadReference("lars_exact/" + name + ".json");
  const json& rows = r.data["x"];
  Eigen::MatrixXd x(rows.size(), rows[0].size());
  for (Eigen::Index i = 0; i < x.rows(); ++i) x.row(i) = ToVector(rows[i]).transpose();
  Eigen::VectorXd y = ToVector(r.data["y"]);
  if (r.data["intercept"].get<bool>()) {
    x.rowwise() -= x.colwise().mean();
    y.array() -= y.mean();
  }
  r.gram = x.transpose() * x;
  r.xty = x.transpose() * y;
  r.yty = y.squaredNorm();
  r.n = x.rows();
  return r;
}

// Largest condition number of the active Gram over the reference's knots.
double LargestActiveCondition(const Reference& r) {
  double largest = 1.0;
  for (const json& knot : r.data["knots"]) {
    const auto active = knot["active"].get<std::vector<int>>();
    if (active.empty()) continue;
    const Eigen::MatrixXd g = r.gram(active, active);
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(g).singularValues();
    largest = std::max(largest, sv(0) / sv(sv.size() - 1));
  }
  return largest;
}

class ExactPathTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ExactPathTest, EveryKnotMatchesTheExactPath) {
  const Reference r = Load(GetParam());
  LarsOptions options;
  options.centred = r.data["intercept"].get<bool>();
  const LarsPath path = LassoPath(r.gram, r.xty, r.yty, r.n, options);
  const json& knots = r.data["knots"];
  ASSERT_EQ(path.knots.size(), knots.size());

  double scale = 0.0;
  for (const json& knot : knots)
    scale = std::max(scale, ToVector(knot["coefficients"]).lpNorm<Eigen::Infinity>());
  const double tol = kSafety * kEps * LargestActiveCondition(r) * std::max(scale, 1.0);
  const double alpha_tol = tol * r.gram.diagonal().maxCoeff() / static_cast<double>(r.n);
  for (size_t t = 0; t < knots.size(); ++t) {
    SCOPED_TRACE(::testing::Message() << "knot " << t);
    const LarsKnot& knot = path.knots[t];
    EXPECT_EQ(knot.active, knots[t]["active"].get<std::vector<int>>());
    EXPECT_EQ(knot.df, knots[t]["df"].get<int>());
    EXPECT_NEAR(knot.alpha, knots[t]["alpha"].get<double>(), alpha_tol);
    EXPECT_TRUE(testing::MatrixNear(knot.coefficients, ToVector(knots[t]["coefficients"]), tol));
    EXPECT_NEAR(knot.rss, knots[t]["rss"].get<double>(), kRssTolerance * r.yty);
  }
  const json& events = r.data["events"];
  ASSERT_EQ(path.events.size(), events.size());
  for (size_t e = 0; e < events.size(); ++e) {
    EXPECT_EQ(path.events[e].knot, events[e]["knot"].get<int>()) << "event " << e;
    EXPECT_EQ(path.events[e].feature, events[e]["feature"].get<int>()) << "event " << e;
    const bool drop = path.events[e].kind == LarsEvent::Kind::kDrop;
    EXPECT_EQ(drop ? "drop" : "add", events[e]["kind"].get<std::string>()) << "event " << e;
  }
  EXPECT_TRUE(path.set_aside.empty());
}

INSTANTIATE_TEST_SUITE_P(LarsExact, ExactPathTest,
                         ::testing::Values("r_5x5", "int_5x5_u", "int_6x6_u", "int_4x9_u",
                                           "int_5x12_u", "int_5x3_u", "int_7x21_u", "int_8x30_u",
                                           "int_6x6_c", "int_5x9_c", "int_6x4_c", "int_7x7_c",
                                           "int_7x20_c"));

}  // namespace
}  // namespace cml
