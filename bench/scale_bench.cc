// Fits at humanoid size (issue 19): the whole fit (features, Gram, least squares, paths)
// of seeded synthetic logs of n_z inputs, degree 2, against rows and inputs, with the
// paths' stopping rule (FitOptions::path_stop kBound, the default) and without (kFull).
// Counters: the phases' seconds (FitSummary::timing; "paths" includes least squares), the
// knots per output and the features chosen. docs/benchmarks.md, "Large fits".
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "cml/fit.h"

namespace {

struct Log {
  std::vector<std::string> state, action;
  Eigen::MatrixXd Z, Y;  // (rows x n_z), (rows x n_s)
};

// A humanoid-like log: n_s = 2 n_z / 3 states and n_z / 3 actions, correlated Gaussian
// inputs, and next states that are sparse in the degree-2 library: the state itself, an
// action, a neighbour, one state-action product and one square, plus noise.
Log MakeLog(int inputs, int rows, int outputs, unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  const int n_s = 2 * inputs / 3, n_a = inputs - n_s;
  Log log;
  for (int i = 0; i < n_s; ++i) log.state.push_back("s" + std::to_string(i));
  for (int i = 0; i < n_a; ++i) log.action.push_back("a" + std::to_string(i));
  // Inputs: z = x M with M = I + a sparse band of couplings (correlated, full rank).
  Eigen::MatrixXd mix = Eigen::MatrixXd::Identity(inputs, inputs);
  for (int i = 0; i + 1 < inputs; ++i) mix(i, i + 1) = 0.4;
  log.Z = Eigen::MatrixXd::NullaryExpr(rows, inputs, [&] { return normal(rng); }) * mix;
  log.Y.resize(rows, outputs);
  for (int i = 0; i < outputs; ++i) {
    const int s = i % n_s, a = n_s + i % n_a, t = (s + 7) % n_s;
    log.Y.col(i) = 0.95 * log.Z.col(s) + 0.1 * log.Z.col(a) + 0.05 * log.Z.col(t) +
                   0.05 * log.Z.col(t).cwiseProduct(log.Z.col(a)) +
                   0.02 * log.Z.col(s).cwiseAbs2() +
                   0.01 * Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
  }
  return log;
}

// range(0) inputs, range(1) rows, range(2) outputs, range(3) the rule: 0 kCapped (the
// default), 1 kFull (whole paths), 2 kBound.
void BM_LargeFit(benchmark::State& state) {
  const int inputs = static_cast<int>(state.range(0));
  const int rows = static_cast<int>(state.range(1));
  const int outputs = static_cast<int>(state.range(2));
  const Log log = MakeLog(inputs, rows, outputs);
  if (outputs > static_cast<int>(log.state.size())) {
    state.SkipWithError("more outputs than states");
    return;
  }
  std::vector<std::string> targets(log.state.begin(), log.state.begin() + outputs);
  cml::FitOptions options;
  const cml::PathStop rules[] = {cml::PathStop::kCapped, cml::PathStop::kFull,
                                 cml::PathStop::kBound};
  options.path_stop = rules[state.range(3)];
  cml::FitSummary summary;
  int features = 0;
  for (auto _ : state) {
    cml::ModelBuilder builder(log.state, log.action, targets, options);
    builder.AddRows(log.Z, log.Y.leftCols(outputs));
    const cml::FeatureModel model = builder.Fit(&summary);
    features = model.num_features();
    benchmark::DoNotOptimize(model.W().data());
  }
  double knots = 0, chosen = 0;
  for (const cml::OutputFit& out : summary.outputs) {
    knots += out.knots;
    chosen += out.r2 > 0 ? 1 : 0;
  }
  state.counters["features"] = features;
  state.counters["features_s"] = summary.timing.features;
  state.counters["gram_s"] = summary.timing.gram;
  state.counters["paths_s"] = summary.timing.paths;
  state.counters["knots_per_output"] = knots / outputs;
  const char* const labels[] = {"capped", "full paths", "bound only"};
  state.SetLabel(labels[state.range(3)]);
}

}  // namespace

// The targets: 90 inputs (4185 features), 60 outputs, 100000 rows; 30 inputs (495
// features), 10 outputs, 60000 rows.
BENCHMARK(BM_LargeFit)
    ->Args({90, 100000, 60, 0})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
BENCHMARK(BM_LargeFit)
    ->Args({30, 60000, 10, 0})
    ->Args({30, 60000, 10, 1})
    ->Args({30, 60000, 10, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
// Curves: against rows (30 inputs, 10 outputs) and against inputs (10000 rows, 10 outputs).
BENCHMARK(BM_LargeFit)
    ->ArgsProduct({{30}, {5000, 10000, 20000, 40000, 80000, 160000}, {10}, {0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
BENCHMARK(BM_LargeFit)
    ->ArgsProduct({{15, 20, 30, 45, 60, 90}, {10000}, {10}, {0}})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
// Whole paths (to their least-squares end) up to 1080 features: beyond, hours.
BENCHMARK(BM_LargeFit)
    ->ArgsProduct({{15, 20, 30, 45}, {10000}, {10}, {1}})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
BENCHMARK_MAIN();
