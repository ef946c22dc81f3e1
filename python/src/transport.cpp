// Transports and H-matrices: relighting, dual images, the SVD of any operator, and
// H-matrix compression of a matrix.
#include "aptk/acquisition/compensation.h"
#include "aptk/acquisition/interreflections.h"
#include "aptk/acquisition/transport.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/algorithms/svd.h"
#include "aptk/core/error.h"
#include "common.h"

#include <tuple>

namespace aptk::python {

using acquisition::TransportFile;
using detail::concat;

namespace {

/// A light vector (every view, flat) from an image of one view or of all of them.
Eigen::VectorXd plane(const py::array& a, Eigen::Index pixels, const char* what) {
  const auto c = numeric_array<double>(a, what);
  if (Eigen::Index(c.size()) != pixels)
    throw InputError(concat(what, ": ", c.size(), " values, the transport needs ", pixels));
  return Eigen::Map<const Eigen::VectorXd>(c.data(), pixels);
}

/// A flat vector of `views` images of h x w as a views x h x w array (h x w for one view).
py::array_t<double> images(const Eigen::VectorXd& v, int views, int h, int w) { return light_images(v, views, h, w); }

/// Camera-side values of `pixels` per channel: gray (every channel alike) or, for colour,
/// h x w x channels (interleaved, as numpy holds images).
Eigen::VectorXd camera_values(const py::array& a, Eigen::Index pixels, int channels, const char* what) {
  if (channels == 1) return plane(a, pixels, what);
  const auto c = numeric_array<double>(a, what);
  if (Eigen::Index(c.size()) == pixels) return Eigen::Map<const Eigen::VectorXd>(c.data(), pixels).replicate(channels, 1);
  if (Eigen::Index(c.size()) != pixels * channels)
    throw InputError(concat(what, ": ", c.size(), " values, the transport needs ", pixels, " (gray) or ", pixels * channels,
                            " (x ", channels, " channels)"));
  return planes_from_interleaved(c.data(), pixels, channels);
}

SvdOptions svd_keywords(const py::kwargs& kw, bool center) {
  SvdOptions o;
  o.center = center;
  Options("svd")
      .field("rank", o.rank)
      .custom("svd_method", [&](py::handle v) { o.method = parse_svd_method(v.cast<std::string>()); })
      .field("oversampling", o.oversampling).field("power_iterations", o.power_iterations)
      .field("lanczos_max_iterations", o.lanczos_max_iterations).field("seed", o.seed).field("threads", o.threads)
      .apply(kw);
  return o;
}

}  // namespace

void bind_transport(py::module_& m) {
  py::class_<TransportFile>(m, "Transport",
                            "A projector-to-camera transport T (camera pixels x projector pixels, every view):\n"
                            "CSR, dense, an H-matrix or a procedural scene, with the rig's geometry.")
      .def_static("from_hmatrix", [](const HMatrix& H, std::pair<int, int> projector_size, std::pair<int, int> camera_size) {
             TransportFile t = TransportFile::hmatrix(H);
             std::tie(t.projector_width, t.projector_height) = projector_size;
             std::tie(t.camera_width, t.camera_height) = camera_size;
             t.validate("Transport.from_hmatrix");
             return t;
           }, py::arg("H"), py::arg("projector_size"), py::arg("camera_size"),
           "A transport held as an H-matrix (camera pixels x projector pixels), one view each; sizes (width, height).")
      .def_static("load", [](const std::string& path) { return acquisition::read_simulation_source(path); },
                  py::arg("path"), "A stored transport, or the procedural scene of aptk dataset symmetric.")
      .def_property_readonly("format", [](const TransportFile& t) { return std::string(acquisition::to_string(t.format)); })
      .def_property_readonly("shape", [](const TransportFile& t) { return py::make_tuple(t.rows(), t.cols()); })
      .def_property_readonly("projector_size", [](const TransportFile& t) {
        return py::make_tuple(t.projector_width, t.projector_height);
      })
      .def_property_readonly("camera_size", [](const TransportFile& t) { return py::make_tuple(t.camera_width, t.camera_height); })
      .def_readonly("projector_views", &TransportFile::projector_views)
      .def_readonly("camera_views", &TransportFile::camera_views)
      .def_readonly("coaxial", &TransportFile::coaxial)
      .def_readonly("channels", &TransportFile::channels)
      .def("relight", [](const TransportFile& t, const py::array& pattern) {
             const Eigen::VectorXd p = plane(pattern, t.cols(), "relight: the pattern");
             Eigen::VectorXd y;
             {
               py::gil_scoped_release release;
               y = t.relight(p);
             }
             return light_images(y, t.camera_views, t.camera_height, t.camera_width, t.channels);
           }, py::arg("pattern"),
           "T p: the camera images under a projector pattern (h x w, or views x h x w; x 3 for an RGB transport).")
      .def("dual", [](const TransportFile& t, py::object light) {
             const Eigen::VectorXd c = light.is_none() ? Eigen::VectorXd(Eigen::VectorXd::Ones(t.rows()))
                                                       : camera_values(py::array::ensure(light), t.channel_rows(), t.channels,
                                                                       "dual: the light");
             Eigen::VectorXd d;
             {
               py::gil_scoped_release release;
               d = t.dual(c);
             }
             return light_images(d, t.projector_views, t.projector_height, t.projector_width, t.channels);
           }, py::arg("light") = py::none(),
           "T^T c: the dual image (uniform white camera light by default); an RGB transport's light is gray or\n"
           "h x w x 3, and its dual image h x w x 3.")
      .def("to_dense", [](const TransportFile& t) { return t.T->to_dense(); })
      .def("svd", [](const TransportFile& t, py::object progress, const py::kwargs& kw) {
             SvdOptions o = svd_keywords(kw, false);
             return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
               o.progress = cb;
               return truncated_svd(*t.T, o);
             });
           }, py::kw_only(), py::arg("progress") = py::none(), "The truncated SVD of the transport (options as aptk.svd).")
      .def("compensate", [](const TransportFile& t, const py::array& target, py::object progress, const py::kwargs& kw) {
             acquisition::CompensationOptions o;
             Options("Transport.compensate")
                 .field("projector_view", o.projector_view).field("camera_view", o.camera_view)
                 .field("black", o.black).field("white", o.white).field("regularization", o.regularization)
                 .field("max_iterations", o.max_iterations).field("tolerance", o.tolerance).field("threads", o.threads)
                 .apply(kw);
             const Eigen::VectorXd c = camera_values(target, t.camera_pixels(), t.channels, "compensate: the target");
             const acquisition::Compensation r = LongCall(std::move(progress)).run([&](ProgressCallback cb) {
               o.progress = cb;
               return acquisition::compensate(t, c, o);
             });
             if (!r.summary.usable() && r.summary.status != Status::Cancelled)
               throw NumericalError(r.summary.method + ": " + r.summary.message);
             py::dict d;
             d["pattern"] = images(r.pattern, 1, t.projector_height, t.projector_width);
             d["predicted"] = light_images(r.predicted, 1, t.camera_height, t.camera_width, t.channels);
             d["relative_error"] = r.relative_error;
             d["reachable_relative_error"] = r.reachable_relative_error;
             d["uniform_relative_error"] = r.uniform_relative_error;
             d["uniform_level"] = r.uniform_level;
             d["unreachable_pixels"] = r.unreachable_pixels;
             d["at_black"] = r.at_black;
             d["at_white"] = r.at_white;
             d["summary"] = summary_dict(r.summary);
             return d;
           }, py::arg("target"), py::kw_only(), py::arg("progress") = py::none(),
           "The projector pattern (h x w) that makes one camera see `target` (its h x w pixels, or h x w x 3 for\n"
           "an RGB transport) through T,\n"
           "as aptk compensate computes it. Options: projector_view, camera_view (0), black (0), white (1),\n"
           "regularization (0), max_iterations (500), tolerance (1e-6), threads. Returns a dict: pattern,\n"
           "predicted, relative_error, reachable_relative_error, uniform_relative_error, unreachable_pixels, ...")
      .def("separate_interreflections", [](const TransportFile& t, py::object image, py::object progress, const py::kwargs& kw) {
             acquisition::InterreflectionOptions o;
             Options("Transport.separate_interreflections")
                 .field("lu_eps", o.lu_eps).field("batch", o.batch).field("threads", o.threads).apply(kw);
             const Eigen::VectorXd L = image.is_none() ? Eigen::VectorXd(t.relight(Eigen::VectorXd::Ones(t.cols())))
                                                       : camera_values(py::array::ensure(image), t.channel_rows(), t.channels,
                                                                       "separate_interreflections: the image");
             const acquisition::InterreflectionSplit r = LongCall(std::move(progress)).run([&](ProgressCallback cb) {
               o.progress = cb;
               return acquisition::cancel_interreflections(t, L, o);
             });
             // A split stopped part way has no images to give.
             if (r.summary.status == Status::Cancelled) throw Cancelled("separate_interreflections: cancelled");
             if (!r.summary.usable()) throw NumericalError(r.summary.method + ": " + r.summary.message);
             py::dict d;
             d["image"] = light_images(L, t.camera_views, t.camera_height, t.camera_width, t.channels);
             d["direct"] = light_images(r.direct, t.camera_views, t.camera_height, t.camera_width, t.channels);
             d["indirect"] = light_images(r.indirect, t.camera_views, t.camera_height, t.camera_width, t.channels);
             d["direct_transport"] = light_images(r.direct_transport, t.camera_views, t.camera_height, t.camera_width, t.channels);
             d["indirect_fraction"] = r.indirect_fraction;
             d["negative_direct"] = r.negative_direct;
             d["summary"] = summary_dict(r.summary);
             return d;
           }, py::arg("image") = py::none(), py::kw_only(), py::arg("progress") = py::none(),
           "The direct and interreflected parts of a camera image (default: the flood-lit one) by inverse\n"
           "light transport (Seitz et al. 2005), as aptk separate interreflections: a square transport, an\n"
           "H-matrix or at most 8192 pixels; an RGB one is split per channel (images h x w x 3).\n"
           "Options: lu_eps (1e-8), batch (64), threads.")
      .def("__repr__", [](const TransportFile& t) { return "<aptk.Transport " + t.T->describe() + ">"; });

  py::class_<HMatrix>(m, "HMatrix", "A hierarchical matrix (aptk/algorithms/hmatrix/hmatrix.h).")
      .def_static("from_dense", [](const py::array& A, const py::array& row_points, const py::array& col_points,
                                   int leaf_size, py::object progress, const py::kwargs& kw) {
             HMatrixOptions o;
             Options("HMatrix.from_dense")
                 .field("eps", o.eps).field("eta", o.eta).field("max_rank", o.max_rank).field("coarsen", o.coarsen)
                 .field("seed", o.seed).field("threads", o.threads)
                 .custom("admissibility", [&](py::handle v) { o.admissibility = parse_admissibility(v.cast<std::string>()); })
                 .custom("method", [&](py::handle v) { o.method = parse_low_rank_method(v.cast<std::string>()); })
                 .apply(kw);
             const Eigen::MatrixXd D = to_matrix(A, "A"), rp = to_matrix(row_points, "row_points").transpose(),
                                   cp = to_matrix(col_points, "col_points").transpose();
             return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
               o.progress = cb;
               return HMatrix::from_dense(D, cluster_points(rp, leaf_size), cluster_points(cp, leaf_size), o);
             });
           }, py::arg("A"), py::arg("row_points"), py::arg("col_points"), py::kw_only(), py::arg("leaf_size") = 32,
           py::arg("progress") = py::none(),
           "Compresses a dense matrix over points (n x d per side). Options: eps (1e-4), eta (2), admissibility,\n"
           "method (aca+), max_rank, coarsen, seed, threads.")
      .def_property_readonly("shape", [](const HMatrix& H) { return py::make_tuple(H.rows(), H.cols()); })
      .def("apply", [](const HMatrix& H, const py::array& X) {
             const Eigen::MatrixXd x = to_matrix(X, "X");
             py::gil_scoped_release release;
             return H.times(x);
           }, py::arg("X"))
      .def("apply_transpose", [](const HMatrix& H, const py::array& X) {
             const Eigen::MatrixXd x = to_matrix(X, "X");
             py::gil_scoped_release release;
             return H.transpose_times(x);
           }, py::arg("X"))
      .def("to_dense", &HMatrix::to_dense)
      .def("storage", &HMatrix::storage)
      .def("stats", [](const HMatrix& H) {
        const HMatrixStats s = H.stats();
        py::dict d;
        d["storage"] = s.storage;
        d["compression"] = s.compression;
        d["low_rank_blocks"] = s.low_rank_blocks;
        d["dense_blocks"] = s.dense_blocks;
        d["max_rank"] = s.max_rank;
        d["mean_rank"] = s.mean_rank;
        return d;
      })
      .def("solve", [](const HMatrix& H, const py::array& B, py::object progress, const py::kwargs& kw) {
             HSolveOptions o;
             Options("HMatrix.solve")
                 .custom("method", [&](py::handle v) { o.method = parse_hsolve_method(v.cast<std::string>()); })
                 .field("shift", o.shift).field("lu_eps", o.lu_eps).field("precondition_eps", o.precondition_eps)
                 .field("tolerance", o.gmres.tolerance).field("max_iterations", o.gmres.max_iterations)
                 .field("restart", o.gmres.restart).field("threads", o.threads)
                 .apply(kw);
             const Eigen::MatrixXd b = to_matrix(B, "B");
             const HSolveResult r = LongCall(std::move(progress)).run([&](ProgressCallback cb) {
               o.progress = cb;
               return hmatrix_solve(H, b, o);
             });
             if (!r.summary.usable() && r.summary.status != Status::Cancelled)
               throw NumericalError(r.summary.method + ": " + r.summary.message);
             py::dict d;
             d["x"] = r.X;
             d["relative_residual"] = r.relative_residual;
             d["iterations"] = r.iterations;
             d["log_abs_determinant"] = r.log_abs_determinant ? py::object(py::float_(*r.log_abs_determinant)) : py::none();
             d["determinant_sign"] = r.determinant_sign;
             d["summary"] = summary_dict(r.summary);
             return d;
           }, py::arg("B"), py::kw_only(), py::arg("progress") = py::none(),
           "X = (H + shift I)^-1 B, as aptk hmatrix solve: method gmres (preconditioned by an H-LU at\n"
           "precondition_eps, 1e-4), lu or cholesky (direct, at lu_eps, 1e-8); shift (0), tolerance (1e-8),\n"
           "max_iterations (1000), restart (50), threads. Returns a dict: x, relative_residual, iterations,\n"
           "log_abs_determinant, determinant_sign, summary.")
      .def("multiply", [](const HMatrix& A, const HMatrix& B, const py::kwargs& kw) {
             HArithmeticOptions o;
             Options("HMatrix.multiply").field("eps", o.eps).field("threads", o.threads).apply(kw);
             py::gil_scoped_release release;
             return multiply(A, B, o);
           }, py::arg("B"),
           "A B in H-arithmetic on A's blocks, every block sum truncated to eps, as aptk hmatrix multiply.\n"
           "Options: eps (1e-6), threads.")
      .def("add", [](const HMatrix& A, const HMatrix& B, double alpha, double beta, const py::kwargs& kw) {
             HArithmeticOptions o;
             Options("HMatrix.add").field("eps", o.eps).field("threads", o.threads).apply(kw);
             py::gil_scoped_release release;
             return add(alpha, A, beta, B, o);
           }, py::arg("B"), py::kw_only(), py::arg("alpha") = 1.0, py::arg("beta") = 1.0,
           "alpha A + beta B in H-arithmetic on A's blocks, as aptk hmatrix add. Options: eps (1e-6), threads.")
      .def_property_readonly("summary", [](const HMatrix& H) { return summary_dict(H.summary()); });

  py::class_<H2Matrix>(m, "H2Matrix", "An H²-matrix: an H-matrix's blocks on nested cluster bases (aptk/algorithms/hmatrix/h2matrix.h).")
      .def_static("from_hmatrix", [](const HMatrix& H, const py::kwargs& kw) {
             H2Options o;
             Options("H2Matrix.from_hmatrix").field("eps", o.eps).field("threads", o.threads).apply(kw);
             py::gil_scoped_release release;
             return H2Matrix::from_hmatrix(H, o);
           }, py::arg("H"),
           "Converts an H-matrix (best one built with coarsen=False) to an H²-matrix within eps ||H||_F of it\n"
           "(Frobenius norm). Options: eps (1e-4), threads.")
      .def_property_readonly("shape", [](const H2Matrix& A) { return py::make_tuple(A.rows(), A.cols()); })
      .def("apply", [](const H2Matrix& A, const py::array& X) {
             const Eigen::MatrixXd x = to_matrix(X, "X");
             py::gil_scoped_release release;
             return A.times(x);
           }, py::arg("X"))
      .def("apply_transpose", [](const H2Matrix& A, const py::array& X) {
             const Eigen::MatrixXd x = to_matrix(X, "X");
             py::gil_scoped_release release;
             return A.transpose_times(x);
           }, py::arg("X"))
      .def("to_dense", &H2Matrix::to_dense)
      .def("storage", &H2Matrix::storage)
      .def("relative_difference", [](const H2Matrix& A, const HMatrix& H, int probes) { return A.relative_difference(H, probes); },
           py::arg("H"), py::arg("probes") = 8, "||A - H||_F / ||H||_F estimated from Gaussian probes.")
      .def("stats", [](const H2Matrix& A) {
        const H2Stats s = A.stats();
        py::dict d;
        d["storage"] = s.storage;
        d["basis_storage"] = s.basis_storage;
        d["coupling_storage"] = s.coupling_storage;
        d["near_storage"] = s.near_storage;
        d["coupling_blocks"] = s.coupling_blocks;
        d["dense_blocks"] = s.dense_blocks;
        d["max_rank"] = s.max_rank;
        d["mean_leaf_rank"] = s.mean_leaf_rank;
        return d;
      })
      .def_property_readonly("summary", [](const H2Matrix& A) { return summary_dict(A.summary()); });
}

}  // namespace aptk::python
