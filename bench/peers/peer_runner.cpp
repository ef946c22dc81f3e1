// aptk's side of the peer comparisons: reads the exact HDF5 input a peer script
// saved (../shared/bench-peers style, --save FILE.h5), runs the same workload
// in-process, and prints ONE JSON line. I/O is outside the timed region, as it
// is for the peers.
//
//   aptk_peer_runner nmf FILE.h5 --rank 8 --iters 200 [--solver hals|mu] [--targets a,b,...]
//   aptk_peer_runner svd FILE.h5 --k 16 --n-iter 4 [--method randomized|krylov|lanczos|exact] [--krylov-iters 4]
//   aptk_peer_runner kmeans FILE.h5 --k 64 [--init file|k-means++] [--assign auto|gemm|kdtree|hamerly]
//   aptk_peer_runner rbf FILE.h5 --neighbors 50 --epsilon 1 [--kernels thin_plate_spline,gaussian]
//   aptk_peer_runner hmatrix PREFIX --kernel cauchy|exp --eps 1e-4 [--coarsen 0|1] [--method aca+|svd] [--h2 EPS]
//   aptk_peer_runner hmatrix-lu PREFIX --kernel exp --eps 1e-6 --shift 0.01 --lu-eps 1e-2 [--solver lu|cholesky|gmres|product]
//       PREFIX.X.bin and PREFIX.Y.bin are h2lib_peer's dump (test vectors and their exact
//       products, float64, n x nvec column-major); the points and kernels are the harness's.
// Common: --threads N, --repeats R (medians reported).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "aptk/core/allocator.h"
#include "aptk/algorithms.h"
#include "aptk/core.h"

namespace {

using nlohmann::json;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(std::stod(item));
  return out;
}

json nmf_workload(const std::string& file, int rank, int iters, const std::string& solver,
                  const std::string& targets, int threads, int repeats) {
  const aptk::h5::File f = aptk::h5::File::open(file);
  const Eigen::MatrixXd X = f.read_matrix("/X");
  aptk::NmfOptions o;
  o.rank = rank;
  o.solver = aptk::parse_nmf_solver(solver);
  o.stop.max_iterations = iters;
  o.stop.tolerance = 0;
  o.threads = threads;
  std::vector<double> times;
  aptk::Factorization last;
  for (int r = 0; r < repeats; ++r) {
    last = aptk::nmf(X, o);
    times.push_back(last.summary.total_seconds);
  }
  json j = {{"workload", "nmf"}, {"toolkit", "aptk"}, {"solver", "nmf-" + solver}, {"m", X.rows()},
            {"n", X.cols()}, {"rank", rank}, {"iters", iters}, {"threads", threads},
            {"median_s", median(times)}, {"all_s", times}, {"init_s", last.summary.init_seconds},
            {"final_rel_err", last.relative_error(X)}};
  json trace = json::array();
  for (const auto& h : last.history) trace.push_back({h.iteration, h.seconds, h.relative_error});
  j["trace_iter_s_err"] = trace;
  json hits = json::array();
  for (double t : parse_list(targets)) {
    json hit = {{"target", t}, {"iter", nullptr}, {"s", nullptr}};
    for (const auto& h : last.history)
      if (h.relative_error <= t) {
        hit["iter"] = h.iteration;
        hit["s"] = h.seconds;
        break;
      }
    hits.push_back(hit);
  }
  j["time_to_target"] = hits;
  return j;
}

json svd_workload(const std::string& file, int k, int n_iter, int krylov_iters, const std::string& method,
                  int oversampling, int threads, int repeats) {
  const aptk::h5::File f = aptk::h5::File::open(file);
  const Eigen::MatrixXd A = f.read_matrix("/A");
  const Eigen::VectorXd s_true = f.read_vector("/s_true");
  aptk::SvdOptions o;
  o.rank = k;
  o.method = aptk::parse_svd_method(method);
  o.power_iterations = n_iter;
  o.oversampling = oversampling;
  o.krylov_iterations = krylov_iters;
  o.threads = threads;
  const bool krylov = o.method == aptk::SvdMethod::BlockKrylov;  // blocks of k (its default)
  std::vector<double> times;
  aptk::Factorization last;
  for (int r = 0; r < repeats; ++r) {
    aptk::Stopwatch clock;
    last = aptk::truncated_svd(A, o);
    times.push_back(clock.seconds());
  }
  const double opt = std::sqrt(s_true.tail(s_true.size() - k).squaredNorm() / A.squaredNorm());
  const double err = last.relative_error(A);
  const double sv_err =
      ((last.singular_values - s_true.head(k)).cwiseAbs().array() / s_true.head(k).array()).maxCoeff();
  return {{"workload", "svd"}, {"toolkit", "aptk"}, {"method", "svd-" + method}, {"m", A.rows()}, {"n", A.cols()},
          {"k", k}, {"n_iter", krylov ? o.krylov_iterations : n_iter},
          {"oversampling", krylov ? o.krylov_oversampling : oversampling}, {"threads", threads},
          {"median_s", median(times)}, {"all_s", times}, {"rel_err", err}, {"opt_rel_err", opt},
          {"excess", err / opt - 1.0}, {"sv_rel_err", sv_err}};
}

json kmeans_workload(const std::string& file, int k, const std::string& init, const std::string& assign, int threads,
                     int repeats, int max_iter, double tol) {
  const aptk::h5::File f = aptk::h5::File::open(file);
  const Eigen::MatrixXd X = f.read_matrix("/X");
  aptk::KmeansOptions o;
  o.clusters = k;
  o.assign = aptk::parse_kmeans_assign(assign);
  o.stop.max_iterations = max_iter;
  o.stop.tolerance = tol;
  o.threads = threads;
  o.one_hot_w = false;
  if (init == "file") {
    o.init = aptk::KmeansInit::Custom;
    o.initial_centers = f.read_matrix("/init_centers_kmeanspp");
  } else {
    o.init = aptk::parse_kmeans_init(init);
  }
  std::vector<double> times;
  aptk::Factorization last;
  for (int r = 0; r < repeats; ++r) {
    last = aptk::kmeans(X, o);
    times.push_back(last.summary.total_seconds);
  }
  double true_inertia = f.number_attribute("/", "true_partition_inertia").value_or(0.0);
  return {{"workload", "kmeans"}, {"toolkit", "aptk"}, {"assign", last.summary.method}, {"init", init},
          {"n", X.rows()}, {"d", X.cols()}, {"k", k}, {"threads", threads}, {"median_s", median(times)},
          {"all_s", times}, {"n_iter", last.summary.iterations}, {"inertia", last.inertia},
          {"inertia_over_true", true_inertia > 0 ? last.inertia / true_inertia : 0.0},
          {"per_iter_s", (median(times) - last.summary.init_seconds) / std::max(1, last.summary.iterations)}};
}

json tucker_workload(const std::string& file, const std::string& ranks_text, int iters, int threads, int repeats) {
  const aptk::h5::File f = aptk::h5::File::open(file);
  const aptk::Tensor<double> T = f.read<double>("/T");
  std::vector<int> ranks;
  for (double v : parse_list(ranks_text)) ranks.push_back(int(v));
  json out = {{"workload", "tucker"}, {"toolkit", "aptk"}, {"shape", T.shape()}, {"ranks", ranks},
              {"threads", threads}, {"variants", json::object()}};
  // The exact methods (Gram matrices), then the randomized HOSVD and ST-HOSVD (block Krylov, q = 1).
  struct Variant {
    aptk::TuckerMethod method;
    aptk::SvdMethod mode_svd;
  };
  for (auto [method, mode_svd] : {Variant{aptk::TuckerMethod::Hosvd, aptk::SvdMethod::Exact},
                                  Variant{aptk::TuckerMethod::StHosvd, aptk::SvdMethod::Exact},
                                  Variant{aptk::TuckerMethod::Hooi, aptk::SvdMethod::Exact},
                                  Variant{aptk::TuckerMethod::Hosvd, aptk::SvdMethod::BlockKrylov},
                                  Variant{aptk::TuckerMethod::StHosvd, aptk::SvdMethod::BlockKrylov}}) {
    aptk::TuckerOptions o;
    o.method = method;
    o.mode_svd.method = mode_svd;
    o.ranks = ranks;
    o.stop.max_iterations = iters;
    o.stop.tolerance = 0;
    o.threads = threads;
    std::vector<double> times;
    aptk::TuckerResult r;
    for (int k = 0; k < repeats; ++k) {
      aptk::Stopwatch c;
      r = aptk::tucker(T, o);
      times.push_back(c.seconds());
    }
    const aptk::Tensor<double> R = r.model.reconstruct();
    double e2 = 0, t2 = 0;
    for (std::size_t i = 0; i < T.size(); ++i) {
      e2 += (T[i] - R[i]) * (T[i] - R[i]);
      t2 += T[i] * T[i];
    }
    std::string name(to_string(method));
    if (mode_svd != aptk::SvdMethod::Exact) name += "-" + std::string(to_string(mode_svd));
    out["variants"][name] = {
        {"median_s", median(times)}, {"all_s", times}, {"sweeps", r.summary.iterations},
        {"rel_err", std::sqrt(e2 / t2)}};
  }
  return out;
}

/// scipy's RBFInterpolator defaults: degree = the kernel's minimum or 0, epsilon only for the
/// kernels that need it (the scale-free ones get 1), smoothing 0.
json rbf_workload(const std::string& file, int neighbors, double epsilon, const std::string& kernels, int threads,
                  int repeats) {
  const aptk::h5::File f = aptk::h5::File::open(file);
  const Eigen::MatrixXd Y = f.read_matrix("/sites"), X = f.read_matrix("/queries");
  const Eigen::VectorXd d = f.read_vector("/values"), fx = f.read_vector("/f_queries");
  json out = {{"workload", "rbf"}, {"toolkit", "aptk"}, {"n", Y.rows()}, {"q", X.rows()}, {"dim", Y.cols()},
              {"neighbors", neighbors}, {"threads", threads}, {"kernels", json::object()}};
  std::stringstream ss(kernels);
  std::string name;
  while (std::getline(ss, name, ',')) {
    aptk::RbfOptions o;
    o.kernel = aptk::parse_rbf_kernel(name);
    const bool scaled = o.kernel == aptk::RbfKernel::Gaussian || o.kernel == aptk::RbfKernel::Multiquadric ||
                        o.kernel == aptk::RbfKernel::InverseMultiquadric ||
                        o.kernel == aptk::RbfKernel::InverseQuadratic;
    o.epsilon = scaled ? epsilon : 1.0;
    o.neighbors = neighbors;
    o.threads = threads;
    std::vector<double> fit_s, eval_s;
    Eigen::MatrixXd v;
    for (int r = 0; r < repeats; ++r) {
      aptk::Stopwatch c;
      const aptk::RbfInterpolator s(Y, d, o);
      fit_s.push_back(c.seconds());
      aptk::Stopwatch e;
      v = s(X);
      eval_s.push_back(e.seconds());
    }
    const double rms = std::sqrt((v.col(0) - fx).squaredNorm() / double(fx.size()));
    out["kernels"][name] = {{"fit_median_s", median(fit_s)}, {"eval_median_s", median(eval_s)},
                            {"fit_plus_eval_s", median(fit_s) + median(eval_s)}, {"fit_all_s", fit_s},
                            {"eval_all_s", eval_s}, {"rms_err", rms},
                            {"rel_rms_err", rms / std::sqrt(fx.squaredNorm() / double(fx.size()))},
                            {"degree", o.tail_degree()}};
  }
  return out;
}

}  // namespace

/// Peak resident memory of this process so far, MiB.
double peak_rss_mib() {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}

Eigen::MatrixXd read_raw(const std::string& path, Eigen::Index rows) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw aptk::InputError("cannot open '" + path + "'");
  const std::streamoff bytes = in.tellg();
  if (rows <= 0 || bytes % std::streamoff(8 * rows) != 0)
    throw aptk::InputError("'" + path + "' does not hold float64 columns of " + std::to_string(rows));
  Eigen::MatrixXd M(rows, Eigen::Index(bytes / std::streamoff(8 * rows)));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(M.data()), bytes);
  return M;
}

/// Read bandwidth of one core (bytes/s): the best of 5 sums over 512 MiB, so a matvec's time
/// can be set against the time to stream its storage once.
double one_core_read_bandwidth() {
  std::vector<double> a(std::size_t(1) << 26, 1.0);
  double best = 0;
  for (int r = 0; r < 5; ++r) {
    aptk::Stopwatch c;
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    for (std::size_t i = 0; i < a.size(); i += 4) {
      s0 += a[i];
      s1 += a[i + 1];
      s2 += a[i + 2];
      s3 += a[i + 3];
    }
    const double t = c.seconds();
    if (s0 + s1 + s2 + s3 != double(a.size())) throw std::runtime_error("bandwidth probe miscounted");
    best = std::max(best, double(a.size() * sizeof(double)) / t);
  }
  return best;
}

/// The harness's problem: its test vectors (PREFIX.X.bin: 5 of them), the pixel-centre grid
/// they live on, and the kernel (Cauchy h = 0.05, exp h = 0.1).
struct PeerKernel {
  Eigen::Index n;
  Eigen::MatrixXd X, points;
  aptk::KernelOracle K;
  PeerKernel(const std::string& prefix, const std::string& kernel)
      : n(vectors_of(prefix)), X(read_raw(prefix + ".X.bin", n)), points(aptk::unit_grid(int(std::lround(std::sqrt(double(n)))))),
        K(points, points, kernel == "exp" ? aptk::Kernel::Exponential : aptk::Kernel::Cauchy, kernel == "exp" ? 0.1 : 0.05) {}
  static Eigen::Index vectors_of(const std::string& prefix) {
    std::ifstream probe(prefix + ".X.bin", std::ios::binary | std::ios::ate);
    if (!probe) throw aptk::InputError("cannot open '" + prefix + ".X.bin'");
    const Eigen::Index n = Eigen::Index(probe.tellg() / std::streamoff(8 * 5));
    const Eigen::Index side = Eigen::Index(std::lround(std::sqrt(double(n))));
    if (side * side != n) throw aptk::InputError("'" + prefix + ".X.bin' does not hold 5 vectors of a square n");
    return n;
  }
};

/// The H2Lib harness's workload (../shared/bench-peers/h2lib_peer.c): kernel matrices on
/// the pixel centres of a sqrt(n) x sqrt(n) grid, built to eps, one vector per product.
json hmatrix_workload(const std::string& prefix, const std::string& kernel, double eps, bool coarsen,
                      const std::string& method, double h2_eps, int threads, int repeats) {
  // n from the file size and the harness's default of 5 vectors.
  const PeerKernel P(prefix, kernel);
  const Eigen::Index n = P.n;
  const Eigen::MatrixXd& X = P.X;
  const Eigen::MatrixXd Y = read_raw(prefix + ".Y.bin", n);
  const Eigen::MatrixXd& pts = P.points;
  const aptk::KernelOracle& K = P.K;
  aptk::HMatrixOptions o;
  o.eps = eps;
  o.coarsen = coarsen;
  o.method = aptk::parse_low_rank_method(method);
  o.threads = threads;
  aptk::Stopwatch clock;
  std::clock_t c0 = std::clock();
  const aptk::HMatrix H = aptk::HMatrix::from_oracle(K, aptk::cluster_points(pts, 32), aptk::cluster_points(pts, 32), o);
  // With --h2 EPS the H-matrix is converted to an H²-matrix (nested bases) inside the timed setup.
  std::optional<aptk::H2Matrix> H2;
  if (h2_eps > 0) {
    aptk::H2Options o2;
    o2.eps = h2_eps;
    o2.threads = threads;
    H2 = aptk::H2Matrix::from_hmatrix(H, o2);
  }
  const double setup = clock.seconds(), setup_cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  const double rss_setup = peak_rss_mib();
  const aptk::HMatrixStats st = H.stats();
  std::size_t near = 0, storage = H.storage();
  for (const aptk::HBlock& b : H.blocks())
    if (!b.low_rank) near += std::size_t(b.dense.size());
  if (H2) {
    const aptk::H2Stats s2 = H2->stats();
    near = s2.near_storage;
    storage = s2.storage;
  }
  aptk::ThreadScope scope(threads);
  auto product = [&](const Eigen::VectorXd& x, bool transpose) -> Eigen::VectorXd {
    if (H2) return transpose ? H2->apply_transpose(x) : H2->apply(x);
    return transpose ? H.apply_transpose(x) : H.apply(x);
  };
  auto time_products = [&](bool transpose) {
    const Eigen::VectorXd x = X.col(0);
    std::vector<double> t;
    for (int r = -1; r < std::max(1, repeats); ++r) {
      aptk::Stopwatch c;
      const Eigen::VectorXd y = product(x, transpose);
      if (r >= 0) t.push_back(c.seconds());
      if (!y.allFinite()) throw std::runtime_error("non-finite product");
    }
    return median(t);
  };
  const double mv = time_products(false), mvt = time_products(true);
  double err_max = 0, err_sum = 0, err_t_max = 0;
  for (Eigen::Index v = 0; v < X.cols(); ++v) {
    const Eigen::VectorXd x = X.col(v);
    const double e = (product(x, false) - Y.col(v)).norm() / Y.col(v).norm();
    const double et = (product(x, true) - Y.col(v)).norm() / Y.col(v).norm();  // K is symmetric
    err_max = std::max(err_max, e);
    err_sum += e;
    err_t_max = std::max(err_t_max, et);
  }
  const double bandwidth = one_core_read_bandwidth();
  const double stream_ms = 1e3 * double(storage) * 8 / bandwidth;
  return {{"lib", "aptk"},
          {"n", n},
          {"read_gb_per_s", bandwidth / 1e9},
          {"matvec_over_stream", 1e3 * mv / stream_ms},
          {"eps", eps},
          {"kernel", kernel},
          {"variant", method + (coarsen ? "+coarsen" : "") + (H2 ? "+h2" : "")},
          {"h2_eps", h2_eps},
          {"threads", aptk::ThreadScope::current()},
          {"setup_s", setup},
          {"setup_cpu_s", setup_cpu},
          {"storage_mib", double(storage) * 8 / 1048576.0},
          {"near_mib", double(near) * 8 / 1048576.0},
          {"rank_max", st.max_rank},
          {"rank_mean", st.mean_rank},
          {"matvec_ms", 1e3 * mv},
          {"matvec_t_ms", 1e3 * mvt},
          {"err_max", err_max},
          {"err_mean", err_sum / double(X.cols())},
          {"err_t_max", err_t_max},
          {"rss_setup_mib", rss_setup},
          {"rss_mib", peak_rss_mib()}};
}

/// H-LU or H-Cholesky of the same kernel matrix plus shift I (h2lib_lu_peer's workload): the
/// factorization's time and storage, a solve's time and its true residual, log |det|.
json hmatrix_lu_workload(const std::string& prefix, const std::string& kernel, double eps, double shift, double lu_eps,
                         const std::string& kind, int threads, int repeats) {
  const PeerKernel P(prefix, kernel);
  const Eigen::Index n = P.n;
  const Eigen::MatrixXd& X = P.X;
  const Eigen::MatrixXd& pts = P.points;
  const aptk::KernelOracle& K = P.K;
  aptk::HMatrixOptions o;
  o.eps = eps;
  o.threads = threads;
  aptk::Stopwatch build_clock;
  const aptk::HMatrix H = aptk::HMatrix::from_oracle(K, aptk::cluster_points(pts, 32), aptk::cluster_points(pts, 32), o);
  const double build_s = build_clock.seconds();
  if (kind == "gmres") {  // GMRES preconditioned by an H-LU at lu_eps, to 1e-8
    aptk::HSolveOptions so;
    so.shift = shift;
    so.precondition_eps = lu_eps;
    so.threads = threads;
    const aptk::HSolveResult r = aptk::hmatrix_solve(H, X.col(0), so);
    return {{"lib", "aptk"}, {"n", n}, {"kernel", kernel}, {"eps_build", eps}, {"shift", shift}, {"kind", kind},
            {"eps_lu", lu_eps}, {"build_s", build_s}, {"storage_mib", double(H.storage()) * 8 / 1048576.0},
            {"factor_s", r.factor_seconds}, {"factor_mib", double(r.factor_storage) * 8 / 1048576.0},
            {"solve_s", r.summary.total_seconds}, {"iterations", r.iterations}, {"rel_residual", r.relative_residual},
            {"status", std::string(aptk::to_string(r.summary.status))}, {"rss_mib", peak_rss_mib()}};
  }
  if (kind == "product") {  // P = H H on H's blocks; error of P x against H (H x)
    aptk::HArithmeticOptions ao;
    ao.eps = lu_eps;
    ao.threads = threads;
    aptk::Stopwatch clock;
    const aptk::HMatrix P = aptk::multiply(H, H, ao);
    const double product_s = clock.seconds();
    aptk::ThreadScope scope(threads);
    const Eigen::VectorXd x = X.col(0), z = H.apply(Eigen::VectorXd(H.apply(x)));
    return {{"lib", "aptk"}, {"n", n}, {"kernel", kernel}, {"eps_build", eps}, {"kind", kind}, {"eps_lu", lu_eps},
            {"build_s", build_s}, {"storage_mib", double(H.storage()) * 8 / 1048576.0}, {"product_s", product_s},
            {"product_mib", double(P.storage()) * 8 / 1048576.0}, {"product_error", (P.apply(x) - z).norm() / z.norm()},
            {"rss_mib", peak_rss_mib()}};
  }
  aptk::HLuOptions lo;
  lo.kind = kind == "cholesky" ? aptk::HFactorization::Cholesky : aptk::HFactorization::Lu;
  lo.eps = lu_eps;
  lo.shift = shift;
  lo.threads = threads;
  std::clock_t c0 = std::clock();
  const aptk::HLu f = aptk::HLu::factorize(H, lo);
  const double factor_cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  if (!f.summary().usable()) throw std::runtime_error("factorization failed: " + f.summary().message);
  aptk::ThreadScope scope(threads);
  const Eigen::VectorXd b = X.col(0);
  std::vector<double> t;
  Eigen::VectorXd x;
  for (int r = -1; r < std::max(1, repeats); ++r) {
    aptk::Stopwatch c;
    x = f.solve(b).col(0);
    if (r >= 0) t.push_back(c.seconds());
  }
  const double residual = (H.apply(x) + shift * x - b).norm() / b.norm();
  return {{"lib", "aptk"},
          {"n", n},
          {"kernel", kernel},
          {"eps_build", eps},
          {"shift", shift},
          {"kind", kind},
          {"eps_lu", lu_eps},
          {"threads", aptk::ThreadScope::current()},
          {"build_s", build_s},
          {"storage_mib", double(H.storage()) * 8 / 1048576.0},
          {"factor_s", f.summary().total_seconds},
          {"factor_cpu_s", factor_cpu},
          {"factor_mib", double(f.storage()) * 8 / 1048576.0},
          {"solve_ms", 1e3 * median(t)},
          {"rel_residual", residual},
          {"logdet", f.log_abs_determinant()},
          {"rss_mib", peak_rss_mib()}};
}

int main(int argc, char** argv) {
  aptk::reuse_large_allocations();  // as the aptk command line does (aptk/core/allocator.h)
  CLI::App app{"aptk side of the peer benchmarks"};
  app.allow_extras();
  std::string workload, file, solver = "hals", method = "randomized", targets, init = "file", assign = "auto",
              ranks = "10,10,10";
  int rank = 8, iters = 200, k = 16, n_iter = 4, krylov_iters = 4, oversampling = 10, threads = 0, repeats = 3, max_iter = 300;
  double tol = 1e-4;
  app.add_option("workload", workload)->required();
  app.add_option("file", file)->required();
  app.add_option("--rank", rank);
  app.add_option("--iters", iters);
  app.add_option("--solver", solver);
  app.add_option("--targets", targets);
  app.add_option("--k", k);
  app.add_option("--n-iter", n_iter);
  app.add_option("--krylov-iters", krylov_iters);
  app.add_option("--method", method);
  app.add_option("--oversampling", oversampling);
  app.add_option("--init", init);
  app.add_option("--assign", assign);
  app.add_option("--max-iter", max_iter);
  app.add_option("--tol", tol);
  app.add_option("--threads", threads);
  app.add_option("--repeats", repeats);
  app.add_option("--ranks", ranks);
  int neighbors = 0;
  double epsilon = 1.0;
  std::string kernels = "thin_plate_spline,gaussian";
  app.add_option("--neighbors", neighbors);
  app.add_option("--epsilon", epsilon);
  app.add_option("--kernels", kernels);
  std::string kernel = "cauchy";
  double eps = 1e-4;
  int coarsen = 1;
  app.add_option("--kernel", kernel);
  app.add_option("--eps", eps);
  app.add_option("--coarsen", coarsen);
  double h2_eps = 0;
  app.add_option("--h2", h2_eps);
  double shift = 0, lu_eps = 1e-2;
  app.add_option("--shift", shift);
  app.add_option("--lu-eps", lu_eps);
  CLI11_PARSE(app, argc, argv);
  try {
    json j;
    if (workload == "nmf")
      j = nmf_workload(file, rank, iters, solver, targets, threads, repeats);
    else if (workload == "svd")
      j = svd_workload(file, k, n_iter, krylov_iters, method, oversampling, threads, repeats);
    else if (workload == "tucker")
      j = tucker_workload(file, ranks, iters == 200 ? 10 : iters, threads, repeats);
    else if (workload == "rbf")
      j = rbf_workload(file, neighbors, epsilon, kernels, threads, repeats);
    else if (workload == "hmatrix")
      j = hmatrix_workload(file, kernel, eps, coarsen != 0, method == "randomized" ? "aca+" : method, h2_eps, threads,
                            repeats);
    else if (workload == "hmatrix-lu")
      j = hmatrix_lu_workload(file, kernel, eps, shift, lu_eps, solver == "hals" ? "lu" : solver, threads, repeats);
    else if (workload == "kmeans")
      j = kmeans_workload(file, k, init, assign, threads, repeats, max_iter, tol);
    else
      throw aptk::InputError("unknown workload '" + workload + "'");
    std::cout << j.dump() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "aptk_peer_runner: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
