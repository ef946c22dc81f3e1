#include "aptk/core/data_matrix.h"

#include <algorithm>
#include <filesystem>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;

std::string default_dataset(const h5::File& f) {
  for (const char* name : {"/svbrdf", "/X", "/A", "/data", "/T"})
    if (f.is_dataset(name)) return name;
  std::vector<std::string> datasets;
  for (const auto& o : f.list())
    if (!o.is_group) datasets.push_back(o.path);
  if (datasets.size() == 1) return datasets.front();
  if (datasets.empty()) throw InputError(concat("file '", f.path(), "' holds no datasets"));
  std::string names;
  for (std::size_t i = 0; i < datasets.size() && i < 8; ++i) names += (i ? ", " : "") + datasets[i];
  throw InputError(concat("file '", f.path(), "' holds several datasets (", names, datasets.size() > 8 ? ", ..." : "",
                          "); name one as FILE.h5:/dataset"));
}

namespace {

/// Shape, axes, row axes and grid of a dataset; throws for what cannot be unfolded.
DataSource source_of(const h5::File& f, const std::string& dataset, const DataMatrixOptions& o) {
  DataSource d;
  d.file = f.path();
  d.dataset = dataset;
  d.shape = f.shape(dataset);
  const std::string where = f.where(dataset);
  if (d.shape.empty()) throw InputError(concat(where, ": is a scalar, expected a matrix or tensor"));
  if (shape_product(d.shape) == 0) throw InputError(concat(where, ": is empty (shape ", shape_to_string(d.shape), ")"));
  if (auto a = f.string_attribute(dataset, "axes")) d.axes = split_axes(*a);
  if (!d.axes.empty() && d.axes.size() != d.shape.size())
    throw InputError(concat(where, ": its axes attribute names ", d.axes.size(), " axes (", join_axes(d.axes),
                            ") for ", d.shape.size(), " dimensions"));
  const std::size_t order = d.shape.size();
  const bool image_rows = d.axes.size() >= 2 && d.axes[0] == "y" && d.axes[1] == "x";
  std::size_t row_axes = o.row_axes;
  if (row_axes == 0) {
    if (order > 2 && d.axes.empty())
      throw InputError(concat(where, ": ", order, "-D (", shape_to_string(d.shape),
                              ") with no 'axes' attribute, so which axes index the rows is unknown; set "
                              "DataMatrixOptions::row_axes (the leading axes that form the rows, e.g. 2 for "
                              "y,x,light,...) or name the axes with an attribute axes = \"y,x,...\""));
    row_axes = (image_rows && order > 2) ? 2 : 1;
  }
  if (order == 1 && row_axes == 1) {
    d.row_axes = 1;  // a vector: one column
  } else if (row_axes >= order) {
    throw InputError(concat("DataMatrixOptions::row_axes = ", row_axes, ": must be in 1..", order - 1, " for ", where,
                            " of shape ", shape_to_string(d.shape), " (the remaining axes form the columns)"));
  }
  d.row_axes = row_axes;
  if (image_rows && row_axes == 2) d.grid = std::make_pair(int(d.shape[0]), int(d.shape[1]));
  const std::size_t rows = shape_product(d.shape, 0, row_axes);
  d.rows = {0, rows, rows};
  return d;
}

std::string resolve(const std::string& spec, std::string& file) {
  auto [f, dataset] = h5::parse_dataset_spec(spec);
  file = f;
  if (dataset.empty()) dataset = default_dataset(h5::File::open(file));
  return dataset;
}

}  // namespace

void DataSource::write_attributes(h5::File& f, std::string_view object) const {
  f.set_attribute(object, "input", spec());
  f.set_attribute(object, "input_shape", std::vector<std::int64_t>(shape.begin(), shape.end()));
  if (!axes.empty()) f.set_attribute(object, "input_axes", join_axes(axes));
  f.set_attribute(object, "row_axes", std::int64_t(row_axes));
  if (grid) f.set_attribute(object, "grid", std::vector<std::int64_t>{grid->first, grid->second});
}

DataSource DataSource::read_attributes(const h5::File& f, std::string_view object) {
  DataSource d;
  if (auto in = f.string_attribute(object, "input")) std::tie(d.file, d.dataset) = h5::parse_dataset_spec(*in);
  if (auto s = f.numbers_attribute(object, "input_shape"))
    for (double v : *s) d.shape.push_back(std::size_t(v));
  if (auto a = f.string_attribute(object, "input_axes")) d.axes = split_axes(*a);
  d.row_axes = std::size_t(f.integer_attribute(object, "row_axes", 0, 64).value_or(1));
  if (auto g = f.numbers_attribute(object, "grid"); g && g->size() == 2) d.grid = std::make_pair(int((*g)[0]), int((*g)[1]));
  const std::size_t rows = d.shape.empty() ? 0 : shape_product(d.shape, 0, std::min(d.row_axes, d.shape.size()));
  d.rows = {0, rows, rows};
  return d;
}

DataSource describe_dataset(const std::string& spec, const DataMatrixOptions& options) {
  std::string file;
  const std::string dataset = resolve(spec, file);
  return source_of(h5::File::open(file), dataset, options);
}

DataMatrix load_data_matrix(const std::string& spec, const DataMatrixOptions& options) {
  return load_data_matrix(spec, options, serial_communicator());
}

namespace {

/// Indices [first, first + count) of axis 0 of a dataset, unfolded as `d` says, read at T in
/// blocks of about 16 MiB straight into the column-major result: the peak is the result plus
/// one block, not a whole row-major copy. InputError names the first non-finite entry.
template <class T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> read_unfolded(const h5::File& f, const std::string& dataset,
                                                               const DataSource& d, std::size_t first, std::size_t count) {
  constexpr std::size_t kBlockBytes = std::size_t(16) << 20;
  const std::size_t inner = shape_product(d.shape, 1, d.row_axes);  // matrix rows per index of axis 0
  const std::size_t cols = d.shape.size() == 1 ? 1 : shape_product(d.shape, d.row_axes);
  f.require_readable(dataset, sizeof(T), count * inner * cols);  // before allocating what the header claims
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> X(Eigen::Index(count * inner), Eigen::Index(cols));
  const std::size_t per_block = std::max<std::size_t>(1, kBlockBytes / (inner * cols * sizeof(T)));
  using RowMajor = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Tensor<T> t;  // one buffer for every block
  for (std::size_t b = 0; b < count; b += per_block) {
    const std::size_t n = std::min(per_block, count - b);
    f.read_rows_into<T>(dataset, first + b, n, t);
    t.require_finite(f.where(dataset), first + b);
    X.middleRows(Eigen::Index(b * inner), Eigen::Index(n * inner)) =
        Eigen::Map<const RowMajor>(t.data(), Eigen::Index(n * inner), Eigen::Index(cols));
  }
  return X;
}

template <class Result>
Result load_unfolded(const std::string& spec, const DataMatrixOptions& options, const Communicator& comm) {
  using T = typename decltype(Result::X)::Scalar;
  Result d;
  collectively(comm, [&] {
    std::string file;
    const std::string dataset = resolve(spec, file);
    const h5::File f = h5::File::open(file);
    static_cast<DataSource&>(d) = source_of(f, dataset, options);
    // Distributed, each process reads its block of the first axis.
    const RowBlock block = row_block(d.shape[0], comm.rank(), comm.size());
    d.X = read_unfolded<T>(f, dataset, d, block.first, block.count);
    const std::size_t inner = shape_product(d.shape, 1, d.row_axes);
    d.rows = {block.first * inner, std::size_t(d.X.rows()), d.shape[0] * inner};
  });
  return d;
}

}  // namespace

DataMatrix load_data_matrix(const std::string& spec, const DataMatrixOptions& options, const Communicator& comm) {
  return load_unfolded<DataMatrix>(spec, options, comm);
}

DataMatrixF load_data_matrix_f(const std::string& spec, const DataMatrixOptions& options) {
  return load_unfolded<DataMatrixF>(spec, options, serial_communicator());
}

std::string stored_type(const DataSource& source) { return h5::File::open(source.file).info(source.dataset).type; }

Eigen::MatrixXd read_matrix_spec(const std::string& spec, std::string_view what, const std::string& fallback) {
  auto [file, dataset] = h5::parse_dataset_spec(spec);
  if (dataset.empty()) dataset = fallback;
  if (dataset.empty()) throw InputError(concat(what, " '", spec, "': name the dataset as FILE.h5:/dataset"));
  return h5::File::open(file).read_matrix(dataset);
}

Eigen::MatrixXd read_matrix_rows_spec(const std::string& spec, std::string_view what, const RowLayout& rows) {
  auto [file, dataset] = h5::parse_dataset_spec(spec);
  if (dataset.empty()) throw InputError(concat(what, " '", spec, "': name the dataset as FILE.h5:/dataset"));
  const h5::File f = h5::File::open(file);
  const Shape shape = f.shape(dataset);
  if (shape.size() != 2 || shape[0] != rows.total)
    throw InputError(concat(what, " '", spec, "' has shape ", shape_to_string(shape), ", expected ", rows.total,
                            " rows x columns"));
  return f.read_rows<double>(dataset, rows.first, rows.count).matrix(1);
}

namespace {
Tensor<double> row_major(const Eigen::MatrixXd& m) {
  Tensor<double> t({std::size_t(m.rows()), std::size_t(m.cols())});
  t.matrix(1) = m;
  return t;
}
}  // namespace

void write_distributed_rows(const std::string& path, const std::string& dataset, const Eigen::MatrixXd& local,
                            const RowLayout& rows, const Communicator& comm) {
  std::error_code ec;
  const bool visible = std::filesystem::exists(path, ec);  // node-local storage: only rank 0 sees it
  const bool parallel = h5::File::parallel_io_available() && comm.max(visible ? 0.0 : 1.0) == 0;
  if (parallel) {
    collectively(comm, [&] {
      h5::File f = h5::File::open_parallel(path, comm);
      f.write_rows(dataset, rows.first, row_major(local));
      f.close();
    });
    return;
  }
  const Eigen::MatrixXd all = gather_rows(comm, local);
  collectively(comm, [&] {
    if (comm.is_root()) h5::File::open(path, h5::File::Mode::ReadWrite).write_rows(dataset, 0, row_major(all));
  });
}

}  // namespace aptk
