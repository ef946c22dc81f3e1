// HDF5 files: tensors, matrices and attributes, in plain layouts that h5py
// reads as numpy arrays (row-major datasets, attributes on objects).
//
// Every failure throws InputError or IoError naming the file, the dataset, the
// shape found and what was expected. Large datasets are written chunked (rows
// of whole trailing dimensions, about 1 MiB per chunk) with shuffle + deflate,
// so row-block (hyperslab) reads for streaming touch only the chunks they need.
// The HDF5 library is used from one thread at a time; aptk calls it only from
// the thread that owns the File. See docs/file-format.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/core/communicator.h"
#include "aptk/core/tensor.h"

namespace aptk::h5 {

enum class DType { Float32, Float64, Int32, Int64, UInt8, UInt16 };
std::string_view to_string(DType t) noexcept;
template <typename T>
DType dtype_of();
template <> DType dtype_of<float>();
template <> DType dtype_of<double>();
template <> DType dtype_of<std::int32_t>();
template <> DType dtype_of<std::int64_t>();
template <> DType dtype_of<std::uint8_t>();
template <> DType dtype_of<std::uint16_t>();

struct WriteOptions {
  /// On-disk element type; empty = the C++ element type.
  std::optional<DType> dtype;
  /// Chunk and deflate when the dataset holds at least this many bytes (0 = always, SIZE_MAX = never).
  std::size_t compress_above_bytes = std::size_t(1) << 20;
  /// Deflate level 1..9 (higher: smaller and slower). After the shuffle, level 1 gets nearly
  /// all of the gain on measured values: an acquired 602 MB H-matrix became 246 MB in 6.8 s at
  /// level 1 and 241 MB in 9.4 s at level 4.
  int deflate_level = 1;
  /// Target chunk size in bytes; chunks are blocks of whole rows along axis 0.
  std::size_t chunk_bytes = std::size_t(1) << 20;
  /// create_dataset: allocate the space at once (a dataset that processes fill in parallel).
  bool allocate_early = false;
};

struct AttributeInfo {
  std::string name;
  std::string value;  ///< Rendered as text (numbers and arrays included).
};

struct ObjectInfo {
  std::string path;        ///< Absolute, e.g. "/truth/weights".
  bool is_group = false;
  Shape shape;             ///< Datasets only.
  std::string type;        ///< "float32", "int64", ..., or "string"; datasets only.
  bool chunked = false;
  Shape chunk;             ///< A chunked dataset's chunk dimensions (empty otherwise).
  std::string filters;     ///< e.g. "shuffle,deflate(1)".
  std::vector<AttributeInfo> attributes;
};

/// "file.h5:/group/data" and "file.h5:group/data" (as h5py names datasets) -> {"file.h5",
/// "/group/data"}; a name without a dataset part gives `default_dataset`. The second form
/// needs the file part to end in .h5, .hdf5, .hdf, .he5 or .nc, or to name an existing file.
std::pair<std::string, std::string> parse_dataset_spec(std::string_view spec,
                                                       std::string_view default_dataset = {});

class File {
 public:
  enum class Mode { Read, ReadWrite };

  /// Opens an existing file. Throws InputError if it is missing, not HDF5, cut off or
  /// corrupt, IoError if it cannot be read (permission) or another program locks it.
  static File open(const std::string& path, Mode mode = Mode::Read);
  /// Creates (truncates) a file.
  static File create(const std::string& path);
  /// Opens an existing file for writing on every process of `comm` at once
  /// (collective), through MPI-IO. Only write_rows may follow, and it is then
  /// collective: every process calls it with its own rows (possibly none), into a
  /// contiguous dataset created with allocate_early; close is collective too.
  /// Throws IoError without the parallel HDF5 build (parallel_io_available()).
  static File open_parallel(const std::string& path, const Communicator& comm);
  static bool parallel_io_available() noexcept;

  File(File&&) noexcept;
  File& operator=(File&&) noexcept;
  ~File();

  const std::string& path() const { return path_; }
  /// Flushes buffers to disk (the capture journal relies on it).
  void flush();
  /// Closes now; further use throws.
  void close();

  bool exists(std::string_view object) const;
  bool is_dataset(std::string_view object) const;
  ObjectInfo info(std::string_view object) const;
  /// Every group and dataset, depth first, in name order.
  std::vector<ObjectInfo> list() const;
  /// Shape of a dataset; throws InputError if it is missing.
  Shape shape(std::string_view dataset) const;

  /// Whole dataset; axis names come from its "axes" attribute when present.
  template <typename T>
  Tensor<T> read(std::string_view dataset) const;
  /// Rows [first, first + count) along axis 0 (a hyperslab read).
  template <typename T>
  Tensor<T> read_rows(std::string_view dataset, std::size_t first, std::size_t count) const;
  /// Indices [first, first + count) along `axis`, every index of the other axes
  /// (a hyperslab read: a process's slab of a distributed tensor).
  template <typename T>
  Tensor<T> read_slab(std::string_view dataset, std::size_t axis, std::size_t first, std::size_t count) const;
  /// read_rows and read_slab into `out`, reusing its storage (a reader of block after block).
  template <typename T>
  void read_rows_into(std::string_view dataset, std::size_t first, std::size_t count, Tensor<T>& out) const;
  template <typename T>
  void read_slab_into(std::string_view dataset, std::size_t axis, std::size_t first, std::size_t count,
                      Tensor<T>& out) const;
  /// A 2-D dataset as a column-major matrix (a 1-D dataset gives one column).
  Eigen::MatrixXd read_matrix(std::string_view dataset) const;
  Eigen::VectorXd read_vector(std::string_view dataset) const;
  std::vector<std::string> read_strings(std::string_view dataset) const;

  /// Writes a dataset (replacing any old one); stores the axis names as "axes".
  template <typename T>
  void write(std::string_view dataset, const Tensor<T>& tensor, const WriteOptions& options = {});
  void write_matrix(std::string_view dataset, const Eigen::MatrixXd& m, const WriteOptions& options = {});
  void write_vector(std::string_view dataset, const Eigen::VectorXd& v, const WriteOptions& options = {});
  void write_strings(std::string_view dataset, const std::vector<std::string>& values);

  /// Creates an empty dataset of the full shape, to be filled by write_rows.
  /// `max_rows_unlimited` makes axis 0 extendible (for append-only journals).
  void create_dataset(std::string_view dataset, const Shape& shape, DType dtype,
                      const WriteOptions& options = {}, bool max_rows_unlimited = false);
  template <typename T>
  void write_rows(std::string_view dataset, std::size_t first, const Tensor<T>& rows);
  /// Grows an extendible dataset's axis 0 to `rows`.
  void resize_rows(std::string_view dataset, std::size_t rows);
  void create_group(std::string_view group);
  void remove(std::string_view object);

  void set_attribute(std::string_view object, std::string_view name, std::string_view value);
  void set_attribute(std::string_view object, std::string_view name, const char* value) {
    set_attribute(object, name, std::string_view(value));
  }
  void set_attribute(std::string_view object, std::string_view name, double value);
  void set_attribute(std::string_view object, std::string_view name, std::int64_t value);
  void set_attribute(std::string_view object, std::string_view name, int value) {
    set_attribute(object, name, static_cast<std::int64_t>(value));
  }
  void set_attribute(std::string_view object, std::string_view name, const std::vector<double>& value);
  void set_attribute(std::string_view object, std::string_view name, const std::vector<std::int64_t>& value);

  bool has_attribute(std::string_view object, std::string_view name) const;
  std::optional<std::string> string_attribute(std::string_view object, std::string_view name) const;
  std::optional<double> number_attribute(std::string_view object, std::string_view name) const;
  std::optional<std::vector<double>> numbers_attribute(std::string_view object, std::string_view name) const;
  /// A whole number in [min, max]; InputError naming the file, object and range otherwise
  /// (a hostile file's 1e300 or NaN never reaches a cast).
  std::optional<std::int64_t> integer_attribute(std::string_view object, std::string_view name, std::int64_t min,
                                                std::int64_t max) const;
  /// The same for an array attribute: every entry a whole number in [min, max].
  std::optional<std::vector<std::int64_t>> integers_attribute(std::string_view object, std::string_view name,
                                                              std::int64_t min, std::int64_t max) const;

  /// The error-message prefix "file 'x.h5', dataset '/d'".
  std::string where(std::string_view object) const;
  /// InputError unless the file can hold the whole numeric dataset (a hostile or cut-off header)
  /// and `in_memory` of its values, `element_bytes` each, fit in this machine's memory: the
  /// checks read() makes, for a caller that reads it in blocks (a process's slab, a stream).
  void require_readable(std::string_view dataset, std::size_t element_bytes, std::uint64_t in_memory) const;

 private:
  File(std::string path, std::int64_t id);
  /// Refuses to read `elements` values of `element_bytes` each from dataset `dset` when the
  /// file cannot hold them (a hostile or damaged header) or they cannot fit in memory,
  /// before anything is allocated.
  /// `in_memory`: the values that will be held at once, when not all of them.
  void require_readable_size(std::string_view dataset, std::int64_t dset, std::uint64_t elements,
                             std::size_t element_bytes, std::optional<std::uint64_t> in_memory = std::nullopt) const;
  std::int64_t id_ = -1;
  std::string path_;
  std::uint64_t file_bytes_ = 0;  ///< size when opened; 0 for a file being created
  bool collective_ = false;  // opened by open_parallel: writes are collective
};

/// Creates the HDF5 file `path` through a temporary beside it (AtomicOutput), renamed into
/// place once `body` has written it and it is closed: an error or an interruption leaves
/// no file at `path` (and any earlier file there untouched).
void write_atomically(const std::string& path, const std::function<void(File&)>& body);

}  // namespace aptk::h5
