#include "common.h"

#include <algorithm>

#include "aptk/core/error.h"

namespace aptk::python {

using detail::concat;

void require_numeric(const py::handle& a, const char* what) {
  const py::array array = py::array::ensure(a);
  if (!array) {
    PyErr_Clear();
    throw InputError(concat(what, ": a ", py::str(py::type::handle_of(a).attr("__name__")).cast<std::string>(),
                            ", expected an array of numbers"));
  }
  const char kind = array.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'b')
    throw InputError(concat(what, ": an array of ", py::str(array.dtype()).cast<std::string>(),
                            ", expected numbers (float, int or bool)"));
}

namespace {
std::string shape_text(const py::array& a) {
  std::string shape;
  for (py::ssize_t k = 0; k < a.ndim(); ++k) shape += (k ? " x " : "") + std::to_string(a.shape(k));
  return a.ndim() ? shape : std::string("()");
}
}  // namespace

Eigen::Matrix3Xd grid_vectors(const py::handle& a, int height, int width, const char* what) {
  const auto g = numeric_array<double>(a, what);
  if (g.ndim() != 3 || g.shape(0) != height || g.shape(1) != width || g.shape(2) != 3)
    throw InputError(concat(what, ": shape ", shape_text(g), ", expected ", height, " x ", width, " x 3"));
  return Eigen::Map<const Eigen::Matrix3Xd>(g.data(), 3, Eigen::Index(height) * width);
}

std::vector<char> mask_flags(const py::handle& mask, int height, int width, const char* what) {
  const auto m = numeric_array<double>(mask, what);
  if (m.ndim() != 2 || m.shape(0) != height || m.shape(1) != width)
    throw InputError(concat(what, ": shape ", shape_text(m), ", expected ", height, " x ", width,
                            " (the images' height x width)"));
  std::vector<char> flags(std::size_t(m.size()));
  for (std::size_t p = 0; p < flags.size(); ++p) flags[p] = m.data()[p] != 0;
  return flags;
}

namespace {

/// The array as float64, Fortran order, 2-D (a 1-D array is one column).
py::array_t<double, py::array::f_style | py::array::forcecast> fortran_double(const py::array& a, const char* what) {
  if (a.ndim() != 1 && a.ndim() != 2)
    throw InputError(concat(what, ": a ", a.ndim(), "-D array, expected a matrix (2-D) or a vector"));
  require_numeric(a, what);
  return py::array_t<double, py::array::f_style | py::array::forcecast>::ensure(a);
}

}  // namespace

namespace {

/// One conversion from a contiguous float32 or float64 array of either order into a
/// column-major double matrix; false for other layouts and types.
template <class Scalar>
bool convert_contiguous(const py::array& a, Eigen::MatrixXd& out) {
  if (!py::isinstance<py::array_t<Scalar>>(a)) return false;
  const Eigen::Index rows = a.shape(0), cols = a.ndim() == 2 ? a.shape(1) : 1;
  const auto* data = static_cast<const Scalar*>(a.data());
  using ColMajor = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
  using RowMajor = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  if (a.flags() & py::array::f_style) {
    out = Eigen::Map<const ColMajor>(data, rows, cols).template cast<double>();
  } else if (a.flags() & py::array::c_style) {
    // numpy's default order: a transposing copy, in tiles that stay in cache, tiles in parallel.
    const Eigen::Map<const RowMajor> in(data, rows, cols);
    out.resize(rows, cols);
    constexpr Eigen::Index kTile = 64;
    const Eigen::Index row_tiles = (rows + kTile - 1) / kTile;
#pragma omp parallel for schedule(static)
    for (Eigen::Index t = 0; t < row_tiles; ++t) {
      const Eigen::Index r0 = t * kTile, nr = std::min(kTile, rows - r0);
      for (Eigen::Index c0 = 0; c0 < cols; c0 += kTile) {
        const Eigen::Index nc = std::min(kTile, cols - c0);
        out.block(r0, c0, nr, nc) = in.block(r0, c0, nr, nc).template cast<double>();
      }
    }
  } else {
    return false;
  }
  return true;
}

}  // namespace

Eigen::MatrixXd to_matrix(const py::array& a, const char* what) {
  if (a.ndim() != 1 && a.ndim() != 2)
    throw InputError(concat(what, ": a ", a.ndim(), "-D array, expected a matrix (2-D) or a vector"));
  Eigen::MatrixXd out;
  if (convert_contiguous<double>(a, out) || convert_contiguous<float>(a, out)) return out;
  const auto f = fortran_double(a, what);  // strided views, integers: numpy converts first
  return Eigen::Map<const Eigen::MatrixXd>(f.data(), f.shape(0), f.ndim() == 2 ? f.shape(1) : 1);
}

Eigen::VectorXd to_vector(const py::array& a, const char* what) {
  const Eigen::MatrixXd m = to_matrix(a, what);
  if (m.cols() != 1 && m.rows() != 1)
    throw InputError(concat(what, ": shape ", m.rows(), " x ", m.cols(), ", expected a vector"));
  return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size());
}

Eigen::Matrix3Xd to_directions(const py::array& a, const char* what) {
  const Eigen::MatrixXd m = to_matrix(a, what);
  if (m.cols() != 3) throw InputError(concat(what, ": shape ", m.rows(), " x ", m.cols(), ", expected N x 3 directions"));
  return m.transpose();
}

namespace {

/// Keeps a Python object alive for as long as an operator views its memory; the last
/// reference may be dropped in a thread that does not hold the GIL.
std::shared_ptr<const void> keep_alive(py::object o) {
  return std::shared_ptr<const void>(new py::object(std::move(o)), [](const void* p) {
    py::gil_scoped_acquire gil;
    delete static_cast<const py::object*>(p);
  });
}

}  // namespace

std::shared_ptr<const LinearOperator> as_operator(const py::array& a, const char* what) {
  if (a.ndim() != 1 && a.ndim() != 2)
    throw InputError(concat(what, ": a ", a.ndim(), "-D array, expected a matrix (2-D) or a vector"));
  const Eigen::Index rows = a.shape(0), cols = a.ndim() == 2 ? a.shape(1) : 1;
  // A contiguous float32 or float64 array is used where it lies, in either order (the
  // operator keeps the array alive); anything else is converted once to Fortran float64.
  const std::shared_ptr<const void> keep = keep_alive(a);
  const bool fortran = (a.flags() & py::array::f_style) != 0, c_order = (a.flags() & py::array::c_style) != 0;
  if (py::isinstance<py::array_t<float>>(a) && (fortran || c_order)) {
    const auto* p = static_cast<const float*>(a.data());
    if (fortran) return std::make_shared<const DenseOperator<float>>(p, rows, cols, keep);
    return std::make_shared<const RowMajorOperator<float>>(p, rows, cols, keep);
  }
  if (py::isinstance<py::array_t<double>>(a) && (fortran || c_order)) {
    const auto* p = static_cast<const double*>(a.data());
    if (fortran) return std::make_shared<const DenseOperator<double>>(p, rows, cols, keep);
    return std::make_shared<const RowMajorOperator<double>>(p, rows, cols, keep);
  }
  const py::array_t<double, py::array::f_style> f = fortran_double(a, what);
  return std::make_shared<const DenseOperator<double>>(f.data(), rows, cols, keep_alive(f));
}

py::dict summary_dict(const Summary& s) {
  py::dict options, used;
  for (const auto& [k, v] : s.options) options[py::str(k)] = v;
  for (const auto& [k, v] : s.options_used) used[py::str(k)] = v;
  py::dict d;
  d["method"] = s.method;
  d["status"] = std::string(to_string(s.status));
  d["usable"] = s.usable();
  d["message"] = s.message;
  d["iterations"] = s.iterations;
  d["init_seconds"] = s.init_seconds;
  d["total_seconds"] = s.total_seconds;
  d["threads_requested"] = s.threads_requested;
  d["threads_used"] = s.threads_used;
  d["options"] = options;
  d["options_used"] = used;
  return d;
}

void Options::apply(const py::kwargs& kwargs) const {
  for (const auto& [key, value] : kwargs) {
    const std::string name = key.cast<std::string>();
    const auto it = setters_.find(name);
    if (it == setters_.end()) {
      std::string known;
      for (const auto& [k, unused] : setters_) known += (known.empty() ? "" : ", ") + k;
      throw py::type_error(concat(function_, "() got an unexpected keyword argument '", name, "'; it takes ", known));
    }
    try {
      it->second(value);
    } catch (const py::cast_error&) {
      throw py::type_error(concat(function_, "(): ", name, " = ", py::str(value).cast<std::string>(),
                                  " has the wrong type (", py::str(value.get_type()).cast<std::string>(), ")"));
    }
  }
}

LongCall::LongCall(py::object progress) : progress_(std::move(progress)) {
  // Said now, not at the first report (which a short call never makes).
  if (!progress_.is_none() && !PyCallable_Check(progress_.ptr()))
    throw py::type_error(concat("progress must be callable (it receives each progress event) or None, not a ",
                                py::str(py::type::handle_of(progress_).attr("__name__")).cast<std::string>()));
}

ProgressCallback LongCall::callback() {
  return [this](const ProgressEvent& e) { return on_event(e); };
}

bool LongCall::on_event(const ProgressEvent& e) {
  py::gil_scoped_acquire gil;
  if (pending_) return false;
  if (PyErr_CheckSignals() != 0) {  // Ctrl-C: a KeyboardInterrupt is set
    pending_ = std::make_shared<py::error_already_set>();
    return false;
  }
  if (progress_.is_none()) return true;
  try {
    const py::object r = progress_(std::string(e.stage), e.done, e.total, std::string(e.detail));
    return r.is_none() || r.cast<bool>();
  } catch (py::error_already_set& raised) {  // kept, and raised again once the call is back
    pending_ = std::make_shared<py::error_already_set>(std::move(raised));
    return false;
  }
}

void LongCall::rethrow_python() {
  if (pending_) {
    pending_->restore();
    throw py::error_already_set();
  }
}

Eigen::VectorXd planes_from_interleaved(const double* values, Eigen::Index pixels, int channels) {
  Eigen::VectorXd planes(pixels * channels);
  for (int k = 0; k < channels; ++k)
    for (Eigen::Index i = 0; i < pixels; ++i) planes(k * pixels + i) = values[i * channels + k];
  return planes;
}

py::array_t<double> light_images(const Eigen::VectorXd& planes, int views, int h, int w, int channels) {
  std::vector<py::ssize_t> shape{h, w};
  if (views > 1) shape.insert(shape.begin(), views);
  if (channels > 1) shape.push_back(channels);
  py::array_t<double> a(shape);
  double* out = a.mutable_data();
  const Eigen::Index pixels = Eigen::Index(views) * h * w;
  for (int k = 0; k < channels; ++k)
    for (Eigen::Index i = 0; i < pixels; ++i) out[i * channels + k] = planes(k * pixels + i);
  return a;
}

}  // namespace aptk::python
