#include "aptk/acquisition/simulated_rig.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "aptk/core/error.h"
#include "aptk/core/parallel.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void SensorModel::validate() const {
  if (!(read_noise >= 0) || !std::isfinite(read_noise))
    throw InputError(concat("SensorModel::read_noise = ", read_noise, ": must be a finite number >= 0"));
  if (!(leakage >= 0 && leakage < 1)) throw InputError(concat("SensorModel::leakage = ", leakage, ": must be in [0, 1)"));
  if (!(view_gain_mismatch >= 0 && view_gain_mismatch < 0.5))
    throw InputError(concat("SensorModel::view_gain_mismatch = ", view_gain_mismatch, ": must be in [0, 0.5)"));
  if (!(pixel_gain_mismatch >= 0 && pixel_gain_mismatch < 0.5))
    throw InputError(concat("SensorModel::pixel_gain_mismatch = ", pixel_gain_mismatch, ": must be in [0, 0.5)"));
}

namespace {

/// The entries of a stored transport are light: finite and >= 0.
void require_light(const LinearOperator& T) {
  auto bad = [](Index i, Index j, double v) {
    return InputError(concat("simulated rig: transport entry (", i, ", ", j, ") = ", v, ", expected finite and >= 0"));
  };
  if (const auto* S = dynamic_cast<const SparseOperator*>(&T)) {
    const auto& M = S->matrix();
    for (Index k = 0; k < M.outerSize(); ++k)
      for (SparseOperator::Csr::InnerIterator it(M, k); it; ++it)
        if (!(it.value() >= 0) || !std::isfinite(it.value())) throw bad(it.row(), it.col(), it.value());
  }
  auto check_dense = [&](const auto& M) {
    for (Index j = 0; j < M.cols(); ++j)
      for (Index i = 0; i < M.rows(); ++i)
        if (!(M(i, j) >= 0) || !std::isfinite(double(M(i, j)))) throw bad(i, j, double(M(i, j)));
  };
  if (const auto* D = dynamic_cast<const DenseOperator<double>*>(&T)) check_dense(D->matrix());
  if (const auto* D = dynamic_cast<const DenseOperator<float>*>(&T)) check_dense(D->matrix());
}

}  // namespace

SimulatedRig::SimulatedRig(Eigen::SparseMatrix<double> transport, ProjectorDescription projector,
                           CameraDescription camera, SensorModel sensor)
    : SimulatedRig(std::make_shared<const SparseOperator>(SparseOperator::Csr(std::move(transport))), projector, camera,
                   sensor) {}

SimulatedRig::SimulatedRig(std::shared_ptr<const LinearOperator> transport, ProjectorDescription projector,
                           CameraDescription camera, SensorModel sensor, bool coaxial)
    : T_(std::move(transport)), projector_(projector), camera_(camera), sensor_(sensor),
      coaxial_(coaxial) {
  projector_.validate();
  camera_.validate();
  sensor_.validate();
  APTK_CHECK(T_ != nullptr, "no transport");
  require_light(*T_);
  if (T_->rows() != camera_.values() || T_->cols() != projector_.pixels())
    throw InputError(concat("simulated rig: the transport is ", T_->rows(), " x ", T_->cols(), ", the camera has ",
                            camera_.pixels(), " pixels", camera_.channels > 1 ? concat(" x ", camera_.channels, " channels") : "",
                            " and the projector ", projector_.pixels()));
  if (coaxial_ && (projector_.width != camera_.width || projector_.height != camera_.height ||
                   projector_.views != camera_.views))
    throw InputError(concat("simulated rig: a coaxial rig pairs equal views; the projector is ", projector_.views, " x ",
                            projector_.width, " x ", projector_.height, ", the camera ", camera_.views, " x ",
                            camera_.width, " x ", camera_.height));
  if (sensor_.view_gain_mismatch > 0 || sensor_.pixel_gain_mismatch > 0) {
    Rng gains(sensor_.seed, 0x6A1);
    camera_gain_.resize(camera_.values());
    for (int v = 0; v < camera_.views; ++v) {
      const double view_gain = 1 + sensor_.view_gain_mismatch * gains.normal();
      for (int y = 0; y < camera_.height; ++y)
        for (int x = 0; x < camera_.width; ++x) {
          const double ramp = camera_.width > 1 ? 2.0 * x / (camera_.width - 1) - 1 : 0.0;
          camera_gain_(v * camera_.view_pixels() + Index(y) * camera_.width + x) =
              view_gain * (1 + sensor_.pixel_gain_mismatch * ramp);
        }
    }
    // A colour sensor's channels share its pixels' gains.
    for (int k = 1; k < camera_.channels; ++k) camera_gain_.segment(k * camera_.pixels(), camera_.pixels()) = camera_gain_.head(camera_.pixels());
  }
}

MatrixXd SimulatedRig::radiance(const Eigen::Ref<const MatrixXd>& light) const {
  MatrixXd r;
  T_->apply(light, r);
  if (camera_gain_.size()) r = camera_gain_.asDiagonal() * r;
  return r;
}

VectorXd SimulatedRig::emitted(const Pattern& p) const {
  const double b = projector_.black_level, g = projector_.gamma;
  const Eigen::ArrayXd response = g == 1.0 ? Eigen::ArrayXd(p.array()) : Eigen::ArrayXd(p.array().pow(g));
  VectorXd light = (b + (1 - b) * response).matrix();
  if (sensor_.leakage > 0) {
    const int w = projector_.width, h = projector_.height;
    VectorXd spread(light.size());
    for (int v = 0; v < projector_.views; ++v)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double sum = 0;
        int n = 0;
        for (auto [dx, dy] : {std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}}) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          sum += light(v * projector_.view_pixels() + Index(yy) * w + xx);
          ++n;
        }
        const Index i = v * projector_.view_pixels() + Index(y) * w + x;
        spread(i) = (1 - sensor_.leakage) * light(i) + (n ? sensor_.leakage * sum / n : sensor_.leakage * light(i));
      }
    light = spread;
  }
  return light;
}

VectorXd SimulatedRig::expected_radiance(const Pattern& p) const {
  validate_pattern(p, projector_, 0);
  return radiance(emitted(p)).col(0);
}

std::vector<Frame> SimulatedRig::capture(const std::vector<Pattern>& patterns) {
  for (std::size_t i = 0; i < patterns.size(); ++i) validate_pattern(patterns[i], projector_, i);
  const Index n = Index(patterns.size());
  std::vector<Frame> frames(patterns.size());
  const double scale = camera_.sensitivity * camera_.exposure, top = camera_.max_dn();
  // Patterns in groups, each one product: an H-matrix or sparse transport is streamed once per
  // group rather than once per pattern (a few hundred MB at most for a megapixel projector).
  constexpr Index kGroup = 16;
  MatrixXd light, R;
  for (Index g0 = 0; g0 < n; g0 += kGroup) {
    const Index g = std::min(kGroup, n - g0);
    light.resize(projector_.pixels(), g);
    for (Index k = 0; k < g; ++k) light.col(k) = emitted(patterns[std::size_t(g0 + k)]);
    R = radiance(light);
    // Noise by frame number: a resumed rig (resume_after) takes the frames an uninterrupted one
    // would, and frames are independent, so they are drawn in parallel.
    FirstError errors;  // an allocation that fails must not leave the parallel region
#pragma omp parallel for schedule(static) if (g > 1 && R.rows() > 4096)
    for (Index k = 0; k < g; ++k) errors.run([&] {
      Frame& f = frames[std::size_t(g0 + k)];
      f.exposure = camera_.exposure;
      f.sequence = sequence_ + std::uint64_t(g0 + k);
      Rng rng(sensor_.seed, 0x5EED + f.sequence);
      const auto r = R.col(k);
      f.dn.resize(r.size());
      for (Index i = 0; i < r.size(); ++i) {
        // An H-matrix's compression error can make tiny entries slightly negative: light is >= 0.
        const double mean = std::max(0.0, scale * r(i));
        double e = mean;
        if (sensor_.shot_noise && mean > 0) {
          // Poisson for small means, its normal limit above (identical to 1e-3 there, far cheaper).
          e = mean < 1e4 ? double(std::poisson_distribution<long long>(mean)(rng.engine()))
                         : mean + std::sqrt(mean) * rng.normal();
        }
        if (sensor_.read_noise > 0) e += sensor_.read_noise * rng.normal();
        f.dn(i) = std::clamp(std::round(camera_.black_level + camera_.gain * e), 0.0, top);
      }
    });
    errors.rethrow();
  }
  sequence_ += std::uint64_t(n);
  frames_ += std::uint64_t(n);
  return frames;
}

bool SimulatedRig::set_exposure(double seconds) {
  if (!(seconds > 0) || !std::isfinite(seconds))
    throw InputError(concat("simulated rig: exposure ", seconds, " s, expected a finite number > 0"));
  camera_.exposure = seconds;
  return true;
}

}  // namespace aptk::acquisition
