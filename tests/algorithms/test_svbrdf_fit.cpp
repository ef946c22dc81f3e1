// Per-texel fits: the batched solver recovers planted parameters, reaches the Ceres solver's
// minima (or lower ones) in every fit space and loss, and its shape derivatives are exact.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "../../algorithms/src/brdf_shapes.h"
#include "aptk/algorithms/brdf_fit.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"
#include "aptk/datasets/svbrdf.h"

namespace aptk {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;

/// 8 lights x 6 views spread over the hemisphere (theta up to 70 degrees).
void directions(Eigen::Matrix3Xd& wi, Eigen::Matrix3Xd& wo) {
  svbrdf_sample_directions(datasets::hemisphere_directions(8, 1.2), datasets::hemisphere_directions(6, 1.2), wi, wo);
}

/// Texels of `model` with parameters drawn around `centre` (shapes within +-30%, colours
/// 0.3-1.7x), their values, and the parameters.
MatrixXd planted(const BrdfModel& model, const std::vector<double>& centre, Index texels, const Eigen::Matrix3Xd& wi,
                 const Eigen::Matrix3Xd& wo, double noise, MatrixXd& params) {
  const auto info = model.parameters();
  params.resize(texels, model.parameter_count());
  MatrixXd V(texels, 3 * wi.cols());
  Rng rng(7, 1);
  for (Index t = 0; t < texels; ++t) {
    std::vector<double> p = centre;
    for (std::size_t i = 0; i < p.size(); ++i)
      p[i] *= info[i].colour ? rng.uniform(0.3, 1.7) : rng.uniform(0.7, 1.3);
    for (std::size_t i = 0; i < p.size(); ++i) params(t, Index(i)) = p[i];
    for (Index s = 0; s < wi.cols(); ++s) {
      double rgb[3];
      model.eval(p.data(), wi.col(s).data(), wo.col(s).data(), rgb);
      for (int c = 0; c < 3; ++c) V(t, 3 * s + c) = rgb[c] * (1 + noise * rng.normal());
    }
  }
  return V;
}

struct Planted {
  const char* spec;
  std::vector<double> centre;
};

TEST(SvbrdfFitBatched, RecoversPlantedParametersOfEveryShapeKind) {
  Eigen::Matrix3Xd wi, wo;
  directions(wi, wo);
  // Ward and Cook-Torrance use the hand-written derivatives; Blinn-Phong and Lafortune the jets.
  const Planted cases[] = {
      {"lambertian+ward", {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18}},
      {"lambertian+cook-torrance", {0.4, 0.3, 0.2, 0.6, 0.5, 0.4, 0.25, 1.8}},
      {"lambertian+blinn-phong", {0.4, 0.3, 0.2, 0.5, 0.4, 0.3, 30}},
      {"lambertian+lafortune", {0.4, 0.3, 0.2, 0.5, 0.4, 0.3, -0.9, 15}},
  };
  for (const Planted& pc : cases) {
    const BrdfModel model = BrdfModel::parse(pc.spec);
    MatrixXd truth;
    const MatrixXd V = planted(model, pc.centre, 30, wi, wo, 0, truth);
    BrdfFitOptions o;
    o.model = model;
    const SvbrdfFit f = fit_svbrdf(wi, wo, V, o);
    for (Index t = 0; t < V.rows(); ++t) {
      EXPECT_EQ(f.status[std::size_t(t)], Status::Success) << pc.spec << " texel " << t;
      EXPECT_LT(f.rms(t), 1e-9) << pc.spec << " texel " << t;
      for (Index i = 0; i < truth.cols(); ++i)
        EXPECT_NEAR(f.params(t, i), truth(t, i), 1e-5 * std::max(1.0, std::fabs(truth(t, i))))
            << pc.spec << " texel " << t << " parameter " << i;
    }
  }
}

/// 1/2 sum of robustified squared residuals in the fit's space: the cost both solvers minimize.
double objective(const BrdfFitOptions& o, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const MatrixXd& V,
                 Index t, const MatrixXd& params) {
  std::vector<double> p(params.cols());
  for (Index i = 0; i < params.cols(); ++i) p[std::size_t(i)] = params(t, i);
  double cost = 0;
  for (Index s = 0; s < wi.cols(); ++s) {
    double rgb[3], n2 = 0;
    o.model.eval(p.data(), wi.col(s).data(), wo.col(s).data(), rgb);
    for (int c = 0; c < 3; ++c) {
      const double v = V(t, 3 * s + c), ci = wi(2, s);
      const double r = o.space == FitSpace::Log ? std::log1p(ci * rgb[c]) - std::log1p(ci * std::max(0.0, v)) : rgb[c] - v;
      n2 += r * r;
    }
    const double a2 = o.loss_scale * o.loss_scale;
    switch (o.loss) {
      case FitLoss::Squared: cost += 0.5 * n2; break;
      case FitLoss::Huber: cost += 0.5 * (n2 <= a2 ? n2 : 2 * o.loss_scale * std::sqrt(n2) - a2); break;
      case FitLoss::Cauchy: cost += 0.5 * a2 * std::log1p(n2 / a2); break;
      case FitLoss::SoftLOne: cost += a2 * (std::sqrt(1 + n2 / a2) - 1); break;
    }
  }
  return cost;
}

TEST(SvbrdfFitBatched, ReachesTheCeresMinimaInEverySpaceAndLoss) {
  Eigen::Matrix3Xd wi, wo;
  directions(wi, wo);
  const BrdfModel model = BrdfModel::parse("lambertian+cook-torrance");
  MatrixXd truth;
  // 5% noise and a few outliers: minima away from the truth, where the solvers could differ.
  MatrixXd V = planted(model, {0.4, 0.3, 0.2, 0.6, 0.5, 0.4, 0.25, 1.8}, 24, wi, wo, 0.05, truth);
  for (Index t = 0; t < V.rows(); t += 3) V(t, 3 * (t % wi.cols())) *= 4;
  struct Case {
    FitSpace space;
    FitLoss loss;
  };
  for (const Case c : {Case{FitSpace::Linear, FitLoss::Squared}, Case{FitSpace::Log, FitLoss::Squared},
                       Case{FitSpace::Linear, FitLoss::Huber}, Case{FitSpace::Linear, FitLoss::Cauchy}}) {
    BrdfFitOptions o;
    o.model = model;
    o.space = c.space;
    o.loss = c.loss;
    o.loss_scale = 0.05;
    BrdfFitOptions ceres = o;
    ceres.solver = FitSolver::Ceres;
    const SvbrdfFit batched = fit_svbrdf(wi, wo, V, o), reference = fit_svbrdf(wi, wo, V, ceres);
    for (Index t = 0; t < V.rows(); ++t) {
      const double cb = objective(o, wi, wo, V, t, batched.params), cr = objective(o, wi, wo, V, t, reference.params);
      EXPECT_LE(cb, cr * (1 + 1e-6) + 1e-14)
          << to_string(c.space) << " " << to_string(c.loss) << " texel " << t << ": batched " << cb << ", Ceres " << cr;
    }
  }
}

TEST(SvbrdfFitBatched, ShapeDerivativesAreExact) {
  Eigen::Matrix3Xd wi, wo;
  directions(wi, wo);
  const BrdfModel model = BrdfModel::parse("lambertian+ward+cook-torrance+blinn-phong");
  const detail::BrdfShapes fast(model, wi, wo), jets(model, wi, wo, true);
  ASSERT_EQ(fast.shape_parameters(), 4);
  const std::vector<double> q = {std::log(0.2), std::log(0.3), 1.7, std::log(25.0)};
  MatrixXd A, B, plus, minus;
  fast.evaluate(q.data(), A, true);
  jets.evaluate(q.data(), B, true);
  EXPECT_LT((A - B).cwiseAbs().maxCoeff(), 1e-11 * B.cwiseAbs().maxCoeff());
  const int T = fast.terms();
  for (int k = 0; k < fast.shape_parameters(); ++k) {
    std::vector<double> qp = q, qm = q;
    const double h = 1e-6;
    qp[std::size_t(k)] += h;
    qm[std::size_t(k)] -= h;
    fast.evaluate(qp.data(), plus, false);
    fast.evaluate(qm.data(), minus, false);
    const Eigen::VectorXd fd = (plus.col(fast.shape_term(k)) - minus.col(fast.shape_term(k))) / (2 * h);
    EXPECT_LT((fd - A.col(T + k)).norm(), 1e-6 * (1 + A.col(T + k).norm())) << "shape parameter " << k;
  }
}

TEST(SvbrdfFitBatched, SamplesOnTheHorizonAreZeroAsInTheModel) {
  Eigen::Matrix3Xd lights = datasets::hemisphere_directions(8, 1.2), wi, wo;
  lights.col(0) << 1, 0, 0;  // grazing: the model is 0 there (validation accepts z >= -1e-9)
  lights.col(1) << 0, -1, -1e-10;  // below it by less than the tolerance
  svbrdf_sample_directions(lights, datasets::hemisphere_directions(6, 1.2), wi, wo);
  for (const char* spec : {"lambertian+ward", "lambertian+cook-torrance", "lambertian+phong"}) {
    const BrdfModel model = BrdfModel::parse(spec);
    MatrixXd truth;
    std::vector<double> centre = model.typical_parameters();
    const MatrixXd V = planted(model, centre, 4, wi, wo, 0, truth);
    BrdfFitOptions o;
    o.model = model;
    const SvbrdfFit f = fit_svbrdf(wi, wo, V, o);
    for (Index t = 0; t < V.rows(); ++t) {
      EXPECT_EQ(f.status[std::size_t(t)], Status::Success) << spec << " texel " << t;
      EXPECT_LT(f.rms(t), 1e-9) << spec << " texel " << t;
    }
  }
}

TEST(SvbrdfFitBatched, ManyLobesStartFromALatinHypercube) {
  Eigen::Matrix3Xd wi, wo;
  directions(wi, wo);
  // Three Lafortune lobes: 6 shape parameters, so the start grid is a Latin hypercube, and
  // identical starting lobes (which would stay identical) are avoided.
  const BrdfModel model = BrdfModel::parse("lambertian+lafortune:3");
  MatrixXd truth;
  const MatrixXd V = planted(model, {0.3, 0.3, 0.3, 0.5, 0.4, 0.3, -1, 30, 0.2, 0.2, 0.2, -0.6, 4, 0.1, 0.1, 0.1, 0.8, 2},
                             12, wi, wo, 0.01, truth);
  BrdfFitOptions o;
  o.model = model;
  BrdfFitOptions ceres = o;
  ceres.solver = FitSolver::Ceres;
  const SvbrdfFit batched = fit_svbrdf(wi, wo, V, o), reference = fit_svbrdf(wi, wo, V, ceres);
  bool hypercube = false;
  for (const auto& [k, v] : batched.summary.options_used) hypercube |= k == "grid" && v == "256 points";
  EXPECT_TRUE(hypercube);
  // 1% noise: both reach the noise level; the batched fits are no worse on average.
  EXPECT_LT(batched.rms.mean(), 0.01 * V.cwiseAbs().mean() * 3);
  EXPECT_LE(batched.cost.sum(), 1.05 * reference.cost.sum());
}

TEST(SvbrdfFitBatched, BoundLimitedAndInvalidInputsAreReported) {
  Eigen::Matrix3Xd wi, wo;
  directions(wi, wo);
  // A mirror-sharp Ward lobe narrower than alpha's range allows ends on the bound: not Success.
  const BrdfModel ward = BrdfModel::parse("ward");
  MatrixXd truth;
  MatrixXd V = planted(ward, {0.3, 0.3, 0.3, 0.2}, 2, wi, wo, 0, truth);
  for (Index s = 0; s < wi.cols(); ++s) {  // a flat BRDF: the widest lobe the range allows
    for (int c = 0; c < 3; ++c) V(0, 3 * s + c) = 0.3;
  }
  BrdfFitOptions o;
  o.model = ward;
  const SvbrdfFit f = fit_svbrdf(wi, wo, V, o);
  EXPECT_EQ(f.status[0], Status::NoConvergence);
  EXPECT_DOUBLE_EQ(f.params(0, 3), 1.0);  // alpha at its upper bound
  EXPECT_EQ(f.status[1], Status::Success);
  V(1, 7) = std::nan("");
  try {
    fit_svbrdf(wi, wo, V, o);
    ADD_FAILURE() << "a NaN value was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("texel 1, sample 2, channel 1"), std::string::npos) << e.what();
  }
  o.grid = 0;
  EXPECT_THROW(fit_svbrdf(wi, wo, planted(ward, {0.3, 0.3, 0.3, 0.2}, 1, wi, wo, 0, truth), o), InputError);
}

}  // namespace
}  // namespace aptk
