#include "h5_recipe.h"

#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <stdexcept>

namespace aptk::fuzz {
namespace {

enum Kind : std::uint8_t { kDataset = 0, kAttribute = 1, kGroup = 2 };
enum Type : std::uint8_t { kF64, kF32, kI64, kI32, kU8, kU16, kVarString, kFixedString, kTypes };
enum Layout : std::uint8_t { kContiguous = 0, kChunked = 1, kCompact = 2 };

constexpr std::uint64_t kMaxWrittenBytes = std::uint64_t(4) << 20;  // larger: header only
constexpr std::uint64_t kMaxDimension = std::uint64_t(1) << 48;
constexpr std::size_t kMaxEncodedBytes = std::size_t(64) << 10;     // values kept per seed object

// --- decoding ---------------------------------------------------------------

class ByteReader {
 public:
  ByteReader(const std::uint8_t* data, std::size_t size) : p_(data), end_(data + size) {}
  bool empty() const { return p_ >= end_; }
  std::uint8_t u8() { return empty() ? 0 : *p_++; }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64 && !empty(); shift += 7) {
      const std::uint8_t b = *p_++;
      v |= std::uint64_t(b & 0x7f) << shift;
      if (!(b & 0x80)) break;
    }
    return v;
  }
  std::string bytes(std::uint64_t n) {
    n = std::min<std::uint64_t>(n, std::uint64_t(end_ - p_));
    std::string s(reinterpret_cast<const char*>(p_), std::size_t(n));
    p_ += n;
    return s;
  }

 private:
  const std::uint8_t* p_;
  const std::uint8_t* end_;
};

struct Record {
  Kind kind = kDataset;
  std::string path, attribute;
  Type type = kF64;
  std::vector<hsize_t> dims;
  Layout layout = kContiguous;
  std::string data;
};

Record read_record(ByteReader& in) {
  Record r;
  r.kind = Kind(in.u8() % 3);
  r.path = in.bytes(in.u8());
  if (r.kind == kAttribute) r.attribute = in.bytes(in.u8());
  if (r.kind == kGroup) return r;
  r.type = Type(in.u8() % kTypes);
  const int rank = in.u8() % 5;
  for (int i = 0; i < rank; ++i) r.dims.push_back(hsize_t(std::min(in.varint(), kMaxDimension)));
  if (r.kind == kDataset) r.layout = Layout(in.u8() % 3);
  r.data = in.bytes(in.varint());
  return r;
}

/// Owns one HDF5 identifier.
struct Id {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  ~Id() {
    if (id >= 0) close(id);
  }
  explicit operator bool() const { return id >= 0; }
};

bool is_string(Type t) { return t == kVarString || t == kFixedString; }

hid_t numeric_file_type(Type t) {
  switch (t) {
    case kF64: return H5T_IEEE_F64LE;
    case kF32: return H5T_IEEE_F32LE;
    case kI64: return H5T_STD_I64LE;
    case kI32: return H5T_STD_I32LE;
    case kU8: return H5T_STD_U8LE;
    default: return H5T_STD_U16LE;
  }
}

hid_t numeric_memory_type(Type t) {
  switch (t) {
    case kF64: return H5T_NATIVE_DOUBLE;
    case kF32: return H5T_NATIVE_FLOAT;
    case kI64: return H5T_NATIVE_INT64;
    case kI32: return H5T_NATIVE_INT32;
    case kU8: return H5T_NATIVE_UINT8;
    default: return H5T_NATIVE_UINT16;
  }
}

std::size_t numeric_bytes(Type t) {
  switch (t) {
    case kF64: case kI64: return 8;
    case kF32: case kI32: return 4;
    case kU8: return 1;
    default: return 2;
  }
}

/// Number of values, or 0 with `overflow` set when it does not fit in 62 bits.
std::uint64_t element_count(const std::vector<hsize_t>& dims, bool& overflow) {
  unsigned __int128 n = 1;
  for (hsize_t d : dims) {
    n *= d;
    if (n > (unsigned __int128)(1) << 62) {
      overflow = true;
      return 0;
    }
  }
  overflow = false;
  return std::uint64_t(n);
}

std::vector<std::string> split_strings(const std::string& data) {
  std::vector<std::string> pieces;
  std::size_t start = 0;
  while (start <= data.size()) {
    const std::size_t end = std::min(data.find('\n', start), data.size());
    pieces.push_back(data.substr(start, end - start));
    start = end + 1;
  }
  return pieces;
}

/// The group `path`, created with its parents when missing.
void ensure_group(hid_t file, const std::string& path) {
  if (path.empty() || path == "/") return;
  if (H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0) return;
  Id lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl.id, 1);
  Id g(H5Gcreate2(file, path.c_str(), lcpl.id, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
}

/// A string type and the values to write for `count` strings (variable: char*; fixed: bytes).
struct StringValues {
  hid_t type = -1;
  std::vector<std::string> values;
  std::vector<const char*> pointers;
  std::string fixed;
  const void* buffer() const { return pointers.empty() ? static_cast<const void*>(fixed.data()) : pointers.data(); }
};

bool make_strings(const Record& r, std::uint64_t count, StringValues& out) {
  if (count > (std::uint64_t(1) << 16)) return false;
  // One string is the whole data (JSON and other text keep their newlines); arrays split at '\n'.
  const std::vector<std::string> pieces = count == 1 ? std::vector<std::string>{r.data} : split_strings(r.data);
  out.values.resize(count);
  std::size_t longest = 1;
  for (std::uint64_t i = 0; i < count; ++i) {
    out.values[i] = pieces[i % pieces.size()];
    longest = std::max(longest, out.values[i].size());
  }
  out.type = H5Tcopy(H5T_C_S1);
  H5Tset_cset(out.type, H5T_CSET_UTF8);
  if (r.type == kVarString) {
    H5Tset_size(out.type, H5T_VARIABLE);
    for (const std::string& s : out.values) out.pointers.push_back(s.c_str());
  } else {
    H5Tset_size(out.type, longest);
    out.fixed.assign(count * longest, '\0');
    for (std::uint64_t i = 0; i < count; ++i) std::memcpy(&out.fixed[i * longest], out.values[i].data(), out.values[i].size());
  }
  return true;
}

std::string repeated(const std::string& data, std::uint64_t bytes) {
  std::string out(bytes, '\0');
  if (!data.empty())
    for (std::uint64_t i = 0; i < bytes; ++i) out[i] = data[i % data.size()];
  return out;
}

/// What a dataset and an attribute record both need: the dataspace, the file and memory
/// types, and (when written) the values.
struct Payload {
  Id space{-1, H5Sclose};
  StringValues strings;
  Id string_type{-1, H5Tclose};
  std::string numbers;  // numeric values, the record's data repeated to fill them
  hid_t file_type = -1, memory_type = -1;
  std::uint64_t count = 0, bytes = 0;
  const void* values() const { return strings.type >= 0 ? strings.buffer() : numbers.data(); }
};

/// False when the record cannot be written (its shape overflows, too many strings).
bool make_payload(const Record& r, std::uint64_t max_strings_or_values, Payload& p) {
  bool overflow = false;
  p.count = element_count(r.dims, overflow);
  if (overflow || p.count > max_strings_or_values) return false;
  p.space.id = r.dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(int(r.dims.size()), r.dims.data(), nullptr);
  if (!p.space) return false;
  if (is_string(r.type)) {
    if (!make_strings(r, p.count, p.strings)) return false;
    p.string_type.id = p.strings.type;
    p.file_type = p.memory_type = p.strings.type;
    p.bytes = p.strings.values.size() * 16;
  } else {
    p.file_type = numeric_file_type(r.type);
    p.memory_type = numeric_memory_type(r.type);
    p.bytes = p.count * numeric_bytes(r.type);
    if (p.bytes <= kMaxWrittenBytes) p.numbers = repeated(r.data, p.bytes);
  }
  return true;
}

void write_dataset(hid_t file, const Record& r) {
  Payload p;
  if (r.path.empty() || !make_payload(r, UINT64_MAX, p)) return;
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  const bool all_positive = !r.dims.empty() && std::all_of(r.dims.begin(), r.dims.end(), [](hsize_t d) { return d > 0; });
  if (r.layout == kChunked && all_positive) {
    // Chunks of up to 4096 along the last axis and 16 along the others: a million tiny
    // chunks would make HDF5 itself slow, which is not what the harnesses look for.
    std::vector<hsize_t> chunk(r.dims.size());
    for (std::size_t i = 0; i < chunk.size(); ++i)
      chunk[i] = std::min<hsize_t>(r.dims[i], i + 1 == chunk.size() ? 4096 : 16);
    H5Pset_chunk(dcpl.id, int(chunk.size()), chunk.data());
    H5Pset_shuffle(dcpl.id);
    H5Pset_deflate(dcpl.id, 1);
  } else if (r.layout == kCompact && p.bytes <= 32000 && !is_string(r.type)) {
    H5Pset_layout(dcpl.id, H5D_COMPACT);
  }
  Id lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl.id, 1);
  Id dset(H5Dcreate2(file, r.path.c_str(), p.file_type, p.space.id, lcpl.id, dcpl.id, H5P_DEFAULT), H5Dclose);
  // Larger than kMaxWrittenBytes: the header alone claims the values.
  if (dset && p.count > 0 && p.bytes <= kMaxWrittenBytes)
    H5Dwrite(dset.id, p.memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.values());
}

void write_attribute(hid_t file, const Record& r) {
  Payload p;
  if (r.attribute.empty() || !make_payload(r, 8192, p)) return;
  const std::string object = r.path.empty() ? "/" : r.path;
  ensure_group(file, object);
  Id obj(H5Oopen(file, object.c_str(), H5P_DEFAULT), H5Oclose);
  if (!obj || H5Aexists(obj.id, r.attribute.c_str()) != 0) return;
  Id attr(H5Acreate2(obj.id, r.attribute.c_str(), p.file_type, p.space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (attr && p.count > 0) H5Awrite(attr.id, p.memory_type, p.values());
}

// --- encoding ---------------------------------------------------------------

void put_varint(std::vector<std::uint8_t>& out, std::uint64_t v) {
  do {
    std::uint8_t b = v & 0x7f;
    v >>= 7;
    out.push_back(b | (v ? 0x80 : 0));
  } while (v);
}

void put_string(std::vector<std::uint8_t>& out, const std::string& s) {
  const std::size_t n = std::min<std::size_t>(s.size(), 255);
  out.push_back(std::uint8_t(n));
  out.insert(out.end(), s.begin(), s.begin() + std::ptrdiff_t(n));
}

/// The recipe type of an HDF5 type, or kTypes when a recipe cannot hold it.
Type recipe_type(hid_t type) {
  const std::size_t size = H5Tget_size(type);
  switch (H5Tget_class(type)) {
    case H5T_FLOAT: return size == 4 ? kF32 : kF64;
    case H5T_INTEGER: {
      const bool is_signed = H5Tget_sign(type) == H5T_SGN_2;
      if (size == 1) return is_signed ? kI32 : kU8;
      if (size == 2) return is_signed ? kI32 : kU16;
      if (size == 4) return is_signed ? kI32 : kI64;
      return kI64;
    }
    case H5T_STRING: return H5Tis_variable_str(type) > 0 ? kVarString : kFixedString;
    default: return kTypes;
  }
}

/// Reads the values of a dataset or attribute into a recipe's data bytes.
template <typename ReadFn>
std::string encoded_values(Type type, hid_t file_type, std::uint64_t count, ReadFn read) {
  if (count == 0) return {};
  if (type == kVarString) {
    std::vector<char*> values(count, nullptr);
    Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mem.id, H5T_VARIABLE);
    H5Tset_cset(mem.id, H5Tget_cset(file_type));
    std::string joined;
    if (read(mem.id, values.data()) >= 0)
      for (std::uint64_t i = 0; i < count; ++i) {
        if (i) joined += '\n';
        if (values[i]) joined += values[i];
        std::free(values[i]);
      }
    return joined;
  }
  if (type == kFixedString) {
    const std::size_t size = H5Tget_size(file_type);
    std::string buffer(count * size, '\0');
    std::string joined;
    if (read(file_type, buffer.data()) >= 0)
      for (std::uint64_t i = 0; i < count; ++i) {
        if (i) joined += '\n';
        joined += std::string(buffer.c_str() + i * size, strnlen(buffer.c_str() + i * size, size));
      }
    return joined;
  }
  const std::uint64_t bytes = count * numeric_bytes(type);
  if (bytes > kMaxEncodedBytes) return {};
  std::string buffer(bytes, '\0');
  if (read(numeric_memory_type(type), buffer.data()) < 0) return {};
  return buffer;
}

std::vector<hsize_t> extent(hid_t space) {
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> dims(std::size_t(std::max(rank, 0)));
  if (rank > 0) H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  return dims;
}

struct Encoder {
  hid_t file;
  std::vector<std::uint8_t> out;

  void header(Kind kind, const std::string& path, const std::string& attribute, Type type,
              const std::vector<hsize_t>& dims) {
    out.push_back(kind);
    put_string(out, path);
    if (kind == kAttribute) put_string(out, attribute);
    out.push_back(type);
    out.push_back(std::uint8_t(std::min<std::size_t>(dims.size(), 4)));
    for (std::size_t i = 0; i < std::min<std::size_t>(dims.size(), 4); ++i) put_varint(out, dims[i]);
  }
  void data(const std::string& bytes) {
    put_varint(out, bytes.size());
    out.insert(out.end(), bytes.begin(), bytes.end());
  }

  void attributes(hid_t obj, const std::string& path) {
    struct Ctx { Encoder* self; std::string path; };
    Ctx ctx{this, path};
    hsize_t index = 0;
    H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_NATIVE, &index,
                [](hid_t loc, const char* name, const H5A_info_t*, void* p) -> herr_t {
                  auto& c = *static_cast<Ctx*>(p);
                  Id attr(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose);
                  Id type(H5Aget_type(attr.id), H5Tclose);
                  Id space(H5Aget_space(attr.id), H5Sclose);
                  const Type t = recipe_type(type.id);
                  if (t == kTypes) return 0;
                  const std::vector<hsize_t> dims = extent(space.id);
                  bool overflow = false;
                  const std::uint64_t count = element_count(dims, overflow);
                  c.self->header(kAttribute, c.path, name, t, dims);
                  c.self->data(encoded_values(t, type.id, count, [&](hid_t mem, void* buf) {
                    return H5Aread(attr.id, mem, buf);
                  }));
                  return 0;
                },
                &ctx);
  }

  void object(const std::string& path) {
    Id obj(H5Oopen(file, path.c_str(), H5P_DEFAULT), H5Oclose);
    if (!obj) return;
    if (H5Iget_type(obj.id) == H5I_DATASET) {
      Id type(H5Dget_type(obj.id), H5Tclose);
      Id space(H5Dget_space(obj.id), H5Sclose);
      Id dcpl(H5Dget_create_plist(obj.id), H5Pclose);
      const Type t = recipe_type(type.id);
      if (t == kTypes) return;
      const std::vector<hsize_t> dims = extent(space.id);
      bool overflow = false;
      const std::uint64_t count = element_count(dims, overflow);
      header(kDataset, path, "", t, dims);
      const H5D_layout_t layout = H5Pget_layout(dcpl.id);
      out.push_back(layout == H5D_CHUNKED ? kChunked : layout == H5D_COMPACT ? kCompact : kContiguous);
      data(encoded_values(t, type.id, count, [&](hid_t mem, void* buf) {
        return H5Dread(obj.id, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
      }));
    } else {
      out.push_back(kGroup);
      put_string(out, path);
    }
    attributes(obj.id, path);
  }
};

}  // namespace

void write_h5_recipe(const std::uint8_t* data, std::size_t size, const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  Id file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!file) return;
  ByteReader in(data, size);
  for (int records = 0; !in.empty() && records < 256; ++records) {
    const Record r = read_record(in);
    switch (r.kind) {
      case kDataset: write_dataset(file.id, r); break;
      case kAttribute: write_attribute(file.id, r); break;
      case kGroup: ensure_group(file.id, r.path); break;
    }
  }
}

std::vector<std::uint8_t> recipe_of(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file) throw std::runtime_error("cannot open " + path + " as HDF5");
  Encoder enc{file.id, {}};
  enc.attributes(file.id, "/");
  std::vector<std::string> names;
  H5Lvisit(file.id, H5_INDEX_NAME, H5_ITER_INC,
           [](hid_t, const char* name, const H5L_info_t*, void* p) -> herr_t {
             static_cast<std::vector<std::string>*>(p)->push_back(std::string("/") + name);
             return 0;
           },
           &names);
  for (const std::string& name : names) enc.object(name);
  return enc.out;
}

}  // namespace aptk::fuzz
