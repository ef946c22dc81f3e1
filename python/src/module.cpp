// aptk's Python module: the library's algorithms, files and acquisition on numpy arrays.
#include "aptk/core/error.h"
#include "aptk/core/version.h"
#include "common.h"

PYBIND11_MODULE(_aptk, m) {
  namespace py = pybind11;
  m.doc() = "aptk, the appearance and transport toolkit: factorize captured reflectance, represent and "
            "acquire light transport (import aptk; help(aptk))";
  m.attr("__version__") = APTK_VERSION_STRING;
  // aptk's errors keep their kinds: every one is an aptk.Error, bad input also a ValueError,
  // the file system an OSError, numerical failure an ArithmeticError; a cancelled run is a
  // KeyboardInterrupt (Ctrl-C).
  static PyObject* error = PyErr_NewException("aptk.Error", PyExc_RuntimeError, nullptr);
  auto derived = [&](const char* name, PyObject* builtin) {
    const py::tuple bases = py::make_tuple(py::handle(error), py::handle(builtin));
    PyObject* type = PyErr_NewException((std::string("aptk.") + name).c_str(), bases.ptr(), nullptr);
    m.attr(name) = py::handle(type);
    return type;
  };
  m.attr("Error") = py::handle(error);
  static PyObject* input_error = derived("InputError", PyExc_ValueError);
  static PyObject* io_error = derived("IoError", PyExc_OSError);
  static PyObject* numerical_error = derived("NumericalError", PyExc_ArithmeticError);
  static PyObject* device_error = derived("DeviceError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const aptk::InputError& e) {
      PyErr_SetString(input_error, e.what());
    } catch (const aptk::IoError& e) {
      PyErr_SetString(io_error, e.what());
    } catch (const aptk::NumericalError& e) {
      PyErr_SetString(numerical_error, e.what());
    } catch (const aptk::DeviceError& e) {
      PyErr_SetString(device_error, e.what());
    } catch (const aptk::Cancelled& e) {
      PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
    } catch (const aptk::Error& e) {
      PyErr_SetString(error, e.what());
    }
  });
  aptk::python::bind_factorizations(m);
  aptk::python::bind_reflectance(m);
  aptk::python::bind_photometric(m);
  aptk::python::bind_imaging(m);
  aptk::python::bind_transport(m);
  aptk::python::bind_acquisition(m);
  aptk::python::bind_io(m);
  aptk::python::bind_view(m);
}
