// Fitting analytic BRDF models (aptk/core/brdf_model.h) to reflectance samples:
// one BRDF with Ceres' Levenberg-Marquardt (fit_brdf), every texel of an SVBRDF with the
// batched solver or Ceres (fit_svbrdf, FitSolver).
//
// Minimizes sum_s rho(w_s ||f(w_i,s, w_o,s; p) - v_s||^2) over the model's
// parameters p within their valid ranges (Ceres bounds), with rho an optional
// robust loss. Exponents and roughnesses (ParameterInfo::log_scale) are
// optimized as logarithms, which conditions the problem far better (the
// Lafortune exponent pitfall of the notes). Multi-start: the first start is
// `initial` (or the model's typical shape with colours from a non-negative
// linear solve), the others perturb the shape parameters log-uniformly within
// a factor of 10; the lowest cost wins. Start s uses seed stream s.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/algorithms/factorization.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/progress.h"
#include "aptk/core/status.h"

namespace aptk {

/// Samples of one BRDF: local unit directions and RGB BRDF values (1/sr).
struct BrdfSamples {
  Eigen::Matrix3Xd wi;
  Eigen::Matrix3Xd wo;
  Eigen::Matrix3Xd values;
  Eigen::VectorXd weights;  ///< Per-sample weights >= 0; empty = all 1.

  Eigen::Index size() const { return wi.cols(); }
  /// Throws InputError for unnormalized or below-horizon directions, non-finite
  /// values, mismatched sizes; `what` names the data in the message.
  void validate(std::string_view what) const;
};

enum class FitLoss { Squared, Huber, Cauchy, SoftLOne };
std::string_view to_string(FitLoss l) noexcept;
FitLoss parse_fit_loss(std::string_view s);

/// Where residuals are measured. Linear: f - v in 1/sr, so the peak of a glossy highlight
/// outweighs everything else. Log: log(1 + f cos th_i) - log(1 + v cos th_i), the compressed
/// error used for fits to measured BRDFs (Low et al. 2012; the loss Sztrajman et al. 2021
/// trained their networks with): a 1000 1/sr mirror peak and a 0.1 1/sr matte lobe count
/// alike. Negative measured values (noise) count as 0 there.
enum class FitSpace { Linear, Log };
std::string_view to_string(FitSpace s) noexcept;
FitSpace parse_fit_space(std::string_view s);

/// How fit_svbrdf solves its per-texel problems (fit_brdf always uses Ceres).
/// Batched: all texels share the sample directions, so their geometry and a coarse grid of
///   shape parameters (every term's shape on every direction, with colours by bounded least
///   squares) are computed once; each texel starts from its best grid points and is refined by a
///   bounded Levenberg-Marquardt with analytic derivatives on that shared geometry.
/// Ceres: one Ceres problem per texel (automatic differentiation, Ceres' bounded LM), each
///   started as fit_brdf starts: the typical shape and random perturbations of it.
enum class FitSolver { Batched, Ceres };
std::string_view to_string(FitSolver s) noexcept;
FitSolver parse_fit_solver(std::string_view s);

struct BrdfFitOptions {
  BrdfModel model = BrdfModel::parse("lambertian+ward");
  std::vector<double> initial;  ///< Empty: typical shape, colours by NNLS.
  /// Multi-start count (>= 1). fit_brdf and the Ceres solver: the typical shape, then random
  /// perturbations. The batched solver: `initial` if given, then the best local minima of its
  /// start grid.
  int starts = 4;
  FitSolver solver = FitSolver::Batched;  ///< fit_svbrdf only.
  /// Batched solver: points of the start grid (>= 1): every combination of cell centres over
  /// the shape parameters' ranges, or a Latin hypercube where that would leave fewer than 3
  /// values per parameter.
  int grid = 256;
  FitLoss loss = FitLoss::Squared;
  double loss_scale = 0.1;      ///< Robust-loss scale in units of the residual (1/sr, or log units).
  FitSpace space = FitSpace::Linear;
  int max_iterations = 200;
  double function_tolerance = 1e-15;
  double gradient_tolerance = 1e-15;
  double parameter_tolerance = 1e-13;
  std::uint64_t seed = 0;
  int threads = 0;            ///< fit_svbrdf: texels in parallel (0 = the OpenMP default).
  ProgressCallback progress;  ///< fit_svbrdf: after each block of texels; false cancels.

  void validate(const BrdfSamples& samples) const;
  OptionValues describe() const;
};

struct BrdfFit {
  BrdfModel model;
  std::vector<double> params;
  double cost = 0;        ///< 1/2 sum of (robustified) squared residuals at the solution, in the fit's space.
  double rms = 0;         ///< sqrt(mean over samples and channels of squared linear residuals), 1/sr.
  /// iterations: LM iterations of the winning start; status from Ceres' termination
  /// (convergence: Success, the iteration budget: NoConvergence, a failure: NumericalIssue);
  /// message: Ceres' own.
  Summary summary;
};

/// Throws InputError on invalid samples or options (e.g. fewer samples than
/// parameters: "3 samples x 3 channels = 9 residuals for 7 parameters ...").
BrdfFit fit_brdf(const BrdfSamples& samples, const BrdfFitOptions& options);

/// Per-texel fits over a registered SVBRDF: every texel shares the sample
/// directions; `values` is texels x (3 samples) with RGB fastest, as the rows of
/// an SVBRDF tensor (y, x, light, view, channel) unfolded with rows = texels.
struct SvbrdfFit {
  BrdfModel model;
  Eigen::MatrixXd params;       ///< texels x parameters
  Eigen::VectorXd rms;          ///< per texel, 1/sr
  Eigen::VectorXd cost;         ///< per texel, the minimized cost (as BrdfFit::cost)
  std::vector<Status> status;   ///< per texel
  int height = 0, width = 0;    ///< The texel grid (row-major), when known (files, the CLI); 0 otherwise.
  Summary summary;
};
/// Texels in parallel (options.threads), by options.solver; cancelled through options.progress,
/// the texels not reached then keep NaN parameters and Status::Cancelled. Throws InputError
/// naming the texel, sample and channel of a non-finite value.
SvbrdfFit fit_svbrdf(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const Eigen::MatrixXd& values,
                     const BrdfFitOptions& options);

/// The directions of every (light, view) pair of an SVBRDF, light-major.
void svbrdf_sample_directions(const Eigen::Matrix3Xd& lights, const Eigen::Matrix3Xd& views, Eigen::Matrix3Xd& wi,
                              Eigen::Matrix3Xd& wo);

/// Covariance sigma2 (J^T J)^{-1} of the fit's parameters in the internal
/// coordinates (logarithms of the log_scale parameters), J the Jacobian of the
/// residuals (in `space`) at `params`, slightly damped where the data leave a direction free.
Eigen::MatrixXd parameter_covariance(const BrdfModel& model, const std::vector<double>& params,
                                     const BrdfSamples& samples, double sigma2, FitSpace space = FitSpace::Linear);
std::vector<double> to_internal_parameters(const BrdfModel& model, const std::vector<double>& params);
std::vector<double> from_internal_parameters(const BrdfModel& model, const std::vector<double>& internal);

/// Colours by non-negative least squares for fixed shape parameters: every
/// colour entry of `params` is replaced. Returns the resulting rms.
double fit_colours(const BrdfModel& model, std::vector<double>& params, const BrdfSamples& samples);

}  // namespace aptk
