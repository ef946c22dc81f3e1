// Inputs and outputs of photometric stereo: image sets (a list file or a folder
// of images under known lights), light files, and the result's HDF5 layout
// (docs/file-format.md), which `aptk share` reads as a known shape with its images.
#pragma once

#include <string>
#include <vector>

#include "aptk/algorithms/basis_brdf_stereo.h"
#include "aptk/algorithms/photometric_stereo.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// How image code values map to radiance.
enum class ImageEncoding {
  Auto,    ///< 8-bit PNG: sRGB; 16-bit PNG, PFM, EXR: linear
  Srgb,    ///< decode the sRGB curve
  Linear,  ///< values are linear already
};
ImageEncoding parse_image_encoding(const std::string& name);

struct ImageSetOptions {
  ImageEncoding encoding = ImageEncoding::Auto;
  std::string lights;  ///< Lights file; empty: lights.txt beside the list or in the folder, or its parent.
  std::string mask;    ///< Mask image; empty: the list's mask line, or a file named *mask* in the folder.
  bool read_lights = true;  ///< false: images alone (light calibration), lights left empty.
};

/// Images of one view under N lights, decoded to linear radiance.
struct ImageSet {
  int height = 0, width = 0;
  ShapeImages images;            ///< radiance (P x 3 each), lights, views (0, 0, 1)
  std::vector<char> mask;        ///< P (all 1 without a mask)
  
  std::vector<std::string> files;
  std::string lights_file, mask_file;
};

/// `source` is a list file (optional first line N, then N image names, then optionally the mask's,
/// names relative to the list; without N, a last name with "mask" in it is the mask) or a folder
/// (its images in natural order, a file named *mask* as the mask). A file named *mask* is never
/// taken for an image. Images are 8/16-bit PNG, PFM or EXR, all of one size. Throws InputError
/// naming the file.
ImageSet read_image_set(const std::string& source, const ImageSetOptions& options = {});

/// One image decoded to linear radiance as read_image_set decodes each of its images (under
/// Auto, 8-bit PNG is sRGB); channels as in the file.
Image read_linear_image(const std::string& path, ImageEncoding encoding = ImageEncoding::Auto);
/// The image's colour channels as a P x C matrix (row-major pixels; an alpha channel of gray +
/// alpha or RGBA images left out). InputError for NaN or infinite values, naming `path`.
Eigen::MatrixXd colour_values(const Image& image, const std::string& path);
/// A mask image of the given size: 1 where the mean of its colour channels exceeds 0.5.
std::vector<char> read_mask_image(const std::string& path, int height, int width);

/// Light directions, one "x y z" per line, optionally after a first line with their count
/// (normalized on reading). Throws InputError naming the file and line.
Eigen::Matrix3Xd read_lights_file(const std::string& path);
/// The same layout, written atomically.
void write_lights_file(const std::string& path, const Eigen::Matrix3Xd& lights);

/// /geometry (positions, normals, mask), /albedo (H x W x 3), /depth (H x W), /lights_used,
/// /residual, /light_intensities (N), /light_gradients (N x 2), the images equalized: each divided
/// by its light's irradiance (/images, /lights, /views), and the summary on /geometry.
void write_photometric_stereo(h5::File& file, const PhotometricStereoResult& result, const ImageSet& set);

/// Basis-BRDF photometric stereo (basis_brdf_stereo.h) under /basis: weights (H x W x (K+1) x 3,
/// the last "material" each pixel's own Lambertian albedo),
/// materials/<k> (parameters, attribute model), residual and lambertian_residual (H x W),
/// history, the summary. The caller writes its normals and depth as the file's /geometry.
void write_basis_brdf_stereo(h5::File& file, const BasisBrdfStereoResult& result, int height, int width);

}  // namespace aptk
