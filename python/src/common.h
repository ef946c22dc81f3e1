// What the bindings share: numpy arrays in and out, keyword options onto the library's
// Options structs, summaries as dicts, and long calls that release the GIL, report
// progress to a Python callable and stop on Ctrl-C. The module only converts and calls:
// every computation is the library's.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <variant>

#include "aptk/algorithms/image_noise.h"
#include "aptk/core/eigen.h"
#include "aptk/core/linear_operator.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk::python {

namespace py = pybind11;

/// InputError naming `what` unless `a` is (or numpy makes it) an array of numbers: strings,
/// objects (None included) and the like have no float value to give.
void require_numeric(const py::handle& a, const char* what);

/// `a` as a C-order array of T (numpy converting other numeric types), after require_numeric.
template <class T>
py::array_t<T, py::array::c_style | py::array::forcecast> numeric_array(const py::handle& a, const char* what) {
  require_numeric(a, what);
  return py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
}

/// An H x W mask (non-zero: inside) as one flag per pixel, rows first; InputError naming `what`
/// for another shape.
std::vector<char> mask_flags(const py::handle& mask, int height, int width, const char* what);

/// An H x W x 3 array (positions, normals) as 3 x (H W), rows first; InputError naming `what`
/// for another shape.
Eigen::Matrix3Xd grid_vectors(const py::handle& a, int height, int width, const char* what);

/// A 2-D (or 1-D: one column) numpy array as a column-major double matrix (a copy).
Eigen::MatrixXd to_matrix(const py::array& a, const char* what);
Eigen::VectorXd to_vector(const py::array& a, const char* what);
/// 3 x N directions from an N x 3 array.
Eigen::Matrix3Xd to_directions(const py::array& a, const char* what);

/// A numpy matrix as an operator, without a copy where the layout allows (Fortran-order
/// float64 or float32); `keep` holds the array (or the copy) alive as long as the operator.
std::shared_ptr<const LinearOperator> as_operator(const py::array& a, const char* what);

/// A Summary as a dict: method, status, usable, message, iterations, seconds, threads,
/// options (given) and options_used.
py::dict summary_dict(const Summary& s);

/// Colour transports and frames hold one plane per channel (all of R, then G, then B); numpy
/// images interleave them (h x w x 3). `pixels` values per channel.
Eigen::VectorXd planes_from_interleaved(const double* values, Eigen::Index pixels, int channels);
/// Planes as a views x h x w x channels array (h x w for one view, no last axis for one channel).
py::array_t<double> light_images(const Eigen::VectorXd& planes, int views, int h, int w, int channels = 1);

/// Keyword options onto an Options struct: each name a setter; unknown names are a
/// TypeError listing the known ones (as Python's own "unexpected keyword argument").
class Options {
 public:
  explicit Options(std::string function) : function_(std::move(function)) {}
  template <class T>
  Options& field(const std::string& name, T& target) {
    setters_[name] = [&target](py::handle v) { target = v.cast<T>(); };
    return *this;
  }
  /// A field whose Python value needs converting (an enum from its name, an array).
  Options& custom(const std::string& name, std::function<void(py::handle)> set) {
    setters_[name] = std::move(set);
    return *this;
  }
  /// Applies every keyword; raises TypeError for an unknown one.
  void apply(const py::kwargs& kwargs) const;

 private:
  std::string function_;
  std::map<std::string, std::function<void(py::handle)>> setters_;
};

/// A file name given as str or any os.PathLike (pathlib.Path), as Python's own open() takes it.
inline std::string path_string(const py::handle& path) {
  return py::module_::import("os").attr("fspath")(path).cast<std::string>();
}

/// How the images' values were coded (ImageNoise): code_bits (0: floating point), srgb (the codes
/// were sRGB before the linear values given), read_noise, shot_noise.
inline Options& noise_fields(Options& o, ImageNoise& n) {
  return o.field("code_bits", n.code_bits).field("srgb", n.srgb).field("read_noise", n.read_noise)
      .field("shot_noise", n.shot_noise);
}

/// Runs a long library call with the GIL released. `progress` (None or a callable taking
/// (stage, done, total, detail) and returning False to cancel) is called with the GIL held;
/// Ctrl-C (a pending KeyboardInterrupt) cancels too. The callback to hand the library is
/// passed to `body`; after it returns, a pending Python exception (KeyboardInterrupt, or
/// one the callable raised) is raised.
class LongCall {
 public:
  explicit LongCall(py::object progress);
  ProgressCallback callback();
  template <class Body>
  auto run(Body&& body) {
    using Result = decltype(body(callback()));
    ProgressCallback cb = callback();
    std::exception_ptr failure;
    std::optional<Result> result;
    {
      py::gil_scoped_release release;
      try {
        result.emplace(body(cb));
      } catch (...) {
        failure = std::current_exception();
      }
    }
    rethrow_python();
    if (failure) std::rethrow_exception(failure);
    return std::move(*result);
  }

 private:
  bool on_event(const ProgressEvent& e);
  void rethrow_python();
  py::object progress_;
  std::shared_ptr<py::error_already_set> pending_;
};

void bind_io(py::module_& m);
void bind_factorizations(py::module_& m);
void bind_reflectance(py::module_& m);
void bind_photometric(py::module_& m);
void bind_imaging(py::module_& m);
void bind_transport(py::module_& m);
void bind_acquisition(py::module_& m);
void bind_view(py::module_& m);

}  // namespace aptk::python
