// Writing a whole chunked dataset with its shuffle and deflate filters run on every thread.
// HDF5 runs a dataset's filters on one thread, and deflate dominated large writes (an
// acquired 9-view H-matrix spent 5 s there). Here the chunks are shuffled and deflated in
// parallel, each exactly as HDF5's own filters would (the shuffle's byte planes, then a zlib
// stream), and stored with H5Dwrite_chunk, so every HDF5 reader reads them as usual.
#pragma once

#include <hdf5.h>

#include <cstddef>

namespace aptk::h5::internal {

/// Writes every element of `dataset` from `data` (its full extent, row-major, in the file's
/// element type and byte order: no conversion). Returns false, having written nothing, unless
/// the dataset is chunked in blocks of whole rows with exactly the shuffle and deflate filters;
/// the caller then writes through H5Dwrite. Throws IoError when HDF5 refuses a chunk.
bool write_compressed_chunks(hid_t dataset, const void* data, std::size_t element_size, const char* where);

}  // namespace aptk::h5::internal
