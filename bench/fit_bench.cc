// The paper's claim: the whole lasso path costs about one least-squares fit. Both fits
// below do the same work up to the solve (features, one shared Gram for 10 outputs); the
// lasso fit then runs 10 LARS paths and BIC, the OLS fit one factorization.
// Paper-sized problem: 12 inputs (10 states, 2 actions), degree 2, 90 features, 10 outputs.
#include <benchmark/benchmark.h>

#include <random>

#include "cml/fit.h"

namespace {

struct Data {
  Eigen::MatrixXd Z, Y;
};

// Correlated inputs and sparse quadratic outputs with noise, seeded.
Data MakeData(int rows) {
  std::mt19937 rng(42);
  std::normal_distribution<double> normal;
  const Eigen::MatrixXd mix = Eigen::MatrixXd::NullaryExpr(12, 12, [&] { return 0.3 * normal(rng); }) +
                              Eigen::MatrixXd::Identity(12, 12);
  Data d{Eigen::MatrixXd::NullaryExpr(rows, 12, [&] { return normal(rng); }) * mix, Eigen::MatrixXd(rows, 10)};
  for (int i = 0; i < 10; ++i) {
    d.Y.col(i) = 0.9 * d.Z.col(i) + 0.2 * d.Z.col(10 + i % 2).cwiseProduct(d.Z.col((i + 3) % 10)) +
                 0.05 * Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
  }
  return d;
}

void Fit(benchmark::State& state, cml::Criterion criterion) {
  const Data d = MakeData(static_cast<int>(state.range(0)));
  std::vector<std::string> states, actions = {"u0", "u1"}, targets;
  for (int i = 0; i < 10; ++i) states.push_back("s" + std::to_string(i));
  cml::FitOptions options;
  options.criterion = criterion;
  for (auto _ : state) {
    cml::ModelBuilder builder(states, actions, states, options);
    builder.AddRows(d.Z, d.Y);
    benchmark::DoNotOptimize(builder.Fit());
  }
  state.counters["rows"] = static_cast<double>(state.range(0));
}

void BM_FitLassoBic(benchmark::State& state) { Fit(state, cml::Criterion::kBic); }
void BM_FitOls(benchmark::State& state) { Fit(state, cml::Criterion::kOls); }

// The 10 lasso paths alone, from prepared sufficient statistics.
void BM_LassoPaths(benchmark::State& state) {
  const Data d = MakeData(static_cast<int>(state.range(0)));
  std::vector<std::string> inputs;
  for (int i = 0; i < 12; ++i) inputs.push_back("z" + std::to_string(i));
  const cml::PolynomialBasis basis(inputs, 2);
  Eigen::MatrixXd psi(d.Z.rows(), basis.num_features());
  basis.EvaluateRows(d.Z, psi);
  cml::SufficientStatistics stats(basis.num_features(), 10);
  stats.AddRows(psi, d.Y);
  const Eigen::VectorXd inv = (stats.sxx().diagonal() / d.Z.rows()).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd gram = inv.asDiagonal() * stats.sxx() * inv.asDiagonal();
  const Eigen::MatrixXd xty = inv.asDiagonal() * stats.sxy();
  for (auto _ : state) {
    for (int i = 0; i < 10; ++i) {
      benchmark::DoNotOptimize(cml::LassoPath(gram, xty.col(i), stats.syy()(i, i), d.Z.rows()));
    }
  }
}

}  // namespace

BENCHMARK(BM_FitLassoBic)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitOls)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LassoPaths)->Arg(6000)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
