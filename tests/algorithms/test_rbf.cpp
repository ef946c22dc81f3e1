#include <gtest/gtest.h>

#include <cmath>

#include "../test_util.h"
#include "aptk/algorithms/rbf.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// The peer's test function (bench-peers/rbf_peer.py), smooth on [0, 1]^d.
VectorXd smooth(const MatrixXd& X) {
  VectorXd v(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const auto x = X.row(i);
    v(i) = std::exp(-(x.array() - 0.5).square().sum());
    if (X.cols() >= 3) v(i) += 0.5 * std::sin(M_PI * (x(0) + x(1) - x(2)));
  }
  return v;
}

double rms(const MatrixXd& a, const MatrixXd& b) { return std::sqrt((a - b).squaredNorm() / double(a.size())); }

constexpr RbfKernel kAll[] = {RbfKernel::Linear,       RbfKernel::ThinPlateSpline,     RbfKernel::Cubic,
                              RbfKernel::Quintic,      RbfKernel::Multiquadric,        RbfKernel::InverseMultiquadric,
                              RbfKernel::InverseQuadratic, RbfKernel::Gaussian,        RbfKernel::Wendland};

TEST(Rbf, InterpolatesExactlyAtTheCentres) {
  const MatrixXd Y = test::uniform(60, 3, 1);
  MatrixXd F(60, 2);
  F.col(0) = smooth(Y);
  F.col(1) = test::gaussian(60, 1, 2);  // rough values too: interpolation is exact whatever they are
  for (RbfKernel k : kAll) {
    RbfOptions o;
    o.kernel = k;
    o.epsilon = k == RbfKernel::Wendland ? 0.8 : 2.0;  // Wendland: support 1.25 covers the cube's neighbours
    const RbfInterpolator s(Y, F, o);
    EXPECT_LT((s(Y) - F).cwiseAbs().maxCoeff(), 1e-8) << to_string(k);
  }
}

TEST(Rbf, ReproducesPolynomialsUpToTheTailDegree) {
  const MatrixXd Y = test::uniform(80, 2, 3), X = test::uniform(200, 2, 4);
  auto poly = [](const MatrixXd& P, int degree) {
    VectorXd v = VectorXd::Constant(P.rows(), 0.7);
    if (degree >= 1) v += 1.3 * P.col(0) - 0.4 * P.col(1);
    if (degree >= 2) v += 0.9 * P.col(0).cwiseProduct(P.col(1)) - 2.0 * P.col(1).cwiseAbs2();
    return v;
  };
  for (auto [k, degree] : {std::pair{RbfKernel::ThinPlateSpline, 1}, std::pair{RbfKernel::Cubic, 1},
                           std::pair{RbfKernel::Quintic, 2}, std::pair{RbfKernel::Gaussian, 2},
                           std::pair{RbfKernel::Linear, 0}}) {
    RbfOptions o;
    o.kernel = k;
    o.degree = degree;
    o.epsilon = k == RbfKernel::Gaussian ? 6.0 : 1.0;  // a narrower Gaussian keeps the system well conditioned
    const RbfInterpolator s(Y, poly(Y, degree), o);
    // The lambdas vanish: the tail alone reproduces the polynomial everywhere.
    EXPECT_LT((s(X) - poly(X, degree)).cwiseAbs().maxCoeff(), 1e-7) << to_string(k) << " degree " << degree;
  }
}

TEST(Rbf, ErrorDecreasesAsCentresDensify) {
  const MatrixXd X = test::uniform(2000, 3, 9);
  const VectorXd fx = smooth(X);
  double prev = 1e9;
  for (int n : {50, 200, 800}) {
    const MatrixXd Y = test::uniform(n, 3, 10 + unsigned(n));
    const RbfInterpolator s(Y, smooth(Y), RbfOptions{});
    const double e = rms(s(X), fx);
    EXPECT_LT(e, 0.6 * prev) << n << " centres";
    prev = e;
  }
  EXPECT_LT(prev, 1e-2);
}

TEST(Rbf, RangeMarginBoundsLocalExtrapolationOffAThinSlice) {
  // Centres on a barely curved sheet (z = 1e-6 x^2): its z extent is not zero, so the local
  // linear tail keeps z and fits it to rounding noise; just off the sheet that tail is huge.
  const Eigen::Index n = 400;
  Eigen::MatrixXd c = test::uniform(n, 3, 11);
  Eigen::MatrixXd f(n, 1);
  for (Eigen::Index i = 0; i < n; ++i) {
    c(i, 2) = 1e-6 * c(i, 0) * c(i, 0);
    f(i, 0) = std::sin(3 * c(i, 0)) + c(i, 1) + 1e-3 * std::cos(40 * c(i, 0));
  }
  Eigen::MatrixXd q = test::uniform(50, 3, 12);
  q.col(2).setConstant(0.5);  // half the domain off the sheet
  RbfOptions o;
  o.kernel = RbfKernel::Linear;
  o.degree = 1;
  o.neighbors = 30;
  const Eigen::MatrixXd free = RbfInterpolator(c, f, o)(q);
  o.range_margin = 0.5;
  const Eigen::MatrixXd bounded = RbfInterpolator(c, f, o)(q);
  const double lo = f.minCoeff(), hi = f.maxCoeff();
  EXPECT_GT(free.cwiseAbs().maxCoeff(), 10 * (hi - lo));  // the failure the margin exists for
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    EXPECT_GE(bounded(i, 0), lo - 0.5 * (hi - lo) - 1e-12);
    EXPECT_LE(bounded(i, 0), hi + 0.5 * (hi - lo) + 1e-12);
  }
  // On the sheet the margin changes nothing: interpolation stays inside the range.
  o.range_margin = -1;
  const Eigen::MatrixXd on = RbfInterpolator(c, f, o)(c.topRows(20));
  o.range_margin = 0.5;
  EXPECT_LT((RbfInterpolator(c, f, o)(c.topRows(20)) - on).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Rbf, LocalEqualsGlobalWhenTheNeighbourhoodCoversEverything) {
  const MatrixXd Y = test::uniform(120, 4, 5), X = test::uniform(300, 4, 6);
  const VectorXd f = smooth(Y);
  for (RbfKernel k : {RbfKernel::ThinPlateSpline, RbfKernel::Gaussian, RbfKernel::Multiquadric}) {
    RbfOptions o;
    o.kernel = k;
    o.smoothing = 1e-6;
    const RbfInterpolator global(Y, f, o);
    o.neighbors = 500;  // more than the centres: every query sees all of them
    const RbfInterpolator local(Y, f, o);
    EXPECT_LT((global(X) - local(X)).cwiseAbs().maxCoeff(), 1e-7) << to_string(k);
  }
}

TEST(Rbf, LocalSolvesConvergeOnLargeProblemsAndAreThreadIndependent) {
  const MatrixXd Y = test::uniform(4000, 3, 7), X = test::uniform(500, 3, 8);
  RbfOptions o;
  o.neighbors = 40;
  o.threads = 1;
  const RbfInterpolator s1(Y, smooth(Y), o);
  o.threads = 2;
  const RbfInterpolator s2(Y, smooth(Y), o);
  const MatrixXd a = s1(X), b = s2(X);
  EXPECT_EQ((a - b).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LT(rms(a, smooth(X)), 2e-3);
}

TEST(Rbf, AxisScalingEqualsScaledCoordinates) {
  const MatrixXd Y = test::uniform(50, 2, 11), X = test::uniform(40, 2, 12);
  RbfOptions o;
  o.axis_scale = Eigen::Vector2d(3.0, 0.5);
  const RbfInterpolator scaled(Y, smooth(Y), o);
  RbfOptions plain;
  const RbfInterpolator manual(Y * o.axis_scale.asDiagonal(), smooth(Y), plain);
  EXPECT_LT((scaled(X) - manual(X * o.axis_scale.asDiagonal())).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(Rbf, SmoothingTradesExactnessForRegularity) {
  const MatrixXd Y = test::uniform(200, 2, 13);
  const VectorXd f = smooth(Y) + 0.05 * test::gaussian(200, 1, 14);
  RbfOptions o;
  const RbfInterpolator exact(Y, f, o);
  o.smoothing = 1.0;
  const RbfInterpolator smoothed(Y, f, o);
  EXPECT_LT((exact(Y) - f).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_GT(rms(smoothed(Y), f), 0.01);                  // no longer interpolates the noise
  EXPECT_LT(rms(smoothed(Y), smooth(Y)), rms(f, smooth(Y)));  // and is closer to the truth
}

TEST(Rbf, BadInputsAreNamed) {
  const MatrixXd Y = test::uniform(30, 3, 15);
  const VectorXd f = smooth(Y);
  auto message = [&](const MatrixXd& y, const MatrixXd& v, RbfOptions o) -> std::string {
    try {
      RbfInterpolator(y, v, o);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  MatrixXd dup = Y;
  dup.row(7) = dup.row(3);
  EXPECT_NE(message(dup, f, {}).find("centres 3 and 7 coincide"), std::string::npos);
  RbfOptions smooth_o;
  smooth_o.smoothing = 1e-3;
  EXPECT_EQ(message(dup, f, smooth_o), "");  // duplicates are fine when smoothing
  EXPECT_NE(message(Y.topRows(3), f.head(3), {}).find("has 4 terms"), std::string::npos);
  MatrixXd nan = Y;
  nan(4, 1) = std::nan("");
  EXPECT_NE(message(nan, f, {}).find("centre 4 has a non-finite"), std::string::npos);
  VectorXd fn = f;
  fn(5) = INFINITY;
  EXPECT_NE(message(Y, fn, {}).find("value at centre 5"), std::string::npos);
  RbfOptions o;
  o.kernel = RbfKernel::Cubic;
  o.degree = 0;
  EXPECT_NE(message(Y, f, o).find("needs degree >= 1"), std::string::npos);
  o = {};
  o.epsilon = 0;
  EXPECT_NE(message(Y, f, o).find("epsilon = 0"), std::string::npos);
  o = {};
  o.axis_scale = Eigen::Vector2d(1, 1);
  EXPECT_NE(message(Y, f, o).find("axis_scale has 2 entries"), std::string::npos);
  // An ill-posed system: a Gaussian so wide that the kernel matrix is numerically rank one.
  o = {};
  o.kernel = RbfKernel::Gaussian;
  o.epsilon = 1e-6;
  o.degree = -1;
  // Numerical failure is a status, not an exception: the interpolator says so and evaluates to NaN.
  EXPECT_EQ(message(Y, f, o), "");
  const RbfInterpolator singular(Y, f, o);
  EXPECT_EQ(singular.summary().status, Status::NumericalIssue);
  EXPECT_NE(singular.summary().message.find("raise RbfOptions::smoothing"), std::string::npos) << singular.summary().message;
  EXPECT_TRUE(singular(Y.topRows(2)).array().isNaN().all());
  EXPECT_THROW(parse_rbf_kernel("sinc"), InputError);
  EXPECT_EQ(parse_rbf_kernel("tps"), RbfKernel::ThinPlateSpline);
  const RbfInterpolator s(Y, f, {});
  EXPECT_THROW(s(MatrixXd::Zero(2, 2)), InputError);
}

TEST(Rbf, TailTermCounts) {
  EXPECT_EQ(rbf_tail_terms(5, -1), 0);
  EXPECT_EQ(rbf_tail_terms(5, 0), 1);
  EXPECT_EQ(rbf_tail_terms(5, 1), 6);
  EXPECT_EQ(rbf_tail_terms(3, 2), 10);
  EXPECT_EQ(rbf_tail_terms(4, 3), 35);
}

}  // namespace
}  // namespace aptk
