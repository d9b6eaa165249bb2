// Bindings of the online learner (include/cml/online_learner.h): statistics that forget, a
// worker thread that refits, the hand-over to a controller, the refit log. Calls that may
// wait (a refit, a sample that refits inline, the log) release the GIL; the worker never
// touches Python.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "cml/controller.h"
#include "cml/error.h"
#include "cml/feature_model.h"
#include "cml/online_learner.h"
#include "cml/online_statistics.h"

namespace cml::python {
namespace {

namespace py = pybind11;
using namespace pybind11::literals;

// z = [s; a] of one sample, sizes checked against the learner.
Eigen::VectorXd Inputs(const OnlineLearner& l, const Eigen::Ref<const Eigen::VectorXd>& s,
                       const Eigen::Ref<const Eigen::VectorXd>& a) {
  if (s.size() + a.size() != l.num_inputs()) {
    throw Error("online: expected " + std::to_string(l.num_inputs()) +
                " inputs (state and action), got " + std::to_string(s.size()) + " and " +
                std::to_string(a.size()));
  }
  Eigen::VectorXd z(s.size() + a.size());
  z << s, a;
  return z;
}

// Rows of S, A, Y (and weights) as samples, in order; the number the learner accepted.
long AddSamples(OnlineLearner& l, const DoubleArray& S, const DoubleArray& A, const DoubleArray& Y,
                const std::optional<Eigen::VectorXd>& weights) {
  const StridedMatrix s = MatrixView(S, "add_samples: S");
  const StridedMatrix a = MatrixView(A, "add_samples: A");
  const StridedMatrix y = MatrixView(Y, "add_samples: Y");
  RequireSameRows(s, a, "add_samples: S and A");
  RequireSameRows(s, y, "add_samples: S and Y");
  if (s.cols() + a.cols() != l.num_inputs() || y.cols() != l.num_targets()) {
    throw Error("add_samples: expected " + std::to_string(l.num_inputs()) +
                " input columns (S and A) and " + std::to_string(l.num_targets()) +
                " target columns, got " + std::to_string(s.cols() + a.cols()) + " and " +
                std::to_string(y.cols()));
  }
  if (weights && weights->size() != s.rows()) {
    throw Error("add_samples: expected one weight per row (" + std::to_string(s.rows()) +
                "), got " + std::to_string(weights->size()));
  }
  long accepted = 0;
  py::gil_scoped_release release;
  Eigen::VectorXd z(l.num_inputs()), t(l.num_targets());
  for (Eigen::Index r = 0; r < s.rows(); ++r) {
    z << s.row(r).transpose(), a.row(r).transpose();
    t = y.row(r).transpose();
    accepted += l.AddSample(z, t, weights ? (*weights)[r] : 1.0) ? 1 : 0;
  }
  return accepted;
}

}  // namespace

void BindOnline(py::module_& m) {
  m.attr("MEMORY_KINDS") = MemoryKindNames();

  py::class_<MemoryOptions>(m, "MemoryOptions",
                            "Which samples the statistics hold (online_statistics.h)")
      .def(py::init<>())
      .def_property(
          "kind", [](const MemoryOptions& o) { return std::string(ToString(o.kind)); },
          [](MemoryOptions& o, const std::string& s) { o.kind = ParseMemoryKind(s); },
          "all, forgetting or window")
      .def_readwrite("sample_period", &MemoryOptions::sample_period, "dt, s between samples")
      .def_readwrite("forgetting_s", &MemoryOptions::forgetting_s,
                     "forgetting: time constant T, s (lambda = exp(-dt / T))")
      .def_readwrite("window_s", &MemoryOptions::window_s, "window: its length, s")
      .def_readwrite("window_blocks", &MemoryOptions::window_blocks, "window: blocks (>= 2)")
      .def_property_readonly("forgetting_factor", &MemoryOptions::forgetting_factor)
      .def_property_readonly("block_rows", &MemoryOptions::block_rows)
      .def_property_readonly("settled_weight", &MemoryOptions::SettledWeight)
      .def("validate", &MemoryOptions::Validate, "Raises ValueError naming the bad field");

  py::class_<OnlineLearnerOptions>(m, "OnlineLearnerOptions", "Options of an online learner")
      .def(py::init<>())
      .def_readwrite("fit", &OnlineLearnerOptions::fit)
      .def_readwrite("memory", &OnlineLearnerOptions::memory)
      .def_readwrite("refit_hz", &OnlineLearnerOptions::refit_hz,
                     "refits per second of samples, in (0, 1 / sample_period]")
      .def_readwrite("threaded", &OnlineLearnerOptions::threaded,
                     "refit on a worker thread (else within add_sample, when due)")
      .def_readwrite("pending_capacity", &OnlineLearnerOptions::pending_capacity)
      .def("validate", &OnlineLearnerOptions::Validate, "Raises ValueError naming the bad field");

  py::class_<RefitRecord>(m, "RefitRecord", "One refit: when, on what, what came of it")
      .def_readonly("attempt", &RefitRecord::attempt)
      .def_readonly("version", &RefitRecord::version, "the model it made; 0 when it failed")
      .def_readonly("ok", &RefitRecord::ok)
      .def_readonly("reason", &RefitRecord::reason, "why it failed; empty when ok")
      .def_readonly("samples", &RefitRecord::samples)
      .def_readonly("samples_held", &RefitRecord::samples_held)
      .def_readonly("rows", &RefitRecord::rows)
      .def_readonly("weight", &RefitRecord::weight, "N of the criterion: the sum of the weights")
      .def_readonly("snapshot_s", &RefitRecord::snapshot_s)
      .def_readonly("snapshot_duration_s", &RefitRecord::snapshot_duration_s)
      .def_readonly("started_s", &RefitRecord::started_s)
      .def_readonly("finished_s", &RefitRecord::finished_s)
      .def_readonly("duration_s", &RefitRecord::duration_s)
      .def("__repr__", [](const RefitRecord& r) {
        return "<cml.RefitRecord " + std::to_string(r.attempt) +
               (r.ok ? ": version " + std::to_string(r.version) : ": failed: " + r.reason) + ">";
      });

  py::class_<OnlineLearner>(m, "OnlineLearner",
                            "A forward model refitted while the robot acts (online_learner.h)")
      .def(py::init([](std::vector<std::string> state, std::vector<std::string> action,
                       std::vector<std::string> targets, const OnlineLearnerOptions& options) {
             return std::make_unique<OnlineLearner>(std::move(state), std::move(action),
                                                    std::move(targets), options);
           }),
           "state"_a, "action"_a, "targets"_a, "options"_a = OnlineLearnerOptions{})
      .def(
          "add_sample",
          [](OnlineLearner& l, const Eigen::Ref<const Eigen::VectorXd>& s,
             const Eigen::Ref<const Eigen::VectorXd>& a, const Eigen::Ref<const Eigen::VectorXd>& y,
             double weight) {
            const Eigen::VectorXd z = Inputs(l, s, a);
            const Eigen::VectorXd t = y;
            const py::gil_scoped_release release;
            return l.AddSample(z, t, weight);
          },
          "s"_a, "a"_a, "y"_a, "weight"_a = 1.0,
          "One sample (s_t, a_t) -> y (the targets at t + 1); False when not finite")
      .def("add_samples", &AddSamples, "S"_a, "A"_a, "Y"_a, "weights"_a = py::none(),
           "Rows of S, A and Y as samples in order; the number accepted")
      .def("refit_now", &OnlineLearner::RefitNow, py::call_guard<py::gil_scoped_release>(),
           "A refit now on this thread; its RefitRecord")
      .def("update", &OnlineLearner::Update, "Takes the newest published model; True when it did")
      .def(
          "install", [](OnlineLearner& l, Controller& c) { return l.Install(c); }, "controller"_a,
          py::keep_alive<2, 1>(),
          "Update, then hands the model to the controller (kept alive by it); True when it changed")
      .def_property_readonly("model",
                             [](const OnlineLearner& l) -> std::optional<FeatureModel> {
                               const auto model = l.model();
                               if (!model) return std::nullopt;
                               return *model;
                             })
      .def_property_readonly("version", &OnlineLearner::version)
      .def_property_readonly("log", &OnlineLearner::Log, py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("samples", &OnlineLearner::samples)
      .def_property_readonly("rejected", &OnlineLearner::rejected)
      .def_property_readonly("dropped", &OnlineLearner::dropped)
      .def_property_readonly("refit_period_samples", &OnlineLearner::refit_period_samples)
      .def_property_readonly("num_features", &OnlineLearner::num_features)
      .def_property_readonly("options", &OnlineLearner::options)
      .def("seconds", &OnlineLearner::Seconds, "The learner's clock, s since construction");
}

}  // namespace cml::python
