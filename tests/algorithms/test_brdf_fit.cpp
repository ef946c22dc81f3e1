#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "../test_util.h"
#include "aptk/algorithms/brdf_fit.h"
#include "aptk/algorithms/materials.h"
#include "aptk/algorithms/matching.h"
#include "aptk/algorithms/nnls.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"
#include "aptk/datasets/brdf_collection.h"
#include "aptk/datasets/svbrdf.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

TEST(Nnls, KktConditionsHoldOnRandomProblems) {
  for (unsigned seed = 1; seed <= 30; ++seed) {
    const MatrixXd A = test::gaussian(40, 8, seed);
    const VectorXd b = test::gaussian(40, 1, seed + 100);
    const NnlsResult r = nnls(A, b);
    ASSERT_EQ(r.summary.status, Status::Success);
    const VectorXd g = A.transpose() * (A * r.x - b);  // gradient of 1/2 ||Ax - b||^2
    const double tol = 1e-10 * (A.norm() * b.norm() + 1);
    for (int j = 0; j < 8; ++j) {
      ASSERT_GE(r.x(j), 0.0);
      if (r.x(j) > 0)
        ASSERT_LT(std::fabs(g(j)), tol) << "seed " << seed;
      else
        ASSERT_GT(g(j), -tol) << "seed " << seed;
    }
  }
}

TEST(Nnls, RecoversAPlantedNonnegativeSolution) {
  const MatrixXd A = test::uniform(50, 6, 3);
  VectorXd x(6);
  x << 0.5, 0, 1.5, 0, 0.2, 3;
  const NnlsResult r = nnls(A, A * x);
  EXPECT_LT((r.x - x).norm(), 1e-10);
}

TEST(Nnls, WarmStartsReachTheSameSolution) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const MatrixXd A = test::gaussian(60, 25, seed);
    const VectorXd b = test::gaussian(60, 1, seed + 50);
    const MatrixXd Q = A.transpose() * A;
    const VectorXd q = A.transpose() * b;
    const NnlsResult cold = nnls_normal(Q, q);
    // A nearby problem's solution, and an arbitrary non-negative vector.
    const VectorXd near = nnls_normal(Q, q + 0.05 * test::gaussian(25, 1, seed + 7)).x;
    const VectorXd arbitrary = test::uniform(25, 1, seed + 9);
    for (const VectorXd* start : {&near, &arbitrary}) {
      const NnlsResult warm = nnls_normal(Q, q, 0, start);
      ASSERT_EQ(warm.summary.status, Status::Success);
      EXPECT_LT((warm.x - cold.x).norm(), 1e-9 * (1 + cold.x.norm())) << "seed " << seed;
    }
    const NnlsResult again = nnls_normal(Q, q, 0, &cold.x);
    EXPECT_EQ(again.summary.iterations, 0) << "seed " << seed;  // the solution is its own fixed point
  }
}

BrdfSamples random_samples(const BrdfModel& model, const std::vector<double>& params, int n, unsigned seed) {
  Rng rng(seed);
  BrdfSamples s{Eigen::Matrix3Xd(3, n), Eigen::Matrix3Xd(3, n), Eigen::Matrix3Xd(3, n), {}};
  for (int i = 0; i < n; ++i) {
    for (auto* w : {&s.wi, &s.wo}) {
      const double z = rng.uniform(0.15, 1.0), phi = rng.uniform(0, 2 * std::numbers::pi), r = std::sqrt(1 - z * z);
      w->col(i) << r * std::cos(phi), r * std::sin(phi), z;
    }
    if (i % 4 == 0) s.wo.col(i) << -s.wi(0, i), -s.wi(1, i), s.wi(2, i);  // some mirror pairs sample the highlight
    model.eval(params.data(), s.wi.col(i).data(), s.wo.col(i).data(), s.values.col(i).data());
  }
  return s;
}

struct Planted {
  std::string model;
  std::vector<double> params;
};

class FitRecovers : public ::testing::TestWithParam<Planted> {};

TEST_P(FitRecovers, PlantedParametersFromNoiselessSamples) {
  const BrdfModel model = BrdfModel::parse(GetParam().model);
  const std::vector<double>& truth = GetParam().params;
  const BrdfSamples s = random_samples(model, truth, 300, test::test_seed());
  BrdfFitOptions o;
  o.model = model;
  o.starts = 6;
  const BrdfFit f = fit_brdf(s, o);
  ASSERT_EQ(f.params.size(), truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i)
    EXPECT_NEAR(f.params[i], truth[i], 1e-6 * std::max(1.0, std::fabs(truth[i])))
        << model.spec() << " parameter " << model.parameters()[i].name;
  EXPECT_LT(f.rms, 1e-8);
}

INSTANTIATE_TEST_SUITE_P(
    Models, FitRecovers,
    ::testing::Values(Planted{"lambertian+ward", {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18}},
                      Planted{"lambertian+cook-torrance", {0.3, 0.4, 0.5, 0.6, 0.5, 0.4, 0.25, 1.6}},
                      Planted{"lambertian+blinn-phong-normalized", {0.2, 0.2, 0.6, 0.1, 0.1, 0.1, 40}},
                      Planted{"lambertian+lafortune", {0.5, 0.3, 0.2, 0.8, 0.7, 0.6, -1.05, 12}},
                      Planted{"ward-aniso", {0.3, 0.3, 0.3, 0.1, 0.35}}),
    [](const auto& info) {
      std::string n = info.param.model;
      for (char& c : n)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return n;
    });

TEST(BrdfFit, RobustLossIgnoresOutliers) {
  const BrdfModel model = BrdfModel::parse("lambertian+ward");
  const std::vector<double> truth{0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18};
  BrdfSamples s = random_samples(model, truth, 300, 5);
  for (int i = 0; i < 300; i += 37) s.values.col(i) *= 5.0;  // a few wild samples
  BrdfFitOptions o;
  o.model = model;
  o.loss = FitLoss::Cauchy;
  o.loss_scale = 0.01;
  const BrdfFit robust = fit_brdf(s, o);
  o.loss = FitLoss::Squared;
  const BrdfFit plain = fit_brdf(s, o);
  EXPECT_LT(std::fabs(robust.params[6] - 0.18), 0.2 * std::fabs(plain.params[6] - 0.18) + 1e-3);
}

TEST(BrdfFit, AFitOnItsBoundIsValidAndSaysSo) {
  // A metal-like lobe at the exponent's upper bound: exp(log(bound)) must not fall outside the
  // (inclusive) range, and the fit reports that the range, not the data, stopped it.
  const BrdfModel model = BrdfModel::parse("lambertian+lafortune");
  const std::vector<double> truth{0.1, 0.1, 0.1, 0.8, 0.7, 0.6, -1.0, 1e5};
  const BrdfSamples s = random_samples(model, truth, 200, 3);
  BrdfFitOptions o;
  o.model = model;
  o.initial = truth;
  o.starts = 1;
  const BrdfFit f = fit_brdf(s, o);
  EXPECT_NO_THROW(AnalyticBrdf(model, f.params));
  EXPECT_LE(f.params[7], 1e5);
  EXPECT_EQ(f.summary.status, Status::NoConvergence) << f.summary.message;
  EXPECT_NE(f.summary.message.find("bound-limited: lafortune.n = 100000 at its upper bound"), std::string::npos)
      << f.summary.message;
}

TEST(BrdfFit, BadInputs) {
  const BrdfModel model = BrdfModel::parse("lambertian+ward");
  BrdfSamples s = random_samples(model, {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18}, 2, 1);
  BrdfFitOptions o;
  o.model = model;
  try {
    fit_brdf(s, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("too few samples"), std::string::npos) << e.what();
  }
  s = random_samples(model, {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18}, 20, 1);
  s.wi.col(3) *= 2.0;
  EXPECT_THROW(fit_brdf(s, o), InputError);  // unnormalized
  s = random_samples(model, {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18}, 20, 1);
  s.wo.col(4).z() *= -1;
  EXPECT_THROW(fit_brdf(s, o), InputError);  // below the horizon
  o.initial = {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 3.0};  // alpha outside [1e-3, 1]
  EXPECT_THROW(fit_brdf(random_samples(model, {0.4, 0.3, 0.2, 0.15, 0.12, 0.1, 0.18}, 20, 1), o), InputError);
}

datasets::SvbrdfDataset small_dataset(bool overlay) {
  datasets::SvbrdfOptions o;
  o.noise = 0;  // exact fits below
  o.width = 24;
  o.height = 20;
  o.lights = 20;
  o.views = 3;
  o.overlay = overlay;
  return datasets::make_svbrdf(o);
}

TEST(SvbrdfFit, PerTexelFitsExplainTheirTexels) {
  const auto ds = small_dataset(false);
  Eigen::Matrix3Xd wi, wo;
  svbrdf_sample_directions(ds.lights, ds.views, wi, wo);
  const MatrixXd V = ds.data.matrix(2).cast<double>().topRows(40);
  BrdfFitOptions o;
  o.model = BrdfModel::parse("lambertian+ward");
  o.starts = 2;
  BrdfFitOptions one = o, two = o;
  one.threads = 1;
  two.threads = 2;
  const SvbrdfFit f1 = fit_svbrdf(wi, wo, V, one), f2 = fit_svbrdf(wi, wo, V, two);
  ASSERT_EQ(f1.params.rows(), 40);
  EXPECT_EQ((f1.params - f2.params).norm(), 0.0);  // independent of the thread count
  // Texels of the Ward material ("yellow paper") are fitted exactly.
  for (Eigen::Index t = 0; t < 40; ++t)
    if (ds.weights[std::size_t(t) * ds.weights.dim(2) + 1] == 1.0f) {
      EXPECT_LT(f1.rms(t), 1e-5) << t;
    }
}

TEST(Materials, LenschRecoversPlantedMaterials) {
  const auto ds = small_dataset(false);
  Eigen::Matrix3Xd wi, wo;
  svbrdf_sample_directions(ds.lights, ds.views, wi, wo);
  const MatrixXd V = ds.data.matrix(2).cast<double>();
  LenschOptions o;
  o.clusters = 3;
  const LenschResult r = lensch_materials(wi, wo, V, o);
  std::vector<int> truth;
  const auto W = ds.weights.matrix(2);
  for (Eigen::Index t = 0; t < W.rows(); ++t) {
    Eigen::Index k;
    W.row(t).maxCoeff(&k);
    truth.push_back(int(k));
  }
  EXPECT_EQ(matched_accuracy(r.labels, 3, truth, 3), 1.0);
  EXPECT_GE(r.weights.minCoeff(), 0.0);
  // The projection reproduces the data closely (the clusters' BRDFs are Lafortune fits of other models).
  EXPECT_LT(r.projection_rms.mean(), 0.05 * std::sqrt(V.squaredNorm() / double(V.size())));
  for (std::size_t i = 1; i < r.history.size(); ++i) EXPECT_LE(r.history[i].objective, r.history[i - 1].objective);
}

/// Three finishes in many colours and brightnesses, peaks from 0.02 to 1500 1/sr, in the ranges of
/// the measured set (shared/data/measured-brdfs): matte (Lambertian), semi-gloss (peaks of 3-15
/// 1/sr, as satins and most paints there) and mirror-like coatings (300-1500 1/sr, as car paints).
datasets::BrdfCollection planted_kinds(std::vector<int>* kinds) {
  datasets::BrdfCollection c;
  Rng rng(7);
  const BrdfModel matte = BrdfModel::parse("lambertian"), lobe = BrdfModel::parse("lambertian+lafortune");
  for (int i = 0; i < 24; ++i) {
    const int kind = i % 3;
    const double r = rng.uniform(0.05, 0.8), g = rng.uniform(0.05, 0.8), b = rng.uniform(0.05, 0.8);
    if (kind == 0) {
      c.brdfs.push_back(std::make_shared<AnalyticBrdf>(matte, std::vector<double>{r, g, b}));
    } else if (kind == 1) {
      const double s = rng.uniform(3, 15);
      c.brdfs.push_back(std::make_shared<AnalyticBrdf>(
          lobe, std::vector<double>{r, g, b, s, s, s, -1.0, rng.uniform(60, 150)}));
    } else {
      const double s = std::pow(10.0, rng.uniform(2.5, 3.2));  // the peak (c_xy = -1): 300-1500 1/sr, as car paints
      c.brdfs.push_back(std::make_shared<AnalyticBrdf>(
          lobe, std::vector<double>{0.05 * r, 0.05 * g, 0.05 * b, s, s, s, -1.0, rng.uniform(1500, 3000)}));
    }
    c.names.push_back("planted" + std::to_string(i));
    kinds->push_back(kind);
  }
  return c;
}

TEST(Materials, LogSpaceClustersKindsAcrossFourOrdersOfMagnitude) {
  std::vector<int> kinds;
  const datasets::BrdfCollection c = planted_kinds(&kinds);
  const datasets::SvbrdfMatrix s = datasets::sample_brdf_collection(c, {});
  ASSERT_GT(s.values.maxCoeff() / s.values.rowwise().maxCoeff().minCoeff(), 1e3);
  LenschOptions o;
  o.clusters = 3;
  o.space = FitSpace::Log;
  const LenschResult r = lensch_materials(s.wi, s.wo, s.values, o);
  EXPECT_EQ(matched_accuracy(r.labels, 3, kinds, 3), 1.0);
  for (std::size_t i = 1; i < r.history.size(); ++i) EXPECT_LE(r.history[i].objective, r.history[i - 1].objective);
  // Why the option exists: in linear values the brightest peaks decide every split, and the
  // matte and semi-gloss materials share a cluster.
  o.space = FitSpace::Linear;
  const LenschResult linear = lensch_materials(s.wi, s.wo, s.values, o);
  EXPECT_LT(matched_accuracy(linear.labels, 3, kinds, 3), 0.9);
}

TEST(BrdfFit, LogSpaceRecoversASharpLobeOverAMatteBase) {
  const BrdfModel m = BrdfModel::parse("lambertian+lafortune");
  const std::vector<double> truth{0.04, 0.08, 0.12, 1.5, 1.2, 1.0, -1.0, 1200};
  datasets::BrdfCollection c{{"truth"}, {std::make_shared<AnalyticBrdf>(m, truth)}};
  const datasets::SvbrdfMatrix s = datasets::sample_brdf_collection(c, {});
  BrdfSamples samples{s.wi, s.wo, Eigen::Matrix3Xd(3, s.wi.cols()), {}};
  for (Eigen::Index k = 0; k < s.wi.cols(); ++k) samples.values.col(k) = s.values.row(0).segment(3 * k, 3).transpose();
  BrdfFitOptions o;
  o.model = m;
  o.space = FitSpace::Log;
  const BrdfFit f = fit_brdf(samples, o);
  EXPECT_LT(f.cost, 1e-12);
  for (std::size_t i = 0; i < truth.size(); ++i) EXPECT_NEAR(f.params[i], truth[i], 1e-4 * std::abs(truth[i])) << i;
  EXPECT_NE(std::find(f.summary.options.begin(), f.summary.options.end(), std::pair<std::string, std::string>("space", "log")),
            f.summary.options.end());
}

TEST(BrdfModelKernels, ASaturatedLafortuneLobeWithZeroColourIsZeroNotNaN) {
  // c_xy < -1 lifts the lobe's base above 1 near grazing mirror directions; at n = 1e5 the
  // power overflows, and 0 colour x inf lobe was NaN (which stopped material clustering).
  const BrdfModel m = BrdfModel::parse("lafortune");
  const double p[] = {0, 0, 0, -1.5, 1e5};
  const double wi[] = {0.99498743710662, 0, 0.1}, wo[] = {-0.99498743710662, 0, 0.1};
  double rgb[3];
  m.eval(p, wi, wo, rgb);
  EXPECT_EQ(rgb[0], 0.0);
  const double q[] = {1, 1, 1, -1.5, 1e5};
  m.eval(q, wi, wo, rgb);
  EXPECT_TRUE(std::isfinite(rgb[0]));
  EXPECT_NEAR(rgb[0], std::exp(69.0), 1e-9 * std::exp(69.0));  // saturated at e^69, about 1e30
}

TEST(BrdfCollection, SamplesTheHalfDifferenceGridWithinMaxTheta) {
  const BrdfModel m = BrdfModel::parse("lambertian+ward");
  datasets::BrdfCollection c{{"a", "b"},
                             {std::make_shared<AnalyticBrdf>(m, std::vector<double>{0.2, 0.3, 0.4, 0.1, 0.1, 0.1, 0.2}),
                              std::make_shared<AnalyticBrdf>(m, std::vector<double>{0.5, 0.5, 0.5, 1, 1, 1, 0.05})}};
  datasets::BrdfSamplingOptions so;
  so.max_theta = 60;
  const datasets::SvbrdfMatrix s = datasets::sample_brdf_collection(c, so);
  EXPECT_EQ(s.values.rows(), 2);
  EXPECT_EQ(s.width, 2);
  EXPECT_GT(s.wi.cols(), 50);
  EXPECT_LT(s.wi.cols(), 16 * 8 * 4);
  const double min_cos = std::cos(60 * std::numbers::pi / 180) - 1e-9;
  for (Eigen::Index k = 0; k < s.wi.cols(); ++k) {
    EXPECT_GE(s.wi(2, k), min_cos);
    EXPECT_GE(s.wo(2, k), min_cos);
    EXPECT_NEAR(s.wi.col(k).norm(), 1, 1e-12);
    for (int t = 0; t < 2; ++t) {
      const Eigen::Vector3d f = c.brdfs[std::size_t(t)]->eval(Eigen::Vector3d(s.wi.col(k)), Eigen::Vector3d(s.wo.col(k)));
      EXPECT_LT((s.values.row(t).segment(3 * k, 3).transpose() - f).norm(), 1e-12);
    }
  }
  so.max_theta = 0;
  EXPECT_THROW(datasets::sample_brdf_collection(c, so), InputError);
}

TEST(BrdfCollection, ReadsAListOfSpecsAndNamesABadLine) {
  const std::string path = (std::filesystem::temp_directory_path() / "aptk_brdf_list.txt").string();
  std::ofstream(path) << "# two analytic BRDFs\nlambertian=0.5,0.5,0.5\n\n  lambertian+ward=0.2,0.2,0.2,0.1,0.1,0.1,0.3  \n";
  const datasets::BrdfCollection c = datasets::read_brdf_collection(path);
  ASSERT_EQ(c.brdfs.size(), 2u);
  EXPECT_EQ(c.names[0], "lambertian=0.5,0.5,0.5");
  std::ofstream(path) << "lambertian=0.5,0.5,0.5\nlambertian=0.5,x,0.5\n";
  try {
    datasets::read_brdf_collection(path);
    ADD_FAILURE() << "accepted a bad spec";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2: BRDF 'lambertian=0.5,x,0.5': 'x' is not a number"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
  EXPECT_THROW(datasets::read_brdf_collection(path), InputError);  // gone
}

TEST(Materials, MeasuredSetSeparatesMatteSheenAndMirrorLikeFinishes) {
  const std::string root = test::real_data("measured-brdfs");
  if (root.empty()) GTEST_SKIP() << "measured BRDFs not found (set APTK_REAL_DATA to a folder with measured-brdfs/)";
  const datasets::BrdfCollection c = datasets::read_brdf_collection(root + "/nbrdf_rgl_nielsen.json");
  const datasets::SvbrdfMatrix s = datasets::sample_brdf_collection(c, {});
  LenschOptions o;
  o.clusters = 3;
  o.space = FitSpace::Log;
  const LenschResult r = lensch_materials(s.wi, s.wo, s.values, o);
  auto label_of = [&](const std::string& name) {
    for (std::size_t t = 0; t < c.names.size(); ++t)
      if (c.names[t] == name) return r.labels[t];
    ADD_FAILURE() << "no material " << name;
    return -1;
  };
  // Felts and papers (matte), satins (sheen) and colour-shifting car paints (mirror-like peaks of
  // 400-2500 1/sr) each share a cluster, and the three clusters differ.
  const int matte = label_of("rgl-isotropic/paper_white_rgb"), sheen = label_of("rgl-isotropic/satin_white_rgb"),
            mirror = label_of("rgl-isotropic/cc_amber_citrine_rgb");
  EXPECT_NE(matte, sheen);
  EXPECT_NE(matte, mirror);
  EXPECT_NE(sheen, mirror);
  for (const char* m : {"acrylic_felt_green_rgb", "acrylic_felt_white_rgb", "paper_red_rgb", "spectralon_rgb"})
    EXPECT_EQ(label_of(std::string("rgl-isotropic/") + m), matte) << m;
  for (const char* m : {"satin_blue_rgb", "satin_gold_rgb", "satin_purple_rgb", "satin_rosaline_rgb"})
    EXPECT_EQ(label_of(std::string("rgl-isotropic/") + m), sheen) << m;
  for (const char* m : {"cc_blue_agat_rgb", "cc_green_malachite_rgb", "chm_orange_rgb"})
    EXPECT_EQ(label_of(std::string("rgl-isotropic/") + m), mirror) << m;
  // In linear values nearly everything shares one cluster (the complaint).
  o.space = FitSpace::Linear;
  const LenschResult linear = lensch_materials(s.wi, s.wo, s.values, o);
  std::vector<int> sizes(3, 0);
  for (int l : linear.labels) ++sizes[std::size_t(l)];
  EXPECT_GT(*std::max_element(sizes.begin(), sizes.end()), 45);
}

TEST(Matching, HungarianFindsTheBestAssignment) {
  Eigen::MatrixXd c(3, 3);
  c << 4, 1, 3, 2, 0, 5, 3, 2, 2;
  const std::vector<int> m = min_cost_assignment(c);
  EXPECT_EQ(c(0, m[0]) + c(1, m[1]) + c(2, m[2]), 5.0);  // 1 + 2 + 2
  EXPECT_EQ(matched_accuracy({2, 2, 0, 1}, 3, {0, 0, 1, 2}, 3), 1.0);
  EXPECT_EQ(matched_accuracy({0, 0, 0, 1}, 2, {0, 0, 1, 1}, 2), 0.75);
}

}  // namespace
}  // namespace aptk
