// HDF5 layout of a transport matrix (docs/file-format.md): CSR by camera pixel,
// with the projector's and the camera's image sizes.
#pragma once

#include <Eigen/SparseCore>

#include "aptk/core/h5file.h"

namespace aptk::acquisition {

struct TransportFile {
  Eigen::SparseMatrix<double, Eigen::RowMajor> T;  ///< camera pixels x projector pixels
  int projector_width = 0, projector_height = 0, camera_width = 0, camera_height = 0;
};

/// /transport/data (float64), /transport/indices (int64, projector pixel), /transport/indptr
/// (int64, camera pixels + 1), attributes of /transport: shape and the image sizes.
void write_transport(h5::File& file, const TransportFile& t);
TransportFile read_transport(const h5::File& file);

}  // namespace aptk::acquisition
