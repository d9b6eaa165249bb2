// The oracle's cost on the whole-body plant (plants/ubot5_wholebody.json, 9 actions): one
// control step (Sync, the controller's step through the oracle, the live plant's step) against
// the live plant's step and the copy of its state alone.
#include <benchmark/benchmark.h>

#include <string>

#include "cml/controller.h"
#include "cml/sim/oracle.h"
#include "cml/sim/plant.h"

namespace {

const std::string kWholeBody = std::string(CML_SOURCE_DIR) + "/plants/ubot5_wholebody.json";

// Every plant state and action.
cml::ModelDescription Everything(const cml::sim::Plant& plant) {
  cml::ModelDescription d;
  d.state = plant.state_names();
  d.action = plant.action_names();
  d.outputs = plant.state_names();
  return d;
}

// One action period of the live plant with every action at 0: the unit of the oracle's cost.
void BM_WholeBodyPlantStep(benchmark::State& state) {
  const cml::sim::Plant plant(kWholeBody);
  cml::sim::PlantRun run(plant);
  const Eigen::VectorXd hold = Eigen::VectorXd::Zero(9);
  for (auto _ : state) benchmark::DoNotOptimize(run.Step(hold));
}
BENCHMARK(BM_WholeBodyPlantStep)->Unit(benchmark::kMicrosecond);

// One PlantRun::CopyStateFrom of the live run (mj_copyData and the plant layer's state): the
// oracle makes one per Sync and one per plant step it simulates.
void BM_WholeBodyCopyState(benchmark::State& state) {
  const cml::sim::Plant plant(kWholeBody);
  cml::sim::PlantRun run(plant), copy(plant);
  for (auto _ : state) copy.CopyStateFrom(run);
}
BENCHMARK(BM_WholeBodyCopyState)->Unit(benchmark::kMicrosecond);

// One control step through the oracle at horizon state.range(0): the left hand to a point
// (the controller's defaults, limits saturated in the null space), every action an effector.
void BM_OracleStep(benchmark::State& state) {
  const cml::sim::Plant plant(kWholeBody);
  cml::sim::PlantRun run(plant);
  cml::sim::OracleModel oracle(plant, Everything(plant));
  cml::ControllerOptions options;
  options.horizon = static_cast<int>(state.range(0));
  options.limits = cml::LimitScheme::kNullSpace;
  cml::Controller controller(
      oracle, cml::ParseObjectiveSpec("hand_left_hx=0.3,hand_left_hy=0.3,hand_left_hz=0.5"),
      options);
  for (auto _ : state) {
    oracle.Sync(run);
    const cml::ControlOutput& out = controller.Step(run.state(), run.action());
    if (run.Step(out.action) != cml::sim::PlantStatus::kOk) {
      state.SkipWithError("the robot fell");
      return;
    }
  }
}
BENCHMARK(BM_OracleStep)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
