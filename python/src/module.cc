// _cml: the C++ core of cml for Python (the package cml wraps it in an estimator layer).
#include <pybind11/pybind11.h>

#include <exception>

#include "bindings.h"
#include "cml/error.h"

PYBIND11_MODULE(_cml, m) {
  m.doc() =
      "cml core: polynomial features, LARS-lasso paths, BIC selection, forward models, control";

  // Bad input (cml::Error) becomes ValueError with the library's message; a missing input
  // file, FileNotFoundError.
  pybind11::register_exception_translator([](std::exception_ptr error) {
    try {
      if (error) std::rethrow_exception(error);
    } catch (const cml::MissingFileError& e) {
      PyErr_SetString(PyExc_FileNotFoundError, e.what());
    } catch (const cml::Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  cml::python::BindModel(m);
  cml::python::BindLwpr(m);
  cml::python::BindLassoLarsIc(m);
  cml::python::BindControl(m);
  cml::python::BindOnline(m);
  cml::python::BindStatistics(m);
#ifdef CML_PYTHON_WITH_SIM
  cml::python::BindSim(m);
  m.attr("HAVE_SIM") = true;
#else
  m.attr("HAVE_SIM") = false;
#endif
}
