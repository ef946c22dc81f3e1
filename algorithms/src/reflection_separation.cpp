#include "aptk/algorithms/reflection_separation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "aptk/core/progress.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixX3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

PolarizationSeparation separate_polarization(const MatrixX3d& parallel, const MatrixX3d& crossed, double noise) {
  if (parallel.rows() != crossed.rows())
    throw InputError(concat("polarization separation: the parallel image has ", parallel.rows(),
                            " pixels, the crossed one ", crossed.rows()));
  if (!(noise >= 0)) throw InputError(concat("polarization separation: noise = ", noise, ": must be >= 0"));
  PolarizationSeparation s;
  s.diffuse = 2 * crossed;
  s.specular = parallel - crossed;
  s.most_negative = s.specular.size() ? s.specular.minCoeff() : 0.0;
  for (Index p = 0; p < s.specular.rows(); ++p)
    if (s.specular.row(p).minCoeff() < -noise) ++s.negative_pixels;
  s.specular = s.specular.cwiseMax(0.0);
  return s;
}

void DichromaticOptions::validate() const {
  if (!source_colour.allFinite() || source_colour.minCoeff() < 0 || (source_colour.maxCoeff() > 0 && source_colour.minCoeff() <= 0))
    throw InputError(concat("DichromaticOptions::source_colour = (", source_colour.transpose(),
                            "): must be positive in every channel (or all zero: estimate it)"));
  for (auto [name, v] : {std::pair{"spatial_sigma", spatial_sigma}, {"range_sigma", range_sigma}, {"tolerance", tolerance}})
    if (!(v > 0 && std::isfinite(v))) throw InputError(concat("DichromaticOptions::", name, " = ", v, ": must be > 0"));
  if (!(dark_fraction >= 0 && dark_fraction < 1))
    throw InputError(concat("DichromaticOptions::dark_fraction = ", dark_fraction, ": must be in [0, 1)"));
  if (!(min_saturation >= 0 && min_saturation < 2.0 / 3))
    throw InputError(concat("DichromaticOptions::min_saturation = ", min_saturation, ": must be in [0, 2/3)"));
  if (!(view_quantile >= 0 && view_quantile <= 1))
    throw InputError(concat("DichromaticOptions::view_quantile = ", view_quantile, ": must be in [0, 1]"));
  if (max_iterations < 0) throw InputError(concat("DichromaticOptions::max_iterations = ", max_iterations, ": must be >= 0"));
}

OptionValues DichromaticOptions::describe() const {
  return {{"source_colour", source_colour.maxCoeff() > 0 ? concat(source_colour(0), ",", source_colour(1), ",", source_colour(2))
                                                         : std::string("estimate")},
          {"spatial_sigma", concat(spatial_sigma)},
          {"range_sigma", concat(range_sigma)},
          {"tolerance", concat(tolerance)},
          {"max_iterations", std::to_string(max_iterations)},
          {"dark_fraction", concat(dark_fraction)},
          {"min_saturation", concat(min_saturation)},
          {"share_across_images", share_across_images ? "true" : "false"},
          {"view_quantile", concat(view_quantile)},
          {"filter_shared", filter_shared ? "true" : "false"},
          {"threads", std::to_string(threads)}};
}

namespace {

void check_images(const std::vector<MatrixX3d>& images, int height, int width, const std::vector<char>& mask,
                  const char* what) {
  if (images.empty()) throw InputError(concat(what, ": no images"));
  const Index P = Index(height) * width;
  if (height <= 0 || width <= 0) throw InputError(concat(what, ": image size ", width, " x ", height));
  for (std::size_t j = 0; j < images.size(); ++j) {
    if (images[j].rows() != P)
      throw InputError(concat(what, ": image ", j, " has ", images[j].rows(), " pixels, expected ", P));
    if (!images[j].allFinite()) throw InputError(concat(what, ": image ", j, " holds NaN or infinite values"));
  }
  if (!mask.empty() && mask.size() != std::size_t(P))
    throw InputError(concat(what, ": mask has ", mask.size(), " pixels, expected ", P));
}

// The brightness (sum of channels) below which a pixel of this image is dark.
double dark_level(const MatrixX3d& image, const std::vector<char>& mask, double fraction) {
  std::vector<double> sums;
  for (Index p = 0; p < image.rows(); ++p)
    if (mask.empty() || mask[std::size_t(p)]) sums.push_back(image.row(p).sum());
  if (sums.empty()) return 0;
  const std::size_t k = std::min(sums.size() - 1, std::size_t(0.99 * double(sums.size())));
  std::nth_element(sums.begin(), sums.begin() + std::ptrdiff_t(k), sums.end());
  return fraction * sums[k];
}

// sigma_max and the specular-free chromaticity lambda = (sigma - sigma_min) / (1 - 3 sigma_min)
// of a colour (source already white): the chromaticity of I - min_c I, which a highlight
// does not change.
struct Chromaticity {
  double sigma_max;
  Vector3d lambda;
};
Chromaticity chromaticity(const Vector3d& c) {
  const double sum = c.sum();
  const Vector3d sigma = c / sum;
  const double smin = std::max(0.0, sigma.minCoeff()), denom = 1 - 3 * smin;
  return {sigma.maxCoeff(), denom > 1e-9 ? Vector3d((sigma.array() - smin) / denom) : Vector3d::Constant(1.0 / 3)};
}

// Yang et al.'s iteration on one map: Lambda := max(Lambda, JBF(Lambda; guide)) until stable.
// The range kernel compares the whole specular-free chromaticity (P x 3), not only its
// maximum as Yang et al. do: two hues of equal lambda_max would otherwise pass for one
// colour, and the max operator would carry the larger Lambda across the whole region.
int filter_chromaticity(VectorXd& lambda_max, const MatrixX3d& guide, const std::vector<char>& valid, int height,
                        int width, const DichromaticOptions& o) {
  const int radius = std::max(1, int(std::ceil(2 * o.spatial_sigma)));
  std::vector<double> spatial(std::size_t(2 * radius + 1));
  for (int d = -radius; d <= radius; ++d)
    spatial[std::size_t(d + radius)] = std::exp(-0.5 * d * d / (o.spatial_sigma * o.spatial_sigma));
  const double inv_r = 0.5 / (o.range_sigma * o.range_sigma);
  int it = 0;
  for (; it < o.max_iterations; ++it) {
    VectorXd next = lambda_max;
    double change = 0;
#pragma omp parallel for reduction(max : change) schedule(dynamic, 8)
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const Index p = Index(y) * width + x;
        if (!valid[std::size_t(p)]) continue;
        double num = 0, den = 0;
        for (int dy = -radius; dy <= radius; ++dy) {
          const int yy = y + dy;
          if (yy < 0 || yy >= height) continue;
          for (int dx = -radius; dx <= radius; ++dx) {
            const int xx = x + dx;
            if (xx < 0 || xx >= width) continue;
            const Index q = Index(yy) * width + xx;
            if (!valid[std::size_t(q)]) continue;
            const double g2 = (guide.row(q) - guide.row(p)).squaredNorm();
            const double wgt = spatial[std::size_t(dy + radius)] * spatial[std::size_t(dx + radius)] * std::exp(-g2 * inv_r);
            num += wgt * lambda_max(q);
            den += wgt;
          }
        }
        const double filtered = den > 0 ? num / den : lambda_max(p);
        if (filtered > lambda_max(p)) {
          next(p) = filtered;
          change = std::max(change, filtered - lambda_max(p));
        }
      }
    lambda_max = std::move(next);
    if (change < o.tolerance) {
      ++it;
      break;
    }
  }
  return it;
}

// Splits a white-source colour given its maximum diffuse chromaticity; a diffuse colour
// within `gap` of the source's (Lambda - 1/3 < gap) is left whole.
void split(const Vector3d& c, double Lambda, double gap, Vector3d& diffuse, double& m_s) {
  const double sum = c.sum();
  m_s = 0;
  if (Lambda > 1.0 / 3 + std::max(gap, 1e-6) && sum > 0) {
    const double m_d = (3 * c.maxCoeff() - sum) / (3 * Lambda - 1);
    // The diffuse part stays non-negative: m_s / 3 at most the smallest channel.
    m_s = std::clamp(sum - m_d, 0.0, 3 * std::max(0.0, c.minCoeff()));
  }
  diffuse = c.array() - m_s / 3;
}

}  // namespace

Vector3d estimate_source_colour(const std::vector<MatrixX3d>& images, int height, int width,
                                const std::vector<char>& mask, int window) {
  check_images(images, height, width, mask, "source colour estimate");
  if (window < 2) throw InputError(concat("source colour estimate: window = ", window, ": must be >= 2"));
  const Index P = Index(height) * width, N = Index(images.size());
  std::vector<double> dark(images.size());
  for (std::size_t j = 0; j < images.size(); ++j) dark[j] = dark_level(images[j], mask, 0.05);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Index planes = 0;
  auto add_group = [&](const Eigen::Matrix3d& M) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
    const Vector3d e = es.eigenvalues();  // ascending
    if (!(e(2) > 0)) return;
    // A plane: the colour changes (e1 well above zero), but within two dimensions (e0 small).
    if (e(1) / e(2) < 1e-3 || e(0) / e(1) > 0.05) return;
    const Vector3d n = es.eigenvectors().col(0);
    A += (e(1) / e(2)) * n * n.transpose();
    ++planes;
  };
  if (N >= 3) {
    for (Index p = 0; p < P; ++p) {
      if (!mask.empty() && !mask[std::size_t(p)]) continue;
      Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
      int lit = 0;
      for (Index j = 0; j < N; ++j) {
        const Vector3d c = images[std::size_t(j)].row(p).transpose();
        if (c.sum() <= dark[std::size_t(j)]) continue;
        M += c * c.transpose();
        ++lit;
      }
      if (lit >= 3) add_group(M);
    }
  } else {
    for (std::size_t j = 0; j < images.size(); ++j)
      for (int y0 = 0; y0 + window <= height; y0 += window)
        for (int x0 = 0; x0 + window <= width; x0 += window) {
          Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
          int lit = 0;
          for (int y = y0; y < y0 + window; ++y)
            for (int x = x0; x < x0 + window; ++x) {
              const Index p = Index(y) * width + x;
              if (!mask.empty() && !mask[std::size_t(p)]) continue;
              const Vector3d c = images[j].row(p).transpose();
              if (c.sum() <= dark[j]) continue;
              M += c * c.transpose();
              ++lit;
            }
          if (lit >= 3) add_group(M);
        }
  }
  if (planes < 10)
    throw InputError(concat("source colour estimate: only ", planes,
                            " pixels or windows change colour as a highlight does; give the source colour"));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(A);
  Vector3d s = es.eigenvectors().col(0);
  if (s.sum() < 0) s = -s;
  if (s.minCoeff() <= 0)
    throw InputError(concat("source colour estimate: the dichromatic planes meet at (", s.transpose(),
                            "), not a colour; give the source colour"));
  return s.normalized();
}

DichromaticSeparation separate_dichromatic(const std::vector<MatrixX3d>& images, int height, int width,
                                           const std::vector<char>& mask, const DichromaticOptions& options) {
  options.validate();
  check_images(images, height, width, mask, "dichromatic separation");
  const ThreadScope threads(options.threads);
  Stopwatch clock;
  const Index P = Index(height) * width, N = Index(images.size());
  DichromaticSeparation r;
  r.source_estimated = options.source_colour.maxCoeff() <= 0;
  Vector3d S = r.source_estimated ? estimate_source_colour(images, height, width, mask) : options.source_colour;
  S /= S.mean();
  r.source_colour = S;
  // White-source colours and which are bright enough to trust their chromaticity.
  std::vector<MatrixX3d> white(images.size());
  std::vector<std::vector<char>> bright(images.size());
  for (Index j = 0; j < N; ++j) {
    white[std::size_t(j)] = images[std::size_t(j)] * S.cwiseInverse().asDiagonal();
    const double dark = dark_level(white[std::size_t(j)], mask, options.dark_fraction);
    bright[std::size_t(j)].resize(std::size_t(P));
    for (Index p = 0; p < P; ++p)
      bright[std::size_t(j)][std::size_t(p)] = (mask.empty() || mask[std::size_t(p)]) &&
                                               white[std::size_t(j)].row(p).sum() > std::max(dark, 1e-12) &&
                                               white[std::size_t(j)].row(p).minCoeff() >= 0;
  }
  const bool shared = options.share_across_images && N > 1;
  const Index maps = shared ? 1 : N;
  r.max_chromaticity = MatrixXd::Constant(P, maps, 1.0 / 3);
  int iterations = 0;
  for (Index k = 0; k < maps; ++k) {
    VectorXd Lambda = VectorXd::Constant(P, 1.0 / 3);
    MatrixX3d guide = MatrixX3d::Constant(P, 3, 1.0 / 3);
    std::vector<char> valid(std::size_t(P), 0);
    for (Index p = 0; p < P; ++p) {
      if (!shared) {
        if (!bright[std::size_t(k)][std::size_t(p)]) continue;
        const Chromaticity c = chromaticity(white[std::size_t(k)].row(p).transpose());
        Lambda(p) = c.sigma_max;
        guide.row(p) = c.lambda.transpose();
        valid[std::size_t(p)] = 1;
        continue;
      }
      // Over the images where the pixel is lit well (a quarter of its brightest at least, so
      // that noise does not swamp the chromaticity): a quantile of sigma_max over those views
      // (a highlight only lowers it); the guide is the mean specular-free chromaticity.
      double top = 0;
      for (Index j = 0; j < N; ++j)
        if (bright[std::size_t(j)][std::size_t(p)]) top = std::max(top, white[std::size_t(j)].row(p).sum());
      std::vector<double> views;
      Vector3d guide_sum = Vector3d::Zero();
      for (Index j = 0; j < N; ++j) {
        if (!bright[std::size_t(j)][std::size_t(p)] || white[std::size_t(j)].row(p).sum() < 0.25 * top) continue;
        const Chromaticity c = chromaticity(white[std::size_t(j)].row(p).transpose());
        views.push_back(c.sigma_max);
        guide_sum += c.lambda;
      }
      if (views.empty()) continue;
      std::sort(views.begin(), views.end());
      const double at = options.view_quantile * double(views.size() - 1);
      const std::size_t lo = std::size_t(std::floor(at)), hi = std::min(views.size() - 1, lo + 1);
      Lambda(p) = views[lo] + (at - double(lo)) * (views[hi] - views[lo]);
      const int count = int(views.size());
      guide.row(p) = (guide_sum / count).transpose();
      valid[std::size_t(p)] = 1;
    }
    if (!shared || options.filter_shared)
      iterations = std::max(iterations, filter_chromaticity(Lambda, guide, valid, height, width, options));
    r.max_chromaticity.col(k) = Lambda;
  }
  r.diffuse.resize(images.size());
  r.specular.resize(images.size());
  for (Index j = 0; j < N; ++j) {
    MatrixX3d& d = r.diffuse[std::size_t(j)];
    MatrixX3d& s = r.specular[std::size_t(j)];
    d = images[std::size_t(j)];
    s = MatrixX3d::Zero(P, 3);
    const VectorXd& Lambda = r.max_chromaticity.col(shared ? 0 : j);
    for (Index p = 0; p < P; ++p) {
      if (!bright[std::size_t(j)][std::size_t(p)]) continue;
      Vector3d diffuse;
      double m_s;
      split(white[std::size_t(j)].row(p).transpose(), Lambda(p), options.min_saturation, diffuse, m_s);
      d.row(p) = diffuse.cwiseProduct(S).transpose();
      s.row(p) = (m_s / 3) * S.transpose();
    }
  }
  Summary& sm = r.summary;
  sm.method = "dichromatic-bilateral";
  sm.options = options.describe();
  sm.iterations = iterations;
  sm.total_seconds = clock.seconds();
  sm.message = concat(shared ? (options.filter_shared ? "one diffuse chromaticity per pixel (filtered) over "
                                                     : "one diffuse chromaticity per pixel over ")
                             : "per image, ",
                      N, " images; source colour (",
                      S(0), ", ", S(1), ", ", S(2), ")", r.source_estimated ? " estimated" : " given");
  return r;
}

double rank3_residual(const std::vector<MatrixX3d>& images, const std::vector<char>& mask, double dark_fraction,
                      Index* pixels) {
  if (images.empty()) throw InputError("rank3_residual: no images");
  const Index P = images[0].rows(), N = Index(images.size());
  for (std::size_t j = 0; j < images.size(); ++j)
    if (images[j].rows() != P) throw InputError(concat("rank3_residual: image ", j, " has ", images[j].rows(), " pixels, image 0 ", P));
  if (!mask.empty() && mask.size() != std::size_t(P))
    throw InputError(concat("rank3_residual: mask has ", mask.size(), " pixels, expected ", P));
  std::vector<double> dark(images.size());
  for (std::size_t j = 0; j < images.size(); ++j) dark[j] = dark_level(images[j], mask, dark_fraction);
  std::vector<Index> lit;
  for (Index p = 0; p < P; ++p) {
    if (!mask.empty() && !mask[std::size_t(p)]) continue;
    bool all = true;
    for (Index j = 0; j < N && all; ++j) all = images[std::size_t(j)].row(p).sum() > dark[std::size_t(j)];
    if (all) lit.push_back(p);
  }
  if (pixels) *pixels = Index(lit.size());
  MatrixXd M(N, Index(lit.size()));
  for (Index j = 0; j < N; ++j)
    for (std::size_t i = 0; i < lit.size(); ++i) M(j, Index(i)) = images[std::size_t(j)].row(lit[i]).mean();
  return energy_beyond_rank(M, 3);
}

double energy_beyond_rank(const MatrixXd& M, int rank) {
  if (rank < 0) throw InputError(concat("energy_beyond_rank: rank = ", rank, ": must be >= 0"));
  const bool wide = M.cols() > M.rows();
  const MatrixXd G = wide ? MatrixXd(M * M.transpose()) : MatrixXd(M.transpose() * M);
  const VectorXd e = Eigen::SelfAdjointEigenSolver<MatrixXd>(G, Eigen::EigenvaluesOnly).eigenvalues().reverse();
  const double total = e.cwiseMax(0.0).sum();
  if (!(total > 0)) return 0;
  double beyond = 0;
  for (Index k = rank; k < e.size(); ++k) beyond += std::max(0.0, e(k));
  return beyond / total;
}

}  // namespace aptk
