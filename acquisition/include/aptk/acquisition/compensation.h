// Radiometric compensation: the projector pattern that makes a camera see a chosen image
// on a coloured, textured, interreflecting scene, through its measured transport T.
//
//   minimize ||T_vc p - c||^2 + lambda ||p||^2   subject to   black <= p <= white,
//
// where T_vc is the block of T from projector view v to camera view c. Because the whole
// transport is used (not a per-pixel colour mixing matrix), interreflections, blur and
// subsurface light are compensated too: the inverse-light-transport route of Wetzstein
// and Bimber (2007), with the projector's range as bounds instead of clipping afterwards.
// The bounded solve is the spectral projected gradient (bounded_least_squares.h), so it
// runs matrix-free on CSR, H-matrix, dense and procedural transports.
#pragma once

#include "aptk/acquisition/transport_io.h"
#include "aptk/algorithms/bounded_least_squares.h"

namespace aptk::acquisition {

struct CompensationOptions {
  int projector_view = 0;        ///< The projector that shows the pattern (the others stay black).
  int camera_view = 0;           ///< The camera that should see the target.
  double black = 0.0;            ///< The projector's range: the darkest and brightest pixel values.
  double white = 1.0;
  double regularization = 0.0;   ///< lambda, in units of ||T_vc||_F^2 / projector pixels (>= 0).
  int max_iterations = 500;
  double tolerance = 1e-6;       ///< Projected-gradient stopping rule (BoundedLeastSquaresOptions).
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

struct Compensation {
  Eigen::VectorXd pattern;       ///< Projector pixels, rows first, in [black, white].
  Eigen::VectorXd predicted;     ///< Camera pixels: T_vc pattern, what the camera will see.
  double relative_error = 0;     ///< ||predicted - target|| / ||target||.
  /// The same over the camera pixels the projector can reach (see unreachable_pixels):
  /// how well the pattern does where something can be done.
  double reachable_relative_error = 0;
  /// The same for the best uniform pattern (one grey level for every projector pixel): what
  /// projecting without compensation achieves at best, for comparison.
  double uniform_relative_error = 0;
  double uniform_level = 0;
  Eigen::VectorXd uniform_predicted;  ///< The camera image under that uniform pattern.
  /// Camera pixels the projector cannot reach: the target is brighter than the image under
  /// a white pattern, or darker than the one under a black pattern.
  Eigen::Index unreachable_pixels = 0;
  Eigen::Index at_black = 0, at_white = 0;  ///< Projector pixels on their bounds.
  std::vector<double> objective;            ///< Per iteration.
  Summary summary;
};

/// `target`: camera view pixels (camera_width x camera_height, rows first; one such plane
/// per channel of an RGB transport, which then compensates the colours in one least-squares
/// problem for the one projector pattern), in the transport's radiance units (what `aptk relight` writes in linear PFM). InputError for a
/// view, a size or a value that does not fit.
Compensation compensate(const TransportFile& transport, const Eigen::VectorXd& target,
                        const CompensationOptions& options = {});

/// The block T_vc of a transport as an operator (projector view v's pixels to camera view c's,
/// every channel's plane of them).
class TransportViewOperator final : public LinearOperator {
 public:
  TransportViewOperator(const TransportFile& t, int projector_view, int camera_view);
  Eigen::Index rows() const override { return t_.camera_pixels() * t_.channels; }
  Eigen::Index cols() const override { return t_.projector_pixels(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  std::optional<double> squared_norm() const override;
  std::string describe() const override;

 private:
  const TransportFile& t_;
  int pv_, cv_;
};

}  // namespace aptk::acquisition
