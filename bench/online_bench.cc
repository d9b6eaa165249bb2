// The online learner (docs/learning.md, "Online learning") on the paper-sized problem: 12
// inputs (10 states, 2 actions), degree 2, 90 features, 10 outputs; synthetic correlated
// inputs with sparse quadratic outputs (bench/fit_bench.cc's data).
//   BM_OnlineUpdate/<memory>: one sample into the statistics, as the control thread adds it
//     (features, the update; no refit due). Memory 0 all, 1 forgetting, 2 window.
//   BM_Refit/<memory>: one refit of the ten outputs from statistics of 6000 samples (the
//     snapshot, then the lasso + BIC fit), on the calling thread. Counters snapshot_us and
//     snapshot_max_us: the median and the longest time the statistics stayed locked for
//     the snapshot (a copy; the window: the merge of its 10 blocks).
//   BM_ControlTick/<refit_hz x 10>: a control loop at 1 kHz for 10 s (sample period 1 ms):
//     per tick AddSample, Install and the controller's step, timed; the worker refitting at
//     refit_hz of sample time (0: a rate that never comes due; 1000: a refit due at every
//     tick, so that the worker refits back to back). Counters: the tick's wall time, maximum,
//     99.9th and 99th percentiles and median in us; its CPU time (the thread's clock, which
//     leaves out time spent descheduled), maximum and 99.9th percentile; the installs, the
//     refits and their median duration, the samples dropped.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "cml/controller.h"
#include "cml/online_learner.h"

namespace {

struct Data {
  Eigen::MatrixXd Z, Y;
};

// Correlated inputs and sparse quadratic outputs with noise, seeded (as fit_bench.cc).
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

std::vector<std::string> Names(const char* prefix, int n) {
  std::vector<std::string> names;
  names.reserve(n);
  for (int i = 0; i < n; ++i) names.push_back(prefix + std::to_string(i));
  return names;
}

cml::OnlineLearnerOptions Options(int memory, double dt, double refit_hz, bool threaded) {
  cml::OnlineLearnerOptions o;
  o.memory.kind = memory == 0   ? cml::MemoryKind::kAll
                  : memory == 1 ? cml::MemoryKind::kForgetting
                                : cml::MemoryKind::kWindow;
  o.memory.sample_period = dt;
  o.memory.forgetting_s = 6000 * dt;  // the memory of the 6000 samples of the data
  o.memory.window_s = 6000 * dt;      // 10 blocks of 600
  o.memory.window_blocks = 10;
  o.refit_hz = refit_hz;
  o.threaded = threaded;
  return o;
}

const char* MemoryName(int memory) {
  return memory == 0 ? "all" : memory == 1 ? "forgetting" : "window";
}

void BM_OnlineUpdate(benchmark::State& state) {
  const int memory = static_cast<int>(state.range(0));
  const Data d = MakeData(6000);
  // Refits due every 10^9 samples: none here
  cml::OnlineLearner learner(Names("s", 10), Names("a", 2), Names("s", 10),
                             Options(memory, 0.04, 2.5e-8, false));
  Eigen::Index r = 0;
  for (auto _ : state) {
    learner.AddSample(d.Z.row(r).transpose(), d.Y.row(r).transpose());
    r = (r + 1) % d.Z.rows();
  }
  state.SetLabel(MemoryName(memory));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_OnlineUpdate)->DenseRange(0, 2)->Unit(benchmark::kMicrosecond);

void BM_Refit(benchmark::State& state) {
  const int memory = static_cast<int>(state.range(0));
  const Data d = MakeData(6000);
  cml::OnlineLearner learner(Names("s", 10), Names("a", 2), Names("s", 10),
                             Options(memory, 0.04, 2.5e-8, false));
  for (Eigen::Index r = 0; r < d.Z.rows(); ++r) {
    learner.AddSample(d.Z.row(r).transpose(), d.Y.row(r).transpose());
  }
  std::vector<double> snapshot;
  for (auto _ : state) {
    const cml::RefitRecord record = learner.RefitNow();
    if (!record.ok) state.SkipWithError(record.reason.c_str());
    snapshot.push_back(record.snapshot_duration_s * 1e6);
  }
  std::sort(snapshot.begin(), snapshot.end());
  state.counters["snapshot_us"] = snapshot[snapshot.size() / 2];
  state.counters["snapshot_max_us"] = snapshot.back();
  state.SetLabel(MemoryName(memory));
}
BENCHMARK(BM_Refit)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

// CPU time of the calling thread, us (what a tick costs, without the time it waited to be
// scheduled on a shared machine).
double ThreadCpuMicroseconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e6 + static_cast<double>(t.tv_nsec) * 1e-3;
}

// The q-quantile of sorted values.
double Quantile(const std::vector<double>& sorted, double q) {
  const auto i = static_cast<size_t>(q * static_cast<double>(sorted.size() - 1));
  return sorted[i];
}

void BM_ControlTick(benchmark::State& state) {
  const double refit_hz = static_cast<double>(state.range(0)) / 10.0;
  constexpr double kTick = 0.001;  // s
  constexpr int kTicks = 10000;
  const Data d = MakeData(6000);
  // Forgetting with a 6 s memory; without refits a rate that comes due every 10^9 samples
  cml::OnlineLearner learner(Names("s", 10), Names("a", 2), Names("s", 10),
                             Options(1, kTick, refit_hz > 0 ? refit_hz : 1e-6, true));
  for (Eigen::Index r = 0; r < 3000; ++r) {
    learner.AddSample(d.Z.row(r).transpose(), d.Y.row(r).transpose());
  }
  learner.RefitNow();
  learner.Update();
  // The paper's step (as BM_ControlStep in control_bench.cc)
  cml::ControllerOptions options;
  options.horizon = 1;
  options.scheme = cml::ActionScheme::kProportional;
  options.jacobian_rows = cml::JacobianRows::kAll;
  options.estimate_disturbance = false;
  options.check_domain = false;
  cml::Controller controller(*learner.model(), cml::ParseObjectiveSpec("s3=0,s4=0"), options);

  std::vector<double> ticks, cpu;
  ticks.reserve(kTicks);
  cpu.reserve(kTicks);
  int installs = 0;
  for (auto _ : state) {
    ticks.clear();
    cpu.clear();
    auto next = std::chrono::steady_clock::now();
    for (int t = 0; t < kTicks; ++t) {
      const Eigen::Index r = 3000 + t % 3000;
      const double cpu_start = ThreadCpuMicroseconds();
      const auto start = std::chrono::steady_clock::now();
      learner.AddSample(d.Z.row(r).transpose(), d.Y.row(r).transpose());
      installs += learner.Install(controller) ? 1 : 0;
      const cml::ControlOutput& out =
          controller.Step(d.Z.row(r).head(10).transpose(), d.Z.row(r).tail(2).transpose());
      benchmark::DoNotOptimize(out.action.data());
      const auto end = std::chrono::steady_clock::now();
      ticks.push_back(std::chrono::duration<double, std::micro>(end - start).count());
      cpu.push_back(ThreadCpuMicroseconds() - cpu_start);
      next += std::chrono::microseconds(static_cast<int>(kTick * 1e6));
      std::this_thread::sleep_until(next);
    }
  }
  std::sort(ticks.begin(), ticks.end());
  std::sort(cpu.begin(), cpu.end());
  std::vector<double> fits;
  for (const cml::RefitRecord& r : learner.Log()) {
    if (r.attempt > 1) fits.push_back(r.duration_s * 1e3);
  }
  std::sort(fits.begin(), fits.end());
  state.counters["max_us"] = ticks.back();
  state.counters["p999_us"] = Quantile(ticks, 0.999);
  state.counters["p99_us"] = Quantile(ticks, 0.99);
  state.counters["p50_us"] = Quantile(ticks, 0.5);
  state.counters["max_cpu_us"] = cpu.back();
  state.counters["p999_cpu_us"] = Quantile(cpu, 0.999);
  state.counters["installs"] = installs;
  state.counters["refits"] = static_cast<double>(fits.size());
  state.counters["refit_ms"] = fits.empty() ? 0.0 : Quantile(fits, 0.5);
  state.counters["dropped"] = static_cast<double>(learner.dropped());
}
BENCHMARK(BM_ControlTick)
    ->Arg(0)
    ->Arg(50)
    ->Arg(10000)
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
