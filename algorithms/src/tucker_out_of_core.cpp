#include "aptk/algorithms/tucker_out_of_core.h"

#include <cmath>
#include <memory>
#include <filesystem>
#include <numeric>
#include <optional>
#include <unistd.h>

#include "aptk/algorithms/multilinear.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::size_t parse_byte_size(std::string_view text) {
  std::string s(text);
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    throw InputError(concat("memory size '", text, "': expected a number with an optional unit, e.g. 2GiB or 512M"));
  }
  std::string unit = s.substr(used);
  while (!unit.empty() && unit.front() == ' ') unit.erase(unit.begin());
  double scale = 1;
  if (unit.empty() || unit == "B") scale = 1;
  else if (unit == "K" || unit == "KiB" || unit == "k") scale = 1024.0;
  else if (unit == "M" || unit == "MiB") scale = 1024.0 * 1024;
  else if (unit == "G" || unit == "GiB") scale = 1024.0 * 1024 * 1024;
  else if (unit == "T" || unit == "TiB") scale = 1024.0 * 1024 * 1024 * 1024;
  else if (unit == "KB") scale = 1e3;
  else if (unit == "MB") scale = 1e6;
  else if (unit == "GB") scale = 1e9;
  else throw InputError(concat("memory size '", text, "': unknown unit '", unit, "' (use B, KiB, MiB, GiB)"));
  if (!(v > 0)) throw InputError(concat("memory size '", text, "' must be positive"));
  // inf, or beyond what a size_t holds (the conversion would wrap to 0).
  if (!(v * scale < 0x1p63)) throw InputError(concat("memory size '", text, "' is too large; expected at most 8 EiB"));
  return std::size_t(v * scale);
}

namespace {

/// A tensor that is read in row blocks: an HDF5 dataset, or one in memory.
class RowSource {
 public:
  RowSource(const h5::File& f, std::string ds) : file_(&f), dataset_(std::move(ds)), shape_(f.shape(dataset_)) {}
  explicit RowSource(Tensor<double> t) : memory_(std::move(t)), shape_(memory_.shape()) {}
  const Shape& shape() const { return shape_; }
  bool in_memory() const { return file_ == nullptr; }
  const Tensor<double>& tensor() const { return memory_; }
  Tensor<double> read(std::size_t first, std::size_t count) const {
    if (file_) {
      Tensor<double> t = file_->read_rows<double>(dataset_, first, count);
      t.require_finite(file_->where(dataset_), first);
      return t;
    }
    Shape s = shape_;
    s[0] = count;
    const std::size_t row = shape_product(shape_, 1);
    std::vector<double> v(memory_.data() + first * row, memory_.data() + (first + count) * row);
    return Tensor<double>(s, std::move(v), {});
  }

 private:
  const h5::File* file_ = nullptr;
  std::string dataset_;
  Tensor<double> memory_;
  Shape shape_;
};

struct Blocks {
  std::size_t rows;   // per block
  std::size_t count;  // number of blocks
};

Blocks plan(const Shape& shape, std::size_t budget, const std::string& what) {
  const std::size_t row_bytes = shape_product(shape, 1) * sizeof(double);
  // A block, its converted copy inside HDF5, and contraction intermediates.
  const std::size_t per_block = budget / 4;
  if (row_bytes > per_block)
    throw InputError(concat("memory budget of ", budget, " bytes is too small for one row block of ", what, ": a row (",
                            shape_to_string(Shape(shape.begin() + 1, shape.end())), " values) needs ", row_bytes,
                            " bytes as float64 and the budget must hold 4 of them; raise OutOfCoreOptions::memory_bytes to at least ",
                            4 * row_bytes));
  const std::size_t rows = std::max<std::size_t>(1, std::min(shape[0], per_block / row_bytes));
  return {rows, (shape[0] + rows - 1) / rows};
}

Tensor<double> contract(Tensor<double> Y, const std::vector<MatrixXd>& U, const std::vector<std::size_t>& modes) {
  for (std::size_t m : modes) Y = mode_product_transposed(Y, U[m], m);
  return Y;
}

class Streamer {
 public:
  Streamer(const TuckerOptions& o, const OutOfCoreOptions& ooc, ProgressCallback progress)
      : o_(o), ooc_(ooc), progress_(std::move(progress)) {}

  /// ||T||^2 and the Grams of modes >= 1, in one pass.
  std::vector<MatrixXd> grams_after_0(const RowSource& src, double* norm2, const std::vector<bool>& want) {
    const Shape& s = src.shape();
    const Blocks b = plan(s, ooc_.memory_bytes, "the tensor");
    std::vector<MatrixXd> G(s.size());
    for (std::size_t n = 1; n < s.size(); ++n)
      if (want[n]) G[n] = MatrixXd::Zero(Index(s[n]), Index(s[n]));
    double nrm = 0;
    ProgressReporter rep(progress_, "streaming Grams", b.count);
    for (std::size_t k = 0; k < b.count; ++k) {
      const std::size_t r0 = k * b.rows, nr = std::min(b.rows, s[0] - r0);
      const Tensor<double> B = src.read(r0, nr);
      nrm += squared_norm(B);
      for (std::size_t n = 1; n < s.size(); ++n)
        if (want[n]) G[n] += unfolding_gram(B, n);
      check(rep.update(k + 1));
    }
    if (norm2) *norm2 = nrm;
    return G;
  }

  /// The mode-0 Gram from pairs of row blocks.
  MatrixXd gram_0(const RowSource& src) {
    const Shape& s = src.shape();
    const Blocks b = plan(s, ooc_.memory_bytes / 2, "the tensor (two blocks at once)");
    const Index I0 = Index(s[0]);
    const Index cols = Index(shape_product(s, 1));
    MatrixXd G = MatrixXd::Zero(I0, I0);
    ProgressReporter rep(progress_, "streaming the mode-0 Gram", b.count * (b.count + 1) / 2);
    std::size_t done = 0;
    using RowMap = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
    for (std::size_t i = 0; i < b.count; ++i) {
      const std::size_t ri = i * b.rows, ni = std::min(b.rows, s[0] - ri);
      const Tensor<double> Bi = src.read(ri, ni);
      const RowMap A(Bi.data(), Index(ni), cols);
      G.block(Index(ri), Index(ri), Index(ni), Index(ni)).noalias() = A * A.transpose();
      check(rep.update(++done));
      for (std::size_t j = i + 1; j < b.count; ++j) {
        const std::size_t rj = j * b.rows, nj = std::min(b.rows, s[0] - rj);
        const Tensor<double> Bj = src.read(rj, nj);
        const RowMap C(Bj.data(), Index(nj), cols);
        G.block(Index(ri), Index(rj), Index(ni), Index(nj)).noalias() = A * C.transpose();
        G.block(Index(rj), Index(ri), Index(nj), Index(ni)) = G.block(Index(ri), Index(rj), Index(ni), Index(nj)).transpose();
        check(rep.update(++done));
      }
    }
    return G;
  }

  /// T x_{m in modes} U_m^T. Rows stay independent unless mode 0 is contracted, in which case
  /// the block results are summed. The result is kept in memory.
  Tensor<double> contract_rows(const RowSource& src, const std::vector<MatrixXd>& U, std::vector<std::size_t> modes) {
    const Shape& s = src.shape();
    const Blocks b = plan(s, ooc_.memory_bytes, "the tensor");
    const bool sum0 = std::find(modes.begin(), modes.end(), std::size_t(0)) != modes.end();
    modes.erase(std::remove(modes.begin(), modes.end(), std::size_t(0)), modes.end());
    Shape out = s;
    for (std::size_t m : modes) out[m] = std::size_t(U[m].cols());
    if (sum0) out[0] = std::size_t(U[0].cols());
    require_fits(out, "a contracted tensor");
    Tensor<double> Y(out);
    const std::size_t out_row = shape_product(out, 1);
    ProgressReporter rep(progress_, "streaming a contraction", b.count);
    for (std::size_t k = 0; k < b.count; ++k) {
      const std::size_t r0 = k * b.rows, nr = std::min(b.rows, s[0] - r0);
      const Tensor<double> B = contract(src.read(r0, nr), U, modes);
      if (sum0) {
        const Tensor<double> P = mode_product_transposed(B, U[0].middleRows(Index(r0), Index(nr)), 0);
        for (std::size_t i = 0; i < Y.size(); ++i) Y[i] += P[i];
      } else {
        std::copy(B.data(), B.data() + B.size(), Y.data() + r0 * out_row);
      }
      check(rep.update(k + 1));
    }
    return Y;
  }

  /// Like contract_rows for modes without 0, writing the rows to a scratch
  /// HDF5 dataset instead of memory (for results larger than the budget).
  void contract_rows_to_file(const RowSource& src, const std::vector<MatrixXd>& U, std::vector<std::size_t> modes,
                             h5::File& scratch, const std::string& ds) {
    const Shape& s = src.shape();
    const Blocks b = plan(s, ooc_.memory_bytes, "the tensor");
    Shape out = s;
    for (std::size_t m : modes) out[m] = std::size_t(U[m].cols());
    scratch.create_dataset(ds, out, h5::DType::Float64);
    ProgressReporter rep(progress_, "streaming a contraction to scratch", b.count);
    for (std::size_t k = 0; k < b.count; ++k) {
      const std::size_t r0 = k * b.rows, nr = std::min(b.rows, s[0] - r0);
      scratch.write_rows(ds, r0, contract(src.read(r0, nr), U, modes));
      check(rep.update(k + 1));
    }
    scratch.flush();
  }

  bool fits(const Shape& s) const { return shape_product(s) * sizeof(double) <= ooc_.memory_bytes / 2; }

  void require_fits(const Shape& s, const std::string& what) const {
    const std::size_t bytes = shape_product(s) * sizeof(double);
    if (bytes > ooc_.memory_bytes / 2)
      throw InputError(concat("memory budget of ", ooc_.memory_bytes, " bytes cannot hold ", what, " of shape ",
                              shape_to_string(s), " (", bytes, " bytes); lower the ranks or raise OutOfCoreOptions::memory_bytes"));
  }

 private:
  void check(bool keep_going) const {
    if (!keep_going) throw Cancelled("out-of-core Tucker cancelled");
  }
  const TuckerOptions& o_;
  const OutOfCoreOptions& ooc_;
  ProgressCallback progress_;
};

int rank_from_tail(const VectorXd& s, double budget) {
  double tail = 0;
  Index k = s.size();
  while (k > 1 && tail + s(k - 1) * s(k - 1) <= budget) {
    tail += s(k - 1) * s(k - 1);
    --k;
  }
  return int(k);
}

}  // namespace

namespace {
TuckerResult streamed_tucker(const h5::File& file, const std::string& dataset, const TuckerOptions& o,
                             const OutOfCoreOptions& ooc);
}  // namespace

TuckerResult tucker_out_of_core(const h5::File& file, const std::string& dataset, const TuckerOptions& o,
                                const OutOfCoreOptions& ooc) {
  Stopwatch clock;
  if (std::error_code ec; !ooc.scratch_dir.empty() && !std::filesystem::is_directory(ooc.scratch_dir, ec))
    throw InputError(concat("OutOfCoreOptions::scratch_dir '", ooc.scratch_dir, "': ",
                            std::filesystem::exists(ooc.scratch_dir, ec) ? "is not a folder" : "does not exist",
                            "; expected a folder for spilled intermediates"));
  try {
    return streamed_tucker(file, dataset, o, ooc);
  } catch (const Cancelled&) {  // a stream stopped between blocks: no model to return
    TuckerResult r;
    r.summary.method = "tucker-" + std::string(to_string(o.method)) + "-out-of-core";
    r.summary.status = Status::Cancelled;
    r.summary.message = "cancelled by the progress callback";
    r.summary.total_seconds = clock.seconds();
    r.summary.options = o.describe();
    return r;
  }
}

namespace {
TuckerResult streamed_tucker(const h5::File& file, const std::string& dataset, const TuckerOptions& o,
                             const OutOfCoreOptions& ooc) {
  const Shape shape = file.shape(dataset);
  o.validate(shape);
  if (o.method == TuckerMethod::Nonnegative)
    throw InputError("non-negative Tucker (ntucker) runs in memory only; use sthosvd, hosvd or hooi out of core");
  if (o.mode_svd.method != SvdMethod::Exact)
    throw InputError(detail::concat("TuckerOptions::mode_svd.method = ", to_string(o.mode_svd.method),
                                    " runs in memory only; out of core the modes' Gram matrices are streamed (exact)"));
  ThreadScope threads(o.threads);
  Stopwatch clock;
  Streamer st(o, ooc, o.progress);
  const RowSource src(file, dataset);
  const std::size_t N = shape.size();
  TuckerResult r;
  r.summary.method = "tucker-" + std::string(to_string(o.method)) + "-out-of-core";
  r.model.factors.resize(N);
  r.singular_values.resize(N);
  if (auto a = file.string_attribute(dataset, "axes")) {
    r.model.axes = split_axes(*a);
    if (r.model.axes.size() != N) r.model.axes.clear();
  }
  double norm2 = 0;
  std::vector<int> ranks = o.ranks;

  if (o.method == TuckerMethod::Hosvd) {
    std::vector<MatrixXd> G = st.grams_after_0(src, &norm2, std::vector<bool>(N, true));
    G[0] = st.gram_0(src);
    std::vector<MatrixXd> full(N);
    for (std::size_t n = 0; n < N; ++n) leading_singular_vectors(G[n], int(shape[n]), full[n], r.singular_values[n]);
    if (ranks.empty()) ranks = ranks_for_tolerance(r.singular_values, norm2, o.tolerance);
    for (std::size_t n = 0; n < N; ++n) r.model.factors[n] = full[n].leftCols(ranks[n]);
    std::vector<std::size_t> all(N);
    std::iota(all.begin(), all.end(), 0);
    r.model.core = st.contract_rows(src, r.model.factors, all);
  } else {
    // ST-HOSVD: modes >= 1 first (in the requested order), streaming until the
    // truncated tensor fits in memory; mode 0 last.
    std::vector<std::size_t> order = o.mode_order;
    if (order.empty()) {  // default: 1, 2, ..., N-1, 0 (mode 0 last, when the tensor is small)
      for (std::size_t n = 1; n < N; ++n) order.push_back(n);
      order.push_back(0);
    }
    const double per_mode = o.tolerance * o.tolerance / double(N);
    bool have_norm = false;
    std::optional<RowSource> current;  // empty: still the file
    const RowSource* cur = &src;
    // Spilled intermediates: scratch files, removed when done.
    std::vector<std::unique_ptr<h5::File>> scratch;
    std::vector<std::string> scratch_paths;
    struct Cleanup {
      std::vector<std::unique_ptr<h5::File>>& files;
      std::vector<std::string>& paths;
      ~Cleanup() {
        files.clear();
        std::error_code ec;  // a destructor must not throw: a file that cannot be removed stays
        for (const auto& p : paths) std::filesystem::remove(p, ec);
      }
    } cleanup{scratch, scratch_paths};
    for (std::size_t n : order) {
      MatrixXd U;
      VectorXd s;
      if (cur->in_memory()) {
        leading_singular_vectors(unfolding_gram(cur->tensor(), n), int(cur->shape()[n]), U, s);
        if (!have_norm) {
          norm2 = squared_norm(cur->tensor());
          have_norm = true;
        }
      } else {
        std::vector<bool> want(N, false);
        if (n > 0) want[n] = true;
        double nrm = 0;
        MatrixXd G = n > 0 ? st.grams_after_0(*cur, &nrm, want)[n] : st.gram_0(*cur);
        if (n == 0 && !have_norm) st.grams_after_0(*cur, &nrm, std::vector<bool>(N, false));
        if (!have_norm) {
          norm2 = nrm;
          have_norm = true;
        }
        leading_singular_vectors(G, int(cur->shape()[n]), U, s);
      }
      r.singular_values[n] = s;
      const int rank = ranks.empty() ? rank_from_tail(s, per_mode * norm2) : ranks[n];
      r.model.factors[n] = U.leftCols(rank);
      std::vector<MatrixXd> one(N);
      one[n] = r.model.factors[n];
      Shape out = cur->shape();
      out[n] = std::size_t(rank);
      if (cur->in_memory()) {
        current.emplace(mode_product_transposed(cur->tensor(), one[n], n));
      } else if (st.fits(out) || n == 0) {
        current.emplace(st.contract_rows(*cur, one, {n}));
      } else {
        namespace fs = std::filesystem;
        const fs::path dir = ooc.scratch_dir.empty() ? fs::temp_directory_path() : fs::path(ooc.scratch_dir);
        const std::string path =
            (dir / ("aptk-tucker-scratch-" + std::to_string(::getpid()) + "-" + std::to_string(scratch.size()) + ".h5"))
                .string();
        scratch_paths.push_back(path);
        scratch.push_back(std::make_unique<h5::File>(h5::File::create(path)));
        st.contract_rows_to_file(*cur, one, {n}, *scratch.back(), "/Y");
        current.emplace(*scratch.back(), "/Y");
      }
      cur = &*current;
    }
    if (ranks.empty())
      for (const auto& U : r.model.factors) ranks.push_back(int(U.cols()));
    if (!cur->in_memory()) {  // every mode streamed and still too large: read the core
      st.require_fits(cur->shape(), "the core");
      current.emplace(cur->read(0, cur->shape()[0]));
      cur = &*current;
    }
    r.model.core = cur->tensor();
  }
  auto error_of = [&] {
    const double e2 = std::max(0.0, norm2 - squared_norm(r.model.core));
    return norm2 > 0 ? std::sqrt(e2 / norm2) : 0.0;
  };
  r.relative_error = error_of();
  r.history.push_back({0, r.relative_error * r.relative_error * norm2, r.relative_error, clock.seconds()});
  r.summary.init_seconds = clock.seconds();
  r.summary.status = Status::Success;
  r.summary.message = concat("relative error ", r.relative_error);

  if (o.method == TuckerMethod::Hooi) {
    r.summary.status = Status::NoConvergence;
    ProgressReporter sweeps(o.progress, "hooi sweeps", std::size_t(o.stop.max_iterations));
    for (int it = 1; it <= o.stop.max_iterations; ++it) {
      Tensor<double> Y;
      for (std::size_t n = 0; n < N; ++n) {
        std::vector<std::size_t> modes;
        for (std::size_t m = 0; m < N; ++m)
          if (m != n) modes.push_back(m);
        Y = st.contract_rows(src, r.model.factors, modes);
        MatrixXd U;
        VectorXd s;
        leading_singular_vectors(unfolding_gram(Y, n), ranks[n], U, s);
        r.model.factors[n] = U;
      }
      r.model.core = mode_product_transposed(Y, r.model.factors[N - 1], N - 1);
      const double prev = r.history.back().objective;
      r.relative_error = error_of();
      const double f = r.relative_error * r.relative_error * norm2;
      r.history.push_back({it, f, r.relative_error, clock.seconds()});
      r.summary.iterations = it;
      if (!sweeps.update(std::size_t(it), concat("rel. error ", r.relative_error))) {
        r.summary.status = Status::Cancelled;
        break;
      }
      if (prev <= 0 || (prev - f) / prev < o.stop.tolerance) {
        r.summary.status = Status::Success;
        r.summary.message = concat("relative error ", r.relative_error, ", improvement below ", o.stop.tolerance);
        break;
      }
    }
  }
  r.summary.total_seconds = clock.seconds();
  r.summary.threads_requested = o.threads;
  r.summary.threads_used = ThreadScope::current();
  r.summary.options = o.describe();
  r.summary.options.push_back({"memory_bytes", std::to_string(ooc.memory_bytes)});
  return r;
}

}  // namespace

}  // namespace aptk
