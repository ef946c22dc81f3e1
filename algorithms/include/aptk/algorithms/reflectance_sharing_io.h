// HDF5 layouts of reflectance sharing (docs/file-format.md): the images of a
// known shape, its geometry, and the shared-reflectance model.
#pragma once

#include <string>

#include "aptk/algorithms/reflectance_sharing.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// /geometry/positions, /geometry/normals (H x W x 3), /geometry/mask (H x W, int64 0/1).
void write_shape_geometry(h5::File& file, const ShapeGeometry& g);
ShapeGeometry read_shape_geometry(const h5::File& file);

/// /images (N x H x W x 3, float32 radiance), /lights and /views (N x 3), root attributes
/// light_colour and irradiance, and /specular (N x H x W) when the parts are given.
void write_shape_images(h5::File& file, const ShapeImages& images, int height, int width,
                        const std::string& prefix = "");
ShapeImages read_shape_images(const h5::File& file, const std::string& prefix = "");

void write_shared_reflectance(h5::File& file, const SharedReflectance& model);
/// Reads the model and rebuilds its interpolator.
SharedReflectance read_shared_reflectance(const h5::File& file);

}  // namespace aptk
