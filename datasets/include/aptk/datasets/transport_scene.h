// Scenes with ground-truth projector-to-camera transports for the simulated rig.
//
//  Direct: the projector lights a textured, tilted plane the camera sees; each
//          camera pixel receives light from the few projector pixels its surface
//          point blurs over (a small Gaussian footprint), scaled by the texture's
//          albedo and the cosine; a disk-shaped occluder casts a shadow (no light),
//          and a second, nearer plane strip creates an occlusion boundary.
//  Refractive: a glass-like region maps projector pixels to displaced camera
//          pixels (a caustic-like permutation), elsewhere as Direct.
// Sizes from 8 x 8 to 1024 x 768 projector pixels; the camera has its own size.
// In colour (channels = 3) the albedo is tinted: checker squares alternate warm and
// cool, the nearer strip is green and the glass blue, so every channel's transport
// differs from the others' in more than a scale.
#pragma once

#include "aptk/core/eigen.h"
#include <Eigen/SparseCore>
#include <cstdint>
#include <string>

namespace aptk::datasets {

enum class TransportScene { Direct, Refractive };

struct TransportSceneOptions {
  TransportScene scene = TransportScene::Direct;
  int projector_width = 64, projector_height = 64;
  int camera_width = 64, camera_height = 64;
  double blur = 0.6;   ///< Footprint standard deviation in projector pixels.
  int channels = 1;    ///< Camera channels: 1, or 3 for an RGB camera.
  std::uint64_t seed = 0;

  void validate() const;
};

/// (channels x camera pixels) x projector pixels, one block of rows per channel (R first),
/// non-negative; row sums are at most about 1.
Eigen::SparseMatrix<double> make_transport_scene(const TransportSceneOptions& options);

TransportScene parse_transport_scene(const std::string& name);

}  // namespace aptk::datasets
