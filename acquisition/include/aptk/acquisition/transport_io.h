// Transports on disk (docs/file-format.md, "Transports"): CSR by camera pixel (dual
// photography, scenes), an H-matrix (symmetric photography) or a dense matrix
// (/transport/T: transports rendered by other programs), with the projector's and
// the camera's image sizes, view counts and whether the rig is coaxial.
#pragma once

#include <memory>
#include <string>

#include "aptk/core/eigen.h"
#include <Eigen/SparseCore>

#include "aptk/algorithms/hmatrix/hmatrix.h"
#include "aptk/algorithms/hmatrix/hmatrix_io.h"
#include "aptk/core/data_matrix.h"
#include "aptk/core/h5file.h"
#include "aptk/core/linear_operator.h"

namespace aptk::acquisition {

enum class TransportFormat { Csr, HMatrix, Dense, Scene };
std::string_view to_string(TransportFormat f) noexcept;

/// A transport with the geometry of the rig it belongs to. A colour camera's transport stacks
/// one camera-pixel plane per channel (R, G, B) over the same projector pixels: its rows are
/// channels x camera views x camera pixels, channel first, so that T p is the colour image and
/// each channel's block of rows is that channel's transport.
struct TransportFile {
  /// camera values (every channel and view) x projector pixels (every view): a SparseOperator
  /// (CSR), an HMatrix, a DenseOperator or a procedural scene.
  std::shared_ptr<const LinearOperator> T;
  TransportFormat format = TransportFormat::Csr;
  int projector_width = 0, projector_height = 0, camera_width = 0, camera_height = 0;
  int projector_views = 1, camera_views = 1;
  int channels = 1;  ///< Camera channels: 1 or 3 (RGB).
  /// Projector view v and camera view v share their rays (beam splitters): T is symmetric.
  bool coaxial = false;

  /// A CSR transport (format Csr).
  static TransportFile csr(Eigen::SparseMatrix<double, Eigen::RowMajor> T);
  /// An H-matrix transport (format HMatrix).
  static TransportFile hmatrix(HMatrix H);

  Eigen::Index rows() const { return T ? T->rows() : 0; }
  Eigen::Index cols() const { return T ? T->cols() : 0; }
  /// The CSR matrix, or null when the transport is stored otherwise.
  const Eigen::SparseMatrix<double, Eigen::RowMajor>* sparse() const;
  /// The H-matrix, or null.
  const HMatrix* h_matrix() const;
  /// T p: the camera images (every channel and view) under the pattern p (every projector view).
  Eigen::VectorXd relight(const Eigen::VectorXd& pattern) const;
  /// The dual image over the projectors' pixels for camera-side light c (rows() values): one
  /// plane of cols() values per channel, channel k being T_k^T c_k (T^T c for one channel).
  Eigen::VectorXd dual(const Eigen::VectorXd& camera_light) const;
  /// One projector's and one camera's pixels (rows first) of a multi-view rig.
  Eigen::Index projector_pixels() const { return Eigen::Index(projector_width) * projector_height; }
  Eigen::Index camera_pixels() const { return Eigen::Index(camera_width) * camera_height; }
  /// Rows of one channel: every camera view's pixels.
  Eigen::Index channel_rows() const { return camera_pixels() * camera_views; }
  /// The image of camera `camera_view` (channels planes of its pixels) when projector
  /// `projector_view` shows `pattern` (its pixels) and the other projectors are black.
  /// InputError for a view or size out of range.
  Eigen::VectorXd relight_view(const Eigen::VectorXd& pattern, int projector_view, int camera_view) const;
  /// The dual image over projector `projector_view`'s pixels (channels planes) when camera
  /// `camera_view` emits `light` (its pixels, the same in every channel, or one plane per
  /// channel) and the other cameras are dark; up to one scale (pixel etendue).
  Eigen::VectorXd dual_view(const Eigen::VectorXd& light, int camera_view, int projector_view) const;
  /// Channel k's transport alone (its block of rows; channels 1, the same rig): a copy for
  /// CSR and dense storage, the channel's row-tree node for an H-matrix (the layout
  /// symmetric photography writes). The transport itself for one channel. InputError for a
  /// channel out of range, a procedural scene, or an H-matrix whose rows do not keep the
  /// channels apart.
  TransportFile channel(int k) const;
  /// InputError unless the sizes and views agree with T's shape (`where` names the source).
  void validate(const std::string& where) const;
};

/// CSR: /transport/data (float64), /transport/indices (int64, projector pixel), /transport/indptr
/// (int64, rows + 1). H-matrix: the H-matrix layout at the root (hmatrix_io.h) and
/// /transport's attribute format = "hmatrix". Dense: /transport/T (camera x projector pixels,
/// float32 or float64). Attributes of /transport: format, shape, projector_size, camera_size,
/// projector_views, camera_views, channels (1 when absent), coaxial. A procedural scene is stored by its parameters
/// instead (aptk/datasets/symmetric_scene.h): InputError here.
void write_transport(h5::File& file, const TransportFile& t);
/// Validates every size and index (InputError naming what is wrong).
TransportFile read_transport(const h5::File& file);
/// What the simulated rig renders from: a stored transport, or the procedural scene of a file
/// written by `aptk dataset symmetric` (/symmetric_scene, coaxial).
TransportFile read_simulation_source(const std::string& path);

/// A matrix for the matrix-free algorithms (truncated SVD and PCA, NMF), from a spec: a
/// transport file named alone (CSR, dense or H-matrix: rows are camera pixels, and the grid is
/// the camera's when it has one view), else a dataset, unfolded as load_data_matrix does, in
/// memory at its stored precision (float32 stays float32) or, when it holds more than
/// `memory_bytes` as stored (0: no limit), streamed from the file in blocks (H5MatrixOperator).
/// `row_major`: in memory as the file stores it, row-major and without a transposed copy
/// (k-means reads whole rows); otherwise column-major.
struct MatrixSource {
  std::shared_ptr<const LinearOperator> op;
  DataSource source;
  bool streamed = false;
};
MatrixSource open_matrix_source(const std::string& spec, const DataMatrixOptions& options = {},
                                std::size_t memory_bytes = 0, bool row_major = false);

}  // namespace aptk::acquisition
