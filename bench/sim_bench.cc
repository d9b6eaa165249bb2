// Simulation speed of the paper's uBot plant: the closed loop (LQR balancing, shoulder servo,
// physics), a whole exploration run, the set-up and the ramp experiment. Targets: >= 200x real
// time at a 2 ms step, 240 s exploration < 2 s.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "cml/fit.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_exploration.h"
#include "cml/sim/ramp.h"

namespace {

// One simulated second of the uBot's closed loop on the plant layer (plants/ubot5.json:
// the wheel LQR at 250 Hz, the shoulder servos following moving references, physics) per
// iteration; reports x real time.
void BM_PlantClosedLoopSecond(benchmark::State& state) {
  cml::sim::PlantSpec spec =
      cml::sim::ReadPlantFile(std::string(CML_SOURCE_DIR) + "/plants/ubot5.json");
  spec.timestep_s = static_cast<double>(state.range(0)) * 1e-3;
  const cml::sim::Plant plant(std::move(spec));
  cml::sim::PlantRun run(plant);
  const int steps = static_cast<int>(1.0 / plant.action_period_s());
  Eigen::Vector2d action;
  long step = 0;
  for (auto _ : state) {
    for (int i = 0; i < steps; ++i, ++step) {
      const double reference = (step / 10) % 2 == 0 ? 0.8 : -0.8;
      action << reference, -reference;
      if (run.Step(action) != cml::sim::PlantStatus::kOk) {
        state.SkipWithError("the robot fell");
        return;
      }
    }
  }
  state.counters["x_real_time"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PlantClosedLoopSecond)->Arg(2)->Arg(1)->Unit(benchmark::kMillisecond);

// The paper's exploration: 240 s at 25 Hz of the built-in plant, including its set-up (load,
// settle, linearize, both LQR designs).
void BM_PlantExploration240s(benchmark::State& state) {
  cml::sim::PlantExplorationOptions options;
  options.seconds = 240.0;
  for (auto _ : state) {
    const cml::sim::Plant plant(cml::sim::PaperPlantSpec());
    cml::sim::PlantRun run(plant);
    const cml::sim::ExplorationLog log = cml::sim::ExplorePlant(run, options);
    benchmark::DoNotOptimize(log.values.data());
  }
}
BENCHMARK(BM_PlantExploration240s)->Unit(benchmark::kSecond)->Iterations(3);

// Set-up alone: MJCF load, contact settling, mjd_transitionFD and both LQR designs.
void BM_PaperPlantSetUp(benchmark::State& state) {
  for (auto _ : state) {
    const cml::sim::Plant plant(cml::sim::PaperPlantSpec());
    benchmark::DoNotOptimize(plant.inner_loop().front().lqr.gain.data());
  }
}
BENCHMARK(BM_PaperPlantSetUp)->Unit(benchmark::kMillisecond);

// The paper's ramp experiment on the plant layer: the three 30 s conditions of cml reproduce
// (2253 action steps, the learned arm controller at horizon 10 in one of them), with a model
// fitted once on 60 s of exploration without the wheel angles; plant loaded once.
void BM_RampExperiment30s(benchmark::State& state) {
  const cml::sim::Plant plant(cml::sim::PaperPlantSpec());
  cml::sim::PlantRun run(plant);
  cml::sim::PlantExplorationOptions exploration;
  exploration.seconds = 60.0;
  const cml::sim::ExplorationLog log = cml::sim::ExplorePlant(run, exploration);
  std::vector<std::string> states;
  for (const std::string& name : plant.state_names()) {
    if (name != "wheel_left_pos" && name != "wheel_right_pos") states.push_back(name);
  }
  const std::vector<std::string>& actions = plant.action_names();
  std::vector<std::size_t> columns;
  for (const std::vector<std::string>* names : {&std::as_const(states), &actions}) {
    for (const std::string& name : *names) {
      columns.push_back(static_cast<std::size_t>(
          std::find(log.columns.begin(), log.columns.end(), name) - log.columns.begin()));
    }
  }
  // Transitions: consecutive rows, inputs [s; a] of a row, targets s of the next.
  const auto n = static_cast<Eigen::Index>(log.rows()) - 1;
  const auto ns = static_cast<Eigen::Index>(states.size());
  Eigen::MatrixXd z(n, static_cast<Eigen::Index>(columns.size())), y(n, ns);
  for (Eigen::Index r = 0; r < n; ++r) {
    for (Eigen::Index c = 0; c < z.cols(); ++c) z(r, c) = log.at(r, columns[c]);
    for (Eigen::Index c = 0; c < ns; ++c) y(r, c) = log.at(r + 1, columns[c]);
  }
  cml::ModelBuilder builder(states, actions, states);
  builder.AddRows(z, y);
  const cml::FeatureModel model = builder.Fit();
  cml::sim::RampOptions options;
  for (auto _ : state) {
    const cml::sim::RampResult result = cml::sim::RunRampExperiment(plant, model, options);
    benchmark::DoNotOptimize(result.runs.back().series.t.data());
  }
}
BENCHMARK(BM_RampExperiment30s)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
