// The feature library psi(z) over the model inputs z (n_z): k features, each a product of
// univariate factors of distinct kinds, z_j^p, sin(f z_j)^p or cos(f z_j)^p, without the
// constant term (the intercept is fitted separately). A library is declared by a
// specification string (docs/learning.md, "Feature libraries"):
//
//   poly:D              all monomials of degree 1..D of every input (the paper's: D = 2)
//   poly(v1,v2,...):D   all monomials of degree 1..D of those inputs
//   trig(v1,v2,...):K   sin(k v) and cos(k v), k = 1..K, for each variable
//   v  v^p  sin(v)  cos(k*v)  sin(v)^p   one feature (a product of them is one feature)
//   A + B               union: A's features, then those of B that are not in A
//   A * B               tensor product: a*b for each feature a of A, each b of B, in that
//                       order, a product already there kept once; * binds tighter than +
//   (A)                 grouping
//
// Factors of the same function of the same input multiply into a power (x*x = x^2,
// sin(x)*sin(x) = sin(x)^2); other factors stay side by side (x*sin(x), sin(x)*cos(x)). No
// other identity is applied: sin(2x) and 2 sin(x) cos(x) are two features, and the fit
// sets the second aside as collinear. Orders: poly lists monomials by degree, then
// lexicographically over the inputs in z order, as scikit-learn's PolynomialFeatures
// (include_bias=False): 12 inputs at degree 2 give 12 + 78 = 90 features. trig lists, per
// variable in z order, sin(v), cos(v), sin(2*v), cos(2*v), ... Variables are listed in z
// order whatever order the specification names them in.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <string_view>
#include <vector>

#include "cml/error.h"

namespace cml {

// A specification string that does not parse, names an unknown variable, or asks for a
// degree, frequency or size out of range; column() is the 1-based column in the string
// where the problem starts (0: the whole string).
class BasisError : public Error {
 public:
  BasisError(const std::string& message, int column) : Error(message), column_(column) {}
  int column() const { return column_; }

 private:
  int column_;
};

// The bounds a specification is checked against.
inline constexpr int kMaxBasisDegree = 32;        // D of poly, and the power p of a factor
inline constexpr int kMaxBasisFrequency = 32;     // K of trig, and f of sin(f*v)
inline constexpr int kMaxBasisFeatures = 100000;  // features of a library, and of any part

// Checks the syntax of a specification (not its variables, which need the inputs): throws
// BasisError naming the column.
void CheckBasisSyntax(std::string_view spec);

// The specification of the polynomial library of degree d: "poly:d".
std::string PolynomialSpec(int degree);
// A variable's name as a specification writes it: in double quotes when it holds a
// character of the syntax (space, + * ( ) ^ : , "), is a keyword (poly, trig, sin, cos) or
// is made of digits only; as it is otherwise.
std::string SpecVariable(const std::string& name);

enum class FactorKind { kPower, kSin, kCos };

// One univariate factor of a feature: z_j^p (kPower), sin(f z_j)^p or cos(f z_j)^p.
struct BasisFactor {
  int input = 0;  // j
  FactorKind kind = FactorKind::kPower;
  int frequency = 1;  // f (1 for a power)
  int power = 1;      // p >= 1
  int slot = -1;      // trigonometric factors: sin(f z_j) in scratch[2 slot], cos in 2 slot + 1
};

class Basis {
 public:
  // The polynomial library poly:degree over every input. Throws cml::Error for degree < 1
  // (BasisError beyond kMaxBasisDegree), no inputs, or duplicate or empty input names.
  Basis(std::vector<std::string> input_names, int degree);
  // The library a specification declares over these inputs. Throws BasisError naming the
  // column of the specification (syntax, unknown or repeated variable, a degree or
  // frequency out of range, too many features, no feature at all), cml::Error for the names.
  Basis(std::vector<std::string> input_names, std::string_view spec);

  int num_inputs() const { return static_cast<int>(input_names_.size()); }
  int num_features() const { return static_cast<int>(term_begin_.size()) - 1; }
  const std::vector<std::string>& input_names() const { return input_names_; }

  // The canonical specification: variables in z order, single spaces around "+", minimal
  // parentheses. Basis(input_names(), ToString()) has the same features in the same order.
  const std::string& ToString() const { return spec_; }
  // D when the library is exactly poly:D over every input (ToString() == "poly:D"), else 0.
  int degree() const { return degree_; }

  // Exponents P (k x n_z) of the power factors: a monomial psi_m(z) = prod_j z_j^P(m, j);
  // trigonometric factors are not counted in P.
  const Eigen::MatrixXi& powers() const { return powers_; }
  // Index of the monomial with these exponents (n_z), or -1.
  int FindFeature(const Eigen::Ref<const Eigen::VectorXi>& exponents) const;
  // Index of the feature with this name (as feature_names() writes it), or -1.
  int FindFeature(std::string_view name) const;

  // Readable names: "pitch", "pitch^2", "pitch*shoulder_l", "sin(q1)", "cos(2*q1)",
  // "cos(pitch)*shoulder_left_vel_ref". Each is also the specification of that one feature,
  // unless an input's name holds a character of the specification syntax (space, + * ( ) ^
  // : , "), a keyword (poly, trig, sin, cos) or digits only: feature_spec() then writes such
  // a name in double quotes.
  std::vector<std::string> feature_names() const;
  std::string feature_name(int m) const;
  std::string feature_spec(int m) const;

  // Feature m's factors: factor(t) for t in [factor_begin(m), factor_begin(m + 1)), by
  // input, then power, sin, cos, then frequency.
  int factor_begin(int m) const { return term_begin_[m]; }
  const BasisFactor& factor(int t) const { return term_[t]; }
  // Whether feature m has a factor of input j.
  bool UsesInput(int m, int j) const;

  // The evaluations allocate nothing. They run inside the control tick, so their sizes are
  // checked by assertions only (debug builds): the callers size the buffers (the model's
  // own workspace, which its every call checks). Trigonometric factors are computed once
  // per call into caller storage, scratch (scratch_size(): 2 per input and frequency in
  // use; 0 for a polynomial library).
  int scratch_size() const { return 2 * num_slots_; }
  // sin(f z_j), cos(f z_j) of every trigonometric factor into scratch.
  void FillScratch(const Eigen::Ref<const Eigen::VectorXd>& z,
                   Eigen::Ref<Eigen::VectorXd> scratch) const;
  // psi(z) (k) into caller storage.
  void Evaluate(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> psi,
                Eigen::Ref<Eigen::VectorXd> scratch) const;
  // d psi / d z (k x n_z), by the product rule: d psi_m / d z_j = sum over m's factors g of
  // z_j of g'(z_j) times m's other factors; for a monomial P_mj z_j^(P_mj - 1) prod_{i != j}
  // z_i^P_mi.
  void Jacobian(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> dpsi_dz,
                Eigen::Ref<Eigen::VectorXd> scratch) const;
  // The same without scratch: allocates it when scratch_size() > 0 (tests, Python; the
  // control tick passes its workspace's).
  void Evaluate(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> psi) const;
  void Jacobian(const Eigen::Ref<const Eigen::VectorXd>& z,
                Eigen::Ref<Eigen::MatrixXd> dpsi_dz) const;

  // Feature rows for a block of inputs: Z (rows x n_z) -> Psi (rows x k), column by column,
  // each entry computed as Evaluate computes it (bit for bit). Allocates the trigonometric
  // columns of the block (the fit's use, not the tick's).
  void EvaluateRows(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                    Eigen::Ref<Eigen::MatrixXd> Psi) const;

  // Value and derivative (by its own input) of factor f at z, the trigonometric values
  // read from scratch as FillScratch leaves them.
  static double FactorValue(const BasisFactor& f, const Eigen::Ref<const Eigen::VectorXd>& z,
                            const Eigen::Ref<const Eigen::VectorXd>& scratch);
  static double FactorDerivative(const BasisFactor& f, const Eigen::Ref<const Eigen::VectorXd>& z,
                                 const Eigen::Ref<const Eigen::VectorXd>& scratch);

  // The library over some of the inputs (indices into input_names(), ascending): the
  // features of the others left out, the rest in order, and the specification with the
  // left-out variables taken out of every list (a part left with no variable goes). That
  // is the specification applied to the kept inputs. feature_index[m] is the index here of
  // the kept library's feature m. Throws BasisError when no feature is left.
  Basis Restrict(const std::vector<int>& kept_inputs, std::vector<int>* feature_index) const;

  // This library with these features (specifications of one feature each, such as
  // feature_spec()) appended, those it already has skipped; its specification is this one
  // followed by " + name" for each feature added. Throws BasisError for a name that is not
  // one feature over these inputs.
  Basis Extend(const std::vector<std::string>& features) const;

 private:
  struct Built;
  explicit Basis(Built built);
  std::string FeatureText(int m, bool quote) const;
  // The evaluations on views the public ones pass on (scratch of scratch_size() doubles).
  void FillSlots(const Eigen::Ref<const Eigen::VectorXd>& z, double* scratch) const;
  void EvaluateInto(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd>& psi,
                    Eigen::Ref<Eigen::VectorXd>& scratch) const;
  void JacobianInto(const Eigen::Ref<const Eigen::VectorXd>& z,
                    Eigen::Ref<Eigen::MatrixXd>& dpsi_dz,
                    Eigen::Ref<Eigen::VectorXd>& scratch) const;

  std::vector<std::string> input_names_;
  std::string spec_;
  int degree_ = 0;
  int num_slots_ = 0;
  // Feature m's factors: term_[term_begin_[m] .. term_begin_[m + 1]).
  std::vector<int> term_begin_;
  std::vector<BasisFactor> term_;
  Eigen::MatrixXi powers_;
  // Evaluation: feature m is feature parent_[m] (an earlier one) times one more factor
  // value, atom_[m] (z[atom] when >= 0, scratch[-1 - atom] otherwise); with parent -1 the
  // product of its factor values, left to right.
  std::vector<int> parent_;
  std::vector<int> atom_;
  std::vector<int> slot_input_, slot_frequency_;  // per trigonometric slot
};

// The name the library had when it held monomials only.
using PolynomialBasis = Basis;

namespace basis_detail {
// z^p for a small non-negative integer p, by repeated multiplication.
inline double IntPow(double z, int p) {
  double r = 1.0;
  for (int i = 0; i < p; ++i) r *= z;
  return r;
}
}  // namespace basis_detail

inline double Basis::FactorValue(const BasisFactor& f, const Eigen::Ref<const Eigen::VectorXd>& z,
                                 const Eigen::Ref<const Eigen::VectorXd>& scratch) {
  using basis_detail::IntPow;
  switch (f.kind) {
    case FactorKind::kPower:
      return IntPow(z[f.input], f.power);
    case FactorKind::kSin:
      return IntPow(scratch[Eigen::Index{2} * f.slot], f.power);
    case FactorKind::kCos:
      return IntPow(scratch[Eigen::Index{2} * f.slot + 1], f.power);
  }
  return 0.0;
}

inline double Basis::FactorDerivative(const BasisFactor& f,
                                      const Eigen::Ref<const Eigen::VectorXd>& z,
                                      const Eigen::Ref<const Eigen::VectorXd>& scratch) {
  using basis_detail::IntPow;
  switch (f.kind) {
    case FactorKind::kPower:
      return f.power * IntPow(z[f.input], f.power - 1);
    case FactorKind::kSin:  // d sin(f z)^p = p sin(f z)^(p-1) f cos(f z)
      return f.power * IntPow(scratch[Eigen::Index{2} * f.slot], f.power - 1) *
             (f.frequency * scratch[Eigen::Index{2} * f.slot + 1]);
    case FactorKind::kCos:  // d cos(f z)^p = -p cos(f z)^(p-1) f sin(f z)
      return -(f.power * IntPow(scratch[Eigen::Index{2} * f.slot + 1], f.power - 1) *
               (f.frequency * scratch[Eigen::Index{2} * f.slot]));
  }
  return 0.0;
}

}  // namespace cml
