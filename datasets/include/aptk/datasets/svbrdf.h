// A synthetic planar SVBRDF with known materials, the default input of
// `make demo` and the ground truth of many tests.
//
// K base materials (Lambertian plus a Blinn-Phong or Ward lobe) are laid out
// in a spatial pattern: a background, wavy stripes, and disks. A
// semi-transparent overlay (a tilted band, like tape on a card) covers part of
// every base material and is only ever seen mixed with what lies below it:
// texel = (1 - alpha) * base + alpha * overlay. This is the case that defeats
// clustering. The sample is sampled at every texel for L light directions x V
// view directions x RGB, optional multiplicative Gaussian noise, and stored
// with its ground truth (weights and per-material BRDF values).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/core/brdf_model.h"
#include "aptk/core/tensor.h"

namespace aptk::datasets {

struct SvbrdfOptions {
  int width = 96;             ///< Texels along x.
  int height = 96;            ///< Texels along y.
  int lights = 40;            ///< Light directions: a Fibonacci spiral on the hemisphere, theta <= 75 degrees.
  int views = 5;              ///< View directions: the normal, then a ring at 40 degrees.
  int materials = 3;          ///< Base materials, 2..6.
  bool overlay = true;        ///< Add the semi-transparent overlay as one more material.
  double overlay_alpha = 0.5; ///< Its opacity, in (0, 1).
  double noise = 0.01;        ///< Multiplicative Gaussian noise: value * (1 + noise N(0, 1)), clipped at 0 (1%: a calibrated HDR capture).
  std::uint64_t seed = 0;     ///< Noise and disk placement.

  void validate() const;
};

struct Material {
  std::string name;
  BrdfModel model;
  std::vector<double> params;
};

struct SvbrdfDataset {
  Tensor<float> data;        ///< (y, x, light, view, channel): BRDF values in 1/sr.
  Eigen::Matrix3Xd lights;   ///< 3 x L unit directions toward the lights (local frame, normal +z).
  Eigen::Matrix3Xd views;    ///< 3 x V unit directions toward the camera.
  std::vector<Material> materials;  ///< Base materials, then the overlay.
  Tensor<float> weights;     ///< (y, x, material): ground-truth blending weights; each texel sums to 1.
  Tensor<float> basis;       ///< (material, light, view, channel): each material's BRDF values.
  SvbrdfOptions options;
};

SvbrdfDataset make_svbrdf(const SvbrdfOptions& options);
/// Writes the layout of docs/file-format.md ("SVBRDF datasets") atomically.
void write_svbrdf(const SvbrdfDataset& dataset, const std::string& path, const std::string& command = "");
/// Reads a file written by write_svbrdf (ground truth included when present).
SvbrdfDataset read_svbrdf(const std::string& path);

/// An SVBRDF file (/svbrdf with /lights and /views) as the matrix the per-texel algorithms
/// (fits, materials, the shade tree) take: texels x (3 samples), RGB fastest, with the
/// sample directions and the ground truth when the file has it.
struct SvbrdfMatrix {
  Eigen::MatrixXd values;          ///< texels x 3S
  Eigen::Matrix3Xd wi, wo;         ///< 3 x S: the direction pairs, light-major
  Eigen::Matrix3Xd lights, views;  ///< the grid behind the samples: S = lights x views
  int height = 0, width = 0;
  Eigen::MatrixXd truth_weights;   ///< texels x materials, empty if absent
  std::vector<int> truth_labels;   ///< argmax of /truth/weights, empty if absent
  int truth_materials = 0;
  std::vector<std::string> truth_names;
};
/// Throws InputError naming a non-finite entry by its index (y, x, light, view, channel).
SvbrdfMatrix read_svbrdf_matrix(const std::string& path);

/// Fibonacci-spiral directions on the hemisphere up to max_theta (radians).
Eigen::Matrix3Xd hemisphere_directions(int count, double max_theta);

}  // namespace aptk::datasets
