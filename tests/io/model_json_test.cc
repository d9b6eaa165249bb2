#include "cml/io/model_json.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "cml/error.h"
#include "cml/fit.h"
#include "io_test_util.h"

namespace cml::io {
namespace {

using cml::testing::ReadFile;
using cml::testing::ScratchDir;
using cml::testing::WriteFile;

// A model fitted on a planted sparse system (seeded), with one constant input dropped.
ForwardModel PlantedModel(TargetMode mode = TargetMode::kNext) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  constexpr int kRows = 400;
  Eigen::MatrixXd Z(kRows, 5), Y(kRows, 3);
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < 4; ++c) Z(r, c) = normal(rng);
    Z(r, 4) = 1.0;  // constant action: set aside
    Y(r, 0) = 0.9 * Z(r, 0) + 0.5 * Z(r, 3) + 0.01 * normal(rng);
    Y(r, 1) = 0.8 * Z(r, 1) - 0.3 * Z(r, 0) * Z(r, 3) + 0.01 * normal(rng);
    Y(r, 2) = 0.7 * Z(r, 2) + 0.2 * Z(r, 1) * Z(r, 1) + 0.01 * normal(rng);
  }
  FitOptions options;
  options.target_mode = mode;
  ModelBuilder builder({"x", "y", "w"}, {"u", "brake"}, {"x", "y", "w"}, options);
  builder.AddRows(Z, Y);
  return builder.Fit();
}

nlohmann::json SavedJson(const ForwardModel& model) {
  return nlohmann::json::parse(ModelToJson(model));
}

// The error LoadModel gives for a file holding text ("" if none).
std::string LoadError(const std::string& text) {
  ScratchDir dir;
  const std::string path = dir.File("model.json");
  WriteFile(path, text);
  try {
    LoadModel(path);
  } catch (const Error& e) {
    std::string what = e.what();
    return what.substr(what.find("model.json"));
  }
  return "";
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(ModelJsonTest, RoundTripIsBitExact) {
  const ForwardModel model = PlantedModel();
  ASSERT_EQ(model.data().dropped.size(), 1u);
  ScratchDir dir;
  const std::string path = dir.File("model.json");
  SaveModel(model, path);
  const ForwardModel loaded = LoadModel(path);

  // Every number reads back as the same double.
  const ForwardModelData& a = model.data();
  const ForwardModelData& b = loaded.data();
  EXPECT_EQ(a.state, b.state);
  EXPECT_EQ(a.action, b.action);
  EXPECT_EQ(b.dropped[0].name, "brake");
  EXPECT_EQ(a.dropped[0].reason, b.dropped[0].reason);
  EXPECT_EQ(a.degree, b.degree);
  EXPECT_EQ(a.criterion, b.criterion);
  EXPECT_EQ(a.samples, b.samples);
  EXPECT_TRUE((loaded.W().array() == model.W().array()).all());
  EXPECT_TRUE((loaded.b().array() == model.b().array()).all());
  EXPECT_TRUE((a.noise_covariance.array() == b.noise_covariance.array()).all());
  EXPECT_TRUE((a.input_min.array() == b.input_min.array()).all());
  EXPECT_TRUE((a.input_max.array() == b.input_max.array()).all());
  for (int i = 0; i < model.num_outputs(); ++i) {
    EXPECT_EQ(a.outputs[i].selected, b.outputs[i].selected);
    EXPECT_EQ(a.outputs[i].criterion_value, b.outputs[i].criterion_value);
    EXPECT_EQ(a.outputs[i].alpha, b.outputs[i].alpha);
    EXPECT_EQ(a.outputs[i].rss, b.outputs[i].rss);
    EXPECT_EQ(a.outputs[i].r2, b.outputs[i].r2);
    EXPECT_EQ(a.outputs[i].knots, b.outputs[i].knots);
  }
  EXPECT_EQ(ModelToJson(loaded), ReadFile(path));

  // Predictions and Jacobians at random points are identical bit for bit.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uniform(-3.0, 3.0);
  auto ws_a = model.MakeWorkspace();
  auto ws_b = loaded.MakeWorkspace();
  Eigen::VectorXd s(model.num_state()), u(model.num_action());
  Eigen::VectorXd ya(model.num_outputs()), yb(model.num_outputs());
  Eigen::MatrixXd ja(model.num_outputs(), model.num_state()), jb(ja.rows(), ja.cols());
  for (int trial = 0; trial < 50; ++trial) {
    for (Eigen::Index j = 0; j < s.size(); ++j) s[j] = uniform(rng);
    for (Eigen::Index j = 0; j < u.size(); ++j) u[j] = uniform(rng);
    model.Predict(s, u, ya, ws_a);
    loaded.Predict(s, u, yb, ws_b);
    ASSERT_TRUE((ya.array() == yb.array()).all()) << ya.transpose() << "\n" << yb.transpose();
    model.JacobianState(s, u, ja, ws_a);
    loaded.JacobianState(s, u, jb, ws_b);
    ASSERT_TRUE((ja.array() == jb.array()).all());
  }
}

TEST(ModelJsonTest, FileHoldsEveryDocumentedField) {
  const nlohmann::json j = SavedJson(PlantedModel(TargetMode::kDelta));
  EXPECT_EQ(j["format"], "cml-forward-model");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["target_mode"], "delta");
  EXPECT_EQ(j["basis"]["kind"], "polynomial");
  EXPECT_EQ(j["basis"]["features"].size(), 14u);                     // 4 kept inputs at degree 2
  EXPECT_EQ(j["basis"]["powers"][5], (nlohmann::json{1, 1, 0, 0}));  // x*y
  EXPECT_EQ(j["outputs"][0]["coefficients"].size(), 14u);
  for (const char* key :
       {"target", "intercept", "selected", "criterion_value", "alpha", "rss", "r2", "knots"}) {
    EXPECT_TRUE(j["outputs"][2].contains(key)) << key;
  }
  EXPECT_EQ(j["training"]["min"].size(), 4u);
  for (const char* key : {"read", "features", "gram", "paths", "total"}) {
    EXPECT_TRUE(j["timing_s"].contains(key)) << key;
  }
}

TEST(ModelJsonTest, TruncatedFileGivesLineAndColumn) {
  const std::string text = ModelToJson(PlantedModel());
  const std::string e = LoadError(text.substr(0, text.size() / 2));
  EXPECT_TRUE(Contains(e, "not valid JSON")) << e;
  // model.json:<line>:<column>:
  EXPECT_EQ(std::count(e.begin(), e.begin() + e.find(": "), ':'), 2) << e;
  EXPECT_TRUE(Contains(LoadError(""), "model.json:1:1: not valid JSON")) << LoadError("");
}

TEST(ModelJsonTest, SyntaxErrorPointsAtTheLine) {
  std::string text = ModelToJson(PlantedModel());
  // Break the third line.
  const std::size_t line3 = text.find('\n', text.find('\n') + 1) + 1;
  text.insert(line3 + 2, "}");
  const std::string e = LoadError(text);
  EXPECT_TRUE(Contains(e, "model.json:3:")) << e;
}

TEST(ModelJsonTest, AlteredValueType) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["outputs"][1]["coefficients"][3] = "0.5";
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "outputs[1].coefficients[3]: expected a number, got a string")) << e;
}

TEST(ModelJsonTest, MissingField) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["outputs"][2].erase("rss");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "outputs[2].rss: missing field"))
      << LoadError(j.dump());
  j = SavedJson(PlantedModel());
  j.erase("noise_covariance");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "noise_covariance: missing field"));
  j = SavedJson(PlantedModel());
  j["training"]["max"].erase("y");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "training.max.y: missing field"));
}

TEST(ModelJsonTest, ActionKindsRoundTripAndAreOptional) {
  // Set by name: the fit set "brake" aside, so only "u" is in the model
  const ForwardModel model =
      WithActionKinds(PlantedModel(), {"brake", "u"}, {ActionKind::kVelocity, ActionKind::kTorque});
  ASSERT_EQ(model.data().action_kinds, std::vector<ActionKind>{ActionKind::kTorque});
  nlohmann::json j = SavedJson(model);
  EXPECT_EQ(j["action_kinds"], nlohmann::json::array({"torque"}));
  EXPECT_EQ(ModelFromJson(j.dump(), "m.json").data().action_kinds, model.data().action_kinds);

  // Without the field every action is a velocity reference; a bad kind names its place
  j.erase("action_kinds");
  EXPECT_EQ(ModelFromJson(j.dump(), "m.json").data().action_kinds,
            std::vector<ActionKind>{ActionKind::kVelocity});
  j["action_kinds"] = {"thrust"};
  std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e,
                       "action_kinds[0]: action kind: expected 'velocity' or 'torque', got "
                       "'thrust'"))
      << e;
  j["action_kinds"] = {"torque", "torque"};
  e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "action_kinds: expected 1 kinds (one per action), got 2")) << e;
}

TEST(ModelJsonTest, LoadsAVersionOneFileOfTheFirstRelease) {
  // Written by `cml fit` before action kinds existed (tests/data/model_v1.json)
  const ForwardModel model = LoadModel(std::string(CML_TEST_DATA_DIR) + "/model_v1.json");
  EXPECT_EQ(model.data().action, std::vector<std::string>{"tau"});
  EXPECT_EQ(model.data().action_kinds, std::vector<ActionKind>{ActionKind::kVelocity});
}

TEST(ModelJsonTest, OtherVersion) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["version"] = 2;
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(
      Contains(e, "version: model file version 2 is not supported; this cml reads version 1"))
      << e;
  j["version"] = "1";
  EXPECT_TRUE(Contains(LoadError(j.dump()), "version: expected an integer, got a string"));
}

TEST(ModelJsonTest, OtherFormat) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["format"] = "cml-lasso-path";
  EXPECT_TRUE(Contains(LoadError(j.dump()), "format: expected \"cml-forward-model\""));
  EXPECT_TRUE(Contains(LoadError("[1, 2]"), "expected a JSON object"));
}

TEST(ModelJsonTest, WrongSizes) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["outputs"][0]["coefficients"].erase(0);
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "outputs[0].coefficients: expected 14 entries, got 13")) << e;
  j = SavedJson(PlantedModel());
  j["noise_covariance"][1].push_back(0.0);
  EXPECT_TRUE(Contains(LoadError(j.dump()), "noise_covariance[1]: expected 3 entries, got 4"));
}

TEST(ModelJsonTest, PowersMustMatchTheBasis) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["basis"]["powers"][5] = {2, 0, 0, 0};
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "basis.powers[5][0]: exponent 2 does not match")) << e;
  j = SavedJson(PlantedModel());
  j["basis"]["features"][0] = "speed";
  EXPECT_TRUE(Contains(LoadError(j.dump()), "basis.features[0]: expected \"x\", got \"speed\""));
  j = SavedJson(PlantedModel());
  j["basis"]["degree"] = 3;
  EXPECT_TRUE(Contains(LoadError(j.dump()), "basis.features: expected 34 entries"));
}

TEST(ModelJsonTest, NonFiniteNumber) {
  std::string text = ModelToJson(PlantedModel());
  const std::string key = "\"intercept\": ";
  const std::size_t at = text.find(key) + key.size();
  text.replace(at, text.find(',', at) - at, "1e999");
  const std::string e = LoadError(text);
  const auto [line, column] = [&] {
    const long l =
        static_cast<long>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n')) + 1;
    return std::pair<long, long>(l, static_cast<long>(at - text.rfind('\n', at)));
  }();
  EXPECT_TRUE(Contains(e, "model.json:" + std::to_string(line) + ":" + std::to_string(column) +
                              ": not valid JSON (number '1e999' is out of the range of a double)"))
      << e;
}

TEST(ModelJsonTest, BadSelectedIndex) {
  nlohmann::json j = SavedJson(PlantedModel());
  j["outputs"][0]["selected"].push_back(99);
  EXPECT_TRUE(Contains(LoadError(j.dump()), "feature index 99 >= 14"));
}

TEST(ModelJsonTest, MissingFile) {
  ScratchDir dir;
  EXPECT_THROW(LoadModel(dir.File("none.json")), Error);
}

}  // namespace
}  // namespace cml::io
