#include "aptk/acquisition/transport_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "aptk/core/error.h"
#include "aptk/core/h5_matrix_operator.h"
#include "aptk/datasets/symmetric_scene.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Csr = Eigen::SparseMatrix<double, Eigen::RowMajor>;

std::string_view to_string(TransportFormat f) noexcept {
  switch (f) {
    case TransportFormat::Csr: return "csr";
    case TransportFormat::HMatrix: return "hmatrix";
    case TransportFormat::Dense: return "dense";
    case TransportFormat::Scene: return "scene";
  }
  return "?";
}

TransportFile TransportFile::csr(Csr T) {
  TransportFile t;
  T.makeCompressed();
  t.T = std::make_shared<const SparseOperator>(std::move(T));
  t.format = TransportFormat::Csr;
  return t;
}

TransportFile TransportFile::hmatrix(HMatrix H) {
  TransportFile t;
  t.T = std::make_shared<const HMatrix>(std::move(H));
  t.format = TransportFormat::HMatrix;
  return t;
}

const Csr* TransportFile::sparse() const {
  const auto* s = dynamic_cast<const SparseOperator*>(T.get());
  return s ? &s->matrix() : nullptr;
}

const HMatrix* TransportFile::h_matrix() const { return dynamic_cast<const HMatrix*>(T.get()); }

Eigen::VectorXd TransportFile::relight(const Eigen::VectorXd& p) const {
  APTK_CHECK(T != nullptr, "no transport");
  if (p.size() != cols())
    throw InputError(concat("relight: the pattern has ", p.size(), " pixels, the transport's projectors ", cols()));
  return T->times(p);
}

Eigen::VectorXd TransportFile::dual(const Eigen::VectorXd& c) const {
  APTK_CHECK(T != nullptr, "no transport");
  if (c.size() != rows())
    throw InputError(concat("dual image: the camera light has ", c.size(), " values, the transport's cameras ", rows()));
  if (channels == 1) return T->transpose_times(c);
  // Channel k's light alone in column k: one product gives every channel's dual image.
  const Index n = channel_rows();
  Eigen::MatrixXd light = Eigen::MatrixXd::Zero(rows(), channels), d;
  for (int k = 0; k < channels; ++k) light.col(k).segment(k * n, n) = c.segment(k * n, n);
  T->apply_transpose(light, d);
  return d.reshaped();
}

namespace {

/// Rows [first, first + count) of a dense operator of any scalar and layout, as a copy.
template <class Scalar, int Layout>
std::shared_ptr<const LinearOperator> dense_rows(const LinearOperator& op, Index first, Index count) {
  const auto* d = dynamic_cast<const DenseOperator<Scalar, Layout>*>(&op);
  if (!d) return nullptr;
  return std::make_shared<const DenseOperator<Scalar, Layout>>(
      typename DenseOperator<Scalar, Layout>::Matrix(d->matrix().middleRows(first, count)));
}

}  // namespace

TransportFile TransportFile::channel(int k) const {
  APTK_CHECK(T != nullptr, "no transport");
  if (k < 0 || k >= channels) throw InputError(concat("transport channel ", k, ": the transport has channels 0..", channels - 1));
  if (channels == 1) return *this;
  if (channel_rows() * channels != rows())
    throw InputError(concat("transport channel ", k, ": ", rows(), " rows are not ", channels, " channels of ", camera_views,
                            " views of ", camera_width, " x ", camera_height, " pixels"));
  TransportFile c = *this;
  c.channels = 1;
  const Index n = channel_rows(), first = k * n;
  if (const Csr* s = sparse()) {
    c.T = std::make_shared<const SparseOperator>(Csr(s->middleRows(first, n)));
  } else if (const HMatrix* H = h_matrix()) {
    // The channel's plane is the row-tree node covering exactly its rows.
    const ClusterTree& rows = H->row_tree();
    int node = -1;
    for (std::size_t v = 0; v < rows.nodes().size() && node < 0; ++v)
      if (rows.nodes()[v].size() == n) {
        const auto& perm = rows.perm();
        const auto [lo, hi] = std::minmax_element(perm.begin() + rows.nodes()[v].begin, perm.begin() + rows.nodes()[v].end);
        if (*lo == first && *hi == first + n - 1) node = int(v);
      }
    if (node < 0)
      throw InputError(concat("transport channel ", k, ": no node of the H-matrix's row tree holds exactly its rows [", first,
                              ", ", first + n, "); rebuild the H-matrix one channel at a time"));
    c.T = std::make_shared<const HMatrix>(H->row_slice(node));
  } else {
    for (auto slice : {dense_rows<float, Eigen::ColMajor>, dense_rows<double, Eigen::ColMajor>,
                       dense_rows<float, Eigen::RowMajor>, dense_rows<double, Eigen::RowMajor>})
      if ((c.T = slice(*T, first, n))) return c;
    throw InputError(concat("transport channel ", k, ": a ", to_string(format), " transport (", T->describe(),
                            ") is not split into channels; store it as CSR, dense or an H-matrix"));
  }
  return c;
}

namespace {
void check_view(int view, int views, const char* which) {
  if (view < 0 || view >= views) throw InputError(concat(which, " view ", view, ": the transport has views 0..", views - 1));
}
}  // namespace

Eigen::VectorXd TransportFile::relight_view(const Eigen::VectorXd& pattern, int projector_view, int camera_view) const {
  check_view(projector_view, projector_views, "projector");
  check_view(camera_view, camera_views, "camera");
  const Index np = projector_pixels(), nc = camera_pixels();
  if (pattern.size() != np)
    throw InputError(concat("relight: the pattern has ", pattern.size(), " pixels, a projector ", np, " (",
                            projector_width, " x ", projector_height, ")"));
  Eigen::VectorXd p = Eigen::VectorXd::Zero(cols());
  p.segment(projector_view * np, np) = pattern;
  const Eigen::VectorXd image = relight(p);
  Eigen::VectorXd view(nc * channels);
  for (int k = 0; k < channels; ++k) view.segment(k * nc, nc) = image.segment(k * channel_rows() + camera_view * nc, nc);
  return view;
}

Eigen::VectorXd TransportFile::dual_view(const Eigen::VectorXd& light, int camera_view, int projector_view) const {
  check_view(projector_view, projector_views, "projector");
  check_view(camera_view, camera_views, "camera");
  const Index np = projector_pixels(), nc = camera_pixels();
  if (light.size() != nc && light.size() != nc * channels)
    throw InputError(concat("dual image: the camera light has ", light.size(), " values, a camera ", nc, " (",
                            camera_width, " x ", camera_height, ")",
                            channels > 1 ? concat(", or ", nc * channels, " for one plane per channel") : ""));
  Eigen::VectorXd c = Eigen::VectorXd::Zero(rows());
  for (int k = 0; k < channels; ++k)
    c.segment(k * channel_rows() + camera_view * nc, nc) = light.size() == nc ? light : light.segment(k * nc, nc);
  const Eigen::VectorXd d = dual(c);
  Eigen::VectorXd view(np * channels);
  for (int k = 0; k < channels; ++k) view.segment(k * np, np) = d.segment(k * cols() + projector_view * np, np);
  return view;
}

void TransportFile::validate(const std::string& where) const {
  if (!T) throw InputError(concat(where, ": holds no transport"));
  if (projector_width < 1 || projector_height < 1 || camera_width < 1 || camera_height < 1 || projector_views < 1 ||
      camera_views < 1)
    throw InputError(concat(where, ": image sizes ", projector_width, " x ", projector_height, " (projector) and ",
                            camera_width, " x ", camera_height, " (camera), views ", projector_views, " and ",
                            camera_views, ": expected positive numbers"));
  if (channels != 1 && channels != 3)
    throw InputError(concat(where, ": ", channels, " camera channels, expected 1 or 3 (RGB)"));
  const Index rows = Index(camera_width) * camera_height * camera_views * channels,
              cols = Index(projector_width) * projector_height * projector_views;
  if (T->rows() != rows || T->cols() != cols)
    throw InputError(concat(where, ": the transport is ", T->rows(), " x ", T->cols(), ", the image sizes, views",
                            channels > 1 ? " and channels" : "", " make ", rows, " x ", cols));
  if (coaxial && (projector_width != camera_width || projector_height != camera_height || projector_views != camera_views))
    throw InputError(concat(where, ": coaxial, but the projector and camera views differ in size or number"));
}

namespace {

void write_sizes(h5::File& f, const TransportFile& t) {
  f.set_attribute("/transport", "format", std::string(to_string(t.format)));
  f.set_attribute("/transport", "shape", std::vector<std::int64_t>{std::int64_t(t.rows()), std::int64_t(t.cols())});
  f.set_attribute("/transport", "projector_size", std::vector<std::int64_t>{t.projector_width, t.projector_height});
  f.set_attribute("/transport", "camera_size", std::vector<std::int64_t>{t.camera_width, t.camera_height});
  f.set_attribute("/transport", "projector_views", std::int64_t(t.projector_views));
  f.set_attribute("/transport", "camera_views", std::int64_t(t.camera_views));
  f.set_attribute("/transport", "coaxial", std::int64_t(t.coaxial ? 1 : 0));
  f.set_attribute("/transport", "channels", std::int64_t(t.channels));
}

/// The CSR arrays, checked: indptr starts at 0, never decreases and ends at the entry count;
/// every index is a projector pixel and every value finite.
Csr read_csr(const h5::File& f, Index rows, Index cols) {
  for (const char* name : {"/transport/data", "/transport/indices", "/transport/indptr"})
    if (!f.is_dataset(name)) throw InputError(concat(f.where(name), ": missing (a CSR transport needs it)"));
  // Positions are integers: floats would be truncated to some other pixel without a word.
  for (const char* name : {"/transport/indices", "/transport/indptr"})
    if (const std::string type = f.info(name).type; type.rfind("int", 0) != 0 && type.rfind("uint", 0) != 0)
      throw InputError(concat(f.where(name), ": holds ", type, " values, expected integers (positions in the CSR arrays)"));
  const Tensor<double> data = f.read<double>("/transport/data");
  const Tensor<std::int64_t> indices = f.read<std::int64_t>("/transport/indices"),
                             indptr = f.read<std::int64_t>("/transport/indptr");
  if (indptr.size() != std::size_t(rows) + 1 || indices.size() != data.size())
    throw InputError(concat(f.where("/transport"), ": inconsistent CSR arrays (", data.size(), " values, ",
                            indices.size(), " indices, ", indptr.size(), " row pointers for ", rows,
                            " camera pixels); expected as many indices as values and camera pixels + 1 row pointers"));
  if (indptr[0] != 0 || std::size_t(indptr[std::size_t(rows)]) != data.size())
    throw InputError(concat(f.where("/transport/indptr"), ": runs from ", indptr[0], " to ", indptr[std::size_t(rows)],
                            ", expected 0 to the ", data.size(), " entries"));
  Csr T(rows, cols);
  T.reserve(Index(data.size()));
  for (Index r = 0; r < rows; ++r) {
    const std::int64_t k0 = indptr[std::size_t(r)], k1 = indptr[std::size_t(r) + 1];
    if (k1 < k0 || k1 > std::int64_t(data.size()))
      throw InputError(concat(f.where("/transport/indptr"), ": entry ", r + 1, " = ", k1, " after ", k0,
                              ", expected non-decreasing values up to ", data.size()));
    T.startVec(r);
    Index last = -1;
    for (std::int64_t k = k0; k < k1; ++k) {
      const Index c = Index(indices[std::size_t(k)]);
      const double v = data[std::size_t(k)];
      if (c < 0 || c >= cols)
        throw InputError(concat(f.where("/transport/indices"), ": entry ", k, " = ", c, ", expected a projector pixel in 0..",
                                cols - 1));
      if (c <= last)
        throw InputError(concat(f.where("/transport/indices"), ": camera pixel ", r, " lists projector pixel ", c,
                                " after ", last, ", expected increasing indices within a row"));
      if (!std::isfinite(v))
        throw InputError(concat(f.where("/transport/data"), ": entry ", k, " (camera pixel ", r, ", projector pixel ", c,
                                ") is ", v, ", expected finite values"));
      T.insertBack(r, c) = v;
      last = c;
    }
  }
  T.finalize();
  return T;
}

}  // namespace

void write_transport(h5::File& f, const TransportFile& t) {
  t.validate(f.path());
  switch (t.format) {
    case TransportFormat::HMatrix: {
      const HMatrix* H = t.h_matrix();
      APTK_CHECK(H != nullptr, "format hmatrix without an H-matrix");
      write_hmatrix(f, *H);
      f.create_group("/transport");
      break;
    }
    case TransportFormat::Csr: {
      const Csr* S = t.sparse();
      APTK_CHECK(S != nullptr, "format csr without a CSR matrix");
      Csr T = *S;
      T.makeCompressed();
      const std::size_t nnz = std::size_t(T.nonZeros()), rows = std::size_t(T.rows());
      Tensor<double> data({nnz}, std::vector<double>(T.valuePtr(), T.valuePtr() + nnz), {"entry"});
      Tensor<std::int64_t> indices({nnz}, {"entry"}), indptr({rows + 1}, {"camera_pixel"});
      for (std::size_t i = 0; i < nnz; ++i) indices[i] = T.innerIndexPtr()[i];
      for (std::size_t i = 0; i <= rows; ++i) indptr[i] = T.outerIndexPtr()[i];
      f.write("/transport/data", data);
      f.write("/transport/indices", indices);
      f.write("/transport/indptr", indptr);
      break;
    }
    case TransportFormat::Dense: {
      const Eigen::MatrixXd D = t.T->to_dense();
      Tensor<double> T({std::size_t(D.rows()), std::size_t(D.cols())}, {"camera_pixel", "projector_pixel"});
      T.matrix(1) = D;
      f.write("/transport/T", T);
      break;
    }
    case TransportFormat::Scene:
      throw InputError(concat(f.path(), ": a procedural scene is stored by its parameters (aptk dataset symmetric), "
                                        "not as a transport"));
  }
  write_sizes(f, t);
}

TransportFile read_transport(const h5::File& f) {
  if (!f.exists("/transport")) {
    if (f.exists("/symmetric_scene"))
      throw InputError(concat(f.path(), " is a symmetric scene (its parameters), not a stored transport: measure it "
                                        "through the simulated rig, device sim:", f.path()));
    throw InputError(concat(f.where("/transport"), ": missing; not an aptk transport (aptk dataset scene or aptk acquire)"));
  }
  const auto shape = f.integers_attribute("/transport", "shape", 0, std::int64_t(1) << 40);
  const auto psize = f.integers_attribute("/transport", "projector_size", 0, 1 << 20);
  const auto csize = f.integers_attribute("/transport", "camera_size", 0, 1 << 20);
  if (!shape || shape->size() != 2 || !psize || psize->size() != 2 || !csize || csize->size() != 2)
    throw InputError(concat(f.where("/transport"), ": needs the attributes shape, projector_size and camera_size "
                                                   "(two integers each)"));
  TransportFile t;
  t.projector_width = int((*psize)[0]);
  t.projector_height = int((*psize)[1]);
  t.camera_width = int((*csize)[0]);
  t.camera_height = int((*csize)[1]);
  t.projector_views = int(f.integer_attribute("/transport", "projector_views", 1, 64).value_or(1));
  t.camera_views = int(f.integer_attribute("/transport", "camera_views", 1, 64).value_or(1));
  t.coaxial = f.number_attribute("/transport", "coaxial").value_or(0) != 0;
  t.channels = int(f.integer_attribute("/transport", "channels", 1, 3).value_or(1));
  if (t.channels != 1 && t.channels != 3)
    throw InputError(concat(f.where("/transport"), ": attribute channels = ", t.channels, ", expected 1 or 3 (RGB)"));
  const Index rows = Index((*shape)[0]), cols = Index((*shape)[1]);
  if (rows < 1 || cols < 1 || rows != Index(t.camera_width) * t.camera_height * t.camera_views * t.channels ||
      cols != Index(t.projector_width) * t.projector_height * t.projector_views)
    throw InputError(concat(f.where("/transport"), ": shape ", rows, " x ", cols, " disagrees with the image sizes, views",
                            t.channels > 1 ? " and channels" : "", " (", t.camera_width, " x ", t.camera_height, " x ",
                            t.camera_views, t.channels > 1 ? concat(" x ", t.channels) : "", " camera values, ",
                            t.projector_width, " x ", t.projector_height, " x ", t.projector_views,
                            " projector pixels)"));
  const std::string format = f.string_attribute("/transport", "format").value_or("csr");
  if (format == "hmatrix") {
    t.format = TransportFormat::HMatrix;
    t.T = std::make_shared<const HMatrix>(read_hmatrix(f));
  } else if (format == "dense") {
    t.format = TransportFormat::Dense;
    if (!f.is_dataset("/transport/T")) throw InputError(concat(f.where("/transport/T"), ": missing (a dense transport)"));
    const Shape s = f.shape("/transport/T");
    if (s.size() != 2 || Index(s[0]) != rows || Index(s[1]) != cols)
      throw InputError(concat(f.where("/transport/T"), ": shape ", shape_to_string(s), ", expected ", rows, "x", cols));
    const Tensor<float> values = f.read<float>("/transport/T");
    if (const std::ptrdiff_t bad = values.first_non_finite(); bad >= 0)
      throw InputError(concat(f.where("/transport/T"), ": entry (", std::size_t(bad) / std::size_t(cols), ", ",
                              std::size_t(bad) % std::size_t(cols), ") is ", values[std::size_t(bad)],
                              ", expected finite values"));
    // float32 keeps half the memory of a transport rendered elsewhere; products accumulate in double.
    t.T = std::make_shared<const DenseOperator<float>>(Eigen::MatrixXf(values.matrix(1)));
  } else if (format == "csr") {
    t.format = TransportFormat::Csr;
    t.T = std::make_shared<const SparseOperator>(read_csr(f, rows, cols));
  } else {
    throw InputError(concat(f.where("/transport"), ": format '", format, "', expected csr, hmatrix or dense"));
  }
  if (t.T->rows() != rows || t.T->cols() != cols)
    throw InputError(concat(f.path(), ": the stored matrix is ", t.T->rows(), " x ", t.T->cols(), ", /transport says ",
                            rows, " x ", cols));
  return t;
}

TransportFile read_simulation_source(const std::string& path) {
  const h5::File f = h5::File::open(path);
  if (f.exists("/symmetric_scene") && !f.exists("/transport")) {
    const datasets::SymmetricSceneOptions o = datasets::read_symmetric_scene(f);
    TransportFile t;
    t.T = std::make_shared<const datasets::SymmetricScene>(o);
    t.format = TransportFormat::Scene;
    t.projector_width = t.camera_width = o.width;
    t.projector_height = t.camera_height = o.height;
    t.projector_views = t.camera_views = o.views;
    t.coaxial = true;
    return t;
  }
  return read_transport(f);
}

namespace {

/// The dataset of `source` in memory as stored, row-major, without a copy (k-means' layout).
template <class T>
std::shared_ptr<const LinearOperator> read_row_major(const DataSource& source) {
  auto t = std::make_shared<Tensor<T>>(h5::File::open(source.file).read<T>(source.dataset));
  t->require_finite(h5::File::open(source.file).where(source.dataset));
  const Eigen::Index rows = Eigen::Index(source.rows.total), cols = Eigen::Index(t->size()) / std::max<Eigen::Index>(rows, 1);
  const T* data = t->data();
  return std::make_shared<const RowMajorOperator<T>>(data, rows, cols, std::move(t));
}

}  // namespace

MatrixSource open_matrix_source(const std::string& spec, const DataMatrixOptions& options, std::size_t memory_bytes,
                                bool row_major) {
  MatrixSource m;
  const auto [file, dataset] = h5::parse_dataset_spec(spec);
  if (dataset.empty()) {
    const h5::File f = h5::File::open(file);
    if (f.exists("/transport")) {
      TransportFile t = read_transport(f);
      m.op = t.T;
      DataSource& d = m.source;
      d.file = file;
      d.dataset = "/transport";
      d.shape = {std::size_t(t.rows()), std::size_t(t.cols())};
      d.axes = {"camera_pixel", "projector_pixel"};
      d.row_axes = 1;
      if (t.camera_views == 1 && t.channels == 1) d.grid = std::make_pair(t.camera_height, t.camera_width);
      d.rows = {0, std::size_t(t.rows()), std::size_t(t.rows())};
      return m;
    }
  }
  m.source = describe_dataset(spec, options);
  const bool float32 = stored_type(m.source) == "float32";
  const std::size_t bytes = shape_product(m.source.shape) * (float32 ? sizeof(float) : sizeof(double));
  if (memory_bytes > 0 && bytes > memory_bytes) {
    H5MatrixOptions ho;
    ho.row_axes = m.source.row_axes;
    ho.block_bytes = std::max<std::size_t>(memory_bytes / 4, shape_product(m.source.shape, 1) * sizeof(double));
    m.op = std::make_shared<const H5MatrixOperator>(m.source.file, m.source.dataset, ho);
    m.streamed = true;
    return m;
  }
  // In memory at the stored precision: float32 data stay float32 (products sum in double).
  if (row_major) {
    m.op = float32 ? read_row_major<float>(m.source) : read_row_major<double>(m.source);
  } else if (float32) {
    DataMatrixF d = load_data_matrix_f(spec, options);
    m.source = d;
    m.op = std::make_shared<const DenseOperator<float>>(std::move(d.X));
  } else {
    DataMatrix d = load_data_matrix(spec, options);
    m.source = d;
    m.op = std::make_shared<const DenseOperator<double>>(std::move(d.X));
  }
  return m;
}

}  // namespace aptk::acquisition
