// Transports and H-matrices: relighting, dual images, the SVD of any operator, and
// H-matrix compression of a matrix.
#include "aptk/acquisition/transport.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/algorithms/svd.h"
#include "aptk/core/error.h"
#include "common.h"

namespace aptk::python {

using acquisition::TransportFile;
using detail::concat;

namespace {

/// A light vector (every view, flat) from an image of one view or of all of them.
Eigen::VectorXd plane(const py::array& a, Eigen::Index pixels, const char* what) {
  const auto c = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  if (Eigen::Index(c.size()) != pixels)
    throw InputError(concat(what, ": ", c.size(), " values, the transport needs ", pixels));
  return Eigen::Map<const Eigen::VectorXd>(c.data(), pixels);
}

/// A flat vector of `views` images of h x w as a views x h x w array (h x w for one view).
py::array_t<double> images(const Eigen::VectorXd& v, int views, int h, int w) {
  std::vector<py::ssize_t> shape = views == 1 ? std::vector<py::ssize_t>{h, w} : std::vector<py::ssize_t>{views, h, w};
  return py::array_t<double>(shape, v.data());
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
      .def("relight", [](const TransportFile& t, const py::array& pattern) {
             const Eigen::VectorXd p = plane(pattern, t.cols(), "relight: the pattern");
             Eigen::VectorXd y;
             {
               py::gil_scoped_release release;
               y = t.relight(p);
             }
             return images(y, t.camera_views, t.camera_height, t.camera_width);
           }, py::arg("pattern"), "T p: the camera images under a projector pattern (h x w, or views x h x w).")
      .def("dual", [](const TransportFile& t, py::object light) {
             const Eigen::VectorXd c = light.is_none() ? Eigen::VectorXd(Eigen::VectorXd::Ones(t.rows()))
                                                       : plane(py::array::ensure(light), t.rows(), "dual: the light");
             Eigen::VectorXd d;
             {
               py::gil_scoped_release release;
               d = t.dual(c);
             }
             return images(d, t.projector_views, t.projector_height, t.projector_width);
           }, py::arg("light") = py::none(), "T^T c: the dual image (uniform camera light by default).")
      .def("to_dense", [](const TransportFile& t) { return t.T->to_dense(); })
      .def("svd", [](const TransportFile& t, py::object progress, const py::kwargs& kw) {
             SvdOptions o = svd_keywords(kw, false);
             return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
               o.progress = cb;
               return truncated_svd(*t.T, o);
             });
           }, py::kw_only(), py::arg("progress") = py::none(), "The truncated SVD of the transport (options as aptk.svd).")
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
      .def_property_readonly("summary", [](const HMatrix& H) { return summary_dict(H.summary()); });
}

}  // namespace aptk::python
