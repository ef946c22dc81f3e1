#include "aptk/acquisition/interreflections.h"

#include <Eigen/LU>

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/hmatrix/hmatrix_lu.h"
#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void InterreflectionOptions::validate() const {
  if (!(lu_eps > 0 && lu_eps < 1)) throw InputError(concat("InterreflectionOptions::lu_eps = ", lu_eps, ": must be in (0, 1)"));
  if (batch < 1) throw InputError(concat("InterreflectionOptions::batch = ", batch, ": must be >= 1"));
}

OptionValues InterreflectionOptions::describe() const {
  return {{"lu_eps", concat(lu_eps)}, {"batch", std::to_string(batch)}, {"threads", std::to_string(threads)}};
}

namespace {

/// One channel's split: t square (n x n), L its n camera values. Fills r's vectors and
/// status; returns false when cancelled or the H-LU failed (status and message set).
bool cancel_channel(const TransportFile& t, const VectorXd& L, const InterreflectionOptions& o, const std::string& label,
                    InterreflectionSplit& r) {
  const Index n = t.rows();
  Summary& s = r.summary;
  // A solver for T X = B: H-LU for an H-matrix, dense LU for a small transport.
  std::function<MatrixXd(const MatrixXd&)> solve;
  HLu hlu;
  Eigen::PartialPivLU<MatrixXd> dense_lu;
  if (const HMatrix* H = t.h_matrix()) {
    HLuOptions lo;
    lo.eps = o.lu_eps;
    lo.threads = o.threads;
    lo.progress = o.progress;
    hlu = HLu::factorize(*H, lo);
    if (!hlu.summary().usable()) {
      s.status = hlu.summary().status;
      s.message = "H-LU of the transport" + label + ": " + hlu.summary().message;
      return false;
    }
    solve = [&](const MatrixXd& B) { return hlu.solve(B); };
  } else {
    dense_lu.compute(t.T->to_dense());
    solve = [&](const MatrixXd& B) { return MatrixXd(dense_lu.solve(B)); };
  }
  // diag(T^-1), from T^-1 applied to blocks of the identity.
  VectorXd diag_inverse(n);
  ProgressReporter progress(o.progress, "diag(T^-1)" + label, std::size_t(n));
  for (Index j0 = 0; j0 < n; j0 += o.batch) {
    const Index m = std::min<Index>(o.batch, n - j0);
    MatrixXd E = MatrixXd::Zero(n, m);
    for (Index k = 0; k < m; ++k) E(j0 + k, k) = 1;
    const MatrixXd X = solve(E);
    for (Index k = 0; k < m; ++k) diag_inverse(j0 + k) = X(j0 + k, k);
    if (!progress.update(std::size_t(j0 + m))) {
      s.status = Status::Cancelled;
      s.message = "cancelled";
      return false;
    }
  }
  r.direct_transport.resize(n);
  for (Index i = 0; i < n; ++i) {
    const double d = diag_inverse(i);
    r.direct_transport(i) = d != 0 && std::isfinite(d) ? 1.0 / d : 0.0;
  }
  const VectorXd x = solve(L).col(0);  // T^-1 L: the illumination that made L
  r.direct = r.direct_transport.cwiseProduct(x);
  return true;
}

}  // namespace

InterreflectionSplit cancel_interreflections(const TransportFile& t, const VectorXd& L, const InterreflectionOptions& o) {
  o.validate();
  if (!t.T) throw InputError("interreflection cancellation: the transport holds no matrix");
  const Index n = t.cols(), channels = t.channels;
  if (t.rows() != n * channels)
    throw InputError(concat("interreflection cancellation needs a square transport (a coaxial rig)",
                            channels > 1 ? " in each channel" : "", "; this one is ", t.rows(), " x ", t.cols(),
                            channels > 1 ? concat(" over ", channels, " channels") : ""));
  if (L.size() != t.rows())
    throw InputError(concat("interreflection cancellation: the image has ", L.size(), " values, T has ", t.rows(),
                            channels > 1 ? concat(" (", n, " pixels x ", channels, " channels)") : ""));
  if (!L.allFinite()) throw InputError("interreflection cancellation: the image has non-finite pixels");
  if (!t.h_matrix() && n > kMaxDensePixels)
    throw InputError(concat("interreflection cancellation of a ", n, "-pixel transport stored as ", to_string(t.format),
                            " needs it as an H-matrix (aptk acquire symmetric, or aptk hmatrix build); at most ",
                            kMaxDensePixels, " pixels are inverted densely"));
  ThreadScope threads(o.threads);
  Stopwatch clock;
  InterreflectionSplit r;
  Summary& s = r.summary;
  s.method = "interreflection-cancellation";
  s.options = o.describe();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  // Each channel's transport is square on its own: a colour image is split channel by channel.
  r.direct.resize(t.rows());
  r.direct_transport.resize(t.rows());
  static const char* const names[] = {"red", "green", "blue"};
  for (Index k = 0; k < channels; ++k) {
    const std::string label = channels == 1 ? "" : concat(", ", k < 3 && channels == 3 ? names[k] : concat("channel ", k));
    InterreflectionSplit c;
    if (!cancel_channel(t.channel(int(k)), L.segment(k * n, n), o, label, c)) {
      s.status = c.summary.status;
      s.message = c.summary.message;
      r.direct.resize(0);  // no part of a split that did not finish
      r.direct_transport.resize(0);
      return r;
    }
    r.direct.segment(k * n, n) = c.direct;
    r.direct_transport.segment(k * n, n) = c.direct_transport;
  }
  const Index singular = (r.direct_transport.array() == 0).count();
  r.indirect = L - r.direct;
  r.negative_direct = (r.direct.array() < 0).count();
  const double l1 = L.lpNorm<1>();
  r.indirect_fraction = l1 > 0 ? r.indirect.lpNorm<1>() / l1 : 0;
  s.status = singular ? Status::NumericalIssue : Status::Success;
  s.message = singular ? concat(singular, " entries of diag(T^-1) are zero or not finite")
                       : concat("indirect light is ", r.indirect_fraction, " of the image (L1 norm)");
  s.iterations = int(channels * ((n + o.batch - 1) / o.batch));
  s.total_seconds = clock.seconds();
  return r;
}

}  // namespace aptk::acquisition
