// Files of reflectance transformation images (docs/file-format.md):
//  - aptk's HDF5 layout under /rti (full precision, with the fit error and normals);
//  - PTM 1.2 (Malzbender and Gelb's "PTM File Format", version 1.2), formats PTM_FORMAT_LRGB
//    and PTM_FORMAT_RGB: an ASCII header (PTM_1.2, the format, width, height, six scales,
//    six integer biases) then bytes, rows from the bottom of the image up; a coefficient is
//    (byte - bias) * scale in units where 255 is the brightest displayed value;
//    LRGB: six coefficient bytes per pixel, then three colour bytes per pixel; RGB: a plane of
//    six bytes per pixel for red, then green, then blue;
//  - HSH RTI files (.rti, as RTIBuilder writes them and RTIViewer reads them): '#' comment lines,
//    then "3" (the file type), "width height bands", "terms basis_type element_size"
//    ("N 2 1": hemispherical harmonics, one byte per coefficient), then terms little-endian
//    float32 scales and as many biases, then rows from the bottom up, per pixel per band per
//    term a byte b: coefficient = b / 255 * scale + bias, values 0-1 displayed.
// Every reader checks sizes against the file before allocating and names what is wrong.
#pragma once

#include <string>

#include "aptk/algorithms/rti.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// /rti/coefficients (H x W x planes x T), /rti/colour (LRGB, H x W x 3), /rti/mask, /rti/error,
/// /rti/normals (H x W x 3), /rti/lights (N x 3); attributes basis, order, colour, the summary.
void write_rti(h5::File& file, const RtiFit& fit, const Eigen::Matrix3Xd& normals);
Rti read_rti(const h5::File& file);

/// PTM 1.2, written atomically; LRGB or RGB PTMs only (InputError for HSH).
void write_ptm(const std::string& path, const Rti& rti);
Rti read_ptm(const std::string& path);
/// HSH .rti, written atomically; HSH RGB only (InputError for a PTM).
void write_hsh_rti(const std::string& path, const Rti& rti);
Rti read_hsh_rti(const std::string& path);

/// Any of the three by the name's ending: .ptm, .rti, else HDF5 (FILE.h5).
Rti load_rti(const std::string& path);
/// A viewer file by the name's ending: .ptm (PTM 1.2) or .rti (HSH); InputError otherwise, and
/// for linear values (viewer files are display-encoded).
void save_rti(const std::string& path, const Rti& rti);

}  // namespace aptk
