// The paper's claim: the whole lasso path costs about one least-squares fit. Both fits
// below do the same work up to the solve (features, one shared Gram for 10 outputs); the
// lasso fit then runs 10 LARS paths and BIC, the OLS fit one factorization.
// Paper-sized problem: 12 inputs (10 states, 2 actions), degree 2, 90 features, 10 outputs,
// on two data sets: synthetic correlated inputs with sparse quadratic outputs, and (when
// built with the simulation) the robot's own exploration log, the paper's data.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <random>

#include "cml/basis_growth.h"
#include "cml/fit.h"
#ifdef CML_WITH_SIM
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant_exploration.h"
#endif

namespace {

struct Data {
  Eigen::MatrixXd Z, Y;
};

// Correlated inputs and sparse quadratic outputs with noise, seeded.
Data MakeData(int rows) {
  std::mt19937 rng(42);
  std::normal_distribution<double> normal;
  const Eigen::MatrixXd mix =
      Eigen::MatrixXd::NullaryExpr(12, 12, [&] { return 0.3 * normal(rng); }) +
      Eigen::MatrixXd::Identity(12, 12);
  Data d{Eigen::MatrixXd::NullaryExpr(rows, 12, [&] { return normal(rng); }) * mix,
         Eigen::MatrixXd(rows, 10)};
  for (int i = 0; i < 10; ++i) {
    d.Y.col(i) = 0.9 * d.Z.col(i) + 0.2 * d.Z.col(10 + i % 2).cwiseProduct(d.Z.col((i + 3) % 10)) +
                 0.05 * Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
  }
  return d;
}

#ifdef CML_WITH_SIM
// The paper's 10 varying states and 2 actions from a seeded exploration of rows / 25 s.
Data RobotData(int rows) {
  const cml::sim::Plant plant(cml::sim::PaperPlantSpec());
  cml::sim::PlantRun run(plant);
  cml::sim::PlantExplorationOptions options;
  const double rate = plant.spec().action_rate_hz;
  options.seconds = rows / rate + 1.0 / rate;
  const cml::sim::ExplorationLog log = cml::sim::ExplorePlant(run, options);
  const std::vector<std::string> inputs = {"pitch",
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
  Data d{Eigen::MatrixXd(rows, 12), Eigen::MatrixXd(rows, 10)};
  for (int c = 0; c < 12; ++c) {
    const auto column =
        std::find(log.columns.begin(), log.columns.end(), inputs[c]) - log.columns.begin();
    for (int r = 0; r < rows; ++r) {
      d.Z(r, c) = log.at(r, column);
      if (c < 10) d.Y(r, c) = log.at(r + 1, column);
    }
  }
  return d;
}
#endif

void Fit(benchmark::State& state, cml::Criterion criterion, [[maybe_unused]] bool robot,
         cml::FitMethod method = cml::FitMethod::kLasso) {
#ifdef CML_WITH_SIM
  const Data d = robot ? RobotData(static_cast<int>(state.range(0)))
                       : MakeData(static_cast<int>(state.range(0)));
#else
  const Data d = MakeData(static_cast<int>(state.range(0)));
#endif
  std::vector<std::string> states, actions = {"u0", "u1"}, targets;
  for (int i = 0; i < 10; ++i) states.push_back("s" + std::to_string(i));
  cml::FitOptions options;
  options.method = method;
  options.criterion = criterion;
  for (auto _ : state) {
    cml::ModelBuilder builder(states, actions, states, options);
    builder.AddRows(d.Z, d.Y);
    benchmark::DoNotOptimize(builder.Fit());
  }
  state.counters["rows"] = static_cast<double>(state.range(0));
}

void BM_FitLassoBic(benchmark::State& state) { Fit(state, cml::Criterion::kBic, false); }
void BM_FitOls(benchmark::State& state) { Fit(state, cml::Criterion::kOls, false); }
// Ridge: one eigendecomposition of the Gram and a GCV search per output.
void BM_FitRidgeGcv(benchmark::State& state) {
  Fit(state, cml::Criterion::kBic, false, cml::FitMethod::kRidge);
}
#ifdef CML_WITH_SIM
void BM_FitLassoBicRobot(benchmark::State& state) { Fit(state, cml::Criterion::kBic, true); }
void BM_FitOlsRobot(benchmark::State& state) { Fit(state, cml::Criterion::kOls, true); }
void BM_FitRidgeGcvRobot(benchmark::State& state) {
  Fit(state, cml::Criterion::kBic, true, cml::FitMethod::kRidge);
}
#endif

// The 10 lasso paths alone, from prepared sufficient statistics.
void BM_LassoPaths(benchmark::State& state) {
  const Data d = MakeData(static_cast<int>(state.range(0)));
  std::vector<std::string> inputs;
  inputs.reserve(12);
  for (int i = 0; i < 12; ++i) inputs.push_back("z" + std::to_string(i));
  const cml::PolynomialBasis basis(inputs, 2);
  Eigen::MatrixXd psi(d.Z.rows(), basis.num_features());
  basis.EvaluateRows(d.Z, psi);
  cml::SufficientStatistics stats(basis.num_features(), 10);
  stats.AddRows(psi, d.Y);
  const Eigen::VectorXd inv = (stats.sxx().diagonal() / d.Z.rows()).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd gram = inv.asDiagonal() * stats.sxx() * inv.asDiagonal();
  const Eigen::MatrixXd xty = inv.asDiagonal() * stats.sxy();
  std::vector<cml::LarsPath> paths(10);
  for (auto _ : state) {
    for (int i = 0; i < 10; ++i) {
      paths[i] = cml::LassoPath(gram, xty.col(i), stats.syy()(i, i), d.Z.rows());
      benchmark::DoNotOptimize(paths[i]);
    }
  }
  // The work the paths did, from their knots: with m = |A| on each step, the direction
  // solve is m^2 / 2 multiply-adds and the inactive correlations (k - m) m; the paper's
  // BIC picks knot bic_knot_max at the latest.
  const double k = static_cast<double>(basis.num_features());
  double steps = 0, drops = 0, active = 0, solve = 0, inactive = 0, bic_knot_max = 0;
  for (const cml::LarsPath& path : paths) {
    steps += path.steps;
    drops += static_cast<double>(std::count_if(
        path.events.begin(), path.events.end(),
        [](const cml::LarsEvent& e) { return e.kind == cml::LarsEvent::Kind::kDrop; }));
    for (std::size_t t = 0; t + 1 < path.knots.size(); ++t) {
      const double m = static_cast<double>(path.knots[t].active.size());
      active += m;
      solve += m * m / 2;
      inactive += (k - m) * m;
    }
    const cml::Selection bic =
        cml::SelectKnot(path, cml::Criterion::kBic, d.Z.rows(), path.knots[0].rss, 0.0, 0);
    bic_knot_max = std::max(bic_knot_max, static_cast<double>(bic.knot));
  }
  state.counters["steps"] = steps;
  state.counters["drops"] = drops;
  state.counters["mean_active"] = active / steps;
  state.counters["solve_madds"] = solve;
  state.counters["inactive_madds"] = inactive;
  state.counters["bic_knot_max"] = bic_knot_max;
}

#ifdef CML_WITH_SIM
// Fits of other libraries on the paper-sized robot log (12 inputs, 10 outputs, 6000 rows),
// against degree 2 (docs/benchmarks.md, docs/learning.md): the same pass, Gram and paths.
const char* const kLibraries[] = {
    "poly:2",                              // 90 features
    "poly:2 + trig(s0,s6,s7):1 * poly:1",  // 162
    "poly:3",                              // 454
    "poly:4",                              // 1819
};

void BM_FitLibraryRobot(benchmark::State& state) {
  const Data d = RobotData(6000);
  std::vector<std::string> states, actions = {"u0", "u1"};
  for (int i = 0; i < 10; ++i) states.push_back("s" + std::to_string(i));
  cml::FitOptions options;
  options.basis = kLibraries[state.range(0)];
  int features = 0;
  for (auto _ : state) {
    cml::ModelBuilder builder(states, actions, states, options);
    builder.AddRows(d.Z, d.Y);
    const cml::FeatureModel model = builder.Fit();
    features = model.num_features();
    benchmark::DoNotOptimize(model.W().data());
  }
  state.counters["features"] = features;
  state.SetLabel(options.basis);
}

// Growing the library from poly:1 on the same log, every round.
void BM_GrowRobot(benchmark::State& state) {
  const Data d = RobotData(6000);
  std::vector<std::string> states, actions = {"u0", "u1"};
  for (int i = 0; i < 10; ++i) states.push_back("s" + std::to_string(i));
  cml::FitOptions options;
  options.basis = "poly:1";
  int features = 0, rounds = 0;
  for (auto _ : state) {
    const cml::GrowthResult grown = cml::GrowBasis(states, actions, states, d.Z, d.Y, options);
    features = grown.model.num_features();
    rounds = static_cast<int>(grown.summary.growth.size()) - 1;
    benchmark::DoNotOptimize(grown.model.W().data());
  }
  state.counters["features"] = features;
  state.counters["rounds"] = rounds;
}
#endif

}  // namespace

BENCHMARK(BM_FitLassoBic)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitOls)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitRidgeGcv)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LassoPaths)->Arg(6000)->Unit(benchmark::kMillisecond);
#ifdef CML_WITH_SIM
BENCHMARK(BM_FitLassoBicRobot)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitOlsRobot)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitRidgeGcvRobot)->Arg(6000)->Arg(60000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitLibraryRobot)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
// About 90 s a fit on this machine: one iteration.
BENCHMARK(BM_FitLibraryRobot)->Arg(3)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GrowRobot)->Unit(benchmark::kMillisecond);
#endif
BENCHMARK_MAIN();
