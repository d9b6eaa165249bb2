// Bindings of the control side: objectives over named variables in priority levels, the
// damped-pseudoinverse controller, and the task-priority pieces it is built from (damped least
// squares, the null-space projector, the prioritized solver). A step is microseconds, so it
// keeps the GIL.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "bindings.h"
#include "cml/controller.h"
#include "cml/error.h"
#include "cml/forward_model.h"
#include "cml/objective.h"
#include "cml/task_priority.h"

namespace cml::python {
namespace {

namespace py = pybind11;
using namespace pybind11::literals;

// An objective spec from text ("name=target[:weight],...") or a list of ObjectiveTerm.
ObjectiveSpec SpecFrom(const py::object& spec) {
  if (py::isinstance<py::str>(spec)) return ParseObjectiveSpec(spec.cast<std::string>());
  if (py::isinstance<ObjectiveSpec>(spec)) return spec.cast<ObjectiveSpec>();
  return ObjectiveSpec{spec.cast<std::vector<ObjectiveTerm>>()};
}

void CheckValues(const Objective& o, const Eigen::Ref<const Eigen::VectorXd>& y) {
  if (y.size() != o.num_variables()) {
    throw Error("objective: expected " + std::to_string(o.num_variables()) + " values, got " +
                std::to_string(y.size()));
  }
}

void CheckLevel(const Objective& o, int level) {
  if (level < 0 || level >= o.num_levels()) {
    throw Error("objective: level " + std::to_string(level) + " out of range; it has " +
                std::to_string(o.num_levels()) + " level(s), 0 the highest");
  }
}

void BindObjective(py::module_& m) {
  py::class_<ObjectiveTerm>(m, "ObjectiveTerm", "One term 1/2 weight (variable - target)^2")
      .def(py::init([](std::string variable, double target, double weight, int level) {
             return ObjectiveTerm{std::move(variable), target, weight, level};
           }),
           "variable"_a, "target"_a = 0.0, "weight"_a = 1.0, "level"_a = 0)
      .def_readwrite("variable", &ObjectiveTerm::variable)
      .def_readwrite("target", &ObjectiveTerm::target)
      .def_readwrite("weight", &ObjectiveTerm::weight)
      .def_readwrite("level", &ObjectiveTerm::level, "priority level, 0 the highest")
      .def("__repr__", [](const ObjectiveTerm& t) {
        return "<cml.ObjectiveTerm " + ToString(ObjectiveSpec{{t}}) + ">";
      });

  py::class_<ObjectiveSpec>(m, "ObjectiveSpec", "A sum of quadratic terms by variable name")
      .def(py::init(&SpecFrom), "spec"_a)
      .def_readwrite("terms", &ObjectiveSpec::terms)
      .def("__str__", [](const ObjectiveSpec& s) { return ToString(s); })
      .def("__add__", [](const ObjectiveSpec& a, const ObjectiveSpec& b) { return a + b; });

  m.def("parse_objective_spec", &ParseObjectiveSpec, "text"_a,
        "Parses 'name=target[:weight],...;...' (levels separated by ';') into an ObjectiveSpec");

  py::class_<Objective>(m, "Objective", "A spec resolved against an ordered list of variable names")
      .def(py::init([](const py::object& spec, std::vector<std::string> variables) {
             return Objective(SpecFrom(spec), std::move(variables));
           }),
           "spec"_a, "variables"_a)
      .def_property_readonly("spec", &Objective::spec)
      .def_property_readonly("variables", &Objective::variables)
      .def(
          "value",
          [](const Objective& o, const Eigen::Ref<const Eigen::VectorXd>& y) {
            CheckValues(o, y);
            return o.Value(y);
          },
          "y"_a, "phi(y)")
      .def(
          "value_and_gradient",
          [](const Objective& o, const Eigen::Ref<const Eigen::VectorXd>& y) {
            CheckValues(o, y);
            Eigen::VectorXd grad(o.num_variables());
            const double value = o.ValueAndGradient(y, grad);
            return py::make_tuple(value, grad);
          },
          "y"_a, "(phi(y), grad phi(y))")
      .def_property_readonly("num_levels", &Objective::num_levels)
      .def(
          "level_value_and_gradient",
          [](const Objective& o, int level, const Eigen::Ref<const Eigen::VectorXd>& y) {
            CheckLevel(o, level);
            CheckValues(o, y);
            Eigen::VectorXd grad(o.num_variables());
            const double value = o.LevelValueAndGradient(level, y, grad);
            return py::make_tuple(value, grad);
          },
          "level"_a, "y"_a, "(phi_k(y), grad phi_k(y)) of level k's terms alone")
      .def("hessian_diagonal", &Objective::HessianDiagonal)
      .def("__add__", [](const Objective& a, const Objective& b) { return a + b; })
      .def("__repr__",
           [](const Objective& o) { return "<cml.Objective " + ToString(o.spec()) + ">"; });
}

void BindController(py::module_& m) {
  py::class_<ControllerOptions>(m, "ControllerOptions",
                                "Options of the controller (see controller.h)")
      .def(py::init<>())
      .def_property(
          "scheme", [](const ControllerOptions& o) { return std::string(ToString(o.scheme)); },
          [](ControllerOptions& o, const std::string& s) { o.scheme = ParseActionScheme(s); })
      .def_property(
          "evaluate_at",
          [](const ControllerOptions& o) { return std::string(ToString(o.evaluate_at)); },
          [](ControllerOptions& o, const std::string& s) {
            o.evaluate_at = ParseObjectivePoint(s);
          })
      .def_property(
          "jacobian_rows",
          [](const ControllerOptions& o) { return std::string(ToString(o.jacobian_rows)); },
          [](ControllerOptions& o, const std::string& s) {
            o.jacobian_rows = ParseJacobianRows(s);
          })
      .def_property(
          "action_kinds", [](const ControllerOptions& o) { return ToStrings(o.action_kinds); },
          [](ControllerOptions& o, const std::vector<std::string>& kinds) {
            o.action_kinds = ParseActionKinds(kinds);
          })
      .def_property(
          "limits", [](const ControllerOptions& o) { return std::string(ToString(o.limits)); },
          [](ControllerOptions& o, const std::string& s) { o.limits = ParseLimitScheme(s); })
      .def_readwrite("gain", &ControllerOptions::gain)
      .def_readwrite("damping", &ControllerOptions::damping)
      .def_readwrite("singular_ratio", &ControllerOptions::singular_ratio)
      .def_readwrite("conflict_ratio", &ControllerOptions::conflict_ratio)
      .def_readwrite("horizon", &ControllerOptions::horizon)
      .def_readwrite("check_domain", &ControllerOptions::check_domain)
      .def_readwrite("domain_margin", &ControllerOptions::domain_margin)
      .def_readwrite("progress_window", &ControllerOptions::progress_window)
      .def_readwrite("estimate_disturbance", &ControllerOptions::estimate_disturbance)
      .def_readwrite("limit_to_training_range", &ControllerOptions::limit_to_training_range)
      .def_readwrite("effectors", &ControllerOptions::effectors)
      .def_readwrite("action_min", &ControllerOptions::action_min)
      .def_readwrite("action_max", &ControllerOptions::action_max)
      .def_readwrite("max_rate", &ControllerOptions::max_rate)
      .def_readwrite("safe_action", &ControllerOptions::safe_action)
      .def("validate", &ControllerOptions::Validate);

  py::class_<LevelOutput>(m, "LevelOutput", "One priority level's part of a control step")
      .def_readonly("objective", &LevelOutput::objective)
      .def_property_readonly("status",
                             [](const LevelOutput& o) { return std::string(ToString(o.status)); })
      .def_readonly("scale", &LevelOutput::scale)
      .def_readonly("residual", &LevelOutput::residual)
      .def_readonly("sigma_min", &LevelOutput::sigma_min)
      .def_readonly("sigma_max", &LevelOutput::sigma_max)
      .def_readonly("damping", &LevelOutput::lambda)
      .def("__repr__", [](const LevelOutput& o) {
        return std::string("<cml.LevelOutput status=") + ToString(o.status) + ">";
      });

  py::class_<ControlOutput>(m, "ControlOutput", "One control step's result (a copy)")
      .def_readonly("action", &ControlOutput::action)
      .def_readonly("step", &ControlOutput::step)
      .def_property_readonly("status",
                             [](const ControlOutput& o) { return std::string(ToString(o.status)); })
      .def_readonly("saturated", &ControlOutput::saturated)
      .def_readonly("near_singular", &ControlOutput::near_singular)
      .def_readonly("objective", &ControlOutput::objective)
      .def_readonly("sigma_min", &ControlOutput::sigma_min)
      .def_readonly("sigma_max", &ControlOutput::sigma_max)
      .def_readonly("damping", &ControlOutput::lambda)
      .def_readonly("levels", &ControlOutput::levels, "per priority level, a LevelOutput")
      .def("__repr__", [](const ControlOutput& o) {
        return std::string("<cml.ControlOutput status=") + ToString(o.status) + ">";
      });

  // The model is kept alive as long as the controller (it holds a pointer to it).
  py::class_<Controller>(m, "Controller", "Descends an objective through a model's action Jacobian")
      .def(py::init([](const ForwardModel& model, const py::object& objective,
                       ControllerOptions options) {
             return Controller(model, SpecFrom(objective), std::move(options));
           }),
           "model"_a, "objective"_a, "options"_a = ControllerOptions{}, py::keep_alive<1, 2>())
      .def(
          "step",
          [](Controller& c, const Eigen::Ref<const Eigen::VectorXd>& s,
             const Eigen::Ref<const Eigen::VectorXd>& a) { return c.Step(s, a); },
          "s"_a, "a"_a,
          "One step from state s_t and the current action a_{t-1}; returns a ControlOutput")
      .def_property_readonly("effectors", &Controller::effectors)
      .def_property_readonly("horizon", &Controller::horizon, "The horizon in use (steps)")
      .def_property_readonly("progress_window", &Controller::progress_window)
      .def_property_readonly("action_min", &Controller::action_min)
      .def_property_readonly("action_max", &Controller::action_max)
      .def_property_readonly("objective", &Controller::objective)
      .def_property_readonly("options", &Controller::options)
      .def_property_readonly("last", &Controller::last);
}

// Sizes the task-priority classes assert, checked here so that Python gets a ValueError.
void CheckShape(const char* what, Eigen::Index rows, Eigen::Index cols, Eigen::Index want_rows,
                Eigen::Index want_cols) {
  if (rows != want_rows || cols != want_cols) {
    throw Error(std::string(what) + ": expected " + std::to_string(want_rows) + " x " +
                std::to_string(want_cols) + ", got " + std::to_string(rows) + " x " +
                std::to_string(cols));
  }
}

void BindTaskPriority(py::module_& m) {
  py::class_<DampedLeastSquares>(
      m, "DampedLeastSquares",
      "x = J^T (J J^T + lambda^2 I)^-1 b for J of a fixed shape, adaptively damped")
      .def(py::init([](int rows, int cols, double damping, double singular_ratio) {
             if (rows < 1 || cols < 1)
               throw Error("DampedLeastSquares: rows and cols must be >= 1");
             if (!(damping > 0.0) || !(singular_ratio > 0.0 && singular_ratio < 1.0)) {
               throw Error("DampedLeastSquares: expected damping > 0 and singular_ratio in (0, 1)");
             }
             return DampedLeastSquares(rows, cols, DampingOptions{damping, singular_ratio});
           }),
           "rows"_a, "cols"_a, "damping"_a = 0.1, "singular_ratio"_a = 1e-2)
      .def(
          "compute",
          [](DampedLeastSquares& d, const Eigen::Ref<const Eigen::MatrixXd>& J, int rank,
             double scale) {
            CheckShape("DampedLeastSquares.compute: J", J.rows(), J.cols(), d.rows(), d.cols());
            if (rank < -1 || rank > std::min(d.rows(), d.cols())) {
              throw Error("DampedLeastSquares.compute: rank must be -1 or in [0, min(rows, cols)]");
            }
            if (!(scale >= 0.0)) throw Error("DampedLeastSquares.compute: scale must be >= 0");
            d.Compute(J, rank, scale);
          },
          "J"_a, "rank"_a = -1, "scale"_a = 0.0, "Factors J (rank: structural rank, -1 full)")
      .def(
          "solve",
          [](DampedLeastSquares& d, const Eigen::Ref<const Eigen::VectorXd>& b) {
            CheckShape("DampedLeastSquares.solve: b", b.size(), 1, d.rows(), 1);
            Eigen::VectorXd x(d.cols());
            d.Solve(b, x);
            return x;
          },
          "b"_a, "x = J^# b of the last compute")
      .def_property_readonly("sigma_min", &DampedLeastSquares::sigma_min)
      .def_property_readonly("sigma_max", &DampedLeastSquares::sigma_max)
      .def_property_readonly("damping", &DampedLeastSquares::lambda)
      .def_property_readonly("near_singular", &DampedLeastSquares::near_singular);

  py::class_<NullSpaceProjector>(m, "NullSpaceProjector",
                                 "P (n x n), the orthogonal projector onto the free directions")
      .def(py::init([](int n) {
             if (n < 1) throw Error("NullSpaceProjector: n must be >= 1");
             return NullSpaceProjector(n);
           }),
           "n"_a)
      .def("reset", &NullSpaceProjector::Reset, "P = I")
      .def(
          "remove",
          [](NullSpaceProjector& p, const Eigen::Ref<const Eigen::MatrixXd>& V) {
            CheckShape("NullSpaceProjector.remove: V", V.rows(), V.cols(), p.size(), V.cols());
            p.Remove(V);
          },
          "V"_a, "P <- P - V V^T for orthonormal V inside the range of P")
      .def(
          "fix",
          [](NullSpaceProjector& p, int j, double min_pivot) {
            if (j < 0 || j >= p.size()) throw Error("NullSpaceProjector.fix: j out of range");
            Eigen::VectorXd shift(p.size());
            const bool fixed = p.Fix(j, min_pivot, shift);
            return py::make_tuple(fixed, shift);
          },
          "j"_a, "min_pivot"_a = 1e-9,
          "Restricts P to coordinate j zero; (fixed, the direction that moves j by 1)")
      .def(
          "project",
          [](const NullSpaceProjector& p, const Eigen::Ref<const Eigen::MatrixXd>& J) {
            CheckShape("NullSpaceProjector.project: J", J.rows(), J.cols(), J.rows(), p.size());
            Eigen::MatrixXd JP(J.rows(), p.size());
            p.Project(J, JP);
            return JP;
          },
          "J"_a, "J P")
      .def_property_readonly("dimension", &NullSpaceProjector::dimension)
      .def_property_readonly("matrix", &NullSpaceProjector::matrix);

  py::class_<LevelResult>(m, "LevelResult", "What a level's solve in a TaskStack came to")
      .def_property_readonly("status",
                             [](const LevelResult& r) { return std::string(ToString(r.status)); })
      .def_readonly("scale", &LevelResult::scale)
      .def_readonly("residual", &LevelResult::residual)
      .def_readonly("sigma_min", &LevelResult::sigma_min)
      .def_readonly("sigma_max", &LevelResult::sigma_max)
      .def_readonly("damping", &LevelResult::lambda);

  py::class_<TaskStack>(m, "TaskStack",
                        "Prioritized damped least squares with saturation in the null space")
      .def(py::init([](std::vector<int> rows, int cols, double damping, double singular_ratio,
                       bool saturate, double conflict_ratio) {
             if (rows.empty() || cols < 1 ||
                 std::any_of(rows.begin(), rows.end(), [](int r) { return r < 1; })) {
               throw Error("TaskStack: expected at least one level of >= 1 rows and cols >= 1");
             }
             if (!(damping > 0.0) || !(singular_ratio > 0.0 && singular_ratio < 1.0) ||
                 !(conflict_ratio > 0.0 && conflict_ratio < 1.0)) {
               throw Error(
                   "TaskStack: expected damping > 0, singular_ratio and conflict_ratio in (0, 1)");
             }
             return TaskStack(
                 std::move(rows), cols,
                 TaskStackOptions{{damping, singular_ratio}, saturate, conflict_ratio});
           }),
           "rows"_a, "cols"_a, "damping"_a = 0.1, "singular_ratio"_a = 1e-2, "saturate"_a = true,
           "conflict_ratio"_a = 0.1)
      .def(
          "solve",
          [](TaskStack& t, const Eigen::Ref<const Eigen::MatrixXd>& J,
             const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::VectorXd>& lo,
             const Eigen::Ref<const Eigen::VectorXd>& hi) {
            CheckShape("TaskStack.solve: J", J.rows(), J.cols(), t.num_rows(), t.num_cols());
            CheckShape("TaskStack.solve: x", x.size(), 1, t.num_rows(), 1);
            CheckShape("TaskStack.solve: lo", lo.size(), 1, t.num_cols(), 1);
            CheckShape("TaskStack.solve: hi", hi.size(), 1, t.num_cols(), 1);
            if (!J.allFinite() || !x.allFinite() || (lo.array() > hi.array()).any() ||
                lo.array().isNaN().any() || hi.array().isNaN().any()) {
              throw Error("TaskStack.solve: expected finite J and x and lo <= hi");
            }
            Eigen::VectorXd delta(t.num_cols());
            t.Solve(J, x, lo, hi, delta);
            return delta;
          },
          "J"_a, "x"_a, "lo"_a, "hi"_a,
          "delta with J_k delta = x_k level by level, lo <= delta <= hi (the levels' rows stacked)")
      .def_property_readonly("levels", &TaskStack::levels)
      .def_property_readonly("saturated", &TaskStack::saturated)
      .def_property_readonly("num_levels", &TaskStack::num_levels);
}

}  // namespace

void BindControl(py::module_& m) {
  // The accepted names of the controller's options and statuses (the C++ name tables).
  m.attr("ACTION_SCHEMES") = ActionSchemeNames();
  m.attr("OBJECTIVE_POINTS") = ObjectivePointNames();
  m.attr("JACOBIAN_ROWS") = JacobianRowsNames();
  m.attr("CONTROL_STATUSES") = ControlStatusNames();
  m.attr("LIMIT_SCHEMES") = LimitSchemeNames();
  m.attr("LEVEL_STATUSES") = LevelStatusNames();
  BindObjective(m);
  BindController(m);
  BindTaskPriority(m);
}

}  // namespace cml::python
