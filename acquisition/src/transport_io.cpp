#include "aptk/acquisition/transport_io.h"

#include <cstdint>
#include <vector>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;

Eigen::VectorXd TransportFile::relight(const Eigen::VectorXd& p) const {
  if (p.size() != cols())
    throw InputError(concat("relight: the pattern has ", p.size(), " pixels, the transport's projectors ", cols()));
  return H ? H->apply(p) : Eigen::VectorXd(T * p);
}

Eigen::VectorXd TransportFile::dual(const Eigen::VectorXd& c) const {
  if (c.size() != rows())
    throw InputError(concat("dual image: the camera light has ", c.size(), " pixels, the transport's cameras ", rows()));
  return H ? H->apply_transpose(c) : Eigen::VectorXd(T.transpose() * c);
}

namespace {

void write_sizes(h5::File& f, const TransportFile& t, Index rows, Index cols) {
  f.set_attribute("/transport", "shape", std::vector<std::int64_t>{std::int64_t(rows), std::int64_t(cols)});
  f.set_attribute("/transport", "projector_size", std::vector<std::int64_t>{t.projector_width, t.projector_height});
  f.set_attribute("/transport", "camera_size", std::vector<std::int64_t>{t.camera_width, t.camera_height});
  f.set_attribute("/transport", "projector_views", std::int64_t(t.projector_views));
  f.set_attribute("/transport", "camera_views", std::int64_t(t.camera_views));
}

}  // namespace

void write_transport(h5::File& f, const TransportFile& t) {
  if (t.H) {
    write_hmatrix(f, *t.H);
    f.create_group("/transport");
    f.set_attribute("/transport", "format", "hmatrix");
    write_sizes(f, t, t.H->rows(), t.H->cols());
    return;
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> T = t.T;
  T.makeCompressed();
  const std::size_t nnz = std::size_t(T.nonZeros()), rows = std::size_t(T.rows());
  Tensor<double> data({nnz}, std::vector<double>(T.valuePtr(), T.valuePtr() + nnz), {"entry"});
  Tensor<std::int64_t> indices({nnz}, {"entry"}), indptr({rows + 1}, {"camera_pixel"});
  for (std::size_t i = 0; i < nnz; ++i) indices[i] = T.innerIndexPtr()[i];
  for (std::size_t i = 0; i <= rows; ++i) indptr[i] = T.outerIndexPtr()[i];
  f.write("/transport/data", data);
  f.write("/transport/indices", indices);
  f.write("/transport/indptr", indptr);
  f.set_attribute("/transport", "format", "csr");
  write_sizes(f, t, T.rows(), T.cols());
}

TransportFile read_transport(const h5::File& f) {
  if (!f.exists("/transport")) {
    if (f.exists("/symmetric_scene"))
      throw InputError(concat(f.path(), " is a symmetric scene, not a measured transport: acquire it with "
                                        "`aptk acquire symmetric --device sim:", f.path(), "`"));
    throw InputError(concat(f.where("/transport"), ": missing; not an aptk transport (aptk dataset scene or aptk acquire)"));
  }
  const auto shape = f.numbers_attribute("/transport", "shape");
  const auto psize = f.numbers_attribute("/transport", "projector_size");
  const auto csize = f.numbers_attribute("/transport", "camera_size");
  if (!shape || shape->size() != 2 || !psize || psize->size() != 2 || !csize || csize->size() != 2)
    throw InputError(concat(f.where("/transport"), ": needs the attributes shape, projector_size and camera_size"));
  TransportFile t;
  t.projector_width = int((*psize)[0]);
  t.projector_height = int((*psize)[1]);
  t.camera_width = int((*csize)[0]);
  t.camera_height = int((*csize)[1]);
  t.projector_views = int(f.number_attribute("/transport", "projector_views").value_or(1));
  t.camera_views = int(f.number_attribute("/transport", "camera_views").value_or(1));
  const Index rows = Index((*shape)[0]), cols = Index((*shape)[1]);
  if (t.projector_views < 1 || t.camera_views < 1 ||
      rows != Index(t.camera_width) * t.camera_height * t.camera_views ||
      cols != Index(t.projector_width) * t.projector_height * t.projector_views)
    throw InputError(concat(f.where("/transport"), ": shape ", rows, " x ", cols, " disagrees with the image sizes and views"));
  if (f.string_attribute("/transport", "format").value_or("csr") == "hmatrix") {
    auto H = std::make_shared<HMatrix>(read_hmatrix(f));
    if (H->rows() != rows || H->cols() != cols)
      throw InputError(concat(f.path(), ": the H-matrix is ", H->rows(), " x ", H->cols(), ", /transport says ", rows, " x ", cols));
    t.H = std::move(H);
    return t;
  }
  if (!f.exists("/transport/data")) throw InputError(concat(f.where("/transport/data"), ": missing (a CSR transport)"));
  const Tensor<double> data = f.read<double>("/transport/data"), indices = f.read<double>("/transport/indices"),
                       indptr = f.read<double>("/transport/indptr");
  if (indptr.size() != std::size_t(rows) + 1 || indices.size() != data.size() ||
      std::size_t(indptr[std::size_t(rows)]) != data.size())
    throw InputError(concat(f.where("/transport"), ": inconsistent CSR arrays (", data.size(), " values, ",
                            indices.size(), " indices, ", indptr.size(), " row pointers)"));
  std::vector<Eigen::Triplet<double>> e;
  e.reserve(data.size());
  for (Index r = 0; r < rows; ++r)
    for (std::size_t k = std::size_t(indptr[std::size_t(r)]); k < std::size_t(indptr[std::size_t(r) + 1]); ++k) {
      const Index c = Index(indices[k]);
      if (c < 0 || c >= cols) throw InputError(concat(f.where("/transport/indices"), ": entry ", k, " = ", c, " is out of range"));
      e.emplace_back(r, c, data[k]);
    }
  t.T.resize(rows, cols);
  t.T.setFromTriplets(e.begin(), e.end());
  return t;
}

}  // namespace aptk::acquisition
