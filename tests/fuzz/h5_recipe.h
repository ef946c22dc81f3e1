// A fuzzer's bytes read as the description of an HDF5 file (a "recipe"), so that
// libFuzzer mutates what aptk's readers look at (names, types, shapes, attribute
// values, numbers) rather than HDF5's own binary format, which libhdf5 parses.
//
// A recipe is a sequence of records, read until the bytes run out:
//
//   kind    u8       0 dataset, 1 attribute, 2 group (modulo 3)
//   path    u8 n, n bytes   object path; an attribute then has  u8 n, n bytes  its name
//   type    u8       float64 float32 int64 int32 uint8 uint16 string (variable) string (fixed), modulo 8
//   rank    u8       0..4 (modulo 5); then one LEB128 varint per dimension
//   layout  u8       datasets only: contiguous, chunked, compact (modulo 3)
//   data    varint n, n bytes   repeated to fill the values (strings: split at '\n')
//
// A dataset whose values would exceed 4 MiB is written without its data (the header
// claims what the dimensions say, as a hostile or damaged file may), so the readers'
// checks against the file's size are exercised without a large file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace aptk::fuzz {

/// Writes the HDF5 file described by `data` to `path`, replacing it. Records that HDF5
/// refuses (a name that collides, a dimension it cannot store) are skipped; never throws.
void write_h5_recipe(const std::uint8_t* data, std::size_t size, const std::string& path);

/// The recipe of an existing HDF5 file: every group, dataset and attribute with its values,
/// so that files written by aptk seed the corpora. Throws std::runtime_error if unreadable.
std::vector<std::uint8_t> recipe_of(const std::string& path);

}  // namespace aptk::fuzz
