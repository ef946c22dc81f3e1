#include "aptk/acquisition/patterns.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"
#include "aptk/core/image.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::VectorXd;

namespace {

int bits_for(int n) {
  int b = 0;
  while ((1 << b) < n) ++b;
  return b;
}

unsigned to_gray(unsigned v) { return v ^ (v >> 1); }
unsigned from_gray(unsigned g) {
  for (unsigned shift = 1; shift < 32; shift <<= 1) g ^= g >> shift;
  return g;
}

}  // namespace

void write_pattern_png(const std::string& path, const Pattern& pattern, const ProjectorDescription& p, int view) {
  validate_pattern(pattern, p, 0);
  APTK_CHECK(view >= 0 && view < p.views, "no such projector view");
  Image img(p.width, p.height, 1);
  const Index first = Index(view) * p.view_pixels();
  for (Index k = 0; k < p.view_pixels(); ++k) img.pixels[std::size_t(k)] = float(pattern(first + k));
  write_png(path, img, PngOptions{16, false});
}

Pattern full_pattern(const ProjectorDescription& p, double value) {
  p.validate();
  if (!(value >= 0 && value <= 1)) throw InputError(concat("full pattern: value ", value, " is outside [0, 1]"));
  return Pattern::Constant(p.pixels(), value);
}

std::vector<Pattern> block_patterns(const ProjectorDescription& p, int level) {
  require_single_view(p, "block patterns");
  p.validate();
  const int n = 1 << std::max(level, 0);
  if (level < 0 || n > std::min(p.width, p.height))
    throw InputError(concat("block patterns: level ", level, " needs 0..", bits_for(std::min(p.width, p.height) + 1) - 1,
                            " for a ", p.width, " x ", p.height, " projector"));
  const int bw = p.width / n, bh = p.height / n;
  std::vector<Pattern> out;
  for (int by = 0; by < n; ++by)
    for (int bx = 0; bx < n; ++bx) {
      Pattern pat = Pattern::Zero(p.pixels());
      const int x1 = bx == n - 1 ? p.width : (bx + 1) * bw, y1 = by == n - 1 ? p.height : (by + 1) * bh;
      for (int y = by * bh; y < y1; ++y)
        for (int x = bx * bw; x < x1; ++x) pat(Index(y) * p.width + x) = 1;
      out.push_back(std::move(pat));
    }
  return out;
}

std::vector<Pattern> stripe_patterns(const ProjectorDescription& p, bool gray, bool inverse) {
  require_single_view(p, "stripe patterns");
  p.validate();
  std::vector<Pattern> out;
  for (int axis = 0; axis < 2; ++axis) {
    const int extent = axis == 0 ? p.width : p.height, bits = bits_for(extent);
    for (int b = bits - 1; b >= 0; --b) {
      Pattern pat(p.pixels());
      for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x) {
          const unsigned v = unsigned(axis == 0 ? x : y), code = gray ? to_gray(v) : v;
          pat(Index(y) * p.width + x) = (code >> b) & 1u ? 1.0 : 0.0;
        }
      out.push_back(pat);
      if (inverse) out.push_back((1.0 - pat.array()).matrix());
    }
  }
  return out;
}

StripeDecoding decode_stripes(const std::vector<VectorXd>& radiance, const ProjectorDescription& p, bool gray,
                              double min_contrast) {
  const int bx = bits_for(p.width), by = bits_for(p.height);
  const std::size_t expected = std::size_t(2 * (bx + by));
  if (radiance.size() != expected)
    throw InputError(concat("stripe decoding: ", radiance.size(), " frames, a ", p.width, " x ", p.height,
                            " projector's stripes with complements need ", expected));
  const Index n = radiance.front().size();
  StripeDecoding d;
  d.x.assign(std::size_t(n), 0);
  d.y.assign(std::size_t(n), 0);
  d.valid.assign(std::size_t(n), 1);
  for (Index i = 0; i < n; ++i) {
    std::size_t f = 0;
    for (int axis = 0; axis < 2; ++axis) {
      const int bits = axis == 0 ? bx : by;
      unsigned code = 0;
      for (int b = bits - 1; b >= 0; --b, f += 2) {
        const double diff = radiance[f](i) - radiance[f + 1](i);
        if (std::fabs(diff) <= min_contrast) d.valid[std::size_t(i)] = 0;
        code |= (diff > 0 ? 1u : 0u) << b;
      }
      const int v = int(gray ? from_gray(code) : code);
      (axis == 0 ? d.x : d.y)[std::size_t(i)] = v;
      if (v >= (axis == 0 ? p.width : p.height)) d.valid[std::size_t(i)] = 0;
    }
  }
  return d;
}

std::vector<Pattern> checkerboard_patterns(const ProjectorDescription& p, int square, int step) {
  require_single_view(p, "checkerboard patterns");
  p.validate();
  if (square < 1 || step < 1 || square % step != 0)
    throw InputError(concat("checkerboards: square ", square, " and step ", step,
                            ": both must be >= 1 and the step must divide the square"));
  std::vector<Pattern> out;
  for (int sy = 0; sy < square; sy += step)
    for (int sx = 0; sx < square; sx += step) {
      Pattern pat(p.pixels());
      for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x)
          pat(Index(y) * p.width + x) = (((x + sx) / square + (y + sy) / square) % 2) ? 1.0 : 0.0;
      out.push_back(pat);
      out.push_back((1.0 - pat.array()).matrix());  // the complement: every pixel lit in half the set
    }
  return out;
}

DirectGlobal separate_direct_global(const std::vector<VectorXd>& radiance, double b) {
  if (radiance.size() < 2) throw InputError("direct/global separation: needs at least 2 frames");
  if (!(b >= 0 && b < 1)) throw InputError(concat("direct/global separation: black level ", b, " is outside [0, 1)"));
  VectorXd hi = radiance.front(), lo = radiance.front();
  for (const auto& r : radiance) {
    if (r.size() != hi.size()) throw InputError("direct/global separation: the frames differ in size");
    hi = hi.cwiseMax(r);
    lo = lo.cwiseMin(r);
  }
  DirectGlobal out;
  out.direct = ((hi - lo) / (1 - b)).cwiseMax(0.0);
  out.global = (2 * (lo - b * out.direct) / (1 + b)).cwiseMax(0.0);
  return out;
}

Eigen::MatrixXd hadamard_s_matrix(int n) {
  if (n < 1 || ((n + 1) & n) != 0) throw InputError(concat("S-matrix order ", n, ": must be 2^k - 1"));
  const int m = n + 1;
  Eigen::MatrixXd H = Eigen::MatrixXd::Ones(1, 1);
  while (H.rows() < m) {
    const Index k = H.rows();
    Eigen::MatrixXd N(2 * k, 2 * k);
    N << H, H, H, -H;
    H = N;
  }
  return (1.0 - H.bottomRightCorner(n, n).array()) / 2.0;
}

std::vector<Pattern> hadamard_patterns(const ProjectorDescription& p, const std::vector<std::vector<Index>>& sources) {
  require_single_view(p, "Hadamard patterns");
  p.validate();
  if (sources.empty()) throw InputError("Hadamard patterns: no sources");
  int n = 1;
  while (n < int(sources.size())) n = 2 * n + 1;
  const Eigen::MatrixXd S = hadamard_s_matrix(n);
  for (std::size_t j = 0; j < sources.size(); ++j)
    for (Index px : sources[j])
      if (px < 0 || px >= p.pixels())
        throw InputError(concat("Hadamard patterns: source ", j, " holds pixel ", px, ", outside 0..", p.pixels() - 1));
  std::vector<Pattern> out;
  for (int i = 0; i < n; ++i) {
    Pattern pat = Pattern::Zero(p.pixels());
    for (std::size_t j = 0; j < sources.size(); ++j)
      if (S(i, Index(j)) > 0.5)
        for (Index px : sources[j]) pat(px) = 1;
    out.push_back(std::move(pat));
  }
  return out;
}

std::vector<VectorXd> hadamard_demultiplex(const std::vector<VectorXd>& radiance, std::size_t sources) {
  const int n = int(radiance.size());
  if (n < 1 || ((n + 1) & n) != 0 || sources > std::size_t(n))
    throw InputError(concat("Hadamard demultiplexing: ", n, " frames for ", sources,
                            " sources; expected the 2^k - 1 >= sources frames of hadamard_patterns"));
  const Eigen::MatrixXd S = hadamard_s_matrix(n);
  const Eigen::MatrixXd Sinv = (2.0 / (n + 1)) * (2 * S.transpose().array() - 1.0).matrix();
  Eigen::MatrixXd M(radiance.front().size(), n);
  for (int i = 0; i < n; ++i) {
    if (radiance[std::size_t(i)].size() != M.rows()) throw InputError("Hadamard demultiplexing: the frames differ in size");
    M.col(i) = radiance[std::size_t(i)];
  }
  const Eigen::MatrixXd X = M * Sinv.transpose();  // x_j = sum_i Sinv(j, i) m_i
  std::vector<VectorXd> out;
  for (std::size_t j = 0; j < sources; ++j) out.push_back(X.col(Index(j)));
  return out;
}

}  // namespace aptk::acquisition
