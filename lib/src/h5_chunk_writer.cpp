#include "h5_chunk_writer.h"

#include <zlib.h>

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <vector>

#include "aptk/core/error.h"
#include "h5_handle.h"

namespace aptk::h5::internal {

namespace {

/// HDF5's shuffle: byte j of element i goes to position j n + i (n elements).
void shuffle(const unsigned char* in, unsigned char* out, std::size_t n, std::size_t size) {
  for (std::size_t j = 0; j < size; ++j)
    for (std::size_t i = 0; i < n; ++i) out[j * n + i] = in[i * size + j];
}

}  // namespace

bool write_compressed_chunks(hid_t dataset, const void* data, std::size_t element_size, const char* where) {
  const Handle dcpl(H5Dget_create_plist(dataset), H5Pclose);
  const Handle space(H5Dget_space(dataset), H5Sclose);
  if (dcpl.get() < 0 || space.get() < 0 || H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return false;
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 1) return false;
  const std::size_t order = std::size_t(rank);
  std::vector<hsize_t> dims(order), chunk(order);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  if (H5Pget_chunk(dcpl.get(), rank, chunk.data()) != rank) return false;
  // Whole rows only: a chunk is then one contiguous run of the data.
  for (int a = 1; a < rank; ++a)
    if (chunk[std::size_t(a)] != dims[std::size_t(a)]) return false;
  // Exactly shuffle, then deflate.
  if (H5Pget_nfilters(dcpl.get()) != 2) return false;
  unsigned level = 0;
  for (unsigned f = 0; f < 2; ++f) {
    unsigned flags = 0, cd[4] = {0, 0, 0, 0};
    std::size_t ncd = 4;
    const H5Z_filter_t id = H5Pget_filter2(dcpl.get(), f, &flags, &ncd, cd, 0, nullptr, nullptr);
    if (f == 0 && id != H5Z_FILTER_SHUFFLE) return false;
    if (f == 1 && (id != H5Z_FILTER_DEFLATE || ncd < 1)) return false;
    if (f == 1) level = cd[0];
  }
  std::size_t row = element_size;  // bytes per row along axis 0
  for (int a = 1; a < rank; ++a) row *= std::size_t(dims[std::size_t(a)]);
  const std::size_t rows = std::size_t(dims[0]), per_chunk = std::size_t(chunk[0]);
  const std::size_t chunks = (rows + per_chunk - 1) / per_chunk, chunk_bytes = per_chunk * row;
  const auto* bytes = static_cast<const unsigned char*>(data);
  // In waves of a few chunks per thread: compressed together, then written in order.
  const std::size_t wave = std::min<std::size_t>(chunks, 4 * std::size_t(std::max(1, omp_get_max_threads())));
  std::vector<std::unique_ptr<unsigned char[]>> shuffled(wave), packed(wave);
  const uLong bound = compressBound(uLong(chunk_bytes));
  for (std::size_t k = 0; k < wave; ++k) {
    shuffled[k].reset(new unsigned char[chunk_bytes]);
    packed[k].reset(new unsigned char[bound]);
  }
  std::vector<uLongf> packed_size(wave);
  std::vector<int> status(wave);
  std::vector<unsigned char> last;
  if (rows % per_chunk) last.assign(chunk_bytes, 0);  // the last chunk is stored whole, padded with the fill value 0
  for (std::size_t first = 0; first < chunks; first += wave) {
    const std::size_t count = std::min(wave, chunks - first);
#pragma omp parallel for schedule(dynamic, 1)
    for (std::size_t k = 0; k < count; ++k) {
      const std::size_t c = first + k, begin = c * per_chunk, have = std::min(per_chunk, rows - begin);
      const unsigned char* in = bytes + begin * row;
      if (have < per_chunk) {  // only the last chunk: `last` has one user
        std::memcpy(last.data(), in, have * row);
        in = last.data();
      }
      shuffle(in, shuffled[k].get(), chunk_bytes / element_size, element_size);
      packed_size[k] = bound;
      status[k] = compress2(packed[k].get(), &packed_size[k], shuffled[k].get(), uLong(chunk_bytes), int(level));
    }
    for (std::size_t k = 0; k < count; ++k) {
      if (status[k] != Z_OK) throw IoError(detail::concat(where, ": deflate failed (zlib error ", status[k], ")"));
      std::vector<hsize_t> offset(order, 0);
      offset[0] = hsize_t((first + k) * per_chunk);
      // As HDF5 does: deflate is optional, and a chunk it would not shrink is stored shuffled
      // only, the mask's bit 1 saying that filter 1 was skipped.
      const bool shrunk = packed_size[k] <= chunk_bytes;
      const herr_t e = shrunk ? H5Dwrite_chunk(dataset, H5P_DEFAULT, 0, offset.data(), std::size_t(packed_size[k]), packed[k].get())
                              : H5Dwrite_chunk(dataset, H5P_DEFAULT, 1u << 1, offset.data(), chunk_bytes, shuffled[k].get());
      if (e < 0) throw IoError(detail::concat(where, ": write failed (chunk ", first + k, " of ", chunks, ")"));
    }
  }
  return true;
}

}  // namespace aptk::h5::internal
