// Scenes with dense but data-sparse, symmetric transport for coaxial rigs (the
// simulated rig of symmetric photography). Every device pixel (a projector pixel
// and the camera pixel sharing its ray) lands on the surface where its ray hits;
// light deposited there leaves as radiance through the surface operator R, so
//
//   T = P^T R P + S,
//
// with P (surface patches x device pixels) the bilinear footprints of the rays,
// R symmetric, and S the direct specular lobe between views: T = T^T by
// construction, as Helmholtz reciprocity makes a calibrated coaxial rig's.
//
//  Corner:     two perpendicular diffuse walls with a textured albedo rho; R is
//              radiosity with every bounce, R = (diag(1/rho) - F)^-1, F the point-to-patch
//              form factors between the walls (distances regularized by a quarter
//              patch so that patches at the crease stay bounded).
//  Subsurface: a flat translucent slab (Jensen et al.'s dipole, marble by default)
//              under a thin pigment layer of transmittance tau:
//              R = diag(tau) K diag(tau), K_st = R_d(|x_s - x_t|) area.
//
// The dense kernels (F, K) are held as H-matrices to kernel_eps, so scenes from
// 32 x 32 to 256 x 256 pixels per device and up to 9 devices render in
// milliseconds per pattern. Views: 1 looks head-on (at the corner's bisector);
// 2..9 take directions on a 3 x 3 grid, view_spacing degrees apart, centre first.
#pragma once

#include "aptk/core/eigen.h"
#include <Eigen/SparseCore>
#include <functional>
#include <memory>
#include <string>

#include "aptk/core/dipole.h"
#include "aptk/core/h5file.h"
#include "aptk/core/linear_operator.h"

namespace aptk {
class HMatrix;
}

namespace aptk::datasets {

enum class SymmetricSceneKind { Corner, Subsurface };
SymmetricSceneKind parse_symmetric_scene(const std::string& name);
std::string to_string(SymmetricSceneKind kind);

struct SymmetricSceneOptions {
  SymmetricSceneKind kind = SymmetricSceneKind::Corner;
  int width = 64, height = 64;  ///< Pixels per device, 8 .. 512.
  int views = 1;                ///< Coaxial projector-camera pairs, 1 .. 9.
  double view_spacing = 8;      ///< Degrees between neighbouring views, 0 .. 20.
  double albedo = 0.6;          ///< Corner: mean diffuse albedo, in (0, 0.9].
  double texture = 0.25;        ///< Relative contrast of the albedo or pigment texture, in [0, 0.9].
  double specular = 0.15;       ///< Albedo of the direct Phong lobe, >= 0 (0: none).
  double shininess = 40;        ///< Phong exponent of that lobe, >= 1.
  DipoleMaterial material{0.0021, 2.19, 1.3};  ///< Subsurface: marble (1/mm).
  double size_mm = 40;          ///< Subsurface: width of the slab (mm).
  double kernel_eps = 1e-7;     ///< H-matrix tolerance of the dense kernel.

  void validate() const;
};

/// The scene's transport T as a LinearOperator (T = T^T: apply_transpose is apply).
class SymmetricScene final : public LinearOperator {
 public:
  explicit SymmetricScene(const SymmetricSceneOptions& options);
  ~SymmetricScene();
  SymmetricScene(SymmetricScene&&) noexcept;

  const SymmetricSceneOptions& options() const noexcept { return options_; }
  /// Device pixels: views x height x width, view after view, each row-major.
  Eigen::Index pixels() const noexcept { return Eigen::Index(options_.views) * options_.width * options_.height; }
  Eigen::Index patches() const noexcept { return rho_.size(); }

  /// T X for X of pixels() rows (one light pattern per column).
  Eigen::MatrixXd apply(const Eigen::MatrixXd& X) const;
  Eigen::VectorXd apply(const Eigen::VectorXd& x) const;
  /// The whole transport (pixels() <= 16384).
  Eigen::MatrixXd dense() const;

  Eigen::Index rows() const override { return pixels(); }
  Eigen::Index cols() const override { return pixels(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  Eigen::MatrixXd to_dense() const override { return dense(); }
  std::string describe() const override;

 private:
  Eigen::MatrixXd surface(const Eigen::MatrixXd& E) const;  // R E
  SymmetricSceneOptions options_;
  Eigen::SparseMatrix<double> P_;         // patches x pixels
  Eigen::SparseMatrix<double> specular_;  // pixels x pixels
  Eigen::VectorXd rho_;                   // corner: albedo; subsurface: pigment transmittance
  std::unique_ptr<HMatrix> kernel_;       // F or K, patches x patches
};

/// The options as attributes of /symmetric_scene (what `sim:` rebuilds the scene from).
void write_symmetric_scene(h5::File& file, const SymmetricSceneOptions& options);
/// Throws InputError naming a missing or invalid attribute.
SymmetricSceneOptions read_symmetric_scene(const h5::File& file);

}  // namespace aptk::datasets
