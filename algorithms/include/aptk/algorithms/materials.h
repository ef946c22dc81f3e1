// Lensch-style material clustering (Lensch, Kautz, Goesele, Heidrich and Seidel
// 2001/2003): divisive clustering of texels into a few component materials,
// each an analytic BRDF (by default Lambertian plus a Lafortune lobe) fitted
// to all samples of its cluster with Levenberg-Marquardt, then every texel as
// a non-negative combination of the cluster BRDFs (the spatial blending weights).
//
//   1. One cluster holding every texel; fit its BRDF.
//   2. Split the cluster with the largest error: two parameter sets p +- d e,
//      e the principal eigenvector of the fit's parameter covariance
//      sigma^2 (J^T J)^{-1}, d = split_scale sqrt(lambda_max) (one standard deviation).
//   3. Reassign every texel to the cluster whose BRDF explains its samples with
//      the least squared error, refit every cluster; repeat refinement_iterations
//      times or until no label changes. Repeat from 2 until `clusters` clusters.
//   4. Project: per texel, non-negative least squares onto the cluster BRDFs.
//
// For registered data (all texels share the sample directions, as an SVBRDF
// tensor) the fit to all samples of a cluster equals, exactly, the fit to the
// cluster's mean reflectance weighted by its size, which is how it is computed;
// the within-cluster scatter enters sigma^2. When a split leaves one side
// empty, the second cluster is seeded instead by the worst-explained texel.
//
// Beyond the papers: errors, fits and assignments can be measured in the
// compressed space of fits to measured BRDFs (FitSpace::Log, brdf_fit.h). Lensch
// et al. clustered one object's texels, whose values span a range a linear error
// handles; a collection of measured materials spans four orders of magnitude
// (0.07 1/sr felt to 2500 1/sr car-paint peaks), and a linear error then clusters
// by the brightest highlights alone. The mean-equivalence above holds in either
// space (the mean is taken of the compressed values).
#pragma once

#include <cstdint>
#include <vector>

#include "aptk/algorithms/brdf_fit.h"
#include "aptk/algorithms/factorization.h"

namespace aptk {

struct LenschOptions {
  int clusters = 3;
  BrdfModel model = BrdfModel::parse("lambertian+lafortune");
  int refinement_iterations = 10;
  double split_scale = 1.0;
  int fit_starts = 3;
  FitSpace space = FitSpace::Linear;  ///< Where errors are measured (the papers: linear).
  std::uint64_t seed = 0;
  int threads = 0;
  ProgressCallback progress;

  void validate(Eigen::Index texels) const;
  OptionValues describe() const;
};

struct LenschResult {
  std::vector<std::vector<double>> materials;  ///< Parameters of each cluster's BRDF (model of the options).
  BrdfModel model;
  std::vector<int> labels;          ///< Cluster of every texel.
  Eigen::MatrixXd weights;          ///< texels x clusters, >= 0: the per-texel projection.
  Eigen::VectorXd projection_rms;   ///< per texel, after projection (1/sr)
  Eigen::VectorXd cluster_error;    ///< sum of squared errors of each cluster under its BRDF (in the options' space)
  std::vector<IterationRecord> history;  ///< One record per split: objective = total squared error.
  int height = 0, width = 0;        ///< The texel grid (row-major), when known (files, the CLI); 0 otherwise.
  Summary summary;
};

/// wi, wo: 3 x S directions shared by all texels; values: texels x 3S (RGB fastest).
LenschResult lensch_materials(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const Eigen::MatrixXd& values,
                              const LenschOptions& options);

}  // namespace aptk
