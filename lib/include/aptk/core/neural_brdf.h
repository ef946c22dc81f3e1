// Measured BRDFs stored as small neural networks (Sztrajman, Rainer, Ritschel
// and Weyrich 2021, "Neural BRDF representation and importance sampling").
//
// Each material is a 6-21-21-3 multilayer perceptron fitted by its authors to
// one measured isotropic BRDF. In the Keras layout they publish (out = x W + b,
// ReLU between layers):
//
//   f(x) = exp( relu( relu(x W1 + b1) W2 + b2 ) W3 + b3 ) - 1        (RGB, 1/sr)
//
// with x = (h, d) in Cartesian form: Rusinkiewicz's half vector with phi_h = 0,
// (sin theta_h, 0, cos theta_h), and the difference vector
// (sin theta_d cos phi_d, sin theta_d sin phi_d, cos theta_d) (half_difference.h).
//
// File format (JSON): {"sets": {SET: {MATERIAL: {"W1": 6x21, "b1": 21,
// "W2": 21x21, "b2": 21, "W3": 21x3, "b3": 3}}}}, matrices as nested arrays,
// rows first. Names a BRDF as "FILE.json:MATERIAL" or "FILE.json:SET/MATERIAL"
// (load_brdf, brdf_io.h).
#pragma once

#include <string>
#include <vector>

#include "aptk/core/brdf.h"
#include "aptk/core/half_difference.h"

namespace aptk {

class NeuralBrdf final : public Brdf {
 public:
  /// Weights in the layout above; throws InputError naming the layer whose shape is wrong.
  NeuralBrdf(std::string name, Eigen::MatrixXd W1, Eigen::VectorXd b1, Eigen::MatrixXd W2, Eigen::VectorXd b2,
             Eigen::MatrixXd W3, Eigen::VectorXd b3);

  std::string name() const override { return name_; }
  /// The network's value clamped at 0; zero below the horizon (the fits mean nothing there).
  Eigen::Vector3d eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const override;
  using Brdf::eval;
  /// The fits are not constrained to reciprocity.
  bool reciprocal() const override { return false; }

  /// The raw network output at half/difference angles (phi_h ignored), unclamped:
  /// what the authors' own evaluator returns, for checking against it.
  Eigen::Vector3d network(const HalfDiff& hd) const;

 private:
  Eigen::Vector3d forward(const Eigen::Matrix<double, 6, 1>& x) const;

  std::string name_;
  Eigen::MatrixXd W1t_, W2t_, W3t_;  // transposed: out = W^T x + b
  Eigen::VectorXd b1_, b2_, b3_;
};

struct NamedNeuralBrdf {
  std::string set;       ///< The "sets" key it came from (e.g. the database).
  std::string material;  ///< Its key within the set.
  std::shared_ptr<const NeuralBrdf> brdf;
};

/// Every material of a file, sets in file order and materials in file order within each.
/// Throws InputError naming the file and the key that is malformed.
std::vector<NamedNeuralBrdf> read_neural_brdfs(const std::string& path);

/// One material by "MATERIAL" (unique across sets) or "SET/MATERIAL"; the error lists what is there.
std::shared_ptr<const NeuralBrdf> read_neural_brdf(const std::string& path, const std::string& name);

}  // namespace aptk
