#include "aptk/core/h5file.h"

#include <hdf5.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cctype>
#include <filesystem>
#include <mutex>
#include <sstream>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "h5_chunk_writer.h"
#include "h5_handle.h"
#include "h5_preflight.h"
#include "input_limits.h"

namespace aptk::h5 {

using internal::Handle;

namespace {

using detail::concat;

void silence_hdf5() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

/// The innermost message on HDF5's error stack (what actually failed), or "".
std::string hdf5_message() {
  std::string msg;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
        if (n == 0 && e->desc) *static_cast<std::string*>(data) = e->desc;
        return 0;
      },
      &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg;
}

std::string with_reason(std::string text) {
  std::string m = internal::plain_reason(hdf5_message());
  std::replace(m.begin(), m.end(), '\n', ' ');  // one line, whatever HDF5 says
  if (!m.empty()) text += " (" + m + ")";
  return text;
}

hid_t native_type(DType t) {
  switch (t) {
    case DType::Float32: return H5T_NATIVE_FLOAT;
    case DType::Float64: return H5T_NATIVE_DOUBLE;
    case DType::Int32: return H5T_NATIVE_INT32;
    case DType::Int64: return H5T_NATIVE_INT64;
    case DType::UInt8: return H5T_NATIVE_UINT8;
    case DType::UInt16: return H5T_NATIVE_UINT16;
  }
  return H5T_NATIVE_DOUBLE;
}

hid_t file_type(DType t) {
  switch (t) {
    case DType::Float32: return H5T_IEEE_F32LE;
    case DType::Float64: return H5T_IEEE_F64LE;
    case DType::Int32: return H5T_STD_I32LE;
    case DType::Int64: return H5T_STD_I64LE;
    case DType::UInt8: return H5T_STD_U8LE;
    case DType::UInt16: return H5T_STD_U16LE;
  }
  return H5T_IEEE_F64LE;
}

std::size_t dtype_size(DType t) {
  switch (t) {
    case DType::Float32: return 4;
    case DType::Float64: return 8;
    case DType::Int32: return 4;
    case DType::Int64: return 8;
    case DType::UInt8: return 1;
    case DType::UInt16: return 2;
  }
  return 8;
}

std::string type_name(hid_t type) {
  const H5T_class_t cls = H5Tget_class(type);
  const std::size_t size = H5Tget_size(type);
  switch (cls) {
    case H5T_FLOAT: return "float" + std::to_string(size * 8);
    case H5T_INTEGER: return std::string(H5Tget_sign(type) == H5T_SGN_NONE ? "uint" : "int") + std::to_string(size * 8);
    case H5T_STRING: return "string";
    case H5T_COMPOUND: return "compound";
    case H5T_ENUM: return "enum";
    case H5T_ARRAY: return "array";
    default: return "other";
  }
}

std::string normalize(std::string_view object) {
  std::string s(object);
  if (s.empty() || s[0] != '/') s.insert(s.begin(), '/');
  return s;
}

Handle link_create_plist() {
  Handle p(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(p.get(), 1);
  H5Pset_char_encoding(p.get(), H5T_CSET_UTF8);
  return p;
}

Handle vlen_string_type() {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

std::vector<hsize_t> dims_of(hid_t space) {
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> d(std::max(rank, 0));
  if (rank > 0) H5Sget_simple_extent_dims(space, d.data(), nullptr);
  return d;
}

Shape to_shape(const std::vector<hsize_t>& d) { return Shape(d.begin(), d.end()); }

/// Chunk dimensions: a contiguous block of whole trailing dimensions of about
/// `bytes` bytes (whole rows when a row fits).
std::vector<hsize_t> chunk_dims(const Shape& shape, std::size_t elem, std::size_t bytes) {
  std::vector<hsize_t> c(shape.size(), 1);
  std::size_t have = elem;
  for (std::size_t i = shape.size(); i-- > 0;) {
    const std::size_t dim = std::max<std::size_t>(shape[i], 1);
    if (have * dim <= bytes) {
      c[i] = dim;
      have *= dim;
    } else {
      c[i] = std::max<std::size_t>(1, std::min(dim, bytes / have));
      break;
    }
  }
  return c;
}

std::string render_attribute(hid_t attr) {
  Handle type(H5Aget_type(attr), H5Tclose);
  Handle space(H5Aget_space(attr), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls == H5T_STRING) {
    if (H5Tis_variable_str(type.get()) > 0) {
      std::vector<char*> ptrs(std::max<hssize_t>(n, 1), nullptr);
      Handle mem = vlen_string_type();
      if (H5Aread(attr, mem.get(), ptrs.data()) < 0) return "?";
      std::string out;
      for (hssize_t i = 0; i < n; ++i) {
        if (i) out += ", ";
        out += ptrs[i] ? ptrs[i] : "";
      }
      H5Dvlen_reclaim(mem.get(), space.get(), H5P_DEFAULT, ptrs.data());
      return out;
    }
    const std::size_t size = H5Tget_size(type.get());
    std::string buf(size * std::max<hssize_t>(n, 1), '\0');
    if (H5Aread(attr, type.get(), buf.data()) < 0) return "?";
    buf.erase(std::find(buf.begin(), buf.end(), '\0'), buf.end());
    return buf;
  }
  if (cls == H5T_INTEGER || cls == H5T_FLOAT) {
    std::vector<double> v(std::max<hssize_t>(n, 1));
    if (H5Aread(attr, H5T_NATIVE_DOUBLE, v.data()) < 0) return "?";
    std::ostringstream os;
    os.precision(10);
    const hssize_t shown = std::min<hssize_t>(n, 16);
    if (n != 1) os << '[';
    for (hssize_t i = 0; i < shown; ++i) os << (i ? ", " : "") << v[i];
    if (n > shown) os << ", ... (" << n << " values)";
    if (n != 1) os << ']';
    return os.str();
  }
  return "(" + type_name(type.get()) + ")";
}

}  // namespace

std::string_view to_string(DType t) noexcept {
  switch (t) {
    case DType::Float32: return "float32";
    case DType::Float64: return "float64";
    case DType::Int32: return "int32";
    case DType::Int64: return "int64";
    case DType::UInt8: return "uint8";
    case DType::UInt16: return "uint16";
  }
  return "?";
}

template <> DType dtype_of<float>() { return DType::Float32; }
template <> DType dtype_of<double>() { return DType::Float64; }
template <> DType dtype_of<std::int32_t>() { return DType::Int32; }
template <> DType dtype_of<std::int64_t>() { return DType::Int64; }
template <> DType dtype_of<std::uint8_t>() { return DType::UInt8; }
template <> DType dtype_of<std::uint16_t>() { return DType::UInt16; }

namespace {
bool hdf5_name(std::string_view file) {
  std::string lower(file);
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  for (std::string_view ext : {".h5", ".hdf5", ".hdf", ".he5", ".nc"})
    if (lower.size() > ext.size() && lower.compare(lower.size() - ext.size(), ext.size(), ext) == 0) return true;
  return false;
}
}  // namespace

std::pair<std::string, std::string> parse_dataset_spec(std::string_view spec, std::string_view default_dataset) {
  // FILE:/group/data, or FILE:group/data as h5py names it when FILE is an HDF5 name or an
  // existing file (so a colon inside a path that names no dataset stays part of the path).
  for (std::size_t pos = spec.rfind(':'); pos != std::string_view::npos && pos > 0; pos = spec.rfind(':', pos - 1)) {
    const std::string_view file = spec.substr(0, pos), dataset = spec.substr(pos + 1);
    if (dataset.empty()) break;
    std::error_code ec;
    if (dataset.front() == '/' || hdf5_name(file) || std::filesystem::is_regular_file(std::string(file), ec))
      return {std::string(file), dataset.front() == '/' ? std::string(dataset) : "/" + std::string(dataset)};
    if (pos == 0) break;
  }
  return {std::string(spec), std::string(default_dataset)};
}

// ----------------------------------------------------------------------------

File::File(std::string path, std::int64_t id) : id_(id), path_(std::move(path)) {}

File::File(File&& o) noexcept
    : id_(o.id_), path_(std::move(o.path_)), file_bytes_(o.file_bytes_), collective_(o.collective_) {
  o.id_ = -1;
}

File& File::operator=(File&& o) noexcept {
  if (this != &o) {
    if (id_ >= 0 && H5Fclose(id_) < 0) hdf5_message();
    id_ = o.id_;
    path_ = std::move(o.path_);
    file_bytes_ = o.file_bytes_;
    collective_ = o.collective_;
    o.id_ = -1;
  }
  return *this;
}

File::~File() {
  if (id_ >= 0 && H5Fclose(id_) < 0) hdf5_message();  // unwinding: close() reports errors
}

void File::close() {
  if (id_ < 0) return;
  const herr_t r = H5Fclose(id_);
  id_ = -1;
  // HDF5 writes cached chunks and metadata at close: a full disk may show only now.
  if (r < 0) throw IoError(with_reason(concat("file '", path_, "': the last writes failed when closing it")));
}

File File::open(const std::string& path, Mode mode) {
  silence_hdf5();
  const std::uint64_t bytes = internal::preflight(path, mode == Mode::ReadWrite);
  const hid_t id = H5Fopen(path.c_str(), mode == Mode::Read ? H5F_ACC_RDONLY : H5F_ACC_RDWR, H5P_DEFAULT);
  if (id < 0) {
    const std::string raw = hdf5_message();
    const std::string reason = internal::plain_reason(raw);
    if (raw.find("lock") != std::string::npos) throw IoError(concat("file '", path, "': ", reason));
    throw InputError(concat("file '", path, "' cannot be opened as HDF5, it is damaged (", reason, ")"));
  }
  File f(path, id);
  f.file_bytes_ = bytes;
  return f;
}

bool File::parallel_io_available() noexcept {
#ifdef H5_HAVE_PARALLEL
  return true;
#else
  return false;
#endif
}

File File::open_parallel(const std::string& path, const Communicator& comm) {
  silence_hdf5();
#ifdef H5_HAVE_PARALLEL
  if (const auto* mpi_comm = static_cast<const MPI_Comm*>(comm.native_handle()); mpi_comm && comm.size() > 1) {
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    H5Pset_fapl_mpio(fapl.get(), *mpi_comm, MPI_INFO_NULL);
    const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get());
    if (id < 0) throw IoError(with_reason(concat("file '", path, "' cannot be opened for parallel writing")));
    File f(path, id);
    f.collective_ = true;
    return f;
  }
#endif
  if (comm.size() > 1)
    throw IoError(concat("file '", path, "': parallel writing needs the parallel HDF5 build and an MPI communicator"));
  return open(path, Mode::ReadWrite);
}

File File::create(const std::string& path) {
  silence_hdf5();
  const hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  // Messages name the file the user asked for, not the temporary it is written as.
  const std::string name = AtomicOutput::name_for_messages(path);
  if (id < 0) throw IoError(with_reason(concat("cannot create HDF5 file '", name, "'")));
  return File(name, id);
}

void File::flush() {
  APTK_CHECK(id_ >= 0, "file is closed");
  if (H5Fflush(id_, H5F_SCOPE_GLOBAL) < 0) throw IoError(with_reason(concat("cannot flush '", path_, "'")));
}

std::string File::where(std::string_view object) const {
  return concat("file '", path_, "', dataset '", normalize(object), "'");
}

bool File::exists(std::string_view object) const {
  APTK_CHECK(id_ >= 0, "file is closed");
  const std::string p = normalize(object);
  if (p == "/") return true;
  // Check every prefix: H5Lexists fails on a missing intermediate group.
  std::size_t pos = 0;
  while ((pos = p.find('/', pos + 1)) != std::string::npos) {
    if (H5Lexists(id_, p.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
  }
  const htri_t r = H5Lexists(id_, p.c_str(), H5P_DEFAULT);
  if (r < 0) hdf5_message();
  return r > 0;
}

bool File::is_dataset(std::string_view object) const {
  if (!exists(object)) return false;
  H5O_info_t info;
  if (H5Oget_info_by_name2(id_, normalize(object).c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) {
    hdf5_message();
    return false;
  }
  return info.type == H5O_TYPE_DATASET;
}

namespace {
Handle open_dataset(const File& f, hid_t file_id, std::string_view dataset) {
  const std::string p = normalize(dataset);
  if (!f.is_dataset(p)) {
    std::string known;
    int count = 0;
    for (const auto& o : f.list()) {
      if (o.is_group) continue;
      if (count++ < 8) known += (known.empty() ? "" : ", ") + o.path;
    }
    if (count > 8) known += ", ...";
    throw InputError(concat("file '", f.path(), "' has no dataset '", p, "'",
                            known.empty() ? std::string(" (it holds no datasets)") : " (datasets: " + known + ")"));
  }
  Handle d(H5Dopen2(file_id, p.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) throw InputError(with_reason(f.where(p) + ": cannot be opened"));
  return d;
}

void require_numeric(const File& f, std::string_view ds, hid_t dset) {
  Handle type(H5Dget_type(dset), H5Tclose);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != H5T_INTEGER && cls != H5T_FLOAT)
    throw InputError(concat(f.where(ds), ": has type ", type_name(type.get()), ", expected numbers"));
}

template <typename T>
hid_t native_of() {
  return native_type(dtype_of<T>());
}

/// The number of elements `dims` span; InputError when a hostile header overflows it.
std::uint64_t element_count(const File& f, std::string_view ds, const std::vector<hsize_t>& dims) {
  std::uint64_t n = 1;
  for (hsize_t d : dims) {
    if (d != 0 && n > (std::uint64_t(1) << 62) / d)
      throw InputError(concat(f.where(ds), ": its shape claims more than 2^62 elements; the file is corrupt"));
    n *= d;
  }
  return n;
}
}  // namespace

void File::require_readable_size(std::string_view dataset, std::int64_t dset, std::uint64_t elements,
                                 std::size_t element_bytes, std::optional<std::uint64_t> in_memory) const {
  const double gib = double(std::uint64_t(1) << 30);
  const double bytes = double(in_memory.value_or(elements)) * double(element_bytes);
  // What the file can hold: stored data is at most the file's size, and no HDF5 filter aptk
  // meets compresses more than deflate's ~1032:1. External or virtual storage lies elsewhere.
  Handle dcpl(H5Dget_create_plist(hid_t(dset)), H5Pclose);
  Handle type(H5Dget_type(hid_t(dset)), H5Tclose);
  const bool elsewhere = dcpl.valid() && (H5Pget_external_count(dcpl.get()) > 0 || H5Pget_layout(dcpl.get()) == H5D_VIRTUAL);
  const bool filtered = dcpl.valid() && H5Pget_nfilters(dcpl.get()) > 0;
  const double stored = double(elements) * double(type.valid() ? H5Tget_size(type.get()) : element_bytes);
  if (file_bytes_ > 0 && !elsewhere && !aptk::internal::file_can_hold(stored, double(file_bytes_), filtered))
    throw InputError(concat(where(dataset), ": claims ", elements, " elements (", stored / gib,
                            " GiB) but the whole file has ", file_bytes_, " bytes; the file is cut off or corrupt"));
  // The same against the bytes the dataset itself has stored: a header that claims a huge
  // dataset whose chunks were never written would otherwise be read as gigabytes of fill.
  const double allocated = double(H5Dget_storage_size(hid_t(dset)));
  if (file_bytes_ > 0 && !elsewhere && !aptk::internal::file_can_hold(stored, allocated, filtered))
    throw InputError(concat(where(dataset), ": claims ", elements, " elements (", stored / gib, " GiB) but stores only ",
                            allocated, " bytes; the file is incomplete or corrupt"));
  const double memory = aptk::internal::physical_memory_bytes();
  if (memory > 0 && bytes > memory)
    throw InputError(concat(where(dataset), ": reading its ", in_memory.value_or(elements), " elements needs ", bytes / gib,
                            " GiB of memory, more than this machine's ", memory / gib, " GiB"));
}

ObjectInfo File::info(std::string_view object) const {
  APTK_CHECK(id_ >= 0, "file is closed");
  const std::string p = normalize(object);
  if (!exists(p)) throw InputError(concat("file '", path_, "' has no object '", p, "'"));
  ObjectInfo out;
  out.path = p;
  Handle obj(H5Oopen(id_, p.c_str(), H5P_DEFAULT), H5Oclose);
  if (!obj.valid()) throw InputError(with_reason(where(p) + ": cannot be opened"));
  H5O_info_t oi;
  H5Oget_info2(obj.get(), &oi, H5O_INFO_BASIC | H5O_INFO_NUM_ATTRS);
  out.is_group = oi.type == H5O_TYPE_GROUP;
  if (oi.type == H5O_TYPE_DATASET) {
    Handle space(H5Dget_space(obj.get()), H5Sclose);
    out.shape = to_shape(dims_of(space.get()));
    Handle type(H5Dget_type(obj.get()), H5Tclose);
    out.type = type_name(type.get());
    Handle dcpl(H5Dget_create_plist(obj.get()), H5Pclose);
    out.chunked = H5Pget_layout(dcpl.get()) == H5D_CHUNKED;
    if (out.chunked) {
      std::vector<hsize_t> c(out.shape.size());
      if (H5Pget_chunk(dcpl.get(), int(c.size()), c.data()) == int(c.size())) out.chunk = to_shape(c);
    }
    const int nf = H5Pget_nfilters(dcpl.get());
    for (int i = 0; i < nf; ++i) {
      unsigned flags = 0, cd[8];
      std::size_t ncd = 8;
      char name[64] = {0};
      const H5Z_filter_t id = H5Pget_filter2(dcpl.get(), unsigned(i), &flags, &ncd, cd, sizeof(name), name, nullptr);
      if (!out.filters.empty()) out.filters += ",";
      if (id == H5Z_FILTER_DEFLATE)
        out.filters += "deflate(" + std::to_string(ncd > 0 ? cd[0] : 0) + ")";
      else if (id == H5Z_FILTER_SHUFFLE)
        out.filters += "shuffle";
      else
        out.filters += name[0] ? name : "filter" + std::to_string(id);
    }
  }
  for (hsize_t i = 0; i < oi.num_attrs; ++i) {
    Handle attr(H5Aopen_by_idx(obj.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!attr.valid()) continue;
    char name[256] = {0};
    H5Aget_name(attr.get(), sizeof(name), name);
    out.attributes.push_back({name, render_attribute(attr.get())});
  }
  return out;
}

std::vector<ObjectInfo> File::list() const {
  APTK_CHECK(id_ >= 0, "file is closed");
  std::vector<std::string> names;
  H5Ovisit2(
      id_, H5_INDEX_NAME, H5_ITER_INC,
      [](hid_t, const char* name, const H5O_info_t* info, void* data) -> herr_t {
        if (std::string_view(name) == ".") return 0;
        if (info->type == H5O_TYPE_DATASET || info->type == H5O_TYPE_GROUP)
          static_cast<std::vector<std::string>*>(data)->push_back(std::string("/") + name);
        return 0;
      },
      &names, H5O_INFO_BASIC);
  hdf5_message();
  std::vector<ObjectInfo> out;
  for (const auto& n : names) out.push_back(info(n));
  return out;
}

Shape File::shape(std::string_view dataset) const {
  Handle d = open_dataset(*this, id_, dataset);
  Handle space(H5Dget_space(d.get()), H5Sclose);
  return to_shape(dims_of(space.get()));
}

void File::require_readable(std::string_view dataset, std::size_t element_bytes, std::uint64_t in_memory) const {
  Handle d = open_dataset(*this, id_, dataset);
  require_numeric(*this, dataset, d.get());
  Handle space(H5Dget_space(d.get()), H5Sclose);
  require_readable_size(dataset, d.get(), element_count(*this, dataset, dims_of(space.get())), element_bytes, in_memory);
}

template <typename T>
Tensor<T> File::read(std::string_view dataset) const {
  Handle d = open_dataset(*this, id_, dataset);
  require_numeric(*this, dataset, d.get());
  Handle space(H5Dget_space(d.get()), H5Sclose);
  const std::vector<hsize_t> dims = dims_of(space.get());
  require_readable_size(dataset, d.get(), element_count(*this, dataset, dims), sizeof(T));
  Shape shape = to_shape(dims);
  Tensor<T> t(shape);
  if (t.size() > 0 && H5Dread(d.get(), native_of<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, t.data()) < 0)
    throw InputError(with_reason(where(dataset) + ": read failed; the file may be truncated or corrupt"));
  if (auto axes = string_attribute(dataset, "axes")) {
    auto names = split_axes(*axes);
    if (names.size() == shape.size()) t.set_axes(std::move(names));
  }
  return t;
}

template <typename T>
Tensor<T> File::read_rows(std::string_view dataset, std::size_t first, std::size_t count) const {
  return read_slab<T>(dataset, 0, first, count);
}

template <typename T>
Tensor<T> File::read_slab(std::string_view dataset, std::size_t axis, std::size_t first, std::size_t count) const {
  Tensor<T> t;
  read_slab_into(dataset, axis, first, count, t);
  return t;
}

template <typename T>
void File::read_rows_into(std::string_view dataset, std::size_t first, std::size_t count, Tensor<T>& out) const {
  read_slab_into(dataset, 0, first, count, out);
}

template <typename T>
void File::read_slab_into(std::string_view dataset, std::size_t axis, std::size_t first, std::size_t count,
                          Tensor<T>& out) const {
  Handle d = open_dataset(*this, id_, dataset);
  require_numeric(*this, dataset, d.get());
  Handle space(H5Dget_space(d.get()), H5Sclose);
  std::vector<hsize_t> dims = dims_of(space.get());
  if (dims.empty()) throw InputError(where(dataset) + ": is a scalar, expected rows");
  if (axis >= dims.size())
    throw InputError(concat(where(dataset), ": has ", dims.size(), " axes, no axis ", axis, " to read a slab of"));
  if (first + count > dims[axis])
    throw InputError(concat(where(dataset), ": indices [", first, ", ", first + count, ") of axis ", axis,
                            " requested but it has ", dims[axis]));
  std::vector<hsize_t> start(dims.size(), 0), cnt = dims;
  start[axis] = first;
  cnt[axis] = count;
  require_readable_size(dataset, d.get(), element_count(*this, dataset, cnt), sizeof(T));
  Shape shape = to_shape(cnt);
  // out's storage is reused: a caller reading block after block allocates (and zero-fills) once.
  std::vector<T> values = std::move(out.storage());
  values.resize(shape_product(shape));
  out = Tensor<T>(shape, std::move(values), {});
  Tensor<T>& t = out;
  if (count == 0) return;
  H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start.data(), nullptr, cnt.data(), nullptr);
  Handle mem(H5Screate_simple(int(cnt.size()), cnt.data(), nullptr), H5Sclose);
  if (H5Dread(d.get(), native_of<T>(), mem.get(), space.get(), H5P_DEFAULT, t.data()) < 0)
    throw InputError(with_reason(where(dataset) + ": hyperslab read failed; the file may be truncated or corrupt"));
  if (auto axes = string_attribute(dataset, "axes")) {
    auto names = split_axes(*axes);
    if (names.size() == shape.size()) t.set_axes(std::move(names));
  }
}

Eigen::MatrixXd File::read_matrix(std::string_view dataset) const {
  Tensor<double> t = read<double>(dataset);
  if (t.order() == 1) return Eigen::Map<const Eigen::VectorXd>(t.data(), Eigen::Index(t.size()));
  if (t.order() != 2)
    throw InputError(concat(where(dataset), ": has shape ", t.shape_string(), ", expected a matrix (2 axes)"));
  return t.matrix(1);
}

Eigen::VectorXd File::read_vector(std::string_view dataset) const {
  Tensor<double> t = read<double>(dataset);
  if (t.order() > 1 && t.size() != t.shape().front() && t.size() != t.shape().back())
    throw InputError(concat(where(dataset), ": has shape ", t.shape_string(), ", expected a vector"));
  return Eigen::Map<const Eigen::VectorXd>(t.data(), Eigen::Index(t.size()));
}

std::vector<std::string> File::read_strings(std::string_view dataset) const {
  Handle d = open_dataset(*this, id_, dataset);
  Handle type(H5Dget_type(d.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING)
    throw InputError(concat(where(dataset), ": has type ", type_name(type.get()), ", expected strings"));
  Handle space(H5Dget_space(d.get()), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0) throw InputError(with_reason(where(dataset) + ": has no readable shape"));
  require_readable_size(dataset, d.get(), std::uint64_t(n),
                        H5Tis_variable_str(type.get()) > 0 ? sizeof(char*) : H5Tget_size(type.get()));
  std::vector<std::string> out;
  if (H5Tis_variable_str(type.get()) > 0) {
    std::vector<char*> ptrs(n, nullptr);
    Handle mem = vlen_string_type();
    if (n > 0 && H5Dread(d.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()) < 0)
      throw InputError(with_reason(where(dataset) + ": read failed"));
    for (auto* p : ptrs) out.emplace_back(p ? p : "");
    if (n > 0) H5Dvlen_reclaim(mem.get(), space.get(), H5P_DEFAULT, ptrs.data());
  } else {
    const std::size_t size = H5Tget_size(type.get());
    std::string buf(size * n, '\0');
    if (n > 0 && H5Dread(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
      throw InputError(with_reason(where(dataset) + ": read failed"));
    for (hssize_t i = 0; i < n; ++i) {
      std::string s = buf.substr(i * size, size);
      s.erase(std::find(s.begin(), s.end(), '\0'), s.end());
      out.push_back(s);
    }
  }
  return out;
}

void File::remove(std::string_view object) {
  const std::string p = normalize(object);
  if (exists(p) && H5Ldelete(id_, p.c_str(), H5P_DEFAULT) < 0)
    throw IoError(with_reason(where(p) + ": cannot be removed"));
}

void File::create_group(std::string_view group) {
  const std::string p = normalize(group);
  if (exists(p)) return;
  Handle lcpl = link_create_plist();
  Handle g(H5Gcreate2(id_, p.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  if (!g.valid()) throw IoError(with_reason(concat("file '", path_, "': cannot create group '", p, "'")));
}

void File::create_dataset(std::string_view dataset, const Shape& shape, DType dtype, const WriteOptions& options,
                          bool max_rows_unlimited) {
  APTK_CHECK(id_ >= 0, "file is closed");
  const std::string p = normalize(dataset);
  remove(p);
  std::vector<hsize_t> dims(shape.begin(), shape.end()), maxdims = dims;
  if (max_rows_unlimited) {
    APTK_CHECK(!dims.empty(), "an extendible dataset needs at least one axis");
    maxdims[0] = H5S_UNLIMITED;
  }
  Handle space(dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(int(dims.size()), dims.data(), maxdims.data()),
               H5Sclose);
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  const std::size_t bytes = shape_product(shape) * dtype_size(dtype);
  const bool chunk = !dims.empty() && (max_rows_unlimited || bytes >= options.compress_above_bytes);
  if (chunk) {
    Shape for_chunks = shape;
    if (max_rows_unlimited && for_chunks[0] == 0) for_chunks[0] = 1;
    std::vector<hsize_t> c = chunk_dims(for_chunks, dtype_size(dtype), options.chunk_bytes);
    for (auto& v : c) v = std::max<hsize_t>(v, 1);
    H5Pset_chunk(dcpl.get(), int(c.size()), c.data());
    if (bytes >= options.compress_above_bytes && H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
      H5Pset_shuffle(dcpl.get());
      H5Pset_deflate(dcpl.get(), unsigned(std::clamp(options.deflate_level, 1, 9)));
    }
  }
  if (options.allocate_early) H5Pset_alloc_time(dcpl.get(), H5D_ALLOC_TIME_EARLY);
  Handle lcpl = link_create_plist();
  Handle d(H5Dcreate2(id_, p.c_str(), file_type(dtype), space.get(), lcpl.get(), dcpl.get(), H5P_DEFAULT),
           H5Dclose);
  if (!d.valid()) throw IoError(with_reason(where(p) + ": cannot be created"));
}

template <typename T>
void File::write_rows(std::string_view dataset, std::size_t first, const Tensor<T>& rows) {
  Handle d = open_dataset(*this, id_, dataset);
  Handle space(H5Dget_space(d.get()), H5Sclose);
  std::vector<hsize_t> dims = dims_of(space.get());
  if (dims.empty() || rows.order() != dims.size())
    throw InputError(concat(where(dataset), ": cannot write rows of shape ", rows.shape_string(),
                            " into shape ", shape_to_string(to_shape(dims))));
  for (std::size_t i = 1; i < dims.size(); ++i)
    if (rows.dim(i) != dims[i])
      throw InputError(concat(where(dataset), ": rows of shape ", rows.shape_string(), " do not match shape ",
                              shape_to_string(to_shape(dims))));
  if (first + rows.dim(0) > dims[0])
    throw InputError(concat(where(dataset), ": rows [", first, ", ", first + rows.dim(0), ") exceed its ", dims[0],
                            " rows"));
  Handle xfer(H5Pcreate(H5P_DATASET_XFER), H5Pclose);
#ifdef H5_HAVE_PARALLEL
  if (collective_) H5Pset_dxpl_mpio(xfer.get(), H5FD_MPIO_COLLECTIVE);
#endif
  if (rows.dim(0) == 0) {
    if (!collective_) return;
    // A collective write: a process without rows still takes part, selecting nothing.
    H5Sselect_none(space.get());
    const hsize_t none = 0;
    Handle mem(H5Screate_simple(1, &none, nullptr), H5Sclose);
    H5Sselect_none(mem.get());
    if (H5Dwrite(d.get(), native_of<T>(), mem.get(), space.get(), xfer.get(), rows.data()) < 0)
      throw IoError(with_reason(where(dataset) + ": write failed"));
    return;
  }
  std::vector<hsize_t> start(dims.size(), 0), cnt(rows.shape().begin(), rows.shape().end());
  start[0] = first;
  H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start.data(), nullptr, cnt.data(), nullptr);
  Handle mem(H5Screate_simple(int(cnt.size()), cnt.data(), nullptr), H5Sclose);
  if (H5Dwrite(d.get(), native_of<T>(), mem.get(), space.get(), xfer.get(), rows.data()) < 0)
    throw IoError(with_reason(where(dataset) + ": write failed"));
}

void File::resize_rows(std::string_view dataset, std::size_t rows) {
  Handle d = open_dataset(*this, id_, dataset);
  Handle space(H5Dget_space(d.get()), H5Sclose);
  std::vector<hsize_t> dims = dims_of(space.get());
  APTK_CHECK(!dims.empty());
  dims[0] = rows;
  if (H5Dset_extent(d.get(), dims.data()) < 0) throw IoError(with_reason(where(dataset) + ": cannot be resized"));
}

template <typename T>
void File::write(std::string_view dataset, const Tensor<T>& tensor, const WriteOptions& options) {
  const DType dt = options.dtype.value_or(dtype_of<T>());
  create_dataset(dataset, tensor.shape(), dt, options);
  Handle d = open_dataset(*this, id_, dataset);
  // Compressed chunks are deflated on every thread where no conversion is needed (the file's
  // type is the native one: little-endian IEEE or two's complement, as file_type gives).
  const bool as_stored = dt == dtype_of<T>() && std::endian::native == std::endian::little && !collective_;
  if (tensor.size() > 0 &&
      !(as_stored && internal::write_compressed_chunks(d.get(), tensor.data(), sizeof(T), where(dataset).c_str())) &&
      H5Dwrite(d.get(), native_of<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, tensor.data()) < 0)
    throw IoError(with_reason(where(dataset) + ": write failed"));
  if (!tensor.axes().empty()) set_attribute(dataset, "axes", join_axes(tensor.axes()));
}

void File::write_matrix(std::string_view dataset, const Eigen::MatrixXd& m, const WriteOptions& options) {
  Tensor<double> t({std::size_t(m.rows()), std::size_t(m.cols())});
  t.matrix(1) = m;
  write(dataset, t, options);
}

void File::write_vector(std::string_view dataset, const Eigen::VectorXd& v, const WriteOptions& options) {
  Tensor<double> t({std::size_t(v.size())}, std::vector<double>(v.data(), v.data() + v.size()), {});
  write(dataset, t, options);
}

void File::write_strings(std::string_view dataset, const std::vector<std::string>& values) {
  const std::string p = normalize(dataset);
  remove(p);
  hsize_t n = values.size();
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
  Handle type = vlen_string_type();
  Handle lcpl = link_create_plist();
  Handle d(H5Dcreate2(id_, p.c_str(), type.get(), space.get(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (!d.valid()) throw IoError(with_reason(where(p) + ": cannot be created"));
  std::vector<const char*> ptrs;
  for (const auto& s : values) ptrs.push_back(s.c_str());
  if (n > 0 && H5Dwrite(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()) < 0)
    throw IoError(with_reason(where(p) + ": write failed"));
}

// ----------------------------------------------------------------------------
// Attributes

namespace {
Handle open_object(const File& f, hid_t file_id, std::string_view object) {
  const std::string p = normalize(object);
  if (!f.exists(p)) throw InputError(concat("file '", f.path(), "' has no object '", p, "'"));
  Handle o(H5Oopen(file_id, p.c_str(), H5P_DEFAULT), H5Oclose);
  if (!o.valid()) throw InputError(with_reason(f.where(p) + ": cannot be opened"));
  return o;
}

void write_attribute(const File& f, hid_t file_id, std::string_view object, std::string_view name, hid_t file_type,
                     hid_t mem_type, const std::vector<hsize_t>& dims, const void* data) {
  Handle o = open_object(f, file_id, object);
  const std::string n(name);
  if (H5Aexists(o.get(), n.c_str()) > 0) H5Adelete(o.get(), n.c_str());
  Handle space(dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(int(dims.size()), dims.data(), nullptr),
               H5Sclose);
  Handle a(H5Acreate2(o.get(), n.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  // An empty array (a run with no levels) has nothing to write, and HDF5 refuses a null buffer.
  const bool empty = std::any_of(dims.begin(), dims.end(), [](hsize_t d) { return d == 0; });
  if (!a.valid() || (!empty && H5Awrite(a.get(), mem_type, data) < 0))
    throw IoError(with_reason(concat(f.where(object), ": cannot write attribute '", name, "'")));
}
}  // namespace

void File::set_attribute(std::string_view object, std::string_view name, std::string_view value) {
  Handle type = vlen_string_type();
  const std::string v(value);
  const char* ptr = v.c_str();
  write_attribute(*this, id_, object, name, type.get(), type.get(), {}, &ptr);
}

void File::set_attribute(std::string_view object, std::string_view name, double value) {
  write_attribute(*this, id_, object, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, &value);
}

void File::set_attribute(std::string_view object, std::string_view name, std::int64_t value) {
  write_attribute(*this, id_, object, name, H5T_STD_I64LE, H5T_NATIVE_INT64, {}, &value);
}

void File::set_attribute(std::string_view object, std::string_view name, const std::vector<double>& value) {
  write_attribute(*this, id_, object, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {hsize_t(value.size())},
                  value.data());
}

void File::set_attribute(std::string_view object, std::string_view name, const std::vector<std::int64_t>& value) {
  write_attribute(*this, id_, object, name, H5T_STD_I64LE, H5T_NATIVE_INT64, {hsize_t(value.size())}, value.data());
}

bool File::has_attribute(std::string_view object, std::string_view name) const {
  if (!exists(object)) return false;
  Handle o = open_object(*this, id_, object);
  return H5Aexists(o.get(), std::string(name).c_str()) > 0;
}

std::optional<std::string> File::string_attribute(std::string_view object, std::string_view name) const {
  if (!has_attribute(object, name)) return std::nullopt;
  Handle o = open_object(*this, id_, object);
  Handle a(H5Aopen(o.get(), std::string(name).c_str(), H5P_DEFAULT), H5Aclose);
  Handle type(H5Aget_type(a.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) return std::nullopt;
  return render_attribute(a.get());
}

std::optional<std::vector<double>> File::numbers_attribute(std::string_view object, std::string_view name) const {
  if (!has_attribute(object, name)) return std::nullopt;
  Handle o = open_object(*this, id_, object);
  Handle a(H5Aopen(o.get(), std::string(name).c_str(), H5P_DEFAULT), H5Aclose);
  Handle type(H5Aget_type(a.get()), H5Tclose);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != H5T_INTEGER && cls != H5T_FLOAT) return std::nullopt;
  Handle space(H5Aget_space(a.get()), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  std::vector<double> v(std::max<hssize_t>(n, 0));
  if (n > 0 && H5Aread(a.get(), H5T_NATIVE_DOUBLE, v.data()) < 0)
    throw InputError(with_reason(concat(where(object), ": cannot read attribute '", name, "'")));
  return v;
}

std::optional<double> File::number_attribute(std::string_view object, std::string_view name) const {
  auto v = numbers_attribute(object, name);
  if (!v || v->size() != 1) return std::nullopt;
  return v->front();
}

namespace {
/// Whether `x` is a whole number in [min, max], compared as a double before any cast: a value
/// out of range (or NaN) must not reach one.
bool is_whole_in(double x, std::int64_t min, std::int64_t max) {
  return x >= double(min) && x <= double(max) && std::floor(x) == x;
}
}  // namespace

std::optional<std::vector<std::int64_t>> File::integers_attribute(std::string_view object, std::string_view name,
                                                                  std::int64_t min, std::int64_t max) const {
  const auto v = numbers_attribute(object, name);
  if (!v) return std::nullopt;
  std::vector<std::int64_t> out;
  for (std::size_t i = 0; i < v->size(); ++i) {
    if (!is_whole_in((*v)[i], min, max))
      throw InputError(detail::concat(where(object), ": attribute '", name, "' has ", (*v)[i], " at index ", i,
                                      ", expected integers in ", min, "..", max));
    out.push_back(std::int64_t((*v)[i]));
  }
  return out;
}

std::optional<std::int64_t> File::integer_attribute(std::string_view object, std::string_view name, std::int64_t min,
                                                    std::int64_t max) const {
  const auto v = number_attribute(object, name);
  if (!v) return std::nullopt;
  if (!is_whole_in(*v, min, max))
    throw InputError(detail::concat(where(object), ": attribute '", name, "' is ", *v, ", expected an integer in ", min,
                                    "..", max));
  return std::int64_t(*v);
}

#define APTK_H5_INSTANTIATE(T)                                                                   \
  template Tensor<T> File::read<T>(std::string_view) const;                                      \
  template Tensor<T> File::read_rows<T>(std::string_view, std::size_t, std::size_t) const;       \
  template Tensor<T> File::read_slab<T>(std::string_view, std::size_t, std::size_t, std::size_t) const; \
  template void File::read_rows_into<T>(std::string_view, std::size_t, std::size_t, Tensor<T>&) const; \
  template void File::read_slab_into<T>(std::string_view, std::size_t, std::size_t, std::size_t, Tensor<T>&) const; \
  template void File::write<T>(std::string_view, const Tensor<T>&, const WriteOptions&);         \
  template void File::write_rows<T>(std::string_view, std::size_t, const Tensor<T>&);
APTK_H5_INSTANTIATE(float)
APTK_H5_INSTANTIATE(double)
APTK_H5_INSTANTIATE(std::int64_t)
APTK_H5_INSTANTIATE(std::uint8_t)
APTK_H5_INSTANTIATE(std::uint16_t)
#undef APTK_H5_INSTANTIATE

void write_atomically(const std::string& path, const std::function<void(File&)>& body) {
  AtomicOutput out(path);
  {
    File f = File::create(out.temporary_string());
    body(f);
    f.close();
  }
  out.commit();
}

}  // namespace aptk::h5
