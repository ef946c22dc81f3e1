// HDF5 layout of a transport matrix (docs/file-format.md): CSR by camera pixel
// (dual photography, scenes) or an H-matrix (symmetric photography), with the
// projector's and the camera's image sizes and view counts.
#pragma once

#include <Eigen/SparseCore>
#include <memory>

#include "aptk/algorithms/hmatrix/hmatrix.h"
#include "aptk/algorithms/hmatrix/hmatrix_io.h"
#include "aptk/core/h5file.h"

namespace aptk::acquisition {

struct TransportFile {
  Eigen::SparseMatrix<double, Eigen::RowMajor> T;  ///< camera pixels x projector pixels (CSR)
  std::shared_ptr<const HMatrix> H;                ///< or an H-matrix (then T is empty)
  int projector_width = 0, projector_height = 0, camera_width = 0, camera_height = 0;
  int projector_views = 1, camera_views = 1;

  Eigen::Index rows() const { return H ? H->rows() : T.rows(); }
  Eigen::Index cols() const { return H ? H->cols() : T.cols(); }
  /// T p: the camera images (every view) under the pattern p (every projector view).
  Eigen::VectorXd relight(const Eigen::VectorXd& pattern) const;
  /// T^T c: the dual image over the projectors' pixels for camera-side light c.
  Eigen::VectorXd dual(const Eigen::VectorXd& camera_light) const;
};

/// CSR: /transport/data (float64), /transport/indices (int64, projector pixel), /transport/indptr
/// (int64, camera pixels + 1). H-matrix: the H-matrix layout at the root (hmatrix_io.h) and
/// /transport's attribute format = "hmatrix". Attributes of /transport: shape, the image
/// sizes and the view counts.
void write_transport(h5::File& file, const TransportFile& t);
TransportFile read_transport(const h5::File& file);

}  // namespace aptk::acquisition
