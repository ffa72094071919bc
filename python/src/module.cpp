// The `imulab._imulab` extension module: the host libraries bound for Python (python/imulab wraps it).
#include <string>
#include <system_error>

#include "bindings.hpp"
#include "imulab/calib/calibration.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/version.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_imulab, m) {
  m.doc() = "imulab: estimators, logs, the simulator, calibration and the benchmark, from C++";
  m.attr("__version__") = imulab::kVersion;
  // Input errors keep where they are: file, line, column (1-based, 0 = not applicable), field, value.
  static py::exception<imulab::host::InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<imulab::host::CalibrationError> calibration_error(m, "CalibrationError",
                                                                         PyExc_RuntimeError);
  // pybind11 takes a function pointer of this signature (by value).
  py::register_exception_translator([](std::exception_ptr p) {  // NOLINT(performance-unnecessary-value-param)
    try {
      if (p) std::rethrow_exception(p);
    } catch (const imulab::host::InputError& e) {
      const auto& w = e.where();
      py::object err = py::reinterpret_borrow<py::object>(input_error.ptr())(e.what());
      err.attr("file") = w.file;
      err.attr("line") = w.line;
      err.attr("column") = w.column;
      err.attr("field") = w.field;
      err.attr("value") = w.value;
      err.attr("message") = e.message();
      PyErr_SetObject(input_error.ptr(), err.ptr());
    } catch (const imulab::host::CalibrationError& e) {
      calibration_error(e.what());
    } catch (const std::system_error& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    }
  });
  imulab::python::bind_estimators(m);
  imulab::python::bind_recordings(m);
  imulab::python::bind_analysis(m);
}
