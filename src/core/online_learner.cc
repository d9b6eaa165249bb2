// A model refitted while the robot acts (see include/cml/online_learner.h).
#include "cml/online_learner.h"

#include <cmath>
#include <exception>
#include <sstream>
#include <utility>

#include "cml/error.h"

namespace cml {
namespace {

std::string Number(double x) {
  std::ostringstream os;
  os << x;
  return os.str();
}

bool AllFinite(const FeatureModel& model) {
  for (const OutputModel& out : model.data().outputs) {
    if (!std::isfinite(out.intercept) || !out.coefficients.allFinite()) return false;
  }
  return model.data().noise_covariance.allFinite();
}

}  // namespace

void OnlineLearnerOptions::Validate() const {
  fit.Validate();
  if (!fit.keep_constant_inputs) {
    throw Error(
        "fit.keep_constant_inputs: expected true (an online model keeps every input and "
        "output, so that its shape never changes during a run), got false");
  }
  memory.Validate();
  // At most one refit per sample.
  if (!(std::isfinite(refit_hz) && refit_hz > 0.0 &&
        refit_hz * memory.sample_period <= 1.0 + 1e-9)) {
    throw Error("refit_hz: expected a rate in (0, " + Number(1.0 / memory.sample_period) +
                "] Hz (at most one refit per sample of memory.sample_period " +
                Number(memory.sample_period) + " s), got " + Number(refit_hz));
  }
  if (pending_capacity < 1 || pending_capacity > 1000000) {
    throw Error("pending_capacity: expected 1 to 1000000 samples, got " +
                std::to_string(pending_capacity));
  }
}

OnlineLearnerOptions LearnerOptionsFor(const FeatureModel& model, const MemoryOptions& memory,
                                       double refit_hz, bool threaded) {
  OnlineLearnerOptions o;
  o.fit.basis = model.basis().ToString();
  o.fit.target_mode = model.data().target_mode;
  o.fit.action_kinds = model.action_kinds();
  o.memory = memory;
  o.refit_hz = refit_hz;
  o.threaded = threaded;
  return o;
}

OnlineLearner::OnlineLearner(std::vector<std::string> state, std::vector<std::string> action,
                             std::vector<std::string> targets, const OnlineLearnerOptions& options,
                             const OnlinePrior* prior)
    : options_((options.Validate(), options)),
      start_(std::chrono::steady_clock::now()),
      period_samples_(std::max(1, static_cast<int>(std::lround(
                                      1.0 / (options.refit_hz * options.memory.sample_period))))),
      builder_(std::move(state), std::move(action), std::move(targets), options.fit),
      snapshot_(builder_.num_features(), builder_.num_targets()),
      online_(builder_.num_inputs(), builder_.num_features(), builder_.num_targets(),
              options.memory, prior),
      psi_(builder_.num_features()),
      y_fit_(builder_.num_targets()),
      transform_scratch_(builder_.transform_scratch_size()),
      z_zero_(Eigen::VectorXd::Zero(builder_.num_inputs())),
      y_zero_(Eigen::VectorXd::Zero(builder_.num_targets())),
      queue_z_(options.pending_capacity, builder_.num_inputs()),
      queue_y_(options.pending_capacity, builder_.num_targets()),
      queue_w_(options.pending_capacity) {
  // The lasso needs k + 1 samples' weight: a memory that never holds them never fits.
  const int k = builder_.num_features();
  const MemoryOptions& m = options_.memory;
  if (options_.fit.method == FitMethod::kLasso && m.SettledWeight() < k + 1) {
    const double dt = m.sample_period;
    if (m.kind == MemoryKind::kForgetting) {
      // 1 / (1 - exp(-dt / T)) >= k + 1  <=>  T >= -dt / log(1 - 1 / (k + 1))
      const double least = -dt / std::log1p(-1.0 / (k + 1));
      throw Error("memory.forgetting_s: a memory of " + Number(m.forgetting_s) +
                  " s at sample_period " + Number(dt) + " s settles at a weight of " +
                  Number(m.SettledWeight()) + " samples, fewer than the " + std::to_string(k + 1) +
                  " the lasso needs for " + std::to_string(k) + " features: at least " +
                  Number(least) + " s");
    }
    // (B - 1) L + 1 >= k + 1 with L = ceil(k / (B - 1)) samples per block
    const int rows = (k + m.window_blocks - 2) / (m.window_blocks - 1);
    const double least = static_cast<double>(rows) * m.window_blocks * dt;
    throw Error("memory.window_s: a window of " + Number(m.window_s) + " s holds as few as " +
                Number(m.SettledWeight()) + " samples of " + Number(dt) + " s, fewer than the " +
                std::to_string(k + 1) + " the lasso needs for " + std::to_string(k) +
                " features: at least " + Number(least) + " s");
  }
  log_.reserve(1024);
  if (options_.threaded) worker_ = std::thread([this] { Work(); });
}

OnlineLearner::~OnlineLearner() {
  if (worker_.joinable()) {
    stop_.store(true, std::memory_order_release);
    due_.fetch_add(1, std::memory_order_release);
    due_.notify_all();
    worker_.join();
  }
}

double OnlineLearner::Seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

bool OnlineLearner::AddSample(const Eigen::Ref<const Eigen::VectorXd>& z,
                              const Eigen::Ref<const Eigen::VectorXd>& y, double weight) {
  if (z.size() != num_inputs() || y.size() != num_targets()) {
    throw Error("online: expected a sample of " + std::to_string(num_inputs()) + " inputs and " +
                std::to_string(num_targets()) + " targets, got " + std::to_string(z.size()) +
                " and " + std::to_string(y.size()));
  }
  if (!(std::isfinite(weight) && weight >= 0.0)) {
    throw Error("online: expected a finite sample weight >= 0, got " + Number(weight));
  }
  samples_.fetch_add(1, std::memory_order_relaxed);
  const bool finite = z.allFinite() && y.allFinite();
  if (!finite) rejected_.fetch_add(1, std::memory_order_relaxed);

  // Added now, or queued while the worker holds the statistics for its snapshot.
  const auto add = [this](const Eigen::Ref<const Eigen::VectorXd>& zs,
                          const Eigen::Ref<const Eigen::VectorXd>& ys, double w) {
    std::unique_lock<std::mutex> lock(stats_mutex_, std::try_to_lock);
    if (lock.owns_lock()) {
      // The samples queued before it first, in order.
      AddQueued();
      AddOne(zs, ys, w);
    } else if (queued_ < options_.pending_capacity) {
      queue_z_.row(queued_) = zs.transpose();
      queue_y_.row(queued_) = ys.transpose();
      queue_w_[queued_] = w;
      ++queued_;
    } else {
      dropped_.fetch_add(1, std::memory_order_relaxed);
    }
  };
  // A sample that is not finite only lets its time pass: weight 0, zeros for its values.
  if (finite) {
    add(z, y, weight);
  } else {
    add(z_zero_, y_zero_, 0.0);
  }

  // A refit is due every period_samples_ samples.
  if (++since_due_ >= period_samples_) {
    since_due_ = 0;
    if (options_.threaded) {
      due_.fetch_add(1, std::memory_order_release);
      due_.notify_one();
    } else {
      const std::lock_guard<std::mutex> lock(fit_mutex_);
      Refit();
    }
  }
  return finite;
}

void OnlineLearner::AddQueued() {
  for (int i = 0; i < queued_; ++i)
    AddOne(queue_z_.row(i).transpose(), queue_y_.row(i).transpose(), queue_w_[i]);
  queued_ = 0;
}

void OnlineLearner::AddOne(const Eigen::Ref<const Eigen::VectorXd>& z,
                           const Eigen::Ref<const Eigen::VectorXd>& y, double weight) {
  builder_.Transform(z, y, psi_, y_fit_, transform_scratch_);
  // Features that overflow (a finite input of 1e200 squared) count as a non-finite sample.
  if (!psi_.allFinite() || !y_fit_.allFinite()) {
    rejected_.fetch_add(1, std::memory_order_relaxed);
    online_.Add(z_zero_, psi_.setZero(), y_zero_, 0.0);
    return;
  }
  online_.Add(z, psi_, y_fit_, weight);
}

void OnlineLearner::Retire(std::shared_ptr<Published> p) {
  if (!p) return;
  for (auto& slot : outbox_) {
    if (!slot) {
      slot = std::move(p);
      return;
    }
  }
  // Every slot taken (never: at most two models retire per publication): freed here.
}

bool OnlineLearner::Update() {
  std::unique_lock<std::mutex> lock(slot_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return false;
  // The models the control thread no longer uses go to the worker, which frees them.
  for (auto& slot : outbox_) {
    for (auto& to : retired_) {
      if (slot && !to) to = std::move(slot);
    }
  }
  if (!published_) return false;
  Retire(std::move(current_));
  current_ = std::move(published_);
  return true;
}

bool OnlineLearner::Install(Controller& controller) {
  Update();
  if (!current_ || &controller.model() == current_->model.get()) return false;
  if (current_->workspace) {
    controller.SetModel(*current_->model, std::move(current_->workspace));
  } else {
    controller.SetModel(*current_->model);  // a second controller: it makes its own
  }
  // The learner's model the controller had is freed by the worker once handed over.
  std::shared_ptr<Published> old = std::move(installed_);
  installed_ = current_;
  if (old != current_) Retire(std::move(old));
  return true;
}

std::shared_ptr<const FeatureModel> OnlineLearner::model() const {
  if (!current_) return nullptr;
  return {current_, current_->model.get()};
}

long OnlineLearner::version() const { return current_ ? current_->version : 0; }

RefitRecord OnlineLearner::RefitNow() {
  const std::lock_guard<std::mutex> lock(fit_mutex_);
  return Refit();
}

RefitRecord OnlineLearner::Refit() {
  RefitRecord r;
  r.attempt = ++attempts_;
  // The snapshot: the statistics locked for a copy (or the merge of the window's blocks).
  r.snapshot_s = Seconds();
  {
    const std::lock_guard<std::mutex> lock(stats_mutex_);
    online_.Snapshot(snapshot_, snapshot_min_, snapshot_max_);
    r.samples = online_.samples();
    r.samples_held = online_.samples_held();
  }
  r.started_s = Seconds();
  r.snapshot_duration_s = r.started_s - r.snapshot_s;
  r.rows = static_cast<long>(snapshot_.count());
  r.weight = snapshot_.weight();

  // The fit; a failure keeps the model in use and says why.
  std::unique_ptr<FeatureModel> model;
  try {
    builder_.SetStatistics(snapshot_, snapshot_min_, snapshot_max_);
    model = std::make_unique<FeatureModel>(builder_.Fit());
    if (!AllFinite(*model)) {
      model.reset();
      r.reason = "the fit gave non-finite coefficients, intercepts or noise covariance";
    }
  } catch (const std::exception& e) {
    model.reset();
    r.reason = e.what();
  }

  // Published whole, with its workspace, under the slot's lock; what it replaces and what
  // the control thread retired are freed here, after the lock.
  if (model) {
    auto p = std::make_shared<Published>();
    p->version = ++versions_;
    p->model = std::move(model);
    p->workspace = p->model->MakeWorkspace();
    r.ok = true;
    r.version = p->version;
    std::shared_ptr<Published> replaced;
    std::shared_ptr<Published> freed[kRetiredSlots];
    {
      const std::lock_guard<std::mutex> lock(slot_mutex_);
      replaced = std::move(published_);
      published_ = std::move(p);
      for (int i = 0; i < kRetiredSlots; ++i) freed[i] = std::move(retired_[i]);
    }
  }
  r.finished_s = Seconds();
  r.duration_s = r.finished_s - r.started_s;
  {
    const std::lock_guard<std::mutex> lock(log_mutex_);
    log_.push_back(r);
  }
  return r;
}

void OnlineLearner::Work() {
  std::uint32_t seen = 0;
  for (;;) {
    // Until a refit is due or the learner stops.
    due_.wait(seen, std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    seen = due_.load(std::memory_order_acquire);
    const std::lock_guard<std::mutex> lock(fit_mutex_);
    Refit();
  }
}

std::vector<RefitRecord> OnlineLearner::Log() const {
  const std::lock_guard<std::mutex> lock(log_mutex_);
  return log_;
}

void OnlineLearner::Statistics(SufficientStatistics& statistics, Eigen::VectorXd& input_min,
                               Eigen::VectorXd& input_max) const {
  const std::lock_guard<std::mutex> lock(stats_mutex_);
  online_.Snapshot(statistics, input_min, input_max);
}

}  // namespace cml
