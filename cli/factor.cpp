// aptk factor: truncated SVD / PCA, NMF, k-means, clustered PCA and ACLS of a dataset
// unfolded into a matrix.
#include <iostream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "acls_constraints.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {

struct FactorArgs {
  std::string input;
  std::string output;
  std::string method = "nmf";
  int rank = 0;
  int clusters = 0;
  int iters = 0;          // 0: the method's default
  double tol = -1;        // < 0: the method's default
  double time_budget = 0;
  std::uint64_t seed = 0;
  std::size_t row_axes = 0;
  bool no_pictures = false;
  // svd / pca
  std::string svd_method = "auto";
  int oversampling = 10;
  int power_iters = 4;
  // nmf
  std::string nmf_solver = "hals";
  std::string init;
  std::string init_w, init_h;
  double l1_w = 0, l1_h = 0, l2_w = 0, l2_h = 0;
  // kmeans
  int restarts = 1;
  std::string assign = "auto";
  std::string init_centers;
  // acls
  double sparsity = 0;
  std::string sparsity_form = "auto";
  std::string constraints;
  std::string confidence;
  CommonFlags common;
};

void run_cpca(const FactorArgs& a, const DataMatrix& data, ProgressBar& bar) {
  ClusteredPcaOptions o;
  o.clusters = a.clusters;
  o.rank = a.rank;
  o.kmeans.restarts = a.restarts;
  o.kmeans.seed = a.seed;
  o.threads = a.common.threads;
  o.progress = bar.callback();
  const ClusteredPcaResult r = clustered_pca(data.X, o);
  bar.finish();
  if (r.summary.status == Status::Cancelled) throw Cancelled("interrupted; no output was written");
  {
    AtomicOutput out(a.output);
    h5::File f = h5::File::create(out.temporary_string());
    Tensor<std::int64_t> labels({r.labels.size()});
    for (std::size_t i = 0; i < r.labels.size(); ++i) labels[i] = r.labels[i];
    f.write("/labels", labels);
    f.write_matrix("/coefficients", r.coefficients);
    Eigen::MatrixXd means(o.clusters, data.X.cols());
    for (int c = 0; c < o.clusters; ++c) means.row(c) = r.means[std::size_t(c)];
    f.write_matrix("/means", means);
    for (int c = 0; c < o.clusters; ++c) f.write_matrix("/bases/" + std::to_string(c), r.bases[std::size_t(c)]);
    f.set_attribute("/", "method", "cpca");
    f.set_attribute("/", "relative_error", r.relative_error);
    f.set_attribute("/", "storage", std::int64_t(r.storage));
    f.set_attribute("/", "compression_ratio", double(data.X.size()) / double(r.storage));
    f.set_attribute("/", "input", data.spec());
    if (data.grid) f.set_attribute("/", "grid", std::vector<std::int64_t>{data.grid->first, data.grid->second});
    for (const auto& [kk, v] : r.summary.options) f.set_attribute("/", "option." + kk, v);
    write_provenance(f, "/", make_provenance(command_line(), {data.file}));
    f.close();
    out.commit();
  }
  std::vector<std::string> pictures;
  if (!a.no_pictures && data.grid) {
    const std::string labels = sibling_path(a.output, "labels.png");
    write_png(labels, label_map(r.labels, a.clusters, data.grid->first, data.grid->second));
    pictures.push_back(labels);
  }
  const double ratio = double(data.X.size()) / double(r.storage);
  if (a.common.json) {
    print_json({{"method", "cpca"}, {"clusters", a.clusters}, {"rank", a.rank}, {"relative_error", r.relative_error},
                {"storage", r.storage}, {"compression_ratio", ratio}, {"seconds", r.summary.total_seconds},
                {"output", a.output}, {"pictures", pictures}});
  } else {
    std::cout << r.summary.brief() << "\n";
    for (const auto& p : pictures) std::cout << "wrote " << p << "\n";
    std::cout << "wrote " << a.output << "\n";
  }
}

/// /lights and /views when the input is an SVBRDF file.
std::optional<SampleGrid> sample_grid(const DataMatrix& data) {
  const h5::File f = h5::File::open(data.file);
  if (!f.exists("/lights") || !f.exists("/views")) return std::nullopt;
  return SampleGrid{f.read_matrix("/lights").transpose(), f.read_matrix("/views").transpose()};
}

/// --iters, --tol and --time-budget onto an algorithm's stopping rule.
void apply_stop_flags(const FactorArgs& a, StoppingRule& stop) {
  if (a.iters > 0) stop.max_iterations = a.iters;
  if (a.tol >= 0) stop.tolerance = a.tol;
  stop.time_budget_seconds = a.time_budget;
}

/// --init-w (the data's rows on this process) and --init-h, given together or not at all: true when given.
bool read_initial_factors(const FactorArgs& a, const DataMatrix& data, std::optional<Eigen::MatrixXd>& W,
                          std::optional<Eigen::MatrixXd>& H) {
  if (a.init_w.empty() && a.init_h.empty()) return false;
  if (a.init_w.empty() || a.init_h.empty()) throw InputError("--init-w and --init-h must be given together");
  collectively(world(), [&] {
    W = world().size() > 1 ? read_matrix_rows_spec(a.init_w, "--init-w", data.rows)
                           : read_matrix_spec(a.init_w, "--init-w");
    H = read_matrix_spec(a.init_h, "--init-h");
  });
  return true;
}

AclsOptions acls_options(const FactorArgs& a, const DataMatrix& data) {
  AclsOptions o;
  o.rank = a.rank;
  const bool energy = a.constraints.find("energy") != std::string::npos;
  apply_acls_constraints(a.constraints, o, energy ? sample_grid(data) : std::nullopt, data.X.cols());
  o.sparsity = a.sparsity;
  if (a.sparsity_form == "auto")
    o.sparsity_form = o.w.sum == SumConstraint::Equal ? SparsityForm::PairwiseProducts : SparsityForm::L1;
  else
    o.sparsity_form = a.sparsity_form == "pairwise" ? SparsityForm::PairwiseProducts : SparsityForm::L1;
  if (o.sparsity > 0 && o.sparsity_form == SparsityForm::L1 && o.w.sum == SumConstraint::Equal)
    throw InputError("--sparsity-form l1 with sum=S: an L1 penalty is constant when the weights sum to a constant; "
                     "use --sparsity-form pairwise");
  if (!a.confidence.empty()) {
    collectively(world(), [&] {
      o.confidence = world().size() > 1 ? read_matrix_rows_spec(a.confidence, "--confidence", data.rows)
                                        : read_matrix_spec(a.confidence, "--confidence");
      if (o.confidence->rows() != data.X.rows() || o.confidence->cols() != data.X.cols())
        throw InputError(detail::concat("--confidence '", a.confidence, "' is ", o.confidence->rows(), "x",
                                        o.confidence->cols(), ", expected the data's ", data.X.rows(), "x",
                                        data.X.cols()));
    });
  }
  if (read_initial_factors(a, data, o.initial_w, o.initial_h))
    o.init = AclsInit::Custom;
  else if (!a.init.empty())
    o.init = parse_acls_init(a.init);
  apply_stop_flags(a, o.stop);
  o.restarts = a.restarts;
  o.seed = a.seed;
  o.threads = a.common.threads;
  return o;
}

void write_factor_outputs(const FactorArgs& a, const DataMatrix& data, Factorization f, double rel, int k,
                          bool signed_maps);
void report_factor_outputs(const FactorArgs& a, const DataMatrix& data, const Factorization& f, double rel, int k,
                           bool signed_maps);

void run_factor(const FactorArgs& a) {
  // Under mpirun each process holds a block of X's rows (docs/scaling.md); rank 0 writes.
  const Communicator& comm = world();
  if (a.method == "cpca") require_one_process("aptk factor --method cpca");
  collectively(comm, [&] {
    if (comm.is_root()) check_writable_output(a.output);
  });
  DataMatrix data = load_data_matrix(a.input, a.row_axes, comm);
  const Eigen::MatrixXd& X = data.X;
  const Eigen::Index rows = Eigen::Index(data.rows.total);
  const Eigen::Index limit = std::min(rows, X.cols());
  const int k = a.method == "kmeans" && a.clusters > 0 ? a.clusters : a.rank;
  if (a.method == "kmeans") {
    if (k < 1 || k > rows)
      throw InputError(detail::concat("--clusters ", k, ": must be in 1..", rows, " (the rows of ", data.spec(), ")"));
  } else if (a.rank < 1 || a.rank > limit) {
    throw InputError(detail::concat("--rank ", a.rank, ": must be in 1..", limit, " for ", data.spec(), " (",
                                    rows, " rows x ", X.cols(), " columns)"));
  }
  if (a.method == "cpca" && (a.clusters < 1 || a.clusters > X.rows()))
    throw InputError(detail::concat("--clusters ", a.clusters, ": cpca needs 1..", X.rows(), " clusters"));

  ProgressBar bar(a.common.quiet || !comm.is_root());
  Factorization f;
  bool signed_maps = false;
  if (a.method == "svd" || a.method == "pca") {
    SvdOptions o;
    o.rank = a.rank;
    o.method = parse_svd_method(a.svd_method);
    o.oversampling = a.oversampling;
    o.power_iterations = a.power_iters;
    o.seed = a.seed;
    o.threads = a.common.threads;
    o.progress = bar.callback();
    f = a.method == "pca" ? pca(X, o, comm) : truncated_svd(X, o, comm);
    signed_maps = true;
  } else if (a.method == "nmf") {
    NmfOptions o;
    o.rank = a.rank;
    o.solver = parse_nmf_solver(a.nmf_solver);
    if (read_initial_factors(a, data, o.initial_w, o.initial_h))
      o.init = NmfInit::Custom;
    else if (!a.init.empty())
      o.init = parse_nmf_init(a.init);
    apply_stop_flags(a, o.stop);
    o.l1_w = a.l1_w;
    o.l1_h = a.l1_h;
    o.l2_w = a.l2_w;
    o.l2_h = a.l2_h;
    o.seed = a.seed;
    o.threads = a.common.threads;
    o.progress = bar.callback();
    f = nmf(X, o, comm);
  } else if (a.method == "kmeans") {
    KmeansOptions o;
    o.clusters = k;
    o.assign = parse_kmeans_assign(a.assign);
    if (!a.init_centers.empty()) {
      o.init = KmeansInit::Custom;
      o.initial_centers = read_matrix_spec(a.init_centers, "--init-centers");
    } else if (!a.init.empty()) {
      o.init = parse_kmeans_init(a.init);
    }
    apply_stop_flags(a, o.stop);
    o.restarts = a.restarts;
    o.seed = a.seed;
    o.threads = a.common.threads;
    o.progress = bar.callback();
    f = kmeans(X, o, comm);
  } else if (a.method == "cpca") {
    return run_cpca(a, data, bar);
  } else if (a.method == "acls") {
    AclsOptions o = acls_options(a, data);
    o.progress = bar.callback();
    f = acls(X, o, comm);
  } else {
    throw InputError("--method '" + a.method + "' is unknown; expected svd, pca, nmf, kmeans, cpca or acls");
  }
  bar.finish();
  if (f.summary.status == Status::Cancelled) throw Cancelled("interrupted; no output was written");

  const double rel = f.relative_error(X, comm);
  write_factor_outputs(a, data, std::move(f), rel, k, signed_maps);
}

/// Rank 0 writes the file; distributed, it leaves W's rows to the processes that
/// hold them (write_distributed_rows). The output appears, renamed from its
/// temporary, only once all of it is written.
void write_factor_outputs(const FactorArgs& a, const DataMatrix& data, Factorization f, double rel, int k,
                          bool signed_maps) {
  const Communicator& comm = world();
  const bool distributed = comm.size() > 1;
  Eigen::MatrixXd my_w;
  if (distributed) my_w = std::exchange(f.W, Eigen::MatrixXd(0, f.H.rows()));
  if (distributed && comm.max(f.labels.empty() ? 0.0 : 1.0) > 0) {  // k-means: every block's labels on rank 0
    const std::vector<double> mine(f.labels.begin(), f.labels.end());
    const std::vector<double> all = comm.gather(mine, 0);
    f.labels.assign(all.begin(), all.end());
  }
  std::optional<AtomicOutput> out;
  std::string temporary;
  collectively(comm, [&] {
    if (!comm.is_root()) return;
    out.emplace(a.output);
    temporary = out->temporary_string();
    h5::File file = h5::File::create(temporary);
    write_factorization(file, "/", f);
    if (distributed) {  // W's rows, filled by their processes
      h5::WriteOptions contiguous;
      contiguous.compress_above_bytes = SIZE_MAX;
      contiguous.allocate_early = true;
      file.create_dataset("/W", {data.rows.total, std::size_t(f.H.rows())}, h5::DType::Float64, contiguous);
    }
    file.set_attribute("/", "relative_error", rel);
    file.set_attribute("/", "input", data.spec());
    file.set_attribute("/", "input_shape", [&] {
      std::vector<std::int64_t> s(data.shape.begin(), data.shape.end());
      return s;
    }());
    if (!data.axes.empty()) file.set_attribute("/", "input_axes", join_axes(data.axes));
    file.set_attribute("/", "row_axes", std::int64_t(data.row_axes));
    if (data.grid) file.set_attribute("/", "grid", std::vector<std::int64_t>{data.grid->first, data.grid->second});
    write_provenance(file, "/", make_provenance(command_line(), {data.file}));
  });
  if (distributed) {
    comm.broadcast(temporary, 0);
    write_distributed_rows(temporary, "/W", my_w, data.rows, comm);
  }
  collectively(comm, [&] {
    if (!comm.is_root()) return;
    if (distributed) f.W = h5::File::open(temporary).read_matrix("/W");  // for the pictures
    out->commit();
    report_factor_outputs(a, data, f, rel, k, signed_maps);
  });
}

void report_factor_outputs(const FactorArgs& a, const DataMatrix& data, const Factorization& f, double rel, int k,
                           bool signed_maps) {
  std::vector<std::string> pictures;
  if (!a.no_pictures && data.grid) {
    const auto [h, w] = *data.grid;
    const std::string weights = sibling_path(a.output, "weights.png");
    write_png(weights, weight_map_montage(f.W, h, w, signed_maps));
    pictures.push_back(weights);
    if (!f.labels.empty()) {
      const std::string labels = sibling_path(a.output, "labels.png");
      write_png(labels, label_map(f.labels, k, h, w));
      pictures.push_back(labels);
    }
  }
  if (!a.no_pictures && f.history.size() > 1) {
    const std::string conv = sibling_path(a.output, "convergence.png");
    write_convergence_plot(conv, {&f}, {f.summary.method});
    pictures.push_back(conv);
  }

  if (a.common.json) {
    nlohmann::json j = {{"method", f.summary.method},
                        {"status", std::string(to_string(f.summary.status))},
                        {"message", f.summary.message},
                        {"iterations", f.summary.iterations},
                        {"seconds", f.summary.total_seconds},
                        {"init_seconds", f.summary.init_seconds},
                        {"relative_error", rel},
                        {"rank", k},
                        {"rows", data.rows.total},
                        {"columns", f.H.cols()},
                        {"processes", world().size()},
                        {"input", data.spec()},
                        {"output", a.output},
                        {"pictures", pictures}};
    if (!f.labels.empty()) j["inertia"] = f.inertia;
    print_json(j);
  } else {
    std::cout << f.summary.brief() << "\n";
    std::cout << "relative error ||X - WH|| / ||X|| = " << rel << "\n";
    std::cout << "wrote " << a.output << "\n";
    for (const auto& p : pictures) std::cout << "wrote " << p << "\n";
  }
}

}  // namespace

void add_factor_command(CLI::App& app) {
  auto args = std::make_shared<FactorArgs>();
  CLI::App* c = app.add_subcommand("factor", "Factorize a dataset X ~ W H (SVD/PCA, NMF, k-means, ACLS)");
  c->footer(
      "The dataset is unfolded into a matrix whose rows are its leading axes (y,x for an SVBRDF: one row per\n"
      "texel) and whose columns are the rest. Writes W, H, the iteration history and provenance to OUT.h5, and,\n"
      "when the rows index an image grid, OUT-weights.png with one map per column of W.\n"
      "ACLS --constraints (comma-separated): sum=S | sum<=S (weights of a texel), w<=U, h<=U, w-free, h-free,\n"
      "fix:K=V, energy[<=B] (basis BRDFs conserve energy; SVBRDF inputs). Default: W, H >= 0.\n"
      "In an MPI build, 'mpirun -np N aptk factor ...' splits the rows across N processes (every method but\n"
      "cpca) and writes the same result as one process (docs/scaling.md).\n"
      "Example: aptk factor --method nmf --rank 4 svbrdf.h5 -o nmf.h5\n"
      "Example: aptk factor --method acls --rank 4 --constraints sum=1,energy --sparsity 0.1 svbrdf.h5 -o acls.h5");
  c->add_option("input", args->input, "IN.h5[:/dataset]")->required();
  c->add_option("-o,--output", args->output, "Output HDF5 file")->required();
  c->add_option("-m,--method", args->method, "svd, pca, nmf, kmeans, cpca (clustered PCA) or acls")
      ->check(CLI::IsMember({"svd", "pca", "nmf", "kmeans", "cpca", "acls"}))
      ->capture_default_str();
  c->add_option("-k,--rank", args->rank, "Rank k (per cluster for cpca)");
  c->add_option("--clusters", args->clusters, "Clusters (k-means, cpca); k-means also takes --rank");
  c->add_option("--iters", args->iters, "Maximum iterations (NMF default 200, k-means 300)");
  c->add_option("--tol", args->tol, "Relative-improvement tolerance (default 1e-4)");
  c->add_option("--time-budget", args->time_budget, "Stop after this many seconds (0 = no limit)");
  c->add_option("--seed", args->seed, "Random seed")->capture_default_str();
  c->add_option("--row-axes", args->row_axes, "Leading axes that form the rows (default: 2 for y,x data, else 1)");
  c->add_flag("--no-pictures", args->no_pictures, "Do not write PNG pictures");
  c->add_option("--svd-method", args->svd_method, "SVD backend: auto, exact, lanczos, randomized")
      ->capture_default_str();
  c->add_option("--oversampling", args->oversampling, "Randomized SVD oversampling p")->capture_default_str();
  c->add_option("--power-iters", args->power_iters, "Randomized SVD power iterations q")->capture_default_str();
  c->add_option("--nmf-solver", args->nmf_solver, "NMF solver: hals or mu")->capture_default_str();
  c->add_option("--init", args->init,
                "NMF: nndsvda, nndsvd, random; k-means: k-means++, random; ACLS: kmeans, nndsvd, random");
  c->add_option("--init-w", args->init_w, "NMF/ACLS initial W as FILE.h5:/dataset (with --init-h)");
  c->add_option("--init-h", args->init_h, "NMF/ACLS initial H as FILE.h5:/dataset (with --init-w)");
  c->add_option("--l1-w", args->l1_w, "NMF L1 penalty on W");
  c->add_option("--l1-h", args->l1_h, "NMF L1 penalty on H");
  c->add_option("--l2-w", args->l2_w, "NMF L2 penalty on W");
  c->add_option("--l2-h", args->l2_h, "NMF L2 penalty on H");
  c->add_option("--restarts", args->restarts, "k-means/ACLS restarts (the best objective is kept)")
      ->capture_default_str();
  c->add_option("--sparsity", args->sparsity, "ACLS sparsity weight lambda on the rows of W")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--sparsity-form", args->sparsity_form,
                "ACLS sparsity: l1, pairwise (sum_k!=l w_k w_l), auto (pairwise under sum=S)")
      ->check(CLI::IsMember({"auto", "l1", "pairwise"}))
      ->capture_default_str();
  c->add_option("--constraints", args->constraints, "ACLS constraints (see below)");
  c->add_option("--confidence", args->confidence, "ACLS confidence C (same shape as the data) as FILE.h5:/dataset");
  c->add_option("--assign", args->assign, "k-means assignment: auto, gemm, kdtree, hamerly")->capture_default_str();
  c->add_option("--init-centers", args->init_centers, "k-means initial centers as FILE.h5:/dataset (k x n)");
  add_common_flags(c, args->common);
  c->callback([args] { run_factor(*args); });
}

}  // namespace aptk::cli
