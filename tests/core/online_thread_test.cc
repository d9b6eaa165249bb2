// The online learner's threads: a control loop that adds samples, installs models and steps
// its controller while the worker refits, with readers on a third thread. Run by the tsan
// preset under ThreadSanitizer (docs/hardening.md) and by every other build.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <atomic>
#include <chrono>
#include <random>
#include <thread>
#include <vector>

#include "cml/controller.h"
#include "cml/online_learner.h"
#include "online_test_util.h"

namespace cml {
namespace {

using ::cml::testing::kOnlineAction;
using ::cml::testing::kOnlineState;
using ::cml::testing::kOnlineTargets;
using ::cml::testing::PlantedRows;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// Waits (at most 20 s) until the learner has logged `count` successful refits.
bool WaitForRefits(const OnlineLearner& learner, int count) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    int ok = 0;
    for (const RefitRecord& r : learner.Log()) ok += r.ok ? 1 : 0;
    if (ok >= count) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

// The log of refits: attempts counted in order, versions of the successful ones 1, 2, ...,
// times in order, snapshots of ever more samples.
void ExpectConsistentLog(const std::vector<RefitRecord>& log) {
  long version = 0, samples = 0;
  for (size_t i = 0; i < log.size(); ++i) {
    const RefitRecord& r = log[i];
    EXPECT_EQ(r.attempt, static_cast<long>(i) + 1);
    if (r.ok) {
      EXPECT_EQ(r.version, ++version);
    }
    EXPECT_TRUE(r.ok || !r.reason.empty());
    EXPECT_LE(r.snapshot_s, r.started_s);
    EXPECT_LE(r.started_s, r.finished_s);
    EXPECT_GE(r.samples, samples);
    EXPECT_LE(r.rows, r.samples);
    samples = r.samples;
    if (i > 0) {
      EXPECT_GE(r.snapshot_s, log[i - 1].finished_s);
    }
  }
}

// One control loop: per tick a sample, the hand-over and a step, paced a little so that
// the worker's refits overlap many ticks. Returns the installs.
int ControlLoop(OnlineLearner& learner, Controller& controller, const MatrixXd& Z,
                const MatrixXd& Y, int begin, int end) {
  int installs = 0, bad_steps = 0;
  long version = learner.version();
  for (int t = begin; t < end; ++t) {
    learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    if (learner.Install(controller)) {
      // Only newer models, each whole: the controller uses it at once
      EXPECT_GT(learner.version(), version);
      version = learner.version();
      EXPECT_EQ(&controller.model(), learner.model().get());
      ++installs;
    }
    const ControlOutput& out =
        controller.Step(Z.row(t).head(2).transpose(), Z.row(t).tail(1).transpose());
    if (!out.action.allFinite()) ++bad_steps;
    if (t % 4 == 0) std::this_thread::sleep_for(std::chrono::microseconds(50));
  }
  EXPECT_EQ(bad_steps, 0);
  return installs;
}

OnlineLearnerOptions Threaded(MemoryKind kind) {
  OnlineLearnerOptions o;
  o.memory.kind = kind;
  o.memory.sample_period = 0.04;
  o.memory.forgetting_s = 4.0;
  o.memory.window_s = 4.0;
  o.memory.window_blocks = 4;
  o.refit_hz = 12.5;  // every 2 samples: the worker is busy most of the time
  return o;
}

TEST(OnlineLearnerThreads, RefitsReachTheControllerBetweenTicks) {
  for (const MemoryKind kind : {MemoryKind::kForgetting, MemoryKind::kWindow}) {
    std::mt19937 rng(21);
    MatrixXd Z, Y;
    PlantedRows(2000, rng, 0.5, Z, Y);
    OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Threaded(kind));
    // A first model before the loop (the worker may publish one too)
    for (int t = 0; t < 100; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    ASSERT_TRUE(WaitForRefits(learner, 1));
    while (!learner.Update()) std::this_thread::yield();
    Controller controller(*learner.model(), ParseObjectiveSpec("x2=0"), ControllerOptions{});
    const long first = learner.version();

    int installs = ControlLoop(learner, controller, Z, Y, 100, 2000);
    // A refit due by the end reaches the controller at a later tick
    ASSERT_TRUE(WaitForRefits(learner, static_cast<int>(first) + 1));
    installs += learner.Install(controller) ? 1 : 0;
    EXPECT_GE(installs, 1) << ToString(kind);
    EXPECT_GT(learner.version(), first);
    EXPECT_EQ(&controller.model(), learner.model().get());
    ExpectConsistentLog(learner.Log());
    EXPECT_EQ(learner.samples(), 2000);
    EXPECT_EQ(learner.rejected(), 0);
  }
}

TEST(OnlineLearnerThreads, ReadersOnAnotherThreadSeeWholeRecordsAndStatistics) {
  std::mt19937 rng(22);
  MatrixXd Z, Y;
  PlantedRows(1500, rng, 0.5, Z, Y);
  OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets, Threaded(MemoryKind::kWindow));
  for (int t = 0; t < 100; ++t) learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
  ASSERT_TRUE(WaitForRefits(learner, 1));
  while (!learner.Update()) std::this_thread::yield();
  Controller controller(*learner.model(), ParseObjectiveSpec("x2=0"), ControllerOptions{});
  // A reader: the log, the statistics (waiting for their lock) and the counters
  std::atomic<bool> done{false};
  std::atomic<long> reads{0};
  std::thread reader([&] {
    SufficientStatistics stats(0, 0);
    VectorXd lo, hi;
    while (!done.load()) {
      ExpectConsistentLog(learner.Log());
      learner.Statistics(stats, lo, hi);
      EXPECT_LE(stats.count(), learner.samples());
      EXPECT_EQ(stats.weight(), static_cast<double>(stats.count()));  // a window: weight 1
      reads.fetch_add(1);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  ControlLoop(learner, controller, Z, Y, 100, 1500);
  done.store(true);
  reader.join();
  EXPECT_GT(reads.load(), 0);
}

TEST(OnlineLearnerThreads, DestroyingTheLearnerWaitsForTheRefitInProgress) {
  std::mt19937 rng(23);
  MatrixXd Z, Y;
  PlantedRows(300, rng, 0.5, Z, Y);
  for (int round = 0; round < 10; ++round) {
    OnlineLearner learner(kOnlineState, kOnlineAction, kOnlineTargets,
                          Threaded(round % 2 ? MemoryKind::kWindow : MemoryKind::kForgetting));
    // Due refits, and the learner gone at once, mid-refit or not
    for (int t = 0; t < 100 + 20 * round; ++t) {
      learner.AddSample(Z.row(t).transpose(), Y.row(t).transpose());
    }
  }
}

}  // namespace
}  // namespace cml
