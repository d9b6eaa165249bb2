// Bindings of LWPR: its parameters (LwprOptions), the incremental learner (Lwpr: one sample
// at a time, or epochs over rows with the GIL released) and its forward model (LwprModel,
// a _cml.Model the controller, prediction and the model files take as any other).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "arrays.h"
#include "bindings.h"
#include "cml/error.h"
#include "cml/lwpr.h"

namespace cml::python {
namespace {

using namespace pybind11::literals;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// init_D or init_alpha from Python: a number d (d I) or an n x n array.
Eigen::MatrixXd ParameterMatrix(const DoubleArray& value, const char* name) {
  if (value.ndim() == 0) return Eigen::MatrixXd::Constant(1, 1, *value.data());
  if (value.ndim() != 2) {
    throw Error(std::string(name) + ": expected a number or a 2-D array, got a " +
                std::to_string(value.ndim()) + "-D array");
  }
  return MatrixView(value, name);
}

// A fit's record as a dict.
py::dict SummaryDict(const LwprFitSummary& s) {
  return py::dict("updates"_a = s.updates, "train_nmse"_a = s.train_nmse, "fields"_a = s.fields,
                  "pruned"_a = s.pruned, "refused"_a = s.refused);
}

// The rows of a 2-D array with cols columns, copied (the learner needs contiguous rows).
Eigen::MatrixXd Rows(const DoubleArray& a, Eigen::Index cols, const std::string& what,
                     const char* expected) {
  const StridedMatrix m = MatrixView(a, what);
  RequireColumns(m, cols, what, expected);
  return m;
}

// Per-row queries of an LwprModel: bound or activation (n x n_y) for rows of S and A.
template <class Query>
py::array_t<double> RowsOf(const LwprModel& model, const DoubleArray& S, const DoubleArray& A,
                           const std::string& what, Query query) {
  const StridedMatrix s = MatrixView(S, what + ": S");
  const StridedMatrix a = MatrixView(A, what + ": A");
  RequireColumns(s, model.num_state(), what + ": S", "the model's state inputs");
  RequireColumns(a, model.num_action(), what + ": A", "the model's action inputs");
  RequireSameRows(s, a, what + ": S and A");
  const Eigen::Index n = s.rows();
  const int n_y = model.num_outputs();
  py::array_t<double> out({n, static_cast<Eigen::Index>(n_y)});
  Eigen::Map<RowMatrixXd> result(out.mutable_data(), n, n_y);
  const std::unique_ptr<ModelWorkspace> ws = model.MakeWorkspace();
  Eigen::VectorXd s_row(model.num_state()), a_row(model.num_action()), y(n_y);
  for (Eigen::Index r = 0; r < n; ++r) {
    s_row = s.row(r).transpose();
    a_row = a.row(r).transpose();
    if (!s_row.allFinite() || !a_row.allFinite()) {
      throw Error(what + ": row " + std::to_string(r) + " of S or A is not finite (NaN or Inf)");
    }
    query(s_row, a_row, y, *ws);
    result.row(r) = y.transpose();
  }
  return out;
}

}  // namespace

void BindLwpr(py::module_& m) {
  py::class_<LwprOptions>(m, "LwprOptions",
                          "LWPR's parameters, named as in the publications (see lwpr.h and "
                          "docs/lwpr.md for defaults and ranges)")
      .def(py::init<>())
      .def_property(
          "init_D", [](const LwprOptions& o) { return o.init_D; },
          [](LwprOptions& o, const DoubleArray& v) { o.init_D = ParameterMatrix(v, "init_D"); },
          "metric of a new field: a number d (d I) or an n_in x n_in SPD matrix")
      .def_property(
          "init_alpha", [](const LwprOptions& o) { return o.init_alpha; },
          [](LwprOptions& o, const DoubleArray& v) {
            o.init_alpha = ParameterMatrix(v, "init_alpha");
          },
          "learning rates of the metric: a number or an n_in x n_in matrix")
      .def_readwrite("penalty", &LwprOptions::penalty)
      .def_readwrite("w_gen", &LwprOptions::w_gen)
      .def_readwrite("w_prune", &LwprOptions::w_prune)
      .def_readwrite("prune_wider", &LwprOptions::prune_wider)
      .def_readwrite("init_lambda", &LwprOptions::init_lambda)
      .def_readwrite("final_lambda", &LwprOptions::final_lambda)
      .def_readwrite("tau_lambda", &LwprOptions::tau_lambda)
      .def_readwrite("init_S2", &LwprOptions::init_S2)
      .def_readwrite("add_threshold", &LwprOptions::add_threshold)
      .def_readwrite("update_D", &LwprOptions::update_D)
      .def_readwrite("diag_only", &LwprOptions::diag_only)
      .def_readwrite("meta", &LwprOptions::meta)
      .def_readwrite("meta_rate", &LwprOptions::meta_rate)
      .def_readwrite("norm_in", &LwprOptions::norm_in, "input scales (n_in); empty: ones")
      .def_readwrite("norm_out", &LwprOptions::norm_out, "output scales (n_out); empty: ones")
      .def_readwrite("cutoff", &LwprOptions::cutoff)
      .def_readwrite("max_fields", &LwprOptions::max_fields)
      .def("validate", &LwprOptions::Validate, "num_inputs"_a, "num_outputs"_a,
           "Raises ValueError naming the first parameter out of range");

  py::class_<Lwpr>(m, "Lwpr", "The LWPR learner: receptive fields per output, learned online")
      .def(py::init<int, int, LwprOptions>(), "num_inputs"_a, "num_outputs"_a,
           "options"_a = LwprOptions{})
      .def_property_readonly("num_inputs", &Lwpr::num_inputs)
      .def_property_readonly("num_outputs", &Lwpr::num_outputs)
      .def_property_readonly(
          "options", [](const Lwpr& l) { return LwprOptions(l.options()); },
          "a copy of the options, with their sizes filled in")
      .def_property_readonly("num_fields", &Lwpr::num_fields, "receptive fields over all outputs")
      .def_property_readonly("fields_per_output",
                             [](const Lwpr& l) {
                               std::vector<int> counts;
                               for (int i = 0; i < l.num_outputs(); ++i) {
                                 counts.push_back(static_cast<int>(l.fields(i).size()));
                               }
                               return counts;
                             })
      .def(
          "update",
          [](Lwpr& l, const DoubleArray& x, const DoubleArray& y) {
            l.Update(Eigen::VectorXd(VectorView(x, "lwpr update: x")),
                     Eigen::VectorXd(VectorView(y, "lwpr update: y")));
          },
          "x"_a, "y"_a,
          "Learns one sample (x: n_in inputs, y: n_out targets); ValueError leaves it unchanged")
      .def(
          "fit",
          [](Lwpr& l, const DoubleArray& X, const DoubleArray& Y, int epochs, std::uint64_t seed) {
            const Eigen::MatrixXd x = Rows(X, l.num_inputs(), "lwpr fit: X", "one per input");
            const Eigen::MatrixXd y = Rows(Y, l.num_outputs(), "lwpr fit: Y", "one per output");
            LwprFitSummary summary;
            {
              py::gil_scoped_release release;
              summary = l.Fit(x, y, epochs, seed);
            }
            return SummaryDict(summary);
          },
          "X"_a, "Y"_a, "epochs"_a = 1, "seed"_a = 1,
          "epochs passes over the rows of X and Y, each in an order drawn from seed; returns "
          "{updates, train_nmse (per epoch), fields, pruned, refused (per output)}");

  py::class_<LwprModel, ForwardModel>(m, "LwprModel",
                                      "An LWPR forward model (kind lwpr): a constant snapshot "
                                      "of a learner with names, training box and noise")
      .def_property_readonly(
          "lwpr", [](const LwprModel& mo) { return Lwpr(mo.lwpr()); },
          "a copy of the learner's state, to learn on from (the model stays as it is)")
      .def_property_readonly("num_fields",
                             [](const LwprModel& mo) { return mo.lwpr().num_fields(); })
      .def(
          "confidence",
          [](const LwprModel& mo, const DoubleArray& S, const DoubleArray& A) {
            return RowsOf(mo, S, A, "confidence",
                          [&](const auto& s, const auto& a, Eigen::VectorXd& y,
                              ModelWorkspace& ws) { mo.Confidence(s, a, y, ws); });
          },
          "S"_a, "A"_a, "Confidence bounds (n x n_y, output units; inf where no field is active)")
      .def(
          "max_activation",
          [](const LwprModel& mo, const DoubleArray& S, const DoubleArray& A) {
            return RowsOf(mo, S, A, "max_activation",
                          [&](const auto& s, const auto& a, Eigen::VectorXd& y,
                              ModelWorkspace& ws) { mo.MaxActivation(s, a, y, ws); });
          },
          "S"_a, "A"_a, "Largest activation of a trustworthy field (n x n_y)")
      .def("__repr__", [](const LwprModel& mo) {
        return "<cml.LwprModel: " + std::to_string(mo.num_state()) + " state, " +
               std::to_string(mo.num_action()) + " action, " + std::to_string(mo.num_outputs()) +
               " outputs, " + std::to_string(mo.lwpr().num_fields()) + " receptive fields>";
      });

  m.def(
      "make_lwpr_model",
      [](const Lwpr& lwpr, const DoubleArray& Z, const DoubleArray& Y,
         std::vector<std::string> state, std::vector<std::string> action,
         std::vector<std::string> targets, const std::vector<std::string>& action_kinds) {
        const Eigen::MatrixXd z = Rows(Z, lwpr.num_inputs(), "make_lwpr_model: Z", "one per input");
        const Eigen::MatrixXd y =
            Rows(Y, lwpr.num_outputs(), "make_lwpr_model: Y", "one per output");
        return MakeLwprModel({std::move(state),
                              std::move(action),
                              ParseActionKinds(action_kinds),
                              std::move(targets),
                              {},
                              {},
                              {}},
                             lwpr, z, y);
      },
      "lwpr"_a, "Z"_a, "Y"_a, "state"_a, "action"_a, "targets"_a, "action_kinds"_a,
      "The LwprModel of a learner and the transitions it learned (Z = [S A], Y): training box "
      "and noise covariance from them");
}

}  // namespace cml::python
