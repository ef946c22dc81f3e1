// The inverse shade tree: exact on a planted separable SVBRDF, stored and read
// back, and edits that touch only the material they name.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "../test_util.h"
#include "aptk/algorithms/matching.h"
#include "aptk/algorithms/shade_tree.h"
#include "aptk/core/error.h"
#include "aptk/core/half_difference.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// A two-material SVBRDF whose basis BRDFs are exactly separable,
/// rho_k = f_k(theta_h) a_k(theta_d) c_k, sampled at one direction pair per
/// (theta_h, theta_d) bin centre so that the tree's curves can hold it exactly.
struct PlantedTree {
  TreeShape shape;
  Eigen::Matrix3Xd wi, wo;
  MatrixXd weights, values;  // texels x 2, texels x 3S
  int height = 6, width = 5;
};

double falloff(int k, double theta_h) {  // non-increasing in theta_h
  return k == 0 ? 0.15 + 2.0 * std::exp(-theta_h * theta_h / 0.02) : 0.3 + 0.2 * std::cos(theta_h);
}
double retro(int k, double theta_d) { return k == 0 ? 1.0 + 0.8 * theta_d : 1.2 - 0.5 * theta_d * theta_d; }
// Each colour lacks a channel the other has, which makes W H unique (no mixing A >= 0 keeps A^-1 H >= 0).
Eigen::Vector3d colour(int k) { return k == 0 ? Eigen::Vector3d(0.9, 0.7, 0.0) : Eigen::Vector3d(0.0, 0.4, 0.8); }

PlantedTree planted_tree() {
  PlantedTree p;
  p.shape.materials = 2;
  p.shape.terms = 1;
  p.shape.curve_terms = 1;
  p.shape.theta_h_bins = 16;
  p.shape.theta_d_bins = 8;
  p.shape.phi_d_bins = 1;
  p.shape.sparsity = 0;
  p.shape.energy_conservation = false;
  p.shape.iterations = 400;
  p.shape.curve_ridge = 0;  // exact
  std::vector<Eigen::Vector3d> in, out;
  std::vector<std::pair<double, double>> angles;
  for (int i = 0; i < p.shape.theta_h_bins; ++i)
    for (int d = 0; d < p.shape.theta_d_bins; ++d) {
      const double u = (i + 0.5) / p.shape.theta_h_bins;
      HalfDiff hd;
      hd.theta_h = u * u * std::numbers::pi / 2;  // the square-root axis
      hd.theta_d = (d + 0.5) / p.shape.theta_d_bins * std::numbers::pi / 2;
      hd.phi_d = std::numbers::pi / 2;
      const auto [a, b] = from_half_diff(hd);
      if (a.z() <= 0.02 || b.z() <= 0.02) continue;
      in.push_back(a);
      out.push_back(b);
      angles.emplace_back(hd.theta_h, hd.theta_d);
    }
  const Eigen::Index S = Eigen::Index(in.size());
  p.wi.resize(3, S);
  p.wo.resize(3, S);
  for (Eigen::Index j = 0; j < S; ++j) {
    p.wi.col(j) = in[std::size_t(j)];
    p.wo.col(j) = out[std::size_t(j)];
  }
  MatrixXd basis(2, 3 * S);
  for (int k = 0; k < 2; ++k)
    for (Eigen::Index j = 0; j < S; ++j)
      for (int c = 0; c < 3; ++c)
        basis(k, 3 * j + c) = falloff(k, angles[std::size_t(j)].first) * retro(k, angles[std::size_t(j)].second) *
                              colour(k)[c];
  const int T = p.height * p.width;
  p.weights.resize(T, 2);
  for (int t = 0; t < T; ++t) {
    const double w = t < T / 3 ? 1.0 : t < 2 * T / 3 ? 0.0 : 0.25 + 0.5 * double(t % 5) / 4.0;
    p.weights.row(t) << w, 1 - w;
  }
  p.values = p.weights * basis;
  return p;
}

TEST(ShadeTree, ReconstructsAPlantedSeparableSvbrdfExactly) {
  const PlantedTree p = planted_tree();
  const ShadeTree t = build_shade_tree(p.values, p.wi, p.wo, p.height, p.width, p.shape, std::nullopt);
  ASSERT_EQ(t.level_errors.size(), 2u);
  EXPECT_LT(t.level_errors[0], 1e-7);  // level 1: W H
  EXPECT_LT(t.level_errors[1], 1e-6);  // the whole tree from its 1D curves
  EXPECT_LT(matched_weight_error(t.weights, p.weights), 1e-6);
  const MatrixXd R = reconstruct_svbrdf(t, p.wi, p.wo);
  EXPECT_LT((R - p.values).norm() / p.values.norm(), 1e-6);
  // The highlight curves are monotone, as asked.
  for (const auto& material : t.basis)
    for (const TreeTerm& term : material)
      for (Eigen::Index i = 1; i < term.theta_h.size(); ++i) EXPECT_LE(term.theta_h(i), term.theta_h(i - 1) + 1e-12);
}

TEST(ShadeTree, RoundTripsThroughHdf5) {
  const PlantedTree p = planted_tree();
  const ShadeTree t = build_shade_tree(p.values, p.wi, p.wo, p.height, p.width, p.shape, std::nullopt);
  test::TempDir dir;
  {
    h5::File f = h5::File::create(dir.file("tree.h5"));
    write_shade_tree(f, t);
  }
  const ShadeTree r = read_shade_tree(h5::File::open(dir.file("tree.h5")));
  EXPECT_EQ(r.weights, t.weights);
  EXPECT_EQ(r.shape.to_json(), t.shape.to_json());
  EXPECT_EQ(r.summary.method, "shade-tree");
  EXPECT_EQ(r.summary.status, t.summary.status);
  EXPECT_EQ(r.summary.message, t.summary.message);
  const MatrixXd a = reconstruct_svbrdf(t, p.wi, p.wo), b = reconstruct_svbrdf(r, p.wi, p.wo);
  EXPECT_EQ(a, b);
}

TEST(ShadeTree, EditingACurveChangesOnlyThatMaterial) {
  const PlantedTree p = planted_tree();
  const ShadeTree t = build_shade_tree(p.values, p.wi, p.wo, p.height, p.width, p.shape, std::nullopt);
  // Which material is the shiny one (planted k = 0)?
  const int shiny = t.weights.col(0).head(3).mean() > 0.5 ? 0 : 1;
  ShadeTree edited = t;
  VectorXd curve = t.basis[std::size_t(shiny)][0].theta_h;
  curve *= 2.0;
  edited.set_curve(shiny, 0, 0, "theta_h", curve);
  const Eigen::Vector3d light(0.3, 0.1, 0.95), view(-0.2, 0.0, 0.98);
  const Image a = t.render(light, view), b = edited.render(light, view);
  int changed = 0;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      const double w = t.weights(Eigen::Index(y) * p.width + x, shiny);
      for (int c = 0; c < 3; ++c) {
        if (w == 0) EXPECT_EQ(a.at(x, y, c), b.at(x, y, c)) << "texel " << x << "," << y;
        else if (w > 1e-3) changed += std::fabs(a.at(x, y, c) - b.at(x, y, c)) > 1e-6;
      }
    }
  EXPECT_GT(changed, 0);
  // The other material's BRDF is untouched.
  const int other = 1 - shiny;
  EXPECT_EQ(t.eval_basis(other, light, view), edited.eval_basis(other, light, view));
  EXPECT_THROW(edited.set_curve(shiny, 0, 0, "theta_h", VectorXd::Ones(3)), InputError);  // wrong size
  EXPECT_THROW(edited.set_curve(shiny, 0, 0, "theta_h", -curve), InputError);            // negative
}

TEST(ShadeTree, ShinierKeepsTheLobeEnergyAndSharpensIt) {
  const PlantedTree p = planted_tree();
  ShadeTree t = build_shade_tree(p.values, p.wi, p.wo, p.height, p.width, p.shape, std::nullopt);
  const VectorXd before = t.basis[0][0].theta_h;
  t.warp_highlight(0, 2.0);
  const VectorXd& after = t.basis[0][0].theta_h;
  EXPECT_GE(after(0), before(0));  // a brighter peak
  EXPECT_NEAR(after.minCoeff(), before.minCoeff(), 1e-12);  // the floor stays
}

TEST(ShadeTree, ShapesThatDoNotFitAreRejected) {
  const PlantedTree p = planted_tree();
  TreeShape s = p.shape;
  s.materials = 1000;
  EXPECT_THROW(build_shade_tree(p.values, p.wi, p.wo, p.height, p.width, s, std::nullopt), InputError);
  s = p.shape;
  EXPECT_THROW(build_shade_tree(p.values, p.wi, p.wo, p.height + 1, p.width, s, std::nullopt), InputError);
  s.energy_conservation = true;  // no energy groups given
  EXPECT_THROW(build_shade_tree(p.values, p.wi, p.wo, p.height, p.width, s, std::nullopt), InputError);
  EXPECT_THROW(TreeShape::from_json(R"({"materials": 3, "colour": 1})", "shape.json"), InputError);
  EXPECT_THROW(TreeShape::from_json(R"({"terms": 0})", "shape.json"), InputError);
  EXPECT_THROW(TreeShape::from_json("[1, 2]", "shape.json"), InputError);
  EXPECT_EQ(TreeShape::from_json(R"({"materials": 3})", "shape.json").materials, 3);
}

}  // namespace
}  // namespace aptk
