#include "cml/io/path_json.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>

#include "cml/fit.h"
#include "io_test_util.h"

namespace cml::io {
namespace {

using cml::testing::ReadFile;
using cml::testing::ScratchDir;

TEST(PathJsonTest, HoldsEveryKnotAndEventExactly) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  constexpr int kRows = 300;
  Eigen::MatrixXd Z(kRows, 3), Y(kRows, 1);
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < 3; ++c) Z(r, c) = normal(rng);
    Y(r, 0) = 2.0 * Z(r, 0) - Z(r, 1) * Z(r, 2) + 0.1 * normal(rng) + 4.0;
  }
  ModelBuilder builder({"a", "b", "c"}, {}, {"y"});
  builder.AddRows(Z, Y);
  const OutputPath path = builder.Path(0);
  ScratchDir dir;
  SavePath(path, dir.File("path.json"));
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir.File("path.json")));

  EXPECT_EQ(j["format"], "cml-lasso-path");
  EXPECT_EQ(j["target"], "y");
  EXPECT_EQ(j["features"].get<std::vector<std::string>>(), path.features);
  ASSERT_EQ(j["knots"].size(), path.path.knots.size());
  for (std::size_t i = 0; i < path.path.knots.size(); ++i) {
    const LarsKnot& knot = path.path.knots[i];
    const nlohmann::json& k = j["knots"][i];
    EXPECT_EQ(k["alpha"].get<double>(), knot.alpha);
    EXPECT_EQ(k["active"].get<std::vector<int>>(), knot.active);
    EXPECT_EQ(k["intercept"].get<double>(), path.intercepts[i]);
    EXPECT_EQ(k["rss"].get<double>(), knot.rss);
    EXPECT_EQ(k["df"].get<int>(), knot.df);
    ASSERT_EQ(k["coefficients"].size(), static_cast<std::size_t>(knot.coefficients.size()));
    for (Eigen::Index m = 0; m < knot.coefficients.size(); ++m) {
      EXPECT_EQ(k["coefficients"][m].get<double>(), knot.coefficients[m]);
    }
  }
  ASSERT_EQ(j["events"].size(), path.path.events.size());
  for (std::size_t e = 0; e < path.path.events.size(); ++e) {
    const LarsEvent& event = path.path.events[e];
    const char* kind = event.kind == LarsEvent::Kind::kAdd ? "add" : "drop";
    EXPECT_EQ(j["events"][e]["knot"].get<int>(), event.knot);
    EXPECT_EQ(j["events"][e][kind].get<int>(), event.feature);
    EXPECT_EQ(j["events"][e]["feature"], path.features[event.feature]);
  }
  // The planted terms enter first.
  EXPECT_EQ(j["events"][0]["feature"], "a");
}

}  // namespace
}  // namespace cml::io
