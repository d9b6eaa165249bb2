#include "cml/io/model_json.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>

#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/io/atomic_file.h"
#include "cml/lwpr.h"
#include "json_reader.h"

namespace cml::io {
namespace {

// A string read from the file, as JSON writes it, for a message.
std::string JsonQuoted(const std::string& text) { return "\"" + Printable(text) + "\""; }

Json ToJson(const Eigen::VectorXd& v) {
  Json a = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

// Parses text, turning byte offsets of syntax errors into line:column.
Json Parse(std::string_view text, const std::string& source) {
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    // Not JSON, and not the start of an object: not a damaged model but another file (a CSV).
    const std::size_t first = text.find_first_not_of(" \t\r\n");
    if (first != std::string_view::npos && text[first] != '{') {
      const std::string_view head = text.substr(first, text.find_first_of("\r\n", first) - first);
      throw Error(Where(source) + ": is not a cml model file (a JSON object written by cml fit); " +
                  "it starts with " + Quoted(head));
    }
    const auto [line, column] = LineColumn(text, e.byte > 0 ? e.byte - 1 : 0);
    throw Error(Where(source, line, column) + ": not valid JSON (" + JsonErrorReason(e) +
                "); the model file is truncated or damaged: fit it again");
  } catch (const Json::out_of_range& e) {
    // A number too large for a double: locate the quoted token in the text.
    const std::string what = e.what();
    const std::size_t open = what.find('\'');
    const std::size_t close = what.rfind('\'');
    const std::string token = open < close ? what.substr(open + 1, close - open - 1) : "";
    const std::size_t at = token.empty() ? std::string_view::npos : text.find(token);
    const auto [line, column] = LineColumn(text, at == std::string_view::npos ? 0 : at);
    throw Error(Where(source, line, column) + ": not valid JSON (number " +
                (token.empty() ? Printable(what) : Quoted(token)) +
                " is out of the range of a double)");
  }
}

// The criterion a ridge fit's file names: its penalty is chosen by GCV.
constexpr const char* kRidgeCriterion = "gcv";

// A lasso fit's summary is written as before `method` existed (no `method`, no `df`), so
// that its files stay the same; a ridge fit's names its method, and per output its
// penalty's GCV value, the penalty and its effective degrees of freedom instead of knots.
Json FitToJson(const FitSummary& fit) {
  const bool ridge = fit.method == FitMethod::kRidge;
  Json dropped = Json::array();
  for (const auto& in : fit.dropped) dropped.push_back({{"name", in.name}, {"reason", in.reason}});
  // A criterion value that does not apply is written as null.
  Json outputs = Json::array();
  for (const OutputFit& o : fit.outputs) {
    Json out = {
        {"criterion_value", std::isfinite(o.criterion_value) ? Json(o.criterion_value) : Json()},
        {"alpha", o.alpha}};
    if (ridge) out["df"] = o.df;
    out["rss"] = o.rss;
    out["r2"] = o.r2;
    if (!ridge) out["knots"] = o.knots;
    outputs.push_back(std::move(out));
  }
  const FitTiming& t = fit.timing;
  Json j = Json::object();
  if (ridge) j["method"] = ToString(fit.method);
  j["criterion"] = ridge ? kRidgeCriterion : ToString(fit.criterion);
  j["standardize"] = fit.standardize;
  j["dropped"] = dropped;
  j["samples"] = fit.samples;
  j["outputs"] = outputs;
  j["timing_s"] = {{"read", t.read},
                   {"features", t.features},
                   {"gram", t.gram},
                   {"paths", t.paths},
                   {"total", t.total}};
  // A grown library's rounds, only then (other fits' files are as before).
  if (!fit.growth.empty()) {
    Json rounds = Json::array();
    for (const GrowthRound& g : fit.growth) {
      rounds.push_back({{"features", g.features},
                        {"candidates", g.candidates},
                        {"added", g.added},
                        {"criterion", g.criterion},
                        {"accepted", g.accepted},
                        {"seconds", g.seconds},
                        {"added_features", g.added_features}});
    }
    j["growth"] = {{"stop", fit.growth_stop}, {"rounds", rounds}};
  }
  return j;
}

// A fit summary from `top` (criterion, standardize, dropped, timing_s), per-output records
// and the object holding `samples`: version 1 spreads them over the file, version 2 has them
// all in `fit`.
FitSummary ReadFit(const JsonReader& r, const Json& top, const std::string& at, const Json& outputs,
                   const std::string& outputs_at, const Json& samples,
                   const std::string& samples_at) {
  const auto child = [&](const char* key) { return JsonReader::Child(at, key); };
  FitSummary f;
  // Optional: every file before ridge holds a lasso fit.
  if (top.contains("method")) {
    const std::string method = r.String(top["method"], child("method"));
    try {
      f.method = ParseFitMethod(method);
    } catch (const Error& e) {
      r.Fail(child("method"), e.what());
    }
  }
  const bool ridge = f.method == FitMethod::kRidge;
  const std::string criterion = r.String(r.Field(top, at, "criterion"), child("criterion"));
  if (ridge) {
    if (criterion != kRidgeCriterion) {
      r.Fail(child("criterion"), "expected \"" + std::string(kRidgeCriterion) +
                                     "\" for a ridge fit, got " + JsonQuoted(criterion));
    }
  } else {
    try {
      f.criterion = ParseCriterion(criterion);
    } catch (const Error& e) {
      r.Fail(child("criterion"), e.what());
    }
  }
  f.standardize = r.Boolean(r.Field(top, at, "standardize"), child("standardize"));
  const Json& dropped = r.Array(r.Field(top, at, "dropped"), child("dropped"));
  for (std::size_t i = 0; i < dropped.size(); ++i) {
    const std::string p = JsonReader::Item(child("dropped"), i);
    f.dropped.push_back({r.String(r.Field(dropped[i], p, "name"), p + ".name"),
                         r.String(r.Field(dropped[i], p, "reason"), p + ".reason")});
  }
  f.samples = r.Integer(r.Field(samples, samples_at, "samples"),
                        JsonReader::Child(samples_at, "samples"), 0);
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const std::string p = JsonReader::Item(outputs_at, i);
    const Json& o = outputs[i];
    OutputFit out;
    const Json& cv = r.Field(o, p, "criterion_value");
    out.criterion_value = cv.is_null() ? std::numeric_limits<double>::quiet_NaN()
                                       : r.Number(cv, p + ".criterion_value");
    out.alpha = r.Number(r.Field(o, p, "alpha"), p + ".alpha");
    if (ridge) out.df = r.Number(r.Field(o, p, "df"), p + ".df");
    out.rss = r.Number(r.Field(o, p, "rss"), p + ".rss");
    out.r2 = r.Number(r.Field(o, p, "r2"), p + ".r2");
    if (!ridge) out.knots = static_cast<int>(r.Integer(r.Field(o, p, "knots"), p + ".knots", 0));
    f.outputs.push_back(std::move(out));
  }
  const std::string tp = child("timing_s");
  const Json& timing = r.Field(top, at, "timing_s");
  f.timing.read = r.Number(r.Field(timing, tp, "read"), tp + ".read");
  f.timing.features = r.Number(r.Field(timing, tp, "features"), tp + ".features");
  f.timing.gram = r.Number(r.Field(timing, tp, "gram"), tp + ".gram");
  f.timing.paths = r.Number(r.Field(timing, tp, "paths"), tp + ".paths");
  f.timing.total = r.Number(r.Field(timing, tp, "total"), tp + ".total");
  // Optional: only a grown library's fit has it.
  if (top.contains("growth")) {
    const std::string gp = child("growth");
    const Json& growth = top["growth"];
    f.growth_stop = r.String(r.Field(growth, gp, "stop"), gp + ".stop");
    const Json& rounds = r.Array(r.Field(growth, gp, "rounds"), gp + ".rounds");
    for (std::size_t i = 0; i < rounds.size(); ++i) {
      const std::string p = JsonReader::Item(gp + ".rounds", i);
      const auto field = [&](const char* key) -> const Json& { return r.Field(rounds[i], p, key); };
      GrowthRound g;
      g.features = static_cast<int>(r.Integer(field("features"), p + ".features", 1));
      g.candidates = static_cast<int>(r.Integer(field("candidates"), p + ".candidates", 0));
      g.added = static_cast<int>(r.Integer(field("added"), p + ".added", 0));
      g.criterion = r.Number(field("criterion"), p + ".criterion");
      g.accepted = r.Boolean(field("accepted"), p + ".accepted");
      g.seconds = r.Number(field("seconds"), p + ".seconds");
      g.added_features = r.Strings(field("added_features"), p + ".added_features");
      f.growth.push_back(std::move(g));
    }
  }
  return f;
}

// The feature library kinds of a model file: the polynomial library (degree, features,
// powers: every file before other libraries) and any other library (spec, features).
constexpr const char* kPolynomialBasis = "polynomial";
constexpr const char* kLibraryBasis = "library";

// Kind "linear-features": target_mode and basis at the top level, and per output its
// intercept, coefficients and selected features.
void WriteFeatureModel(const ForwardModel& base, Json& j, Json& outputs) {
  const auto& model = static_cast<const FeatureModel&>(base);
  const Basis& basis = model.basis();
  j["target_mode"] = ToString(model.data().target_mode);
  if (basis.degree() > 0) {
    // The polynomial library as every file has held it: names and exponents (one row of
    // n_z integers per feature).
    Json powers = Json::array();
    for (Eigen::Index m = 0; m < basis.powers().rows(); ++m) {
      Json row = Json::array();
      for (Eigen::Index c = 0; c < basis.powers().cols(); ++c) row.push_back(basis.powers()(m, c));
      powers.push_back(row);
    }
    j["basis"] = {{"kind", kPolynomialBasis},
                  {"degree", basis.degree()},
                  {"features", basis.feature_names()},
                  {"powers", powers}};
  } else {
    // Any other library: its specification, and the names it makes to check it by.
    j["basis"] = {
        {"kind", kLibraryBasis}, {"spec", basis.ToString()}, {"features", basis.feature_names()}};
  }
  for (int i = 0; i < model.num_outputs(); ++i) {
    const OutputModel& o = model.data().outputs[i];
    outputs[i]["intercept"] = o.intercept;
    outputs[i]["coefficients"] = ToJson(o.coefficients);
    outputs[i]["selected"] = o.selected;
  }
}

std::unique_ptr<ForwardModel> ReadFeatureModel(const JsonReader& r, const Json& j,
                                               ModelDescription description) {
  FeatureModelData d;
  d.state = std::move(description.state);
  d.action = std::move(description.action);
  d.action_kinds = std::move(description.action_kinds);
  d.noise_covariance = std::move(description.noise_covariance);
  d.input_min = std::move(description.input_min);
  d.input_max = std::move(description.input_max);
  const std::string mode = r.String(r.Field(j, "", "target_mode"), "target_mode");
  try {
    d.target_mode = ParseTargetMode(mode);
  } catch (const Error& e) {
    r.Fail("target_mode", e.what());
  }

  // Basis: rebuild it from the inputs and the degree or specification, and check the stored
  // description.
  const Json& basis_json = r.Field(j, "", "basis");
  const std::string kind = r.String(r.Field(basis_json, "basis", "kind"), "basis.kind");
  const bool polynomial = kind == kPolynomialBasis;
  if (!polynomial && kind != kLibraryBasis) {
    r.Fail("basis.kind", "unknown feature library kind " + JsonQuoted(kind) +
                             "; this cml reads \"" + kPolynomialBasis + "\" and \"" +
                             kLibraryBasis + "\"");
  }
  std::vector<std::string> inputs = d.state;
  inputs.insert(inputs.end(), d.action.begin(), d.action.end());
  std::optional<Basis> basis;
  if (polynomial) {
    d.degree =
        static_cast<int>(r.Integer(r.Field(basis_json, "basis", "degree"), "basis.degree", 1));
    try {
      basis.emplace(inputs, d.degree);
    } catch (const BasisError& e) {
      r.Fail("basis.degree", e.what());
    } catch (const Error& e) {
      r.Fail("state", std::string("inputs do not form a basis: ") + e.what());
    }
  } else {
    d.basis = r.String(r.Field(basis_json, "basis", "spec"), "basis.spec");
    try {
      basis.emplace(inputs, d.basis);
    } catch (const BasisError& e) {
      r.Fail("basis.spec", e.what());
    } catch (const Error& e) {
      r.Fail("state", std::string("inputs do not form a basis: ") + e.what());
    }
  }
  const long k = basis->num_features();
  const long n_z = basis->num_inputs();
  const std::vector<std::string> names = r.Strings(
      r.Array(r.Field(basis_json, "basis", "features"), "basis.features", k), "basis.features");
  const std::vector<std::string> expected_names = basis->feature_names();
  for (long m = 0; m < k; ++m) {
    if (names[m] != expected_names[m]) {
      r.Fail(JsonReader::Item("basis.features", m),
             "expected \"" + expected_names[m] + "\", got " + JsonQuoted(names[m]));
    }
  }
  if (polynomial) {
    const Json& powers = r.Array(r.Field(basis_json, "basis", "powers"), "basis.powers", k);
    for (long m = 0; m < k; ++m) {
      const std::string p = JsonReader::Item("basis.powers", m);
      r.Array(powers[m], p, n_z);
      for (long c = 0; c < n_z; ++c) {
        const long e = r.Integer(powers[m][c], JsonReader::Item(p, c), 0);
        if (e != basis->powers()(m, c)) {
          r.Fail(JsonReader::Item(p, c),
                 "exponent " + std::to_string(e) + " does not match the degree-" +
                     std::to_string(d.degree) + " basis over state and action (expected " +
                     std::to_string(basis->powers()(m, c)) + ")");
        }
      }
    }
  }

  // Each output's row of W.
  const Json& outputs = j["outputs"];
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const std::string p = JsonReader::Item("outputs", i);
    const Json& o = outputs[i];
    OutputModel out;
    out.target = std::move(description.outputs[i]);
    out.intercept = r.Number(r.Field(o, p, "intercept"), p + ".intercept");
    out.coefficients = r.Numbers(r.Field(o, p, "coefficients"), p + ".coefficients", k);
    const Json& selected = r.Array(r.Field(o, p, "selected"), p + ".selected");
    for (std::size_t s = 0; s < selected.size(); ++s) {
      const std::string ps = JsonReader::Item(p + ".selected", s);
      const long m = r.Integer(selected[s], ps, 0);
      if (m >= k) r.Fail(ps, "feature index " + std::to_string(m) + " >= " + std::to_string(k));
      if (s > 0 && m <= out.selected.back()) r.Fail(ps, "indices must be strictly ascending");
      out.selected.push_back(static_cast<int>(m));
    }
    d.outputs.push_back(std::move(out));
  }
  try {
    return std::make_unique<FeatureModel>(std::move(d));
  } catch (const Error& e) {
    r.FailFile(std::string("inconsistent model: ") + e.what());
  }
}

// A matrix as JSON: rows (n arrays of n), or its upper triangle (row i from column i on).
Json RowsToJson(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) rows.push_back(ToJson(m.row(i).transpose()));
  return rows;
}
Json UpperToJson(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    rows.push_back(ToJson(m.row(i).tail(m.cols() - i).transpose()));
  }
  return rows;
}
Eigen::MatrixXd RowsFromJson(const JsonReader& r, const Json& j, const std::string& path, long n) {
  r.Array(j, path, n);
  Eigen::MatrixXd m(n, n);
  for (long i = 0; i < n; ++i) m.row(i) = r.Numbers(j[i], JsonReader::Item(path, i), n);
  return m;
}
Eigen::MatrixXd UpperFromJson(const JsonReader& r, const Json& j, const std::string& path, long n) {
  r.Array(j, path, n);
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, n);
  for (long i = 0; i < n; ++i) {
    m.row(i).tail(n - i) = r.Numbers(j[i], JsonReader::Item(path, i), n - i);
  }
  return m;
}

// Kind "lwpr": the learning parameters in `parameters`; per output its norm_out and its
// receptive fields, with every statistic, so that learning can go on from the file.
void WriteLwprModel(const ForwardModel& base, Json& j, Json& outputs) {
  const Lwpr& lwpr = static_cast<const LwprModel&>(base).lwpr();
  const LwprOptions& o = lwpr.options();
  j["parameters"] = {{"init_D", RowsToJson(o.init_D)},
                     {"init_alpha", UpperToJson(o.init_alpha)},
                     {"penalty", o.penalty},
                     {"w_gen", o.w_gen},
                     {"w_prune", o.w_prune},
                     {"prune_wider", o.prune_wider},
                     {"init_lambda", o.init_lambda},
                     {"final_lambda", o.final_lambda},
                     {"tau_lambda", o.tau_lambda},
                     {"init_S2", o.init_S2},
                     {"add_threshold", o.add_threshold},
                     {"update_D", o.update_D},
                     {"diag_only", o.diag_only},
                     {"meta", o.meta},
                     {"meta_rate", o.meta_rate},
                     {"cutoff", o.cutoff},
                     {"max_fields", o.max_fields},
                     {"norm_in", ToJson(o.norm_in)}};
  for (int i = 0; i < lwpr.num_outputs(); ++i) {
    Json fields = Json::array();
    for (const LwprReceptiveField& rf : lwpr.fields(i)) {
      Json projections = Json::array();
      for (int p = 0; p < rf.num_projections(); ++p) {
        projections.push_back({{"u", ToJson(rf.U.col(p))},
                               {"p", ToJson(rf.P.col(p))},
                               {"beta", rf.beta[p]},
                               {"SXresYres", ToJson(rf.SXresYres.col(p))},
                               {"SSs2", rf.SSs2[p]},
                               {"SSYres", rf.SSYres[p]},
                               {"SSXres", ToJson(rf.SSXres.col(p))},
                               {"H", rf.H[p]},
                               {"r", rf.r[p]},
                               {"sum_w", rf.sum_w[p]},
                               {"sum_e_cv2", rf.sum_e_cv2[p]},
                               {"n_data", rf.n_data[p]},
                               {"lambda", rf.lambda[p]}});
      }
      fields.push_back({{"center", ToJson(rf.c)},
                        {"M", UpperToJson(rf.M)},
                        {"alpha", UpperToJson(rf.alpha)},
                        {"b", UpperToJson(rf.b)},
                        {"h", UpperToJson(rf.h)},
                        {"beta0", rf.beta0},
                        {"mean_x", ToJson(rf.mean_x)},
                        {"sum_e2", rf.sum_e2},
                        {"SSp", rf.SSp},
                        {"trustworthy", rf.trustworthy},
                        {"projections", projections}});
    }
    outputs[i]["norm_out"] = o.norm_out[i];
    outputs[i]["receptive_fields"] = fields;
  }
}

std::unique_ptr<ForwardModel> ReadLwprModel(const JsonReader& r, const Json& j,
                                            ModelDescription description) {
  const long n = static_cast<long>(description.state.size() + description.action.size());
  const Json& outputs = j["outputs"];
  const long n_y = static_cast<long>(outputs.size());

  // Parameters, checked as the learner checks them.
  const Json& pj = r.Field(j, "", "parameters");
  const auto number = [&](const char* key) {
    return r.Number(r.Field(pj, "parameters", key), JsonReader::Child("parameters", key));
  };
  const auto boolean = [&](const char* key) {
    return r.Boolean(r.Field(pj, "parameters", key), JsonReader::Child("parameters", key));
  };
  LwprOptions o;
  o.init_D = RowsFromJson(r, r.Field(pj, "parameters", "init_D"), "parameters.init_D", n);
  o.init_alpha =
      UpperFromJson(r, r.Field(pj, "parameters", "init_alpha"), "parameters.init_alpha", n);
  o.penalty = number("penalty");
  o.w_gen = number("w_gen");
  o.w_prune = number("w_prune");
  o.prune_wider = boolean("prune_wider");
  o.init_lambda = number("init_lambda");
  o.final_lambda = number("final_lambda");
  o.tau_lambda = number("tau_lambda");
  o.init_S2 = number("init_S2");
  o.add_threshold = number("add_threshold");
  o.update_D = boolean("update_D");
  o.diag_only = boolean("diag_only");
  o.meta = boolean("meta");
  o.meta_rate = number("meta_rate");
  o.cutoff = number("cutoff");
  // Files written before the bound existed have none: the default.
  if (const Json* max_fields = r.Optional(pj, "max_fields")) {
    o.max_fields = static_cast<int>(
        r.Integer(*max_fields, "parameters.max_fields", 1, std::numeric_limits<int>::max()));
  }
  o.norm_in = r.Numbers(r.Field(pj, "parameters", "norm_in"), "parameters.norm_in", n);
  o.norm_out.resize(n_y);

  // Each output's receptive fields.
  std::vector<std::vector<LwprReceptiveField>> fields(n_y);
  for (long i = 0; i < n_y; ++i) {
    const std::string op = JsonReader::Item("outputs", i);
    o.norm_out[i] = r.Number(r.Field(outputs[i], op, "norm_out"), op + ".norm_out");
    const std::string fp = op + ".receptive_fields";
    const Json& fj = r.Array(r.Field(outputs[i], op, "receptive_fields"), fp);
    for (std::size_t k = 0; k < fj.size(); ++k) {
      const std::string at = JsonReader::Item(fp, k);
      const Json& f = fj[k];
      const auto field = [&](const char* key) -> const Json& { return r.Field(f, at, key); };
      const auto path = [&](const char* key) { return at + "." + key; };
      LwprReceptiveField rf;
      rf.c = r.Numbers(field("center"), path("center"), n);
      rf.M = UpperFromJson(r, field("M"), path("M"), n);
      rf.alpha = UpperFromJson(r, field("alpha"), path("alpha"), n);
      rf.b = UpperFromJson(r, field("b"), path("b"), n);
      rf.h = UpperFromJson(r, field("h"), path("h"), n);
      rf.beta0 = r.Number(field("beta0"), path("beta0"));
      rf.mean_x = r.Numbers(field("mean_x"), path("mean_x"), n);
      rf.sum_e2 = r.Number(field("sum_e2"), path("sum_e2"));
      rf.SSp = r.Number(field("SSp"), path("SSp"));
      rf.trustworthy = r.Boolean(field("trustworthy"), path("trustworthy"));
      const Json& pjs = r.Array(field("projections"), path("projections"));
      const long R = static_cast<long>(pjs.size());
      if (R < 1 || R > n) {
        r.Fail(path("projections"),
               "expected 1 to " + std::to_string(n) + " projections, got " + std::to_string(R));
      }
      for (Eigen::MatrixXd* m : {&rf.U, &rf.P, &rf.SXresYres, &rf.SSXres}) m->resize(n, R);
      for (Eigen::VectorXd* v : {&rf.beta, &rf.SSs2, &rf.SSYres, &rf.H, &rf.r, &rf.sum_w,
                                 &rf.sum_e_cv2, &rf.n_data, &rf.lambda}) {
        v->resize(R);
      }
      for (long p = 0; p < R; ++p) {
        const std::string pp = JsonReader::Item(path("projections"), p);
        const auto num = [&](const char* key) {
          return r.Number(r.Field(pjs[p], pp, key), pp + "." + key);
        };
        const auto vec = [&](const char* key) {
          return r.Numbers(r.Field(pjs[p], pp, key), pp + "." + key, n);
        };
        rf.U.col(p) = vec("u");
        rf.P.col(p) = vec("p");
        rf.beta[p] = num("beta");
        rf.SXresYres.col(p) = vec("SXresYres");
        rf.SSs2[p] = num("SSs2");
        rf.SSYres[p] = num("SSYres");
        rf.SSXres.col(p) = vec("SSXres");
        rf.H[p] = num("H");
        rf.r[p] = num("r");
        rf.sum_w[p] = num("sum_w");
        rf.sum_e_cv2[p] = num("sum_e_cv2");
        rf.n_data[p] = num("n_data");
        rf.lambda[p] = num("lambda");
      }
      fields[i].push_back(std::move(rf));
    }
  }
  try {
    o.Validate(static_cast<int>(n), static_cast<int>(n_y));
  } catch (const Error& e) {
    r.Fail("parameters", e.what());
  }
  try {
    return std::make_unique<LwprModel>(std::move(description),
                                       Lwpr(static_cast<int>(n), std::move(o), std::move(fields)));
  } catch (const Error& e) {
    r.FailFile(e.what());
  }
}

// The file format of each model kind.
struct KindFormat {
  const char* kind;
  void (*write)(const ForwardModel& model, Json& j, Json& outputs);
  std::unique_ptr<ForwardModel> (*read)(const JsonReader& r, const Json& j,
                                        ModelDescription description);
};
constexpr KindFormat kKindFormats[] = {
    {FeatureModel::kKind, WriteFeatureModel, ReadFeatureModel},
    {LwprModel::kKind, WriteLwprModel, ReadLwprModel},
};

std::vector<std::string> KindNames() {
  std::vector<std::string> names;
  for (const KindFormat& f : kKindFormats) names.emplace_back(f.kind);
  return names;
}

const KindFormat* FindFormat(std::string_view kind) {
  for (const KindFormat& f : kKindFormats) {
    if (kind == f.kind) return &f;
  }
  return nullptr;
}

const KindFormat& FormatOf(std::string_view kind) {
  const KindFormat* f = FindFormat(kind);
  if (f == nullptr) {
    throw Error("model kind " + Quoted(kind) +
                " has no file format; known: " + JoinNames(KindNames()));
  }
  return *f;
}

}  // namespace

std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowCannotOpen(path, errno);
  std::ostringstream content;
  content << in.rdbuf();
  if (in.bad()) throw Error(Where(path) + ": read error");
  return content.str();
}

std::string ModelToJson(const ForwardModel& model, const FitSummary* fit) {
  const KindFormat& format = FormatOf(model.kind());
  Json j;
  j["format"] = kModelFormat;
  j["version"] = kModelVersion;
  j["kind"] = model.kind();
  j["state"] = model.state_names();
  j["action"] = model.action_names();
  j["action_kinds"] = ToStrings(model.action_kinds());

  // The kind's own fields, and one entry per output with its target and the kind's part.
  Json outputs = Json::array();
  for (const std::string& target : model.output_names()) outputs.push_back({{"target", target}});
  format.write(model, j, outputs);
  j["outputs"] = outputs;
  Json sigma = Json::array();
  for (Eigen::Index r = 0; r < model.noise_covariance().rows(); ++r) {
    sigma.push_back(ToJson(model.noise_covariance().row(r).transpose()));
  }
  j["noise_covariance"] = sigma;

  // Training box, keyed by input name in z = [state; action] order.
  Json min = Json::object(), max = Json::object();
  for (int i = 0; i < model.num_inputs(); ++i) {
    const std::string& name = i < model.num_state() ? model.state_names()[i]
                                                    : model.action_names()[i - model.num_state()];
    min[name] = model.input_min()[i];
    max[name] = model.input_max()[i];
  }
  j["training"] = {{"min", min}, {"max", max}};
  if (fit != nullptr) j["fit"] = FitToJson(*fit);
  return j.dump(2) + "\n";
}

std::unique_ptr<ForwardModel> ModelFromJson(std::string_view text, const std::string& source,
                                            FitSummary* fit) {
  const Json j = Parse(text, source);
  const JsonReader r(source);

  // Format and version first: anything else may differ between versions.
  if (!j.is_object()) r.Fail("(top level)", "expected a JSON object");
  const std::string format = r.String(r.Field(j, "", "format"), "format");
  if (format != kModelFormat) {
    r.Fail("format", "expected \"" + std::string(kModelFormat) + "\", got " + JsonQuoted(format) +
                         ": this is not a cml model file");
  }
  const long version = r.Integer(r.Field(j, "", "version"), "version", 0);
  if (version != 1 && version != kModelVersion) {
    r.Fail("version", "model file version " + std::to_string(version) +
                          " is not supported; this cml reads versions 1 to " +
                          std::to_string(kModelVersion) + ", of kinds " + JoinNames(KindNames()));
  }
  // Version 1 had one kind and no `kind` field.
  const std::string kind =
      version == 1 ? FeatureModel::kKind : r.String(r.Field(j, "", "kind"), "kind");
  const KindFormat* kind_format = FindFormat(kind);
  if (kind_format == nullptr) {
    r.Fail("kind",
           "unknown model kind " + JsonQuoted(kind) + "; this cml reads " + JoinNames(KindNames()));
  }

  // What every kind declares: names, action kinds, outputs, noise, training box.
  ModelDescription d;
  d.state = r.Strings(r.Field(j, "", "state"), "state");
  d.action = r.Strings(r.Field(j, "", "action"), "action");
  // Optional: files written before it existed hold velocity references (the uBot's)
  if (j.contains("action_kinds")) {
    const std::vector<std::string> kinds = r.Strings(j["action_kinds"], "action_kinds");
    for (std::size_t i = 0; i < kinds.size(); ++i) {
      try {
        d.action_kinds.push_back(ParseActionKind(kinds[i]));
      } catch (const Error& e) {
        r.Fail(JsonReader::Item("action_kinds", i), e.what());
      }
    }
    if (d.action_kinds.size() != d.action.size()) {
      r.Fail("action_kinds", "expected " + std::to_string(d.action.size()) +
                                 " kinds (one per action), got " +
                                 std::to_string(d.action_kinds.size()));
    }
  }
  const Json& outputs = r.Array(r.Field(j, "", "outputs"), "outputs");
  if (outputs.empty()) r.Fail("outputs", "expected at least one output");
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const std::string p = JsonReader::Item("outputs", i);
    d.outputs.push_back(r.String(r.Field(outputs[i], p, "target"), p + ".target"));
  }
  const long n_y = static_cast<long>(outputs.size());
  const Json& sigma = r.Array(r.Field(j, "", "noise_covariance"), "noise_covariance", n_y);
  d.noise_covariance.resize(n_y, n_y);
  for (long row = 0; row < n_y; ++row) {
    d.noise_covariance.row(row) =
        r.Numbers(sigma[row], JsonReader::Item("noise_covariance", row), n_y).transpose();
  }
  std::vector<std::string> inputs = d.state;
  inputs.insert(inputs.end(), d.action.begin(), d.action.end());
  const long n_z = static_cast<long>(inputs.size());
  const Json& training = r.Field(j, "", "training");
  d.input_min.resize(n_z);
  d.input_max.resize(n_z);
  for (const char* bound : {"min", "max"}) {
    const std::string p = std::string("training.") + bound;
    const Json& values = r.Field(training, "training", bound);
    if (!values.is_object())
      r.Fail(p, std::string("expected an object, got ") + JsonReader::TypeName(values));
    Eigen::VectorXd& target = bound[1] == 'i' ? d.input_min : d.input_max;
    for (long i = 0; i < n_z; ++i) {
      target[i] = r.Number(r.Field(values, p, inputs[i].c_str()), p + "." + inputs[i]);
    }
  }

  // The fit's provenance: at the top level and in each output in version 1, in `fit` since.
  FitSummary summary;
  if (version == 1) {
    summary = ReadFit(r, j, "", outputs, "outputs", training, "training");
  } else if (j.contains("fit")) {
    const Json& f = j["fit"];
    const Json& per_output = r.Array(r.Field(f, "fit", "outputs"), "fit.outputs", n_y);
    summary = ReadFit(r, f, "fit", per_output, "fit.outputs", f, "fit");
  }
  for (std::size_t i = 0; i < summary.outputs.size(); ++i) {
    summary.outputs[i].target = d.outputs[i];
  }

  // The kind reads its own fields; the model checks the consistency of the parts.
  std::unique_ptr<ForwardModel> model = kind_format->read(r, j, std::move(d));
  if (fit != nullptr) *fit = std::move(summary);
  return model;
}

void SaveModel(const ForwardModel& model, const std::string& path, const FitSummary* fit) {
  WriteFileAtomically(path, ModelToJson(model, fit));
}

std::unique_ptr<ForwardModel> LoadModel(const std::string& path, FitSummary* fit) {
  return ModelFromJson(ReadTextFile(path), path, fit);
}

}  // namespace cml::io
