// The parts of the _cml extension module, each registered by one function.
#pragma once

#include <pybind11/pybind11.h>

namespace cml::python {

// PolynomialBasis, the fitted model (_cml.Model), fits from arrays and logs, lasso paths.
void BindModel(pybind11::module_& m);
// LWPR: its options, the learner and its model (_cml.LwprModel, a _cml.Model).
void BindLwpr(pybind11::module_& m);
// The lasso paths and criterion choices behind cml.LassoLarsIC.
void BindLassoLarsIc(pybind11::module_& m);
// Objectives and the controller.
void BindControl(pybind11::module_& m);
// The online learner: statistics that forget, refits on a worker thread, its log.
void BindOnline(pybind11::module_& m);
// Statistics files: read, write, merge, from a log, fit from them.
void BindStatistics(pybind11::module_& m);
// The simulated robot, as the submodule sim (only with CML_PYTHON_WITH_SIM).
void BindSim(pybind11::module_& m);

}  // namespace cml::python
