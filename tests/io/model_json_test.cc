#include "cml/io/model_json.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "cml/error.h"
#include "cml/fit.h"
#include "cml/lwpr.h"
#include "io_test_util.h"

namespace cml::io {
namespace {

using cml::testing::ReadFile;
using cml::testing::ScratchDir;
using cml::testing::WriteFile;

// A model and the summary of its fit.
struct Fitted {
  FeatureModel model;
  FitSummary fit;
};

// A model fitted on a planted sparse system (seeded), with one constant input dropped;
// "u" is a torque.
Fitted PlantedFit(TargetMode mode = TargetMode::kNext, FitMethod method = FitMethod::kLasso) {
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
  options.method = method;
  options.target_mode = mode;
  options.action_kinds = {ActionKind::kTorque, ActionKind::kVelocity};
  ModelBuilder builder({"x", "y", "w"}, {"u", "brake"}, {"x", "y", "w"}, options);
  builder.AddRows(Z, Y);
  FitSummary fit;
  FeatureModel model = builder.Fit(&fit);
  return {std::move(model), std::move(fit)};
}

FeatureModel PlantedModel(TargetMode mode = TargetMode::kNext) { return PlantedFit(mode).model; }

// The file of the planted model with its fit summary, as JSON.
nlohmann::json SavedJson(TargetMode mode = TargetMode::kNext) {
  const Fitted fitted = PlantedFit(mode);
  return nlohmann::json::parse(ModelToJson(fitted.model, &fitted.fit));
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
  const Fitted fitted = PlantedFit();
  const FeatureModel& model = fitted.model;
  ASSERT_EQ(fitted.fit.dropped.size(), 1u);
  ScratchDir dir;
  const std::string path = dir.File("model.json");
  SaveModel(model, path, &fitted.fit);
  FitSummary fit;
  const FeatureModel loaded = LoadModelOf<FeatureModel>(path, &fit);

  // Every number reads back as the same double.
  const FeatureModelData& a = model.data();
  const FeatureModelData& b = loaded.data();
  EXPECT_EQ(a.state, b.state);
  EXPECT_EQ(a.action, b.action);
  EXPECT_EQ(a.action_kinds, b.action_kinds);
  EXPECT_EQ(fit.dropped[0].name, "brake");
  EXPECT_EQ(fit.dropped[0].reason, fitted.fit.dropped[0].reason);
  EXPECT_EQ(a.degree, b.degree);
  EXPECT_EQ(fit.criterion, fitted.fit.criterion);
  EXPECT_EQ(fit.standardize, fitted.fit.standardize);
  EXPECT_EQ(fit.samples, fitted.fit.samples);
  EXPECT_EQ(fit.timing.total, fitted.fit.timing.total);
  EXPECT_TRUE((loaded.W().array() == model.W().array()).all());
  EXPECT_TRUE((loaded.b().array() == model.b().array()).all());
  EXPECT_TRUE((a.noise_covariance.array() == b.noise_covariance.array()).all());
  EXPECT_TRUE((a.input_min.array() == b.input_min.array()).all());
  EXPECT_TRUE((a.input_max.array() == b.input_max.array()).all());
  for (int i = 0; i < model.num_outputs(); ++i) {
    const OutputFit& was = fitted.fit.outputs[i];
    const OutputFit& is = fit.outputs[i];
    EXPECT_EQ(a.outputs[i].selected, b.outputs[i].selected);
    EXPECT_EQ(is.target, was.target);
    EXPECT_EQ(is.criterion_value, was.criterion_value);
    EXPECT_EQ(is.alpha, was.alpha);
    EXPECT_EQ(is.rss, was.rss);
    EXPECT_EQ(is.r2, was.r2);
    EXPECT_EQ(is.knots, was.knots);
  }
  EXPECT_EQ(ModelToJson(loaded, &fit), ReadFile(path));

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
    model.Predict(s, u, ya, *ws_a);
    loaded.Predict(s, u, yb, *ws_b);
    ASSERT_TRUE((ya.array() == yb.array()).all()) << ya.transpose() << "\n" << yb.transpose();
    model.JacobianState(s, u, ja, *ws_a);
    loaded.JacobianState(s, u, jb, *ws_b);
    ASSERT_TRUE((ja.array() == jb.array()).all());
  }
}

// A ridge fit's file names its method and each output's penalty and degrees of freedom,
// and reads back bit for bit: the model, the summary, and the same text again.
TEST(ModelJsonTest, RidgeFitRoundTripsBitForBit) {
  const Fitted fitted = PlantedFit(TargetMode::kNext, FitMethod::kRidge);
  const std::string text = ModelToJson(fitted.model, &fitted.fit);
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["fit"]["method"], "ridge");
  EXPECT_EQ(j["fit"]["criterion"], "gcv");
  for (const auto& out : j["fit"]["outputs"]) {
    EXPECT_TRUE(out.contains("df") && out.contains("alpha") && !out.contains("knots")) << out;
  }
  FitSummary fit;
  const std::unique_ptr<ForwardModel> loaded = ModelFromJson(text, "ridge.json", &fit);
  EXPECT_EQ(ModelToJson(*loaded, &fit), text);
  EXPECT_EQ(fit.method, FitMethod::kRidge);
  ASSERT_EQ(fit.outputs.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(fit.outputs[i].alpha, fitted.fit.outputs[i].alpha);
    EXPECT_EQ(fit.outputs[i].df, fitted.fit.outputs[i].df);
    EXPECT_EQ(fit.outputs[i].criterion_value, fitted.fit.outputs[i].criterion_value);
  }
  const auto& model = dynamic_cast<const FeatureModel&>(*loaded);
  EXPECT_EQ(model.W(), fitted.model.W());
  EXPECT_EQ(model.b(), fitted.model.b());

  // A lasso fit's file has neither (as before ridge existed).
  const nlohmann::json lasso = SavedJson();
  EXPECT_FALSE(lasso["fit"].contains("method"));
  EXPECT_FALSE(lasso["fit"]["outputs"][0].contains("df"));
}

TEST(ModelJsonTest, RidgeFitFieldsAreChecked) {
  const Fitted fitted = PlantedFit(TargetMode::kNext, FitMethod::kRidge);
  nlohmann::json j = nlohmann::json::parse(ModelToJson(fitted.model, &fitted.fit));
  nlohmann::json bad = j;
  bad["fit"]["criterion"] = "bic";
  EXPECT_TRUE(Contains(LoadError(bad.dump()),
                       "fit.criterion: expected \"gcv\" for a ridge fit, got \"bic\""))
      << LoadError(bad.dump());
  bad = j;
  bad["fit"]["method"] = "elastic-net";
  EXPECT_TRUE(Contains(LoadError(bad.dump()),
                       "fit.method: fit method: expected one of lasso, ridge, got 'elastic-net'"))
      << LoadError(bad.dump());
  bad = j;
  bad["fit"]["outputs"][1].erase("df");
  EXPECT_TRUE(Contains(LoadError(bad.dump()), "fit.outputs[1].df")) << LoadError(bad.dump());
}

TEST(ModelJsonTest, FileHoldsEveryDocumentedField) {
  const nlohmann::json j = SavedJson(TargetMode::kDelta);
  EXPECT_EQ(j["format"], "cml-forward-model");
  EXPECT_EQ(j["version"], 2);
  EXPECT_EQ(j["kind"], "linear-features");
  EXPECT_EQ(j["action_kinds"], nlohmann::json::array({"torque"}));
  EXPECT_EQ(j["target_mode"], "delta");
  EXPECT_EQ(j["basis"]["kind"], "polynomial");
  EXPECT_EQ(j["basis"]["features"].size(), 14u);                     // 4 kept inputs at degree 2
  EXPECT_EQ(j["basis"]["powers"][5], (nlohmann::json{1, 1, 0, 0}));  // x*y
  EXPECT_EQ(j["outputs"][0]["coefficients"].size(), 14u);
  for (const char* key : {"target", "intercept", "coefficients", "selected"}) {
    EXPECT_TRUE(j["outputs"][2].contains(key)) << key;
  }
  EXPECT_EQ(j["outputs"][2].size(), 4u);
  EXPECT_EQ(j["training"]["min"].size(), 4u);
  // The fit's provenance, apart from the model.
  const nlohmann::json& fit = j["fit"];
  EXPECT_EQ(fit["criterion"], "bic");
  EXPECT_EQ(fit["standardize"], true);
  EXPECT_EQ(fit["dropped"], nlohmann::json::parse(R"([{"name": "brake", "reason": "constant"}])"));
  EXPECT_EQ(fit["samples"], 400);
  EXPECT_EQ(fit["outputs"].size(), 3u);
  for (const char* key : {"criterion_value", "alpha", "rss", "r2", "knots"}) {
    EXPECT_TRUE(fit["outputs"][2].contains(key)) << key;
  }
  for (const char* key : {"read", "features", "gram", "paths", "total"}) {
    EXPECT_TRUE(fit["timing_s"].contains(key)) << key;
  }
}

TEST(ModelJsonTest, TheFitSummaryIsOptional) {
  // A model without one (made by hand, or by another tool) loads; its summary reads empty.
  const FeatureModel model = PlantedModel();
  const std::string text = ModelToJson(model);
  EXPECT_FALSE(nlohmann::json::parse(text).contains("fit"));
  FitSummary fit = PlantedFit().fit;
  const std::unique_ptr<ForwardModel> loaded = ModelFromJson(text, "m.json", &fit);
  EXPECT_TRUE(fit.outputs.empty());
  EXPECT_EQ(ModelToJson(*loaded), text);
  // When present, every field of it is required.
  nlohmann::json j = SavedJson();
  j["fit"]["outputs"][1].erase("alpha");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "fit.outputs[1].alpha: missing field"))
      << LoadError(j.dump());
  j = SavedJson();
  j["fit"]["outputs"].erase(0);
  EXPECT_TRUE(Contains(LoadError(j.dump()), "fit.outputs: expected 3 entries, got 2"));
  j = SavedJson();
  j["fit"]["timing_s"].erase("gram");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "fit.timing_s.gram: missing field"));
}

TEST(ModelJsonTest, LoadingDispatchesOnTheKind) {
  nlohmann::json j = SavedJson();
  j["kind"] = "gaussian-process";
  std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(
      e, "kind: unknown model kind \"gaussian-process\"; this cml reads linear-features, lwpr"))
      << e;
  j.erase("kind");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "kind: missing field"));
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
  nlohmann::json j = SavedJson();
  j["outputs"][1]["coefficients"][3] = "0.5";
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "outputs[1].coefficients[3]: expected a number, got a string")) << e;
}

TEST(ModelJsonTest, MissingField) {
  nlohmann::json j = SavedJson();
  j["outputs"][2].erase("intercept");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "outputs[2].intercept: missing field"))
      << LoadError(j.dump());
  j = SavedJson();
  j.erase("noise_covariance");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "noise_covariance: missing field"));
  j = SavedJson();
  j["training"]["max"].erase("y");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "training.max.y: missing field"));
}

TEST(ModelJsonTest, ActionKindsRoundTripAndAreOptional) {
  // Given per action to the fit: it set "brake" aside, so only "u" (a torque) is in the model
  const FeatureModel model = PlantedModel();
  ASSERT_EQ(model.action_kinds(), std::vector<ActionKind>{ActionKind::kTorque});
  nlohmann::json j = SavedJson();
  EXPECT_EQ(j["action_kinds"], nlohmann::json::array({"torque"}));
  EXPECT_EQ(ModelFromJson(j.dump(), "m.json")->action_kinds(), model.action_kinds());

  // Without the field every action is a velocity reference; a bad kind names its place
  j.erase("action_kinds");
  EXPECT_EQ(ModelFromJson(j.dump(), "m.json")->action_kinds(),
            std::vector<ActionKind>{ActionKind::kVelocity});
  j["action_kinds"] = {"thrust"};
  std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e,
                       "action_kinds[0]: action kind: expected one of velocity, torque, got "
                       "'thrust'"))
      << e;
  j["action_kinds"] = {"torque", "torque"};
  e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "action_kinds: expected 1 kinds (one per action), got 2")) << e;
}

TEST(ModelJsonTest, LoadsVersionOneFiles) {
  // Written by `cml fit` before action kinds existed (tests/data/model_v1.json) and by the
  // last version 1 release (model_v1_paper.json, the paper's model): the provenance
  // spread over the file reads into the fit summary.
  FitSummary fit;
  const FeatureModel model =
      LoadModelOf<FeatureModel>(std::string(CML_TEST_DATA_DIR) + "/model_v1.json", &fit);
  EXPECT_EQ(model.data().action, std::vector<std::string>{"tau"});
  EXPECT_EQ(model.data().action_kinds, std::vector<ActionKind>{ActionKind::kVelocity});
  EXPECT_EQ(fit.criterion, Criterion::kBic);
  EXPECT_EQ(fit.samples, 199);
  ASSERT_EQ(fit.outputs.size(), 2u);
  EXPECT_EQ(fit.outputs[1].target, model.output_names()[1]);
  EXPECT_GT(fit.outputs[1].r2, 0.9);

  const std::string paper = std::string(CML_TEST_DATA_DIR) + "/model_v1_paper.json";
  const nlohmann::json v1 = nlohmann::json::parse(ReadFile(paper));
  ASSERT_EQ(v1["version"], 1);
  const FeatureModel loaded = LoadModelOf<FeatureModel>(paper, &fit);
  EXPECT_EQ(loaded.num_features(), 90);
  EXPECT_EQ(fit.dropped.size(), v1["dropped"].size());
  EXPECT_EQ(fit.timing.total, v1["timing_s"]["total"].get<double>());
  for (std::size_t i = 0; i < v1["outputs"].size(); ++i) {
    const nlohmann::json& out = v1["outputs"][i];
    EXPECT_EQ(fit.outputs[i].alpha, out["alpha"].get<double>());
    EXPECT_EQ(fit.outputs[i].knots, out["knots"].get<int>());
    EXPECT_EQ(loaded.data().outputs[i].selected, out["selected"].get<std::vector<int>>());
    for (std::size_t m = 0; m < out["coefficients"].size(); ++m) {
      ASSERT_EQ(loaded.W()(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(m)),
                out["coefficients"][m].get<double>());
    }
  }
  // Saved again it is a version 2 file with the same numbers.
  const nlohmann::json v2 = nlohmann::json::parse(ModelToJson(loaded, &fit));
  EXPECT_EQ(v2["version"], 2);
  EXPECT_EQ(v2["outputs"][3]["coefficients"], v1["outputs"][3]["coefficients"]);
  EXPECT_EQ(v2["fit"]["outputs"][3]["criterion_value"], v1["outputs"][3]["criterion_value"]);
  EXPECT_EQ(v2["fit"]["samples"], v1["training"]["samples"]);
}

// A model class without a file format: one output, a constant prediction.
class ConstantModel final : public ForwardModel {
 public:
  static constexpr const char* kKind = "constant";
  ConstantModel() : ForwardModel({{"x"}, {}, {}, {"x"}, {}, {}, {}}) {}
  const char* kind() const override { return kKind; }
  std::unique_ptr<ModelWorkspace> MakeWorkspace() const override {
    return std::make_unique<Workspace>(*this);
  }

 private:
  struct Workspace : ModelWorkspace {
    explicit Workspace(const ForwardModel& owner) : ModelWorkspace(owner) {}
  };
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>&, const Eigen::Ref<const Eigen::VectorXd>&,
                 Eigen::Ref<Eigen::VectorXd> y, ModelWorkspace&) const override {
    y.setZero();
  }
  void DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>&,
                        const Eigen::Ref<const Eigen::VectorXd>&, Eigen::Ref<Eigen::MatrixXd> J,
                        ModelWorkspace&) const override {
    J.setZero();
  }
  void DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>&,
                       const Eigen::Ref<const Eigen::VectorXd>&, Eigen::Ref<Eigen::MatrixXd> J,
                       ModelWorkspace&) const override {
    J.setZero();
  }
};

TEST(ModelJsonTest, KindsAreNamedWhenTheyDiffer) {
  // Saving a class without a file format, and loading a file as the wrong class.
  try {
    ModelToJson(ConstantModel());
    ADD_FAILURE() << "saved a kind without a file format";
  } catch (const Error& e) {
    EXPECT_TRUE(Contains(e.what(), "model kind 'constant' has no file format")) << e.what();
  }
  ScratchDir dir;
  const std::string path = dir.File("model.json");
  SaveModel(PlantedModel(), path);
  try {
    LoadModelOf<ConstantModel>(path);
    ADD_FAILURE() << "loaded as another kind";
  } catch (const Error& e) {
    EXPECT_TRUE(Contains(e.what(), "kind: expected \"constant\", got \"linear-features\""))
        << e.what();
  }
}

TEST(ModelJsonTest, OtherVersion) {
  nlohmann::json j = SavedJson();
  j["version"] = 3;
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e,
                       "version: model file version 3 is not supported; this cml reads versions "
                       "1 to 2, of kinds linear-features, lwpr"))
      << e;
  j["version"] = "1";
  EXPECT_TRUE(Contains(LoadError(j.dump()), "version: expected an integer, got a string"));
}

TEST(ModelJsonTest, OtherFormat) {
  nlohmann::json j = SavedJson();
  j["format"] = "cml-lasso-path";
  EXPECT_TRUE(Contains(LoadError(j.dump()), "format: expected \"cml-forward-model\""));
  EXPECT_TRUE(Contains(LoadError("[1, 2]"), "expected a JSON object"));
}

TEST(ModelJsonTest, WrongSizes) {
  nlohmann::json j = SavedJson();
  j["outputs"][0]["coefficients"].erase(0);
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "outputs[0].coefficients: expected 14 entries, got 13")) << e;
  j = SavedJson();
  j["noise_covariance"][1].push_back(0.0);
  EXPECT_TRUE(Contains(LoadError(j.dump()), "noise_covariance[1]: expected 3 entries, got 4"));
}

TEST(ModelJsonTest, PowersMustMatchTheBasis) {
  nlohmann::json j = SavedJson();
  j["basis"]["powers"][5] = {2, 0, 0, 0};
  const std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "basis.powers[5][0]: exponent 2 does not match")) << e;
  j = SavedJson();
  j["basis"]["features"][0] = "speed";
  EXPECT_TRUE(Contains(LoadError(j.dump()), "basis.features[0]: expected \"x\", got \"speed\""));
  j = SavedJson();
  j["basis"]["degree"] = 3;
  EXPECT_TRUE(Contains(LoadError(j.dump()), "basis.features: expected 34 entries"));
}

// A model of another library (a pendulum-like system in sin and cos, the brake constant and
// set aside): the file holds the library's specification over the kept inputs and its
// feature names, no powers, and reads back bit for bit.
Fitted LibraryFit() {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> normal;
  constexpr int kRows = 400;
  Eigen::MatrixXd Z(kRows, 5), Y(kRows, 3);
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < 4; ++c) Z(r, c) = 1.5 * normal(rng);
    Z(r, 4) = 1.0;
    Y(r, 0) = 0.9 * Z(r, 0) + 0.5 * std::sin(Z(r, 0)) * Z(r, 3) + 0.01 * normal(rng);
    Y(r, 1) = 0.8 * Z(r, 1) - 0.3 * std::cos(Z(r, 1)) + 0.01 * normal(rng);
    Y(r, 2) = 0.7 * Z(r, 2) + 0.2 * Z(r, 1) * Z(r, 3) + 0.01 * normal(rng);
  }
  FitOptions options;
  options.basis = "poly:2 + trig(x,y,brake):1 * poly(u, brake):1 + trig(y):1";
  ModelBuilder builder({"x", "y", "w"}, {"u", "brake"}, {"x", "y", "w"}, options);
  builder.AddRows(Z, Y);
  FitSummary fit;
  FeatureModel model = builder.Fit(&fit);
  return {std::move(model), std::move(fit)};
}

TEST(ModelJsonTest, LibraryFileRoundTripsBitForBit) {
  const Fitted fitted = LibraryFit();
  const FeatureModel& model = fitted.model;
  // The brake is set aside, and with it its variables in the specification.
  EXPECT_EQ(model.data().basis, "poly:2 + trig(x,y):1*poly(u):1 + trig(y):1");
  EXPECT_EQ(model.data().degree, 0);
  const std::string text = ModelToJson(model, &fitted.fit);
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["basis"]["kind"], "library");
  EXPECT_EQ(j["basis"]["spec"], model.data().basis);
  EXPECT_EQ(j["basis"]["features"].size(), static_cast<std::size_t>(model.num_features()));
  EXPECT_EQ(j["basis"]["features"][14], "sin(x)*u");
  EXPECT_FALSE(j["basis"].contains("powers"));
  EXPECT_FALSE(j["basis"].contains("degree"));
  const std::unique_ptr<ForwardModel> loaded = ModelFromJson(text, "model.json");
  const auto& back = dynamic_cast<const FeatureModel&>(*loaded);
  EXPECT_EQ(back.basis().feature_names(), model.basis().feature_names());
  EXPECT_TRUE((back.W().array() == model.W().array()).all());
  EXPECT_EQ(ModelToJson(back, &fitted.fit), text);
  // The true terms are found (among others of noise size).
  const auto coefficient = [&](int output, const char* name) {
    return model.W()(output, model.basis().FindFeature(std::string_view(name)));
  };
  EXPECT_NEAR(coefficient(0, "sin(x)*u"), 0.5, 0.01);
  EXPECT_NEAR(coefficient(1, "cos(y)"), -0.3, 0.01);
  auto ws_a = model.MakeWorkspace();
  auto ws_b = back.MakeWorkspace();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uniform(-3.0, 3.0);
  Eigen::VectorXd s(3), u(1), ya(3), yb(3);
  Eigen::MatrixXd ja(3, 1), jb(3, 1);
  for (int trial = 0; trial < 20; ++trial) {
    for (int i = 0; i < 3; ++i) s[i] = uniform(rng);
    u[0] = uniform(rng);
    model.Predict(s, u, ya, *ws_a);
    back.Predict(s, u, yb, *ws_b);
    EXPECT_TRUE((ya.array() == yb.array()).all());
    model.JacobianAction(s, u, ja, *ws_a);
    back.JacobianAction(s, u, jb, *ws_b);
    EXPECT_TRUE((ja.array() == jb.array()).all());
  }
}

TEST(ModelJsonTest, LibraryFieldsAreChecked) {
  const Fitted fitted = LibraryFit();
  const nlohmann::json saved = nlohmann::json::parse(ModelToJson(fitted.model, &fitted.fit));
  nlohmann::json j = saved;
  j["basis"]["kind"] = "spline";
  std::string e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e,
                       "basis.kind: unknown feature library kind \"spline\"; this cml reads "
                       "\"polynomial\" and \"library\""))
      << e;
  j = saved;
  j["basis"]["spec"] = "poly:2 + trig(zz):1";
  e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e,
                       "basis.spec: basis 'poly:2 + trig(zz):1', column 15: unknown variable "
                       "'zz' (the inputs are x, y, w, u)"))
      << e;
  j = saved;
  j["basis"]["spec"] = "poly:2 + trig(x,y):1*poly(u):1";  // one part fewer
  e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "basis.features: expected 18 entries, got 20")) << e;
  j = saved;
  j["basis"]["features"][14] = "u*sin(x)";
  e = LoadError(j.dump());
  EXPECT_TRUE(Contains(e, "basis.features[14]: expected \"sin(x)*u\", got \"u*sin(x)\"")) << e;
  j = saved;
  j["basis"].erase("spec");
  EXPECT_TRUE(Contains(LoadError(j.dump()), "basis.spec")) << LoadError(j.dump());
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
  nlohmann::json j = SavedJson();
  j["outputs"][0]["selected"].push_back(99);
  EXPECT_TRUE(Contains(LoadError(j.dump()), "feature index 99 >= 14"));
}

TEST(ModelJsonTest, MissingFile) {
  ScratchDir dir;
  EXPECT_THROW(LoadModel(dir.File("none.json")), Error);
}

// Samples of a smooth map of (s, a) to two outputs, and an LWPR (full metrics, meta
// learning: every part of its state in use) learned from them.
void LwprData(std::uint64_t seed, Eigen::MatrixXd& Z, Eigen::MatrixXd& Y) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Z.resize(300, 2);
  Y.resize(300, 2);
  for (int t = 0; t < 300; ++t) {
    Z(t, 0) = uniform(rng);
    Z(t, 1) = uniform(rng);
    Y(t, 0) = std::sin(2 * Z(t, 0)) + Z(t, 1);
    Y(t, 1) = Z(t, 0) * Z(t, 1);
  }
}
LwprModel SmallLwpr() {
  Eigen::MatrixXd Z, Y;
  LwprData(1, Z, Y);
  LwprOptions o;
  o.diag_only = false;
  o.meta = true;
  o.init_D = Eigen::MatrixXd::Constant(1, 1, 4.0);
  Lwpr lwpr(2, 2, o);
  lwpr.Fit(Z, Y, 3, 1);
  return MakeLwprModel({{"s"}, {"a"}, {ActionKind::kTorque}, {"s", "t"}, {}, {}, {}}, lwpr, Z, Y);
}

TEST(ModelJsonTest, LwprFileKeepsTheLearnerState) {
  const LwprModel model = SmallLwpr();
  const std::string text = ModelToJson(model);
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["kind"], "lwpr");
  EXPECT_EQ(j["parameters"]["diag_only"], false);
  EXPECT_EQ(j["outputs"][1]["receptive_fields"].size(), model.lwpr().fields(1).size());
  const std::unique_ptr<ForwardModel> loaded = ModelFromJson(text, "m.json");
  const auto* lwpr_model = dynamic_cast<const LwprModel*>(loaded.get());
  ASSERT_NE(lwpr_model, nullptr);
  // Learning goes on from the file exactly as from the learner that was saved.
  Eigen::MatrixXd Z, Y;
  LwprData(2, Z, Y);
  Lwpr a = model.lwpr(), b = lwpr_model->lwpr();
  a.Fit(Z, Y, 2, 5);
  b.Fit(Z, Y, 2, 5);
  const ModelDescription d = model.description();
  EXPECT_EQ(ModelToJson(LwprModel(d, a)), ModelToJson(LwprModel(d, b)));
  EXPECT_NE(ModelToJson(LwprModel(d, a)), text);
}

TEST(ModelJsonTest, LwprErrorsNameTheField) {
  const nlohmann::json saved = nlohmann::json::parse(ModelToJson(SmallLwpr()));
  const auto error = [&](auto change) {
    nlohmann::json j = saved;
    change(j);
    return LoadError(j.dump());
  };
  std::string e = error([](nlohmann::json& j) {
    j["outputs"][1]["receptive_fields"][2]["projections"][0].erase("SSs2");
  });
  EXPECT_TRUE(Contains(e, "outputs[1].receptive_fields[2].projections[0].SSs2: missing field"))
      << e;
  e = error([](nlohmann::json& j) { j["outputs"][0]["receptive_fields"][0]["M"][1].push_back(0); });
  EXPECT_TRUE(Contains(e, "outputs[0].receptive_fields[0].M[1]: expected 1 entries, got 2")) << e;
  e = error([](nlohmann::json& j) {
    auto& p = j["outputs"][0]["receptive_fields"][0]["projections"];
    while (p.size() < 3) p.push_back(p[0]);
  });
  EXPECT_TRUE(Contains(e,
                       "outputs[0].receptive_fields[0].projections: expected 1 to 2 "
                       "projections, got 3"))
      << e;
  e = error([](nlohmann::json& j) {
    j["outputs"][0]["receptive_fields"][1]["projections"][0]["SSs2"] = -1.0;
  });
  EXPECT_TRUE(Contains(e, "outputs[0].receptive_fields[1]: SSs2 and sum_w must be positive")) << e;
  e = error([](nlohmann::json& j) { j["outputs"][0]["receptive_fields"][0]["trustworthy"] = 1; });
  EXPECT_TRUE(Contains(e, "outputs[0].receptive_fields[0].trustworthy: expected true or false"))
      << e;
  e = error([](nlohmann::json& j) { j["parameters"]["w_gen"] = 2; });
  EXPECT_TRUE(Contains(e, "parameters: w_gen: expected a number in (0, 1), got 2")) << e;
  e = error([](nlohmann::json& j) { j["parameters"]["init_D"][0][0] = -4.0; });
  EXPECT_TRUE(Contains(e, "parameters: init_D: expected a positive definite matrix")) << e;
  e = error([](nlohmann::json& j) { j["parameters"]["norm_in"].push_back(1.0); });
  EXPECT_TRUE(Contains(e, "parameters.norm_in: expected 2 entries, got 3")) << e;
  e = error([](nlohmann::json& j) { j.erase("parameters"); });
  EXPECT_TRUE(Contains(e, "parameters: missing field")) << e;
  e = error([](nlohmann::json& j) { j["outputs"][1].erase("norm_out"); });
  EXPECT_TRUE(Contains(e, "outputs[1].norm_out: missing field")) << e;
}

}  // namespace
}  // namespace cml::io
