// Feature and derivative evaluation per row (the control tick's psi(z) and d psi / d z) for
// the paper's 12 inputs: the polynomial library of degree 2 (90 features) against a library
// of the same size with sin and cos of the three angles (pitch and the shoulders) and their
// products with every input, and larger ones of each kind (docs/benchmarks.md).
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "cml/basis.h"

namespace {

const std::vector<std::string>& PaperInputs() {
  static const std::vector<std::string> inputs = {"pitch",
                                                  "pitch_rate",
                                                  "wheel_left_pos",
                                                  "wheel_right_pos",
                                                  "wheel_left_vel",
                                                  "wheel_right_vel",
                                                  "shoulder_left_pos",
                                                  "shoulder_right_pos",
                                                  "shoulder_left_vel",
                                                  "shoulder_right_vel",
                                                  "shoulder_left_vel_ref",
                                                  "shoulder_right_vel_ref"};
  return inputs;
}

// The libraries benchmarked, by index.
const char* const kSpecs[] = {
    // 90 features each
    "poly:2",
    ("poly:1 + trig(pitch,shoulder_left_pos,shoulder_right_pos):1 + "
     "trig(pitch,shoulder_left_pos,shoulder_right_pos):1 * poly:1"),
    // 162 and 454 features
    "poly:2 + trig(pitch,shoulder_left_pos,shoulder_right_pos):1 * poly:1",
    "poly:3",
};

void EvaluateAndJacobian(benchmark::State& state) {
  const cml::Basis basis(PaperInputs(), kSpecs[state.range(0)]);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 0.3);
  const Eigen::VectorXd z = Eigen::VectorXd::NullaryExpr(12, [&] { return normal(rng); });
  Eigen::VectorXd psi(basis.num_features()), scratch(basis.scratch_size());
  Eigen::MatrixXd dpsi(basis.num_features(), basis.num_inputs());
  for (auto _ : state) {
    basis.Evaluate(z, psi, scratch);
    basis.Jacobian(z, dpsi, scratch);
    benchmark::DoNotOptimize(psi.data());
    benchmark::DoNotOptimize(dpsi.data());
  }
  state.counters["features"] = basis.num_features();
  state.SetLabel(basis.ToString());
}

void Evaluate(benchmark::State& state) {
  const cml::Basis basis(PaperInputs(), kSpecs[state.range(0)]);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 0.3);
  const Eigen::VectorXd z = Eigen::VectorXd::NullaryExpr(12, [&] { return normal(rng); });
  Eigen::VectorXd psi(basis.num_features()), scratch(basis.scratch_size());
  for (auto _ : state) {
    basis.Evaluate(z, psi, scratch);
    benchmark::DoNotOptimize(psi.data());
  }
  state.counters["features"] = basis.num_features();
}

// The fit's evaluation: a block of 512 rows at a time, column by column.
void EvaluateRows(benchmark::State& state) {
  const cml::Basis basis(PaperInputs(), kSpecs[state.range(0)]);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 0.3);
  const Eigen::MatrixXd Z = Eigen::MatrixXd::NullaryExpr(512, 12, [&] { return normal(rng); });
  Eigen::MatrixXd Psi(512, basis.num_features());
  for (auto _ : state) {
    basis.EvaluateRows(Z, Psi);
    benchmark::DoNotOptimize(Psi.data());
  }
  state.counters["features"] = basis.num_features();
  state.counters["rows"] = 512;
}

void BM_BasisEvaluateAndJacobian(benchmark::State& state) { EvaluateAndJacobian(state); }
void BM_BasisEvaluate(benchmark::State& state) { Evaluate(state); }
void BM_BasisEvaluateRows(benchmark::State& state) { EvaluateRows(state); }

}  // namespace

BENCHMARK(BM_BasisEvaluateAndJacobian)->DenseRange(0, 3)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_BasisEvaluate)->DenseRange(0, 3)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_BasisEvaluateRows)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
