// Fits of the dipole diffusion model (aptk/core/dipole.h, Jensen et al. 2001) to a measured
// radial fall-off: the diffuse reflectance R_d(r) around a point where light enters a
// translucent material (the seed's sections 1.4 and 2.4).
//
// Per channel the fit finds sigma_a and sigma_s' (and, unless the profile is calibrated in
// 1/length^2, a scale: exposure and source power are rarely known), by Levenberg-Marquardt
// (Ceres) on their logarithms within bounds, from the best point of a coarse grid. The
// fall-off spans decades, so by default each radius counts by its relative error
// (residuals of log values). Weyrich et al. (2006) instead take the total diffuse
// reflectance (albedo) from images and fit only the translucency 1/l = sigma_tr to the
// shape: give `albedo` and the reduced albedo alpha' follows from it, then sigma_tr.
//
// Profiles come from a table or from an image of a point of light (radial_profile):
// annuli of equal width around the spot's centre, each pixel's value averaged.
#pragma once

#include "aptk/core/eigen.h"
#include <vector>

#include "aptk/core/summary.h"

namespace aptk {

struct RadialProfile {
  Eigen::VectorXd radius;  ///< K radii (length units, e.g. mm), increasing, > 0
  Eigen::MatrixXd values;  ///< K x C measured values per channel
  Eigen::VectorXd counts;  ///< K samples averaged at each radius (weights; empty: all 1)
  void validate() const;
};

struct RadialProfileOptions {
  double pixel_size = 1;        ///< length per pixel (the profile's radii are in this unit)
  Eigen::Vector2d centre{-1, -1};  ///< the spot's centre (x right, y down, pixels); negative: found
  double min_radius = 1.5;      ///< pixels: inside, the spot's own footprint (and saturation) dominates
  double max_radius = 0;        ///< pixels; 0: to the nearest image edge
  double bin_width = 1;         ///< pixels per annulus
  void validate() const;
};

/// The profile of a point of light in an image (P x C values, row-major, linear). The centre,
/// when not given, is the intensity-weighted centroid of the pixels above half the peak.
/// Throws InputError when no annulus holds a positive value.
/// `usable` (P, empty: all) leaves out pixels such as saturated ones.
RadialProfile radial_profile(const Eigen::MatrixXd& image, int height, int width,
                             const RadialProfileOptions& options = {}, Eigen::Vector2d* centre = nullptr,
                             const std::vector<char>& usable = {});

struct DipoleFitOptions {
  double eta = 1.3;               ///< relative index of refraction (skin, milk, marble: 1.3-1.5)
  bool absolute = false;          ///< the values are R_d in 1/length^2; false: a scale per channel is fitted
  bool relative_errors = true;    ///< residuals of log values; false: of values (weighted by count)
  /// Weyrich et al.: each channel's total diffuse reflectance R_d (from images); then only
  /// sigma_tr (and the scale) are fitted. Empty: sigma_a and sigma_s' both from the shape.
  Eigen::VectorXd albedo;
  double min_coefficient = 1e-5;  ///< bounds of sigma_a and sigma_s' (1/length)
  double max_coefficient = 1e4;
  double floor = 0;               ///< values at or below this are not fitted (noise, black level)
  int max_iterations = 200;
  void validate(Eigen::Index channels) const;
  OptionValues describe() const;
};

struct DipoleChannelFit {
  double sigma_a = 0, sigma_s_prime = 0;  ///< 1/length
  double scale = 1;                       ///< measured = scale * R_d (1 when absolute)
  double sigma_tr = 0;                    ///< effective transport coefficient sqrt(3 sigma_a sigma_t')
  double mean_free_path = 0;              ///< l = 1 / sigma_tr (Weyrich et al.'s translucency is 1 / l)
  double reduced_albedo = 0;              ///< alpha' = sigma_s' / sigma_t'
  double total_reflectance = 0;           ///< R_d integrated over the plane
  double rms_error = 0;                   ///< of the residuals fitted (log or linear)
  int samples = 0;                        ///< radii fitted
  bool at_bound = false;                  ///< a coefficient ended on its bound
};

struct DipoleFit {
  std::vector<DipoleChannelFit> channels;
  double eta = 1.3;
  Summary summary;
};

DipoleFit fit_dipole(const RadialProfile& profile, const DipoleFitOptions& options = {});

}  // namespace aptk
