#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <fstream>
#include <functional>
#include <numbers>

#include "../test_util.h"
#include "aptk/algorithms/basis_brdf_stereo.h"
#include "aptk/algorithms/photometric_stereo.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/frame.h"
#include "aptk/algorithms/photometric_stereo_io.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk {
namespace {

using Eigen::Index;
using Eigen::Vector3d;

/// A hemisphere of radius 0.45 of the grid on a black background, viewed along -z.
struct Sphere {
  int size = 48;
  std::vector<char> mask;
  Eigen::Matrix3Xd normals;
  Eigen::MatrixX3d albedo;
};

Sphere sphere(int size) {
  Sphere s;
  s.size = size;
  const Index P = Index(size) * size;
  s.mask.assign(std::size_t(P), 0);
  s.normals = Eigen::Matrix3Xd::Zero(3, P);
  s.albedo = Eigen::MatrixX3d::Zero(P, 3);
  const double c = 0.5 * (size - 1), r = 0.45 * size;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double nx = (x - c) / r, ny = -(y - c) / r, rr = nx * nx + ny * ny;
      if (rr >= 0.9) continue;  // leave out the limb, where shading is too dim to solve
      const Index p = Index(y) * size + x;
      s.mask[std::size_t(p)] = 1;
      s.normals.col(p) = Vector3d(nx, ny, std::sqrt(1 - rr));
      s.albedo.row(p) << 0.3 + 0.4 * (x > c), 0.5, 0.2 + 0.3 * (y > c);  // four patches
    }
  return s;
}

Eigen::Matrix3Xd lights(int n) {
  Eigen::Matrix3Xd l(3, n);
  for (int j = 0; j < n; ++j) {
    const double phi = 2 * std::numbers::pi * j / n, theta = (20 + 25 * (j % 2)) * std::numbers::pi / 180;
    l.col(j) = Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
  }
  return l;
}

double angle_degrees(const Vector3d& a, const Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / std::numbers::pi;
}

/// Lambertian images with unequal light intensities, a sharp highlight (Phong, exponent 200) and
/// 8-bit sRGB quantization after noise.
/// gradients (N x 2, optional): each light's irradiance varies across the image as exp(g . (u, v))
/// (PhotometricStereoOptions::estimate_gradients).
ShapeImages render(const Sphere& s, const Eigen::Matrix3Xd& L, const Eigen::VectorXd& intensity, double highlight,
                   const Eigen::MatrixX2d& gradients = {}) {
  ShapeImages im;
  im.lights = L;
  im.views = Eigen::Matrix3Xd::Zero(3, L.cols());
  im.views.row(2).setOnes();
  im.noise.code_bits = 8;
  im.noise.srgb = true;
  Rng rng(7);
  const Index P = s.normals.cols();
  for (Index j = 0; j < L.cols(); ++j) {
    Eigen::MatrixX3d r = Eigen::MatrixX3d::Zero(P, 3);
    const Vector3d h = (L.col(j) + Vector3d::UnitZ()).normalized();
    for (Index p = 0; p < P; ++p) {
      if (!s.mask[std::size_t(p)]) continue;
      const double c = std::max(0.0, s.normals.col(p).dot(L.col(j)));
      const double spec = c > 0 ? highlight * std::pow(std::max(0.0, s.normals.col(p).dot(h)), 200) : 0.0;
      const Eigen::Vector2d uv((double(p % s.size) + 0.5 - 0.5 * s.size) / s.size, (0.5 * s.size - double(p / s.size) - 0.5) / s.size);
      const double e = intensity(j) * (gradients.rows() ? std::exp(gradients.row(j).dot(uv)) : 1.0);
      for (int k = 0; k < 3; ++k) {
        double v = e * (c * s.albedo(p, k) + spec) + 0.002 * rng.normal();
        v = std::round(std::clamp(double(srgb_encode(float(std::clamp(v, 0.0, 1.0)))), 0.0, 1.0) * 255) / 255;
        r(p, k) = srgb_decode(float(v));
      }
    }
    im.radiance.push_back(std::move(r));
  }
  return im;
}

struct NormalErrors {
  double median = 0, p99 = 0;
};

NormalErrors normal_errors(const Sphere& s, const PhotometricStereoResult& r) {
  std::vector<double> e;
  for (Index p = 0; p < s.normals.cols(); ++p)
    if (s.mask[std::size_t(p)] && r.geometry.mask[std::size_t(p)]) e.push_back(angle_degrees(s.normals.col(p), r.geometry.normals.col(p)));
  std::sort(e.begin(), e.end());
  return {e[e.size() / 2], e[std::size_t(0.99 * double(e.size()))]};
}

TEST(PhotometricStereo, RecoversPlantedNormalsAlbedoAndLightIntensitiesThroughHighlights) {
  const Sphere s = sphere(48);
  const Eigen::Matrix3Xd L = lights(10);
  Eigen::VectorXd intensity(10);
  intensity << 1.0, 0.8, 1.2, 0.9, 1.1, 0.7, 1.3, 1.0, 0.85, 1.15;
  const ShapeImages im = render(s, L, intensity, 1.5);
  PhotometricStereoOptions o;
  const PhotometricStereoResult robust = photometric_stereo(im, s.size, s.size, s.mask, o);
  ASSERT_EQ(robust.summary.status, Status::Success) << robust.summary.message;
  o.robust = false;
  o.estimate_intensities = false;
  const PhotometricStereoResult plain = photometric_stereo(im, s.size, s.size, s.mask, o);
  const NormalErrors er = normal_errors(s, robust), ep = normal_errors(s, plain);
  RecordProperty("median_degrees_robust", std::to_string(er.median));
  RecordProperty("p99_degrees_robust", std::to_string(er.p99));
  // 8-bit codes and highlights: the robust fit is within half a degree at the median (a highlight's
  // faint tail, below the model tolerance, tilts a few normals by some degrees); plain least squares
  // (Woodham) is pulled toward every highlight and off by the unequal lights.
  EXPECT_LT(er.median, 0.5) << "robust " << er.median << " (p99 " << er.p99 << "), plain " << ep.median << " (p99 " << ep.p99 << ")";
  EXPECT_LT(er.p99, 6.0);
  EXPECT_GT(ep.median, 5 * er.median);
  // The intensities up to one common factor (their geometric mean is 1).
  const Eigen::VectorXd planted = intensity / std::exp(intensity.array().log().mean());
  EXPECT_LT((robust.intensities - planted).cwiseAbs().maxCoeff(), 0.02) << robust.intensities.transpose();
  // Albedo, scaled by the same factor.
  const double k = std::exp(intensity.array().log().mean());
  double worst = 0;
  for (Index p = 0; p < s.normals.cols(); ++p)
    if (s.mask[std::size_t(p)] && robust.geometry.mask[std::size_t(p)])
      worst = std::max(worst, (robust.albedo.row(p) / k - s.albedo.row(p)).cwiseAbs().maxCoeff() / s.albedo.row(p).maxCoeff());
  EXPECT_LT(worst, 0.12);
  EXPECT_GT(robust.rejected_observations, 0);
  // Uniform lights: the estimated gradients stay near 0 (the irradiance within 1% across the sphere).
  EXPECT_LT(robust.light_gradients.cwiseAbs().maxCoeff(), 0.02) << robust.light_gradients;
}


TEST(PhotometricStereo, RecoversEachLightsIrradianceGradientAcrossTheImage) {
  // Real rigs' lights fall off across the object (the development captures: 0.66 to 1.36 of a
  // light's intensity). Planted: gradients of up to 0.7 per image width, unequal intensities,
  // highlights, 8-bit sRGB codes. The gradients are planted where they are identifiable: without
  // their components along (1, l_x, l_y, l_z) over the lights (the albedo's gradient, and those
  // that follow the lights' tilt, which a linear warp of the normals imitates).
  const Sphere s = sphere(48);
  const Eigen::Matrix3Xd L = lights(10);
  Eigen::VectorXd intensity(10);
  intensity << 1.0, 0.8, 1.2, 0.9, 1.1, 0.7, 1.3, 1.0, 0.85, 1.15;
  Eigen::MatrixX2d g(10, 2);
  g << 0.5, -0.3, -0.2, 0.6, 0.1, 0.1, -0.7, -0.2, 0.3, 0.4, 0.0, -0.5, 0.4, 0.2, -0.3, 0.3, 0.2, -0.4, -0.3, -0.2;
  Eigen::MatrixXd held(10, 4);
  held << Eigen::VectorXd::Ones(10), L.transpose();
  g -= held * held.colPivHouseholderQr().solve(Eigen::MatrixXd(g));
  ASSERT_GT(g.cwiseAbs().maxCoeff(), 0.4);
  const ShapeImages im = render(s, L, intensity, 1.5, g);
  PhotometricStereoOptions o;
  const PhotometricStereoResult r = photometric_stereo(im, s.size, s.size, s.mask, o);
  ASSERT_EQ(r.summary.status, Status::Success) << r.summary.message;
  o.estimate_gradients = false;
  const PhotometricStereoResult uniform = photometric_stereo(im, s.size, s.size, s.mask, o);
  const NormalErrors e = normal_errors(s, r), eu = normal_errors(s, uniform);
  RecordProperty("median_degrees", std::to_string(e.median));
  RecordProperty("median_degrees_uniform_lights", std::to_string(eu.median));
  // Within 0.05 per image width: the irradiance within 2.5% of the planted one across the sphere.
  EXPECT_LT((r.light_gradients - g).cwiseAbs().maxCoeff(), 0.05) << r.light_gradients << "\nplanted\n" << g;
  const Eigen::VectorXd planted = intensity / std::exp(intensity.array().log().mean());
  EXPECT_LT((r.intensities - planted).cwiseAbs().maxCoeff(), 0.02) << r.intensities.transpose();
  // The normals as good as under uniform lights; assumed uniform, the gradients tilt them.
  EXPECT_LT(e.median, 0.5) << "with gradients " << e.median << ", uniform lights assumed " << eu.median;
  EXPECT_GT(eu.median, 3 * e.median);
  // Each light's irradiance, pixel for pixel (centre and the sphere's rim), is the planted one
  // (up to the intensities' common factor), and equalized() divides each image by it.
  const ShapeImages eq = r.equalized(im);
  const double k = std::exp(intensity.array().log().mean());
  for (const Index p : {Index(s.size / 2) * s.size + s.size / 2, Index(4) * s.size + s.size / 2,
                        Index(s.size / 2) * s.size + 4, Index(s.size - 5) * s.size + s.size - 10})
    for (Index j = 0; j < 10; ++j) {
      const Eigen::Vector2d uv((double(p % s.size) + 0.5 - 0.5 * s.size) / s.size, (0.5 * s.size - double(p / s.size) - 0.5) / s.size);
      EXPECT_NEAR(r.light_scale(j, p), intensity(j) / k * std::exp(g.row(j).dot(uv)), 0.03) << "light " << j << ", pixel " << p;
      EXPECT_NEAR(eq.radiance[std::size_t(j)](p, 1) * r.light_scale(j, p), im.radiance[std::size_t(j)](p, 1), 1e-12);
    }
  // A light that lights no pixel (behind the object, a dark frame) keeps its intensity and
  // leaves the others' fit as it was; with 4 lights no gradient is free, and none is reported.
  ShapeImages with_dark = im;
  Eigen::Matrix3Xd L11(3, 11);
  L11 << L, Vector3d(0.3, 0.1, -0.9).normalized();
  with_dark.lights = L11;
  with_dark.views = Eigen::Matrix3Xd::Zero(3, 11);
  with_dark.views.row(2).setOnes();
  with_dark.radiance.push_back(Eigen::MatrixX3d::Zero(s.normals.cols(), 3));
  const PhotometricStereoResult d = photometric_stereo(with_dark, s.size, s.size, s.mask, PhotometricStereoOptions{});
  ASSERT_EQ(d.summary.status, Status::Success) << d.summary.message;
  EXPECT_LT((d.light_gradients.topRows(10) - g).cwiseAbs().maxCoeff(), 0.05) << d.light_gradients;
  const Eigen::VectorXd ratio = d.intensities.head(10).cwiseQuotient(planted);
  EXPECT_LT(ratio.maxCoeff() / ratio.minCoeff(), 1.04) << d.intensities.transpose();
  EXPECT_TRUE(std::isfinite(d.intensities(10)) && d.intensities(10) > 0.5 && d.intensities(10) < 2) << d.intensities(10);
  EXPECT_LT(normal_errors(s, d).median, 0.5);
  ShapeImages four = im;
  four.lights = L.leftCols(4);
  four.views = im.views.leftCols(4);
  four.radiance.resize(4);
  const PhotometricStereoResult f = photometric_stereo(four, s.size, s.size, s.mask, PhotometricStereoOptions{});
  EXPECT_TRUE(f.light_gradients.isZero(0)) << f.light_gradients;
}
TEST(PhotometricStereo, IntegratesNormalsToThePlantedDepth) {
  // z = 0.01 (x^2 - y^2) + 0.2 x over a 40 x 30 grid with a hole: the gradient field is exact.
  const int W = 40, H = 30;
  const Index P = Index(W) * H;
  std::vector<char> mask(std::size_t(P), 1);
  Eigen::Matrix3Xd n(3, P);
  Eigen::VectorXd z(P);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const Index p = Index(r) * W + c;
      const double x = c - 20, y = -(r - 15);
      z(p) = 0.01 * (x * x - y * y) + 0.2 * x;
      n.col(p) = Vector3d(-(0.02 * x + 0.2), 0.02 * y, 1).normalized();
      if (std::abs(x) < 3 && std::abs(y) < 3) mask[std::size_t(p)] = 0;
    }
  const Eigen::VectorXd d = integrate_normals(n, mask, H, W);
  double mean_z = 0, mean_d = 0, count = 0;
  for (Index p = 0; p < P; ++p)
    if (mask[std::size_t(p)]) {
      mean_z += z(p);
      mean_d += d(p);
      count += 1;
    }
  EXPECT_NEAR(mean_d / count, 0, 1e-6);  // the free constant: mean 0
  double worst = 0;
  for (Index p = 0; p < P; ++p)
    if (mask[std::size_t(p)]) worst = std::max(worst, std::abs((d(p) - mean_d / count) - (z(p) - mean_z / count)));
  // Central differences of a quadratic are exact; the slope average at pair midpoints is too.
  EXPECT_LT(worst, 0.05);
  for (Index p = 0; p < P; ++p)
    if (!mask[std::size_t(p)]) EXPECT_EQ(d(p), 0);
}

TEST(PhotometricStereo, CalibratesLightsFromAMirrorSphere) {
  const int W = 120, H = 100;
  const Eigen::Vector2d centre(61.5, 48.25);
  const double radius = 40;
  std::vector<char> mask(std::size_t(W) * H, 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) mask[std::size_t(y) * W + std::size_t(x)] = std::hypot(x - centre.x(), y - centre.y()) < radius;
  const Eigen::Matrix3Xd L = lights(8);
  std::vector<Eigen::VectorXd> images;
  for (Index j = 0; j < L.cols(); ++j) {
    const Vector3d h = (L.col(j) + Vector3d::UnitZ()).normalized();
    const Eigen::Vector2d spot(centre.x() + radius * h.x(), centre.y() - radius * h.y());
    Eigen::VectorXd img = Eigen::VectorXd::Zero(Index(W) * H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        img(Index(y) * W + x) = 0.02 + std::exp(-((x - spot.x()) * (x - spot.x()) + (y - spot.y()) * (y - spot.y())) / 2.0);
    images.push_back(img);
  }
  const LightCalibration c = calibrate_lights(images, mask, H, W);
  EXPECT_LT((c.centre - centre).norm(), 0.5);
  EXPECT_NEAR(c.radius, radius, 0.5);
  for (Index j = 0; j < L.cols(); ++j) EXPECT_LT(angle_degrees(c.lights.col(j), L.col(j)), 1.5) << "light " << j;
  // A black image has no highlight: said, not guessed.
  images[3].setZero();
  EXPECT_THROW(calibrate_lights(images, mask, H, W), InputError);
  // A mask that is no disc (the sphere's, stretched 1.3x sideways) is no mirror sphere: refused,
  // not turned into lights.
  images[3] = images[2];
  std::vector<char> ellipse(mask.size(), 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      ellipse[std::size_t(y) * W + std::size_t(x)] = std::hypot((x - centre.x()) / 1.3, y - centre.y()) < radius;
  try {
    calibrate_lights(images, ellipse, H, W);
    FAIL() << "an elliptical mask was taken for a sphere";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("the mask is not a disc"), std::string::npos) << e.what();
  }
}

TEST(PhotometricStereo, LightsFilesOfAnyScaleAreDirections) {
  // Lengths far from 1 are normalized without overflow or underflow (1e300 squared is inf).
  test::TempDir dir;
  std::ofstream(dir.file("l.txt")) << "3\n0 0 1e300\n1e-200 0 0\n0 -3 4\n";
  const Eigen::Matrix3Xd L = read_lights_file(dir.file("l.txt"));
  EXPECT_LT((L.col(0) - Vector3d::UnitZ()).norm(), 1e-15);
  EXPECT_LT((L.col(1) - Vector3d::UnitX()).norm(), 1e-15);
  EXPECT_LT((L.col(2) - Vector3d(0, -0.6, 0.8)).norm(), 1e-15);
  std::ofstream(dir.file("zero.txt")) << "0 0 1\n0 0 0\n";
  try {
    read_lights_file(dir.file("zero.txt"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2: '0 0 0' is not a direction"), std::string::npos) << e.what();
  }
}

TEST(PhotometricStereo, BadInputsAreNamed) {
  const Sphere s = sphere(16);
  Eigen::Matrix3Xd L = lights(4);
  ShapeImages im = render(s, L, Eigen::VectorXd::Ones(4), 0);
  try {
    photometric_stereo(im, 16, 15, s.mask, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("image 0 has 256 pixels, expected 16 x 15 = 240"), std::string::npos) << e.what();
  }
  ShapeImages flat = im;  // every light in one plane through the view axis
  for (Index j = 0; j < 4; ++j) flat.lights.col(j) = Vector3d(std::cos(j), 0, std::sin(j) + 2).normalized();
  EXPECT_THROW(photometric_stereo(flat, 16, 16, s.mask, {}), InputError);
  PhotometricStereoOptions o;
  o.min_lights = 2;
  EXPECT_THROW(photometric_stereo(im, 16, 16, s.mask, o), InputError);
  o = {};
  o.min_gradient_span = 1.5;
  EXPECT_THROW(photometric_stereo(im, 16, 16, s.mask, o), InputError);
}

TEST(PhotometricStereoRealData, ChromeSphereAndRockOfTheSharedCaptures) {
  const std::string root = test::real_data("photometric-stereo");
  if (root.empty()) GTEST_SKIP() << "real captures not found (set APTK_REAL_DATA to a folder with photometric-stereo/)";
  // Lights from the chrome sphere agree with the distributed ones (which assume a slightly larger
  // sphere than its mask: a few degrees).
  ImageSetOptions io;
  io.read_lights = false;
  const ImageSet chrome = read_image_set(root + "/chrome/images.txt", io);
  std::vector<Eigen::VectorXd> gray;
  for (const auto& r : chrome.images.radiance) gray.push_back(r.rowwise().mean());
  const LightCalibration c = calibrate_lights(gray, chrome.mask, chrome.height, chrome.width);
  const Eigen::Matrix3Xd given = read_lights_file(root + "/lights.txt");
  double mean = 0, worst = 0;
  for (Index j = 0; j < given.cols(); ++j) {
    const double a = angle_degrees(c.lights.col(j), given.col(j));
    mean += a / double(given.cols());
    worst = std::max(worst, a);
  }
  RecordProperty("chrome_mean_degrees", std::to_string(mean));
  EXPECT_LT(mean, 4.0);
  EXPECT_LT(worst, 10.0);
  // The rock's photographs are no mirror sphere: its mask is refused rather than read as one.
  {
    const ImageSet not_sphere = read_image_set(root + "/rock/images.txt", io);
    std::vector<Eigen::VectorXd> g;
    for (const auto& r : not_sphere.images.radiance) g.push_back(r.rowwise().mean());
    EXPECT_THROW(calibrate_lights(g, not_sphere.mask, not_sphere.height, not_sphere.width), InputError);
  }
  // The rock: nearly every masked pixel solved, each light trusted almost everywhere it is lit,
  // the lights' intensities within a plausible range, the Lambertian residual a few codes.
  const ImageSet rock = read_image_set(root + "/rock/images.txt");
  EXPECT_EQ(rock.images.noise.code_bits, 8);
  EXPECT_TRUE(rock.images.noise.srgb);
  const PhotometricStereoResult r = photometric_stereo(rock.images, rock.height, rock.width, rock.mask, {});
  ASSERT_TRUE(r.summary.usable()) << r.summary.message;
  Index masked = 0, solved = 0;
  std::vector<double> residual;
  for (std::size_t p = 0; p < rock.mask.size(); ++p) {
    masked += rock.mask[p];
    if (r.geometry.mask[p]) {
      ++solved;
      residual.push_back(r.residual(Index(p)));
    }
  }
  EXPECT_GT(double(solved), 0.95 * double(masked));
  std::nth_element(residual.begin(), residual.begin() + std::ptrdiff_t(residual.size() / 2), residual.end());
  EXPECT_LT(residual[residual.size() / 2], 0.02);
  EXPECT_GT(r.intensities.minCoeff(), 0.5);
  EXPECT_LT(r.intensities.maxCoeff(), 1.5);
}

/// Noiseless images of the sphere under L: at pixel p, sum_k blend(p)_k Ward material k (each a
/// lambertian+ward parameter vector), times a brightness texture (0.6-1), shaded by cos.
ShapeImages render_ward_blend(const Sphere& sp, const Eigen::Matrix3Xd& L,
                              const std::vector<std::vector<double>>& materials,
                              const std::function<std::vector<double>(int x, int y)>& blend) {
  const BrdfModel ward = BrdfModel::parse("lambertian+ward");
  const Index P = sp.normals.cols();
  ShapeImages im;
  im.lights = L;
  im.views = Eigen::Matrix3Xd::Zero(3, L.cols());
  im.views.row(2).setOnes();
  for (Index j = 0; j < L.cols(); ++j) {
    Eigen::MatrixX3d r = Eigen::MatrixX3d::Zero(P, 3);
    for (Index p = 0; p < P; ++p) {
      if (!sp.mask[std::size_t(p)]) continue;
      const int x = int(p % sp.size), y = int(p / sp.size);
      const double texture = 0.8 + 0.2 * std::sin(0.7 * x) * std::cos(0.5 * y);
      const Frame f = Frame::from_normal(sp.normals.col(p));
      const Vector3d wi = f.to_local(L.col(j)), wo = f.to_local(Vector3d::UnitZ());
      const std::vector<double> w = blend(x, y);
      for (std::size_t k = 0; k < materials.size(); ++k) {
        double fk[3];
        ward.eval(materials[k].data(), wi.data(), wo.data(), fk);
        for (int c = 0; c < 3; ++c) r(p, c) += im.irradiance * texture * w[k] * fk[c] * std::max(0.0, wi.z());
      }
    }
    im.radiance.push_back(r);
  }
  return im;
}

/// The robust Lambertian start of basis-BRDF stereo on the 32 x 32 sphere (intensities known).
PhotometricStereoResult lambertian_start(const ShapeImages& im, const Sphere& sp) {
  PhotometricStereoOptions po;
  po.estimate_intensities = false;
  return photometric_stereo(im, 32, 32, sp.mask, po);
}

TEST(BasisBrdfStereo, ExplainsTwoWardMaterialsAndRecoversTheNormalsUnderTheirHighlights) {
  // Goldman et al.'s setting: a glossy sphere, left half one Ward material, right half another,
  // each under a brightness texture (0.6-1), a band across the middle a 50/50 blend, rendered
  // without noise under 12 lights. The robust Lambertian solution rejects the highlights but
  // keeps the broad off-specular sheen, which tilts its normals; the basis BRDFs explain it.
  const Sphere sp = sphere(32);
  const std::vector<std::vector<double>> planted{{0.6, 0.35, 0.2, 0.3, 0.3, 0.3, 0.1}, {0.2, 0.4, 0.6, 0.15, 0.15, 0.15, 0.3}};
  const ShapeImages im = render_ward_blend(sp, lights(12), planted, [](int x, int y) {
    const double left = y >= 14 && y < 18 ? 0.5 : (x < 16 ? 1.0 : 0.0);
    return std::vector<double>{left, 1 - left};
  });
  const Index P = sp.normals.cols();
  const PhotometricStereoResult lambertian = lambertian_start(im, sp);
  BasisBrdfStereoOptions o;
  o.materials = 2;
  const BasisBrdfStereoResult r = basis_brdf_stereo(im, lambertian, o);
  ASSERT_EQ(r.summary.status, Status::Success) << r.summary.message;
  std::vector<double> before, after;
  double e_basis = 0, e_lambertian = 0;
  for (Index p = 0; p < P; ++p) {
    if (!lambertian.geometry.mask[std::size_t(p)]) continue;
    before.push_back(angle_degrees(lambertian.geometry.normals.col(p), sp.normals.col(p)));
    after.push_back(angle_degrees(r.normals.col(p), sp.normals.col(p)));
    e_basis += r.residual(p) * r.residual(p);
    e_lambertian += r.lambertian_residual(p) * r.lambertian_residual(p);
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  EXPECT_LT(median(after), 0.5);
  EXPECT_LT(median(after), 0.5 * median(before)) << "Lambertian median " << median(before);
  EXPECT_LT(std::sqrt(e_basis), 0.2 * std::sqrt(e_lambertian));
  // The lobes' widths themselves are not identifiable from 12 lights (a pixel's blend of two
  // Ward lobes imitates a third width); what the data determine, normals and images, is checked.
  EXPECT_GE(r.weights.minCoeff(), 0.0);
  for (std::size_t i = 1; i < r.history.size(); ++i) EXPECT_LE(r.history[i].objective, r.history[i - 1].objective * (1 + 1e-9));
}

TEST(BasisBrdfStereo, RecoversAPlantedLobeWidthFromAStartThreeTimesWider) {
  // One Ward material (alpha 0.067) under 24 lights; the fit starts at the model's typical
  // alpha, 0.2. The materials' step must move the lobe (variable projection: the weights
  // re-solved at every evaluation); a joint step with the weights bounded at 0 stalled.
  const Sphere sp = sphere(32);
  const std::vector<std::vector<double>> planted{{0.5, 0.4, 0.3, 0.05, 0.05, 0.05, 0.067}};
  const ShapeImages im = render_ward_blend(sp, lights(24), planted, [](int, int) { return std::vector<double>{1.0}; });
  const PhotometricStereoResult lambertian = lambertian_start(im, sp);
  BasisBrdfStereoOptions o;
  o.materials = 1;
  const BasisBrdfStereoResult r = basis_brdf_stereo(im, lambertian, o);
  ASSERT_EQ(r.summary.status, Status::Success) << r.summary.message;
  EXPECT_NEAR(r.materials[0].back(), 0.067, 0.05 * 0.067);
  double e_basis = 0, e_lambertian = 0;
  for (Index p = 0; p < r.residual.size(); ++p) {
    e_basis += r.residual(p) * r.residual(p);
    e_lambertian += r.lambertian_residual(p) * r.lambertian_residual(p);
  }
  EXPECT_LT(std::sqrt(e_basis), 0.05 * std::sqrt(e_lambertian));
}

TEST(BasisBrdfStereo, BlendsAtMostTwoMaterialsPerPixelAsGoldmanEtAl) {
  // Three Ward materials; each quarter of the sphere a blend of two of them, whose pair
  // changes across the quarters. Goldman et al.'s limit (2 per pixel) must hold at every
  // pixel without costing fit: the planted blends obey it.
  const Sphere sp = sphere(32);
  const std::vector<std::vector<double>> planted{{0.5, 0.4, 0.3, 0.3, 0.3, 0.3, 0.05},
                                                 {0.5, 0.4, 0.3, 0.2, 0.2, 0.2, 0.15},
                                                 {0.5, 0.4, 0.3, 0.15, 0.15, 0.15, 0.4}};
  auto blend = [](int x, int y) {
    const double t = 0.25 + 0.5 * (x % 7) / 6.0;
    if (x < 16 && y < 16) return std::vector<double>{t, 1 - t, 0};
    if (x >= 16 && y < 16) return std::vector<double>{0, t, 1 - t};
    if (x < 16) return std::vector<double>{t, 0, 1 - t};
    return std::vector<double>{0, 1, 0};
  };
  const ShapeImages im = render_ward_blend(sp, lights(24), planted, blend);
  const PhotometricStereoResult lambertian = lambertian_start(im, sp);
  BasisBrdfStereoOptions o;
  o.materials = 3;
  o.iterations = 4;
  auto total = [](const Eigen::VectorXd& v) { return std::sqrt(v.squaredNorm()); };
  const BasisBrdfStereoResult limited = basis_brdf_stereo(im, lambertian, o);
  o.materials_per_pixel = 0;
  const BasisBrdfStereoResult free = basis_brdf_stereo(im, lambertian, o);
  ASSERT_EQ(limited.summary.status, Status::Success) << limited.summary.message;
  ASSERT_EQ(free.summary.status, Status::Success) << free.summary.message;
  auto blended = [](const BasisBrdfStereoResult& r, Index p) {
    int n = 0;
    for (int k = 0; k < 3; ++k) n += r.weights.row(p).segment(3 * k, 3).maxCoeff() > 0;
    return n;
  };
  int three_free = 0;
  for (Index p = 0; p < limited.weights.rows(); ++p) {
    if (!lambertian.geometry.mask[std::size_t(p)]) continue;
    EXPECT_LE(std::popcount(limited.active[std::size_t(p)]), 2);
    EXPECT_LE(blended(limited, p), 2) << "pixel " << p;
    for (int k = 0; k < 3; ++k)
      if (!(limited.active[std::size_t(p)] >> k & 1u)) EXPECT_EQ(limited.weights.row(p).segment(3 * k, 3).maxCoeff(), 0.0);
    three_free += blended(free, p) == 3;
  }
  EXPECT_GT(three_free, 0) << "without the limit some pixels blend all three (else the test checks nothing)";
  EXPECT_LT(total(limited.residual), 0.1 * total(limited.lambertian_residual));
  EXPECT_LT(total(limited.residual), 1.5 * total(free.residual) + 1e-6 * total(free.lambertian_residual));
}

}  // namespace
}  // namespace aptk
