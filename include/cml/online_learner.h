// A forward model refitted while the robot acts (docs/learning.md, "Online learning").
//
// The control thread adds one sample per tick to statistics that forget
// (online_statistics.h); every 1 / refit_hz seconds of samples a refit is due, and a worker
// thread takes a snapshot of the statistics, fits the model on it (ModelBuilder::Fit, the
// same lasso + BIC as `cml fit`) and publishes it; the control thread picks the newest
// published model up between two ticks and hands it to its controller (Controller::SetModel).
// The model's inputs, features and outputs are fixed at construction (constant inputs keep
// zero coefficients: FitOptions::keep_constant_inputs), so every model has the same shape.
//
// Threads and what each call may do:
//   control thread: AddSample, Install, Update, model(), version(). None of them ever waits
//     for a lock: AddSample try-locks the statistics and, when the worker holds them for a
//     snapshot, queues the sample (pending_capacity samples) to add at the next tick;
//     Install/Update try-lock the slot of the published model and find it at the next tick
//     when the worker is publishing. They allocate nothing (Install frees the controller's
//     old workspace). The control thread never sees a half-built model: a model is
//     complete, with its workspace, before it is published under the slot's lock.
//   worker thread (threaded): waits for a due refit, locks the statistics for the snapshot
//     only (a copy; kWindow: the merge of its blocks), fits, publishes, logs, and frees the
//     models the control thread has stopped using.
//   any other thread: RefitNow, Log, Statistics, the counters.
// Without a thread (threaded = false) AddSample refits on the caller's thread when one is
// due: the same refits, deterministic, for simulations and tests.
#pragma once

#include <Eigen/Dense>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cml/controller.h"
#include "cml/feature_model.h"
#include "cml/fit.h"
#include "cml/online_statistics.h"

namespace cml {

struct OnlineLearnerOptions {
  // The fit of every refit. keep_constant_inputs must stay true: the model keeps every
  // input and output whatever the samples so far, so its shape never changes.
  FitOptions fit = [] {
    FitOptions f;
    f.keep_constant_inputs = true;
    return f;
  }();
  MemoryOptions memory;  // which samples the statistics hold (memory.sample_period: dt)
  // Refits per second of samples (1 / (refit_hz dt) samples apart, rounded), in
  // (0, 1 / sample_period]. A refit that is due while the last one runs starts when it ends.
  double refit_hz = 2.0;
  bool threaded = true;  // refit on a worker thread; false: within AddSample, when due
  // Samples the control thread queues while the worker holds the statistics (>= 1); beyond
  // it samples are dropped and counted (dropped()).
  int pending_capacity = 256;

  // Throws cml::Error naming the field ("refit_hz: ...", "memory.window_s: ...").
  void Validate() const;
};

// The options of a learner that refits a model like `model` (for a controller started on
// it: every refit has its shape): its feature library, target mode and action kinds, lasso +
// BIC keeping constant inputs; the memory, refit rate and threading as given.
OnlineLearnerOptions LearnerOptionsFor(const FeatureModel& model, const MemoryOptions& memory,
                                       double refit_hz, bool threaded);

// One refit: when, on what, and what came of it. Times in s on the learner's clock
// (steady, 0 at construction).
struct RefitRecord {
  long attempt = 0;  // 1, 2, ...: the refits started, failed ones included
  long version = 0;  // the model it made (1, 2, ...); 0 when it failed
  bool ok = false;
  std::string reason;       // why it failed (the fit's message); empty when ok
  long samples = 0;         // samples added when the snapshot was taken
  long samples_held = 0;    // of them, those the memory held (OnlineStatistics::samples_held)
  long rows = 0;            // rows in the snapshot's statistics (weight > 0; prior rows too)
  double weight = 0.0;      // the sum of their weights: the criterion's N
  double snapshot_s = 0.0;  // when the statistics were locked for the snapshot
  double snapshot_duration_s = 0.0;  // how long they stayed locked
  double started_s = 0.0;            // the fit began (after the snapshot)
  double finished_s = 0.0;           // the model was published (or the failure recorded)
  double duration_s = 0.0;           // finished_s - started_s
};

class OnlineLearner {
 public:
  friend class OnlineLearnerTestPeer;  // tests/core/online_test.cc: the lock and the queue

  // A model of the targets (next values, or changes in delta mode) over z = [state; action].
  // Throws cml::Error, before any thread starts, for bad names (ModelBuilder's), options
  // (OnlineLearnerOptions::Validate), a memory too short for the lasso's k + 1 samples, or a
  // prior of the wrong shape (OnlineStatistics).
  OnlineLearner(std::vector<std::string> state, std::vector<std::string> action,
                std::vector<std::string> targets, const OnlineLearnerOptions& options,
                const OnlinePrior* prior = nullptr);
  // Stops the worker: waits for the refit in progress to end.
  ~OnlineLearner();
  OnlineLearner(const OnlineLearner&) = delete;
  OnlineLearner& operator=(const OnlineLearner&) = delete;

  // --- The control thread ---
  // One sample: z = [s_t; a_t] (n_z) and y, the targets at t + 1 (n_y), with a frequency
  // weight (finite, >= 0). A sample with a non-finite value is not added (false, counted in
  // rejected()) but its time passes. Throws cml::Error on wrong sizes or a bad weight only.
  // Threaded, never waits and allocates nothing; otherwise it refits here when one is due.
  bool AddSample(const Eigen::Ref<const Eigen::VectorXd>& z,
                 const Eigen::Ref<const Eigen::VectorXd>& y, double weight = 1.0);
  // Takes the newest published model as model(), if one came since the last call and the
  // worker is not publishing this instant (then at the next call). True when it did.
  bool Update();
  // Update(), then hands model() to the controller if it has another (SetModel with the
  // workspace the worker made): call it between two ticks. True when the controller's model
  // changed. The controller's model must have the learner's shape (SetModel's check); the
  // learner keeps the model alive while the controller uses it, so the learner must outlive
  // the controller or its next SetModel.
  bool Install(Controller& controller);
  // The model taken by Update (nullptr before the first) and its version (0 before).
  std::shared_ptr<const FeatureModel> model() const;
  long version() const;

  // --- Any thread ---
  // A refit now, on the calling thread (after the worker's refit in progress, if any): the
  // same snapshot, fit and publication as the worker's; the record of it. Not from the
  // control thread while threaded (it waits for the statistics).
  RefitRecord RefitNow();
  std::vector<RefitRecord> Log() const;  // every refit so far, in order
  // A snapshot of the statistics (to keep as a later learner's prior, say): waits for the
  // statistics' lock, so not from the control thread while threaded.
  void Statistics(SufficientStatistics& statistics, Eigen::VectorXd& input_min,
                  Eigen::VectorXd& input_max) const;
  double Seconds() const;  // the learner's clock

  const OnlineLearnerOptions& options() const { return options_; }
  int num_inputs() const { return builder_.num_inputs(); }
  int num_features() const { return builder_.num_features(); }
  int num_targets() const { return builder_.num_targets(); }
  int refit_period_samples() const { return period_samples_; }
  long samples() const { return samples_.load(std::memory_order_relaxed); }    // AddSample calls
  long rejected() const { return rejected_.load(std::memory_order_relaxed); }  // non-finite
  long dropped() const { return dropped_.load(std::memory_order_relaxed); }    // queue full

 private:
  // A published model with the workspace the worker made for it.
  struct Published {
    long version = 0;
    std::unique_ptr<FeatureModel> model;
    std::unique_ptr<ModelWorkspace> workspace;  // moved into the controller by Install
  };
  // The worker's loop: wait for a due refit (or the stop), refit, again.
  void Work();
  // Snapshot, fit, publish, log; the caller holds fit_mutex_.
  RefitRecord Refit();
  // Adds the queued samples, then z, y; the caller holds stats_mutex_.
  void AddQueued();
  void AddOne(const Eigen::Ref<const Eigen::VectorXd>& z,
              const Eigen::Ref<const Eigen::VectorXd>& y, double weight);
  // Puts a model the control thread no longer uses into its outbox, which Update hands to
  // the worker (retired_) to free.
  void Retire(std::shared_ptr<Published> p);

  OnlineLearnerOptions options_;
  const std::chrono::steady_clock::time_point start_;
  int period_samples_ = 1;

  // Fit side (fit_mutex_): the builder, the snapshot, the counters of refits.
  mutable std::mutex fit_mutex_;
  ModelBuilder builder_;  // its Transform is const and reads what Fit never writes
  SufficientStatistics snapshot_;
  Eigen::VectorXd snapshot_min_, snapshot_max_;
  long attempts_ = 0, versions_ = 0;

  // The statistics (stats_mutex_): added to by the control thread, snapshotted by the fit.
  mutable std::mutex stats_mutex_;
  OnlineStatistics online_;

  // The control thread's own: the features of a sample, the queue, the due count.
  Eigen::VectorXd psi_, y_fit_;
  Eigen::VectorXd transform_scratch_;  // the library's trigonometric factors (Transform)
  Eigen::VectorXd z_zero_, y_zero_;    // the values of a sample that is not finite
  Eigen::MatrixXd queue_z_, queue_y_;  // (pending_capacity x n_z), (pending_capacity x n_y)
  Eigen::VectorXd queue_w_;
  int queued_ = 0;
  int since_due_ = 0;                     // samples since the last due refit
  std::shared_ptr<Published> current_;    // the model Update took
  std::shared_ptr<Published> installed_;  // the model the controller was given
  static constexpr int kRetiredSlots = 4;
  std::shared_ptr<Published> outbox_[kRetiredSlots];  // retired, not yet handed over
  std::atomic<long> samples_{0}, rejected_{0}, dropped_{0};

  // The published model and the models the control thread no longer uses (slot_mutex_).
  std::mutex slot_mutex_;
  std::shared_ptr<Published> published_;
  std::shared_ptr<Published> retired_[kRetiredSlots];

  // The refit log (log_mutex_).
  mutable std::mutex log_mutex_;
  std::vector<RefitRecord> log_;

  // The worker: due_ counts the due refits, stop_ ends it.
  std::atomic<std::uint32_t> due_{0};
  std::atomic<bool> stop_{false};
  std::thread worker_;
};

}  // namespace cml
