// Interreflection cancellation by inverse light transport (Seitz, Matsushita and Kutulakos
// 2005, "A theory of inverse light transport"). For a coaxial rig whose device pixels see
// distinct scene points, the transport is T = (I - A)^-1 A1: A1 (diagonal) is the direct
// transport, A (zero diagonal) one bounce between the points. Then diag(T^-1) = 1 / diag(A1),
// and their cancellation operator
//
//   C1 = diag(T^-1)^-1 T^-1
//
// takes any camera image L to its direct part L1 = C1 L: the light that reached the camera
// after one bounce. L - L1 is the interreflected part. T^-1 comes from an H-LU of an H-matrix
// transport (aptk acquire symmetric) or a dense LU (at most kMaxDensePixels pixels), and its
// diagonal from solves against blocks of the identity.
//
// Where pixels blur over neighbouring points (a footprint wider than a pixel), A1 is no longer
// diagonal and C1 is an approximation: its estimate of A1's diagonal absorbs part of the
// footprint, and negative direct values in the output say where.
//
// A colour transport (TransportFile::channels = 3) is split one channel at a time: each
// channel's block of rows is square on its own, with its own first bounce (the points'
// albedos differ by colour), so C1 is applied per channel.
#pragma once

#include "aptk/acquisition/transport_io.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk::acquisition {

struct InterreflectionOptions {
  double lu_eps = 1e-8;  ///< H-LU truncation tolerance (an H-matrix transport).
  int batch = 64;        ///< Identity columns solved at once for diag(T^-1).
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

struct InterreflectionSplit {
  Eigen::VectorXd direct;          ///< L1 = C1 L, camera values (every channel and view, as T's rows).
  Eigen::VectorXd indirect;        ///< L - L1.
  Eigen::VectorXd direct_transport;  ///< diag(A1) = 1 / diag(T^-1), per device pixel and channel.
  Eigen::Index negative_direct = 0;  ///< Pixels where L1 < 0 (footprints wider than a pixel, noise).
  double indirect_fraction = 0;      ///< ||L - L1||_1 / ||L||_1 over the image.
  Summary summary;
};

/// Dense transports up to this many pixels are inverted by LU; larger ones need an H-matrix.
constexpr Eigen::Index kMaxDensePixels = 8192;

/// `image`: camera values of every channel and view (T's rows), in T's units; InputError
/// unless each channel's block of T is square (a coaxial rig), T is stored as an H-matrix or
/// densely small enough, and the image fits.
InterreflectionSplit cancel_interreflections(const TransportFile& transport, const Eigen::VectorXd& image,
                                             const InterreflectionOptions& options = {});

}  // namespace aptk::acquisition
