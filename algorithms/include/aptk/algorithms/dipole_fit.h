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
// The light may be a point (the profile is R_d(r)), a thin line (the line-spread function
// L(u) = integral of R_d over the line, at distance u from it) or a lit half-plane (the edge
// response E(x) = integral of R_d over the half-plane, at distance x into the dark side;
// what a path tracer renders well and a projector shows easily). In polar coordinates about
// the observed point, L(u) = int_u^inf 2 r R_d(r) / sqrt(r^2 - u^2) dr and
// E(x) = int_x^inf 2 r arccos(x / r) R_d(r) dr, evaluated with r = x + w^2 by composite
// Simpson's rule in w out to `integration_extent` times the profile's largest distance.
//
// Profiles come from a table or from an image (radial_profile: annuli of equal width around a
// spot's centre; line_profile: column means across a vertical line or edge).
#pragma once

#include "aptk/core/eigen.h"
#include <string>
#include <vector>

#include "aptk/core/dipole.h"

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

enum class FalloffGeometry {
  Point,  ///< R_d(r) around a point of light
  Line,   ///< L(u) across a thin line of light
  Edge,   ///< E(x) into the dark side of a lit half-plane
};
FalloffGeometry parse_falloff_geometry(const std::string& name);  ///< point, line or edge
const char* to_string(FalloffGeometry g) noexcept;

/// The model's value at distance r for a geometry (R_d, L or E); `extent` bounds the
/// integrals of L and E (distances beyond contribute nothing).
double dipole_falloff(FalloffGeometry geometry, const DipoleMaterial& material, double r, double extent);

/// The profile across a vertical line or edge of light in an image (P x C, row-major): each
/// column's mean, at |x - x0| pixel_size. x0 (pixels) when >= 0, else found: the brightest
/// column's centroid above half its peak (Line) or where the column means cross half-way from
/// the dark to the lit level (Edge; the lit side is the brighter one, only the dark side is kept).
/// Columns closer than min_radius are left out.
RadialProfile line_profile(const Eigen::MatrixXd& image, int height, int width, FalloffGeometry geometry,
                           const RadialProfileOptions& options = {}, double* x0 = nullptr);

struct DipoleFitOptions {
  FalloffGeometry geometry = FalloffGeometry::Point;
  /// Line and Edge: integrate out to this many times the profile's largest distance (the same
  /// reach for every channel, and for DipoleFit::value).
  double integration_extent = 10;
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
  FalloffGeometry geometry = FalloffGeometry::Point;
  double extent = 0;  ///< Line, Edge: the integrals' reach (the profile's units)
  /// The fitted model at distance r for channel c (scale included), in the profile's geometry.
  double value(std::size_t channel, double r) const;
  Summary summary;
};

DipoleFit fit_dipole(const RadialProfile& profile, const DipoleFitOptions& options = {});

}  // namespace aptk
