// Fuzzes the feature library's specifications (basis.h): arbitrary text over four inputs
// gives a library or a cml::Error (a BasisError for the text). A library reads back from its
// canonical specification to the same features, and evaluates finite values and derivatives
// at a point.
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "cml/basis.h"
#include "cml/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Long texts only make longer lists; products are bounded by the library itself.
  if (size > 256) return 0;
  const std::string_view spec(reinterpret_cast<const char*>(data), size);
  // The work of a library grows with its orders: with the sanitizers, poly:4 * poly:14 *
  // poly:4 over four inputs (720k products, 14949 features; 1 s in Release) took 14 s, past
  // run_fuzzers.sh's 10 s per input, and poly:8 * poly:8 (244k products) 5.9 s on a loaded
  // machine. The text's numbers summing to at most 12 keep a product of two libraries
  // under 44k (poly:6 * poly:6).
  int orders = 0;
  for (std::size_t i = 0; i < size; ++i) {
    if (spec[i] < '0' || spec[i] > '9') continue;
    int number = 0;
    for (; i < size && spec[i] >= '0' && spec[i] <= '9' && number <= 12; ++i) {
      number = 10 * number + (spec[i] - '0');
    }
    orders += number;
    if (orders > 12) return 0;
  }
  const std::vector<std::string> inputs = {"a", "b", "q", "u v"};
  try {
    const cml::Basis basis(inputs, spec);
    cml::fuzz::Check(basis.num_features() >= 1 && basis.num_features() <= cml::kMaxBasisFeatures,
                     "library size out of bounds");
    const cml::Basis again(inputs, basis.ToString());
    cml::fuzz::Check(again.feature_names() == basis.feature_names(),
                     "the canonical specification does not read back to the same features");
    cml::fuzz::Check(again.ToString() == basis.ToString(), "ToString is not canonical");
    for (int m = 0; m < basis.num_features(); ++m) {
      const cml::Basis one(inputs, basis.feature_spec(m));
      cml::fuzz::Check(one.num_features() == 1 && one.feature_name(0) == basis.feature_name(m),
                       "a feature's specification is not that feature");
    }
    // Values of size about 1: every power up to 32 stays finite.
    const Eigen::Vector4d z(0.3, -0.7, 1.1, 0.5);
    Eigen::VectorXd psi(basis.num_features()), scratch(basis.scratch_size());
    Eigen::MatrixXd dpsi(basis.num_features(), 4);
    basis.Evaluate(z, psi, scratch);
    basis.Jacobian(z, dpsi, scratch);
    cml::fuzz::Check(psi.allFinite() && dpsi.allFinite(), "non-finite features or derivatives");
  } catch (const cml::BasisError& e) {
    cml::fuzz::Check(e.column() >= 0 && e.column() <= static_cast<int>(size) + 1,
                     "error column outside the text");
  } catch (const cml::Error&) {
  }
  return 0;
}
