#include "cml/basis.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cml/error.h"
#include "test_util.h"

namespace cml {
namespace {

using ::cml::testing::ErrorOf;
using ::cml::testing::MatrixNear;

std::vector<std::string> Names(int n) {
  std::vector<std::string> names;
  names.reserve(n);
  for (int i = 0; i < n; ++i) names.push_back("x" + std::to_string(i));
  return names;
}

// Number of monomials of degree 1..d in n variables: C(n + d, d) - 1.
long CountMonomials(int n, int d) {
  long c = 1;
  for (int i = 1; i <= d; ++i) c = c * (n + i) / i;
  return c - 1;
}

TEST(PolynomialBasis, PaperSizeHasNinetyFeatures) {
  EXPECT_EQ(PolynomialBasis(Names(12), 2).num_features(), 90);
  for (int n = 1; n <= 6; ++n) {
    for (int d = 1; d <= 4; ++d)
      EXPECT_EQ(PolynomialBasis(Names(n), d).num_features(), CountMonomials(n, d));
  }
}

TEST(PolynomialBasis, OrderAndNamesFollowScikitLearn) {
  // PolynomialFeatures(3, include_bias=False).get_feature_names_out(["a","b","c"]) order.
  const PolynomialBasis basis({"a", "b", "c"}, 3);
  const std::vector<std::string> expected = {
      "a",     "b",     "c",     "a^2",   "a*b",   "a*c", "b^2",   "b*c",   "c^2", "a^3",
      "a^2*b", "a^2*c", "a*b^2", "a*b*c", "a*c^2", "b^3", "b^2*c", "b*c^2", "c^3"};
  EXPECT_EQ(basis.feature_names(), expected);
  EXPECT_EQ(basis.powers().row(13), Eigen::RowVector3i(1, 1, 1));
  EXPECT_EQ(basis.FindFeature(Eigen::Vector3i(0, 2, 1)), 16);
  EXPECT_EQ(basis.FindFeature(Eigen::Vector3i(0, 0, 0)), -1);
}

TEST(PolynomialBasis, EvaluateMatchesPowers) {
  const PolynomialBasis basis(Names(4), 3);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  Eigen::VectorXd z(4), psi(basis.num_features());
  for (int trial = 0; trial < 20; ++trial) {
    for (int j = 0; j < 4; ++j) z[j] = normal(rng);
    basis.Evaluate(z, psi);
    for (int m = 0; m < basis.num_features(); ++m) {
      double expected = 1.0;
      for (int j = 0; j < 4; ++j) expected *= std::pow(z[j], basis.powers()(m, j));
      // A product of at most three factors: a few roundings of relative size eps.
      EXPECT_NEAR(psi[m], expected,
                  8 * std::numeric_limits<double>::epsilon() * (1 + std::abs(expected)));
    }
  }
}

TEST(PolynomialBasis, EvaluateRowsMatchesEvaluate) {
  const PolynomialBasis basis(Names(5), 2);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uniform(-2, 2);
  Eigen::MatrixXd Z = Eigen::MatrixXd::NullaryExpr(17, 5, [&] { return uniform(rng); });
  Eigen::MatrixXd Psi(17, basis.num_features());
  basis.EvaluateRows(Z, Psi);
  Eigen::VectorXd psi(basis.num_features());
  for (int r = 0; r < Z.rows(); ++r) {
    basis.Evaluate(Z.row(r).transpose(), psi);
    EXPECT_TRUE(MatrixNear(Psi.row(r).transpose(), psi, 0.0));
  }
}

TEST(PolynomialBasis, JacobianMatchesCentralDifferences) {
  const PolynomialBasis basis(Names(4), 3);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(-1.5, 1.5);
  Eigen::VectorXd z = Eigen::VectorXd::NullaryExpr(4, [&] { return uniform(rng); });
  Eigen::MatrixXd analytic(basis.num_features(), 4), numeric(basis.num_features(), 4);
  basis.Jacobian(z, analytic);
  // Central differences of a cubic: truncation error h^2 |f'''| / 6, with h = 1e-5.
  const double h = 1e-5;
  Eigen::VectorXd plus(basis.num_features()), minus(basis.num_features());
  for (int j = 0; j < 4; ++j) {
    Eigen::VectorXd zp = z, zm = z;
    zp[j] += h;
    zm[j] -= h;
    basis.Evaluate(zp, plus);
    basis.Evaluate(zm, minus);
    numeric.col(j) = (plus - minus) / (2 * h);
  }
  EXPECT_TRUE(MatrixNear(analytic, numeric, 1e-8));
}

TEST(PolynomialBasis, RejectsBadArguments) {
  EXPECT_THROW(PolynomialBasis(Names(3), 0), Error);
  EXPECT_THROW(PolynomialBasis({}, 2), Error);
  EXPECT_THROW(PolynomialBasis({"a", "b", "a"}, 2), Error);
  EXPECT_THROW(PolynomialBasis({"a", ""}, 2), Error);
}

// The polynomial library as the code before other libraries computed it: each monomial an
// earlier one times one input (scikit-learn's order), its derivative p z_j^(p-1) times the
// other factors in input order. The library must reproduce both to the last bit.
struct ReferencePolynomial {
  std::vector<std::vector<int>> combos;
  std::vector<int> parent, factor;
  ReferencePolynomial(int n, int degree) {
    for (int j = 0; j < n; ++j) {
      combos.push_back({j});
      parent.push_back(-1);
      factor.push_back(j);
    }
    std::size_t begin = 0;
    for (int d = 2; d <= degree; ++d) {
      const std::size_t end = combos.size();
      for (std::size_t m = begin; m < end; ++m) {
        for (int j = combos[m].back(); j < n; ++j) {
          std::vector<int> c = combos[m];
          c.push_back(j);
          combos.push_back(c);
          parent.push_back(static_cast<int>(m));
          factor.push_back(j);
        }
      }
      begin = end;
    }
  }
  static double IntPow(double z, int p) {
    double r = 1.0;
    for (int i = 0; i < p; ++i) r *= z;
    return r;
  }
  Eigen::VectorXd Evaluate(const Eigen::VectorXd& z) const {
    Eigen::VectorXd psi(static_cast<Eigen::Index>(combos.size()));
    for (std::size_t m = 0; m < combos.size(); ++m) {
      const auto i = static_cast<Eigen::Index>(m);
      psi[i] = parent[m] < 0 ? z[factor[m]] : psi[parent[m]] * z[factor[m]];
    }
    return psi;
  }
  Eigen::MatrixXd Jacobian(const Eigen::VectorXd& z) const {
    const int n = static_cast<int>(z.size());
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(combos.size()), n);
    for (std::size_t m = 0; m < combos.size(); ++m) {
      std::vector<int> p(n, 0);
      for (int j : combos[m]) ++p[j];
      for (int j = 0; j < n; ++j) {
        if (p[j] == 0) continue;
        double d = p[j] * IntPow(z[j], p[j] - 1);
        for (int u = 0; u < n; ++u) {
          if (u != j && p[u] > 0) d *= IntPow(z[u], p[u]);
        }
        J(static_cast<Eigen::Index>(m), j) = d;
      }
    }
    return J;
  }
};

TEST(PolynomialBasis, EvaluationIsBitForBitTheMonomialRecursion) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  for (const int degree : {1, 2, 3, 4}) {
    const Basis basis(Names(5), degree);
    const ReferencePolynomial reference(5, degree);
    ASSERT_EQ(basis.num_features(), static_cast<int>(reference.combos.size()));
    EXPECT_EQ(basis.scratch_size(), 0);
    Eigen::VectorXd psi(basis.num_features());
    Eigen::MatrixXd J(basis.num_features(), 5);
    Eigen::MatrixXd Z = Eigen::MatrixXd::NullaryExpr(7, 5, [&] { return normal(rng); });
    Eigen::MatrixXd Psi(7, basis.num_features());
    basis.EvaluateRows(Z, Psi);
    for (int r = 0; r < 7; ++r) {
      const Eigen::VectorXd z = Z.row(r).transpose();
      basis.Evaluate(z, psi);
      basis.Jacobian(z, J);
      EXPECT_TRUE(MatrixNear(psi, reference.Evaluate(z), 0.0)) << degree;
      EXPECT_TRUE(MatrixNear(Psi.row(r).transpose(), reference.Evaluate(z), 0.0)) << degree;
      EXPECT_TRUE(MatrixNear(J, reference.Jacobian(z), 0.0)) << degree;
    }
  }
}

// ---- Libraries from specifications

std::vector<std::string> NamesOf(const std::vector<std::string>& inputs, const std::string& spec) {
  return Basis(inputs, spec).feature_names();
}

TEST(Basis, PolyOfSomeInputsIsTheirMonomialsInInputOrder) {
  const std::vector<std::string> abc = {"a", "b", "c"};
  const std::vector<std::string> expected = {"a", "c", "a^2", "a*c", "c^2"};
  EXPECT_EQ(NamesOf(abc, "poly(a,c):2"), expected);
  EXPECT_EQ(NamesOf(abc, "poly( c , a ):2"), expected);  // z order whatever the listed order
  EXPECT_EQ(Basis(abc, "poly( c , a ):2").ToString(), "poly(a,c):2");
  EXPECT_EQ(NamesOf(abc, "poly:2"), Basis(abc, 2).feature_names());
  EXPECT_EQ(Basis(abc, "poly:2").degree(), 2);
  EXPECT_EQ(Basis(abc, "poly(a,b,c):2").degree(), 0);  // the same features, another spelling
  EXPECT_EQ(Basis(abc, "poly:1 + poly:2").feature_names(), Basis(abc, 2).feature_names());
}

TEST(Basis, TrigListsSinAndCosOfEachFrequencyPerVariable) {
  const std::vector<std::string> inputs = {"q", "w", "u"};
  const std::vector<std::string> expected = {"sin(q)", "cos(q)", "sin(2*q)", "cos(2*q)",
                                             "sin(u)", "cos(u)", "sin(2*u)", "cos(2*u)"};
  EXPECT_EQ(NamesOf(inputs, "trig(u,q):2"), expected);
  const Basis basis(inputs, "trig(u,q):2");
  EXPECT_EQ(basis.scratch_size(), 8);  // sin and cos of q, 2q, u, 2u
  EXPECT_EQ(basis.degree(), 0);
  EXPECT_EQ(basis.powers(), Eigen::MatrixXi::Zero(8, 3));
}

TEST(Basis, UnionKeepsTheFirstOfEachFeatureAndProductsMergeEqualFactors) {
  const std::vector<std::string> inputs = {"q", "u"};
  EXPECT_EQ(NamesOf(inputs, "poly:1 + trig(q):1 + q + sin(q)"),
            (std::vector<std::string>{"q", "u", "sin(q)", "cos(q)"}));
  // poly:1 * poly:1: every product of two inputs, q*u once.
  EXPECT_EQ(NamesOf(inputs, "poly:1 * poly:1"), (std::vector<std::string>{"q^2", "q*u", "u^2"}));
  // Equal functions of one input multiply into a power; different ones stay side by side.
  EXPECT_EQ(NamesOf(inputs, "trig(q):1 * trig(q):1"),
            (std::vector<std::string>{"sin(q)^2", "sin(q)*cos(q)", "cos(q)^2"}));
  EXPECT_EQ(NamesOf(inputs, "trig(q):1 * poly:1"),
            (std::vector<std::string>{"q*sin(q)", "sin(q)*u", "q*cos(q)", "cos(q)*u"}));
  EXPECT_EQ(NamesOf(inputs, "u*sin(q)^2*u*q^2"), (std::vector<std::string>{"q^2*sin(q)^2*u^2"}));
  // * binds tighter than +; parentheses group.
  EXPECT_EQ(NamesOf(inputs, "q + trig(q):1 * u"),
            (std::vector<std::string>{"q", "sin(q)*u", "cos(q)*u"}));
  EXPECT_EQ(NamesOf(inputs, "(q + trig(q):1) * u"),
            (std::vector<std::string>{"q*u", "sin(q)*u", "cos(q)*u"}));
}

TEST(Basis, ToStringReadsBackToTheSameFeatures) {
  const std::vector<std::string> inputs = {"pitch", "q1", "q2", "u"};
  for (const std::string spec :
       {"poly:2", "poly:2 + trig(q2,pitch):1 * poly:1", "( poly(u):1+ trig(q1):3 )*(q2 + u)",
        "cos(2*q1)^2*u + sin(pitch) + poly(q1,q2):3", "((poly:1))", "u^3 * (trig(q1):1 + u)"}) {
    const Basis basis(inputs, spec);
    const Basis again(inputs, basis.ToString());
    EXPECT_EQ(again.feature_names(), basis.feature_names()) << spec;
    EXPECT_EQ(again.ToString(), basis.ToString()) << spec;
    // Every feature's name is a specification of that feature.
    for (int m = 0; m < basis.num_features(); ++m) {
      EXPECT_EQ(Basis(inputs, basis.feature_spec(m)).feature_names(),
                std::vector<std::string>{basis.feature_name(m)});
    }
  }
  EXPECT_EQ(Basis(inputs, "poly:2 + trig(q2,pitch):1 * poly:1").ToString(),
            "poly:2 + trig(pitch,q2):1*poly:1");
  EXPECT_EQ(Basis(inputs, "( poly(u):1+ trig(q1):3 )*(q2 + u)").ToString(),
            "(poly(u):1 + trig(q1):3)*(q2 + u)");
}

TEST(Basis, NamesThatAreNotBareAreQuotedInSpecifications) {
  const std::vector<std::string> inputs = {"a+b", "sin", "2", "x y"};
  const Basis basis(inputs, "poly(\"a+b\", \"2\"):1 * trig(\"x y\"):1 + \"sin\"^2");
  EXPECT_EQ(basis.feature_name(0), "a+b*sin(x y)");
  EXPECT_EQ(basis.feature_spec(0), "\"a+b\"*sin(\"x y\")");
  EXPECT_EQ(basis.feature_names().back(), "sin^2");
  EXPECT_EQ(Basis(inputs, basis.ToString()).feature_names(), basis.feature_names());
  EXPECT_EQ(Basis(inputs, "poly:1").feature_names(), inputs);
}

// Each feature from its factors, written out with the standard functions.
double Direct(const Basis& basis, int m, const Eigen::VectorXd& z) {
  double v = 1.0;
  for (int t = basis.factor_begin(m); t < basis.factor_begin(m + 1); ++t) {
    const BasisFactor& g = basis.factor(t);
    const double x = z[g.input];
    const double f = g.kind == FactorKind::kPower ? x
                     : g.kind == FactorKind::kSin ? std::sin(g.frequency * x)
                                                  : std::cos(g.frequency * x);
    v *= std::pow(f, g.power);
  }
  return v;
}

const char* kMixed =
    "poly:2 + trig(q,w):2 * poly(u):1 + q*sin(q) + sin(q)*cos(q) + cos(2*w)^2*u^3 + sin(q)^3 + "
    "trig(u):1";

TEST(Basis, MixedLibraryEvaluatesItsFactors) {
  const std::vector<std::string> inputs = {"q", "w", "u"};
  const Basis basis(inputs, kMixed);
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> uniform(-2, 2);
  Eigen::MatrixXd Z = Eigen::MatrixXd::NullaryExpr(9, 3, [&] { return uniform(rng); });
  Eigen::MatrixXd Psi(9, basis.num_features());
  basis.EvaluateRows(Z, Psi);
  Eigen::VectorXd psi(basis.num_features()), scratch(basis.scratch_size());
  for (int r = 0; r < Z.rows(); ++r) {
    const Eigen::VectorXd z = Z.row(r).transpose();
    basis.Evaluate(z, psi, scratch);
    // The rows' evaluation is the point's, bit for bit.
    EXPECT_TRUE(MatrixNear(Psi.row(r).transpose(), psi, 0.0));
    for (int m = 0; m < basis.num_features(); ++m) {
      // Products of at most six factors of size <= 8: a few roundings.
      const double expected = Direct(basis, m, z);
      EXPECT_NEAR(psi[m], expected, 64 * 1e-16 * (1 + std::abs(expected))) << basis.feature_name(m);
    }
  }
}

TEST(Basis, MixedLibraryJacobianMatchesCentralDifferences) {
  const std::vector<std::string> inputs = {"q", "w", "u"};
  const Basis basis(inputs, kMixed);
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> uniform(-1.5, 1.5);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd z = Eigen::VectorXd::NullaryExpr(3, [&] { return uniform(rng); });
    Eigen::MatrixXd analytic(basis.num_features(), 3), numeric(basis.num_features(), 3);
    Eigen::VectorXd scratch(basis.scratch_size());
    basis.Jacobian(z, analytic, scratch);
    // Central differences: truncation h^2 |f'''| / 6 with |f'''| below about 2e3 for these
    // products on [-1.5, 1.5], rounding eps |f| / h: both about 1e-7 at h = 1e-5.
    const double h = 1e-5;
    Eigen::VectorXd plus(basis.num_features()), minus(basis.num_features());
    for (int j = 0; j < 3; ++j) {
      Eigen::VectorXd zp = z, zm = z;
      zp[j] += h;
      zm[j] -= h;
      basis.Evaluate(zp, plus, scratch);
      basis.Evaluate(zm, minus, scratch);
      numeric.col(j) = (plus - minus) / (2 * h);
    }
    EXPECT_TRUE(MatrixNear(analytic, numeric, 1e-6));
    // A perturbed derivative would fail the same test.
    Eigen::MatrixXd wrong = analytic;
    wrong(basis.FindFeature("q*sin(q)"), 0) += 1e-4;
    EXPECT_FALSE(MatrixNear(wrong, numeric, 1e-6));
  }
}

TEST(Basis, RestrictIsTheSpecificationOverTheKeptInputs) {
  const std::vector<std::string> inputs = {"q", "w", "u", "v"};
  const Basis full(inputs, "poly:2 + trig(q,w):1 * poly(u,w):1 + w*sin(q) + cos(v) + sin(w)");
  std::vector<int> index;
  const Basis kept = full.Restrict({0, 2, 3}, &index);  // w left out
  EXPECT_EQ(kept.ToString(), "poly:2 + trig(q):1*poly(u):1 + cos(v)");
  EXPECT_EQ(kept.input_names(), (std::vector<std::string>{"q", "u", "v"}));
  // The full library's features without w, in order.
  std::vector<std::string> expected;
  std::vector<int> expected_index;
  for (int m = 0; m < full.num_features(); ++m) {
    if (!full.UsesInput(m, 1)) {
      expected.push_back(full.feature_name(m));
      expected_index.push_back(m);
    }
  }
  EXPECT_EQ(kept.feature_names(), expected);
  EXPECT_EQ(index, expected_index);
  // Nothing left: an error naming the library.
  const Basis trig_only(inputs, "trig(w):1 * poly:1");
  const std::string what = ErrorOf([&] { trig_only.Restrict({0, 2}, nullptr); });
  EXPECT_NE(what.find("no feature"), std::string::npos) << what;
}

TEST(Basis, ExtendAppendsNewFeaturesByName) {
  const std::vector<std::string> inputs = {"q", "u"};
  const Basis base(inputs, "poly:1 + trig(q):1");
  const Basis grown = base.Extend({"u*sin(q)", "q", "sin(q)*u", "q^2", "cos(q)*cos(q)"});
  EXPECT_EQ(grown.ToString(), "poly:1 + trig(q):1 + sin(q)*u + q^2 + cos(q)^2");
  EXPECT_EQ(grown.feature_names(), (std::vector<std::string>{"q", "u", "sin(q)", "cos(q)",
                                                             "sin(q)*u", "q^2", "cos(q)^2"}));
  EXPECT_THROW(base.Extend({"q + u"}), BasisError);  // two features
  EXPECT_THROW(base.Extend({"z"}), BasisError);      // not an input
}

// The message and column of the BasisError spec throws.
std::pair<std::string, int> SpecError(const std::string& spec) {
  try {
    Basis({"pitch", "q1", "u"}, spec);
  } catch (const BasisError& e) {
    return {e.what(), e.column()};
  }
  return {"", -1};
}

TEST(Basis, BadSpecificationsNameTheColumn) {
  struct Case {
    std::string spec;
    int column;
    std::string says;
  };
  const std::vector<Case> cases = {
      {"poly:2 + trig(q9):1", 15, "unknown variable 'q9'"},
      {"poly:2 + trig(q9):1", 15, "the inputs are pitch, q1, u"},
      {"poly:0", 6, "degree out of range: expected 1 to 32, got 0"},
      {"poly:33", 6, "degree out of range"},
      {"trig(q1):0", 10, "frequency out of range"},
      {"sin(40*q1)", 5, "frequency out of range"},
      {"q1^0", 4, "power out of range"},
      {"poly:99999999999", 6, "degree out of range"},
      {"poly:", 6, "expected a degree, got the end"},
      {"trig(q1)", 9, "expected ':' and a frequency after trig(...), got the end"},
      {"trig:2", 5, "expected '(' and the variables after trig"},
      {"poly:1 + exp(q1)", 10, "unknown function 'exp': expected poly, trig, sin or cos"},
      {"poly:2 +", 9, "expected poly, trig, a variable, sin(...), cos(...) or '(', got the end"},
      {"poly:2 trig(q1):1", 8, "expected '+', '*' or the end, got 'trig'"},
      {"(poly:1 + q1", 13, "expected ')' to close the '(' of column 1, got the end"},
      {"poly(q1,):2", 9, "expected a variable name, got ')'"},
      {"trig(q1,q1):1", 9, "variable 'q1' appears twice"},
      {"poly:1 + \"q1", 10, "a quoted name is not closed"},
      {"sin(q1", 7, "expected ')' after the variable"},
      {"", 0, "the specification is empty"},
      {"   ", 0, "the specification is empty"},
      {"poly:1 + )", 10, "got ')'"},
  };
  for (const Case& c : cases) {
    const auto [what, column] = SpecError(c.spec);
    EXPECT_EQ(column, c.column) << c.spec << ": " << what;
    EXPECT_NE(what.find(c.says), std::string::npos) << c.spec << ": " << what;
    EXPECT_NE(what.find("basis '" + c.spec + "'"), std::string::npos) << what;
  }
  // Syntax alone is checked without the inputs.
  EXPECT_NO_THROW(CheckBasisSyntax("poly:2 + trig(anything):1"));
  EXPECT_THROW(CheckBasisSyntax("poly:2 +"), BasisError);
}

TEST(Basis, TooManyFeaturesIsAnErrorBeforeTheyAreMade) {
  const std::string what = ErrorOf([] { Basis(Names(12), "poly:9"); });
  EXPECT_NE(what.find("more than 100000 features"), std::string::npos) << what;
  const std::string product = ErrorOf([] { Basis(Names(12), "poly:4 * poly:4"); });
  EXPECT_NE(product.find("3308761 products, more than 1000000"), std::string::npos) << product;
  EXPECT_EQ(Basis(Names(12), "poly:4").num_features(), 1819);
}

#ifndef NDEBUG
// Debug builds (the sanitizer preset) assert the sizes of every evaluation.
TEST(PolynomialBasisDeathTest, EvaluationsAssertTheirSizes) {
  const PolynomialBasis basis(Names(3), 2);  // 9 features
  Eigen::VectorXd short_psi(8);
  Eigen::MatrixXd wide_J(9, 4), Psi(5, 9);
  const Eigen::Vector3d z(0.1, 0.2, 0.3);
  EXPECT_DEATH(basis.Evaluate(z, short_psi), "num_features");
  EXPECT_DEATH(basis.Jacobian(z, wide_J), "num_inputs");
  EXPECT_DEATH(basis.EvaluateRows(Eigen::MatrixXd::Zero(4, 3), Psi), "Z.rows");
}
#endif

}  // namespace
}  // namespace cml
