// aptk factor: truncated SVD / PCA, NMF, k-means, clustered PCA and ACLS of a dataset
// unfolded into a matrix (or, for SVD and PCA, of a transport or a dataset streamed
// from its file).
#include "aptk/acquisition/transport_io.h"
#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

/// The one list of methods: the flag's check, its help and the dispatch below.
const std::vector<std::pair<std::string, std::string>> kMethods = {
    {"svd", "truncated SVD"},       {"pca", "PCA (centred SVD)"},      {"nmf", "non-negative matrix factorization"},
    {"kmeans", "k-means"},          {"cpca", "clustered PCA"},         {"acls", "alternating constrained least squares"}};

std::string method_names() {
  std::string s;
  for (const auto& [name, what] : kMethods) s += (s.empty() ? "" : ", ") + name + " (" + what + ")";
  return s;
}

struct FactorArgs {
  std::string input, output, method = "nmf";
  int rank = 0, clusters = 0;  // rank 0: not given (the library names the valid range)
  bool rank_given = false;
  int iters = 0;
  double tol = 0, time_budget = 0;
  CLI::Option *iters_flag = nullptr, *tol_flag = nullptr;
  std::uint64_t seed = 0;
  std::size_t row_axes = 0;
  std::string memory;
  bool no_pictures = false;
  // svd / pca
  std::string svd_method = "auto";
  int oversampling = 10, power_iters = 4, lanczos_iters = 1000, krylov_iters = 4, krylov_oversampling = 0;
  bool double_sketches = false;
  // nmf
  std::string nmf_solver = "hals", init, init_w, init_h;
  double l1_w = 0, l1_h = 0, l2_w = 0, l2_h = 0;
  // kmeans
  int restarts = 1;
  std::string assign = "auto", init_centers;
  // acls
  double sparsity = 0;
  std::string sparsity_form = "auto", constraints, confidence;
  CommonFlags common;
};

/// --iters, --tol and --time-budget onto an algorithm's stopping rule (given ones only: the
/// library validates them, so --iters 0 is an error, not the default).
void apply_stop_flags(const FactorArgs& a, StoppingRule& stop) {
  if (a.iters_flag->count()) stop.max_iterations = a.iters;
  if (a.tol_flag->count()) stop.tolerance = a.tol;
  stop.time_budget_seconds = a.time_budget;
}

/// --init-w (the data's rows on this process) and --init-h, given together or not at all: true when given.
bool read_initial_factors(const FactorArgs& a, const DataSource& data, std::optional<Eigen::MatrixXd>& W,
                          std::optional<Eigen::MatrixXd>& H) {
  if (a.init_w.empty() && a.init_h.empty()) return false;
  if (a.init_w.empty() || a.init_h.empty()) throw InputError("--init-w and --init-h must be given together");
  collectively(world(), [&] {
    W = world().size() > 1 ? read_matrix_rows_spec(a.init_w, "--init-w", data.rows) : read_matrix_spec(a.init_w, "--init-w");
    H = read_matrix_spec(a.init_h, "--init-h");
  });
  return true;
}

SvdOptions svd_options(const FactorArgs& a, ProgressBar& bar) {
  SvdOptions o;
  o.rank = a.rank;
  o.method = parse_svd_method(a.svd_method);
  o.oversampling = a.oversampling;
  o.power_iterations = a.power_iters;
  o.krylov_iterations = a.krylov_iters;
  o.krylov_oversampling = a.krylov_oversampling;
  o.float_sketches = !a.double_sketches;
  o.lanczos_max_iterations = a.lanczos_iters;
  o.seed = a.seed;
  o.threads = a.common.threads;
  o.progress = bar.callback();
  return o;
}

NmfOptions nmf_options(const FactorArgs& a, const DataSource& data, ProgressBar& bar) {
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
  return o;
}

KmeansOptions kmeans_options(const FactorArgs& a, ProgressBar& bar) {
  KmeansOptions o;
  o.clusters = a.clusters > 0 ? a.clusters : a.rank;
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
  return o;
}

/// /lights and /views when the input is an SVBRDF file.
std::optional<SampleGrid> sample_grid(const DataSource& data) {
  const h5::File f = h5::File::open(data.file);
  if (!f.exists("/lights") || !f.exists("/views")) return std::nullopt;
  return SampleGrid{f.read_matrix("/lights").transpose(), f.read_matrix("/views").transpose()};
}

AclsOptions acls_options(const FactorArgs& a, const DataSource& data, Eigen::Index cols, ProgressBar& bar) {
  AclsOptions o;
  o.rank = a.rank;
  const bool energy = a.constraints.find("energy") != std::string::npos;
  apply_acls_constraints(a.constraints, o, energy ? sample_grid(data) : std::nullopt, cols);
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
  o.progress = bar.callback();
  return o;
}

/// The pictures beside the result, everything committed, and the report.
void finish_factorization(const FactorArgs& a, const DataSource& data, const Factorization& f, double rel,
                          bool signed_maps, Outputs& out) {
  if (!a.no_pictures && data.grid) {
    const auto [h, w] = *data.grid;
    out.map("weights.png", weight_map_montage(f.W, h, w, signed_maps));
    if (!f.labels.empty()) out.map("labels.png", label_map(f.labels, int(f.H.rows()), h, w));
  }
  if (!a.no_pictures && f.history.size() > 1) write_convergence_plot(out.sibling("convergence.png"), {&f}, {f.summary.method});
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();
  nlohmann::json j = {{"method", f.summary.method},
                      {"status", std::string(to_string(f.summary.status))},
                      {"message", f.summary.message},
                      {"iterations", f.summary.iterations},
                      {"seconds", f.summary.total_seconds},
                      {"init_seconds", f.summary.init_seconds},
                      {"relative_error", rel},
                      {"rank", f.H.rows()},
                      {"rows", data.rows.total},
                      {"columns", f.H.cols()},
                      {"processes", world().size()},
                      {"input", data.spec()},
                      {"output", a.output},
                      {"pictures", pictures}};
  if (!f.labels.empty()) j["inertia"] = f.inertia;
  std::string text = concat(f.summary.brief(), "\nrelative error ||X - WH|| / ||X|| = ", rel, "\nwrote ", a.output, "\n");
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

void run_cpca(const FactorArgs& a, const DataMatrix& data, ProgressBar& bar, Outputs& out) {
  ClusteredPcaOptions o;
  o.clusters = a.clusters;
  o.rank = a.rank;
  o.kmeans.restarts = a.restarts;
  o.kmeans.seed = a.seed;
  o.threads = a.common.threads;
  o.progress = bar.callback();
  const ClusteredPcaResult r = clustered_pca(data.X, o);
  bar.finish();
  require_usable(r.summary);
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_clustered_pca(f, r);
    data.write_attributes(f, "/");
    write_provenance(f, "/", provenance({data.file}));
  });
  if (!a.no_pictures && data.grid)
    out.map("labels.png", label_map(r.labels, a.clusters, data.grid->first, data.grid->second));
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();
  const double ratio = double(data.X.size()) / double(r.storage);
  std::string text = r.summary.brief() + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common,
         {{"method", "cpca"}, {"clusters", a.clusters}, {"rank", a.rank}, {"relative_error", r.relative_error},
          {"storage", r.storage}, {"compression_ratio", ratio}, {"seconds", r.summary.total_seconds},
          {"output", a.output}, {"pictures", pictures}},
         text + "wrote " + a.output + "\n");
}

/// SVD, PCA, NMF and k-means of one process take an operator: a dataset in memory at its
/// stored precision (row-major for k-means) or streamed, or a transport (not k-means).
void run_operator_factorization(const FactorArgs& a, ProgressBar& bar, Outputs& out) {
  const bool kmeans_method = a.method == "kmeans";
  acquisition::MatrixSource m = acquisition::open_matrix_source(
      a.input, {a.row_axes}, a.memory.empty() ? 0 : parse_byte_size(a.memory), kmeans_method);
  Factorization f;
  if (a.method == "nmf") {
    f = nmf(*m.op, nmf_options(a, m.source, bar));
  } else if (kmeans_method) {
    f = kmeans(*m.op, kmeans_options(a, bar));
  } else {
    const SvdOptions o = svd_options(a, bar);
    f = a.method == "pca" ? pca(*m.op, o) : truncated_svd(*m.op, o);
  }
  bar.finish();
  require_usable(f.summary);
  // Each reports its final error without a residual block over X: SVD from the singular
  // values (the residual near zero), NMF from W^T X, W^T W and H (to about 1e-8 of ||X||
  // near an exact fit), k-means from the inertia.
  double rel = f.history.back().relative_error;
  if (kmeans_method) {  // ||X - W H|| with one-hot W: the final inertia over k-means' own ||X||^2 (no pass more)
    const double x2 = f.data_squared_norm > 0 ? f.data_squared_norm : m.op->squared_norm().value_or(0.0);
    rel = x2 > 0 ? std::sqrt(f.inertia / x2) : 0.0;
  }
  m.op.reset();  // the data are done with: the output's buffers reuse their memory
  save_factorization(out.result(), f, m.source, rel, provenance({m.source.file}));
  finish_factorization(a, m.source, f, rel, a.method == "svd" || a.method == "pca", out);
}

void run_factor(const FactorArgs& a) {
  if (!a.rank_given)  // the library's "rank = 0" is then the flag left out, not a 0 given
    name_flags({{"SvdOptions::rank = 0", "-k/--rank not given"}, {"NmfOptions::rank = 0", "-k/--rank not given"},
                {"AclsOptions::rank = 0", "-k/--rank not given"}, {"ClusteredPcaOptions::rank = 0", "-k/--rank not given"},
                {"KmeansOptions::clusters = 0", "-k/--rank (or --clusters) not given"}});
  name_flags({{"SvdOptions::rank", "--rank"}, {"NmfOptions::rank", "--rank"}, {"AclsOptions::rank", "--rank"},
              {"ClusteredPcaOptions::rank", "--rank"}, {"KmeansOptions::clusters", a.clusters > 0 ? "--clusters" : "--rank"},
              {"ClusteredPcaOptions::clusters", "--clusters"}, {"SvdOptions::method", "--svd-method"},
              {"SvdOptions::oversampling", "--oversampling"}, {"SvdOptions::power_iterations", "--power-iters"},
              {"SvdOptions::krylov_iterations", "--krylov-iters"}, {"SvdOptions::krylov_oversampling", "--krylov-oversampling"},
              {"SvdOptions::lanczos_max_iterations", "--lanczos-iters"}, {"NmfOptions::stop.max_iterations", "--iters"},
              {"KmeansOptions::stop.max_iterations", "--iters"}, {"AclsOptions::stop.max_iterations", "--iters"},
              {"NmfOptions::stop.tolerance", "--tol"}, {"KmeansOptions::stop.tolerance", "--tol"}, {"AclsOptions::stop.tolerance", "--tol"},
              {"NmfOptions::stop.time_budget_seconds", "--time-budget"}, {"KmeansOptions::stop.time_budget_seconds", "--time-budget"},
              {"AclsOptions::stop.time_budget_seconds", "--time-budget"}, {"NmfOptions::l1_w", "--l1-w"},
              {"NmfOptions::l1_h", "--l1-h"}, {"NmfOptions::l2_w", "--l2-w"}, {"NmfOptions::l2_h", "--l2-h"},
              {"NmfOptions::initial_w", "--init-w"}, {"NmfOptions::initial_h", "--init-h"},
              {"AclsOptions::initial_w", "--init-w"}, {"AclsOptions::initial_h", "--init-h"},
              {"KmeansOptions::initial_centers", "--init-centers"}, {"KmeansOptions::restarts", "--restarts"},
              {"AclsOptions::restarts", "--restarts"}, {"AclsOptions::sparsity", "--sparsity"},
              {"AclsOptions::confidence", "--confidence"}, {"AclsOptions constraint", "--constraints item"},
              {"DataMatrixOptions::row_axes", "--row-axes"}, {"OutOfCoreOptions::memory_bytes", "--memory"}});
  // Under mpirun each process holds a block of X's rows (docs/scaling.md); rank 0 writes.
  const Communicator& comm = world();
  const bool distributed = comm.size() > 1;
  if (a.method == "cpca") require_one_process("aptk factor --method cpca");
  const bool operator_method = a.method == "svd" || a.method == "pca" || a.method == "nmf" || a.method == "kmeans";
  if (!a.memory.empty() && !operator_method)
    throw InputError("--memory streams the data for --method svd, pca, nmf or kmeans only");
  if (!a.memory.empty()) require_one_process("aptk factor --memory");
  // Rank 0 writes: the output is checked (writable, none of the inputs) before any work.
  std::optional<Outputs> out;
  collectively(comm, [&] {
    if (comm.is_root())
      out.emplace(a.output, std::vector<std::string>{a.input, a.init_w, a.init_h, a.confidence, a.init_centers});
  });
  ProgressBar bar(a.common.quiet || !comm.is_root());
  if (operator_method && !distributed) return run_operator_factorization(a, bar, *out);

  if (!distributed) {
    const auto file_dataset = h5::parse_dataset_spec(a.input);  // no structured binding: clang 16 cannot capture one with OpenMP
    std::string file = file_dataset.first, dataset = file_dataset.second;
    if (dataset.empty() && h5::File::open(file).exists("/transport"))
      throw InputError(concat("'", file, "' holds a transport: --method ", a.method,
                              " needs a dense dataset (FILE.h5:/dataset); --method svd, pca and nmf take a transport"));
  }
  if (a.method == "acls" && !distributed &&
      stored_type(describe_dataset(a.input, {a.row_axes})) == "float32") {  // float32 stays float32
    DataMatrixF data = load_data_matrix_f(a.input, {a.row_axes});
    const Factorization f = acls(data.X, acls_options(a, data, data.X.cols(), bar));
    bar.finish();
    require_usable(f.summary);
    const double rel = relative_error_of_float32(f, data.X);
    Eigen::MatrixXf().swap(data.X);  // done with: the output's buffers reuse its memory
    save_factorization(out->result(), f, data, rel, provenance({data.file}));
    finish_factorization(a, data, f, rel, false, *out);
    return;
  }
  DataMatrix data = load_data_matrix(a.input, {a.row_axes}, comm);
  Factorization f;
  bool signed_maps = false;
  if (a.method == "svd" || a.method == "pca") {
    const SvdOptions o = svd_options(a, bar);
    f = a.method == "pca" ? pca(data.X, o, comm) : truncated_svd(data.X, o, comm);
    signed_maps = true;
  } else if (a.method == "nmf") {
    f = nmf(data.X, nmf_options(a, data, bar), comm);
  } else if (a.method == "kmeans") {
    f = kmeans(data.X, kmeans_options(a, bar), comm);
  } else if (a.method == "cpca") {
    return run_cpca(a, data, bar, *out);
  } else if (a.method == "acls") {
    f = acls(data.X, acls_options(a, data, data.X.cols(), bar), comm);
  } else {
    throw InputError("--method '" + a.method + "' is unknown; expected one of " + method_names());
  }
  bar.finish();
  if (comm.is_root()) require_usable(f.summary);
  const double rel = f.relative_error(data.X, comm);
  Eigen::MatrixXd().swap(data.X);  // done with: the output's buffers reuse its memory
  // Distributed, W's rows are written by their processes; rank 0 reads the whole result back for the pictures.
  std::string result = comm.is_root() ? out->result() : "";
  comm.broadcast(result, 0);
  save_factorization(result, f, data, rel, provenance({data.file}), comm);
  collectively(comm, [&] {
    if (!comm.is_root()) return;
    if (distributed) f = read_factorization(h5::File::open(result), "/");
    finish_factorization(a, data, f, rel, signed_maps, *out);
  });
}

}  // namespace

void add_factor_command(CLI::App& app) {
  auto args = std::make_shared<FactorArgs>();
  CLI::App* c = app.add_subcommand("factor", "Factorize a dataset X ~ W H (SVD/PCA, NMF, k-means, ACLS)");
  c->footer(
      "The dataset is unfolded into a matrix whose rows are its leading axes (y,x for an SVBRDF: one row per\n"
      "texel) and whose columns are the rest; a dataset of 3+ axes needs an 'axes' attribute or --row-axes.\n"
      "SVD and PCA also take a transport file (T.h5 from aptk acquire or dataset scene: rows are camera\n"
      "pixels). SVD, PCA, NMF and k-means keep float32 data float32 and, with --memory SIZE, stream a dataset\n"
      "larger than SIZE from its file (NMF: two passes per iteration; k-means: one per iteration and one per\n"
      "k-means++ center), with the same result as in memory.\n"
      "Writes W, H, the iteration history and provenance to OUT.h5, and, when the rows index an image grid,\n"
      "OUT-weights.png with one map per column of W.\n"
      "ACLS --constraints (comma-separated): sum=S | sum<=S (weights of a texel), w<=U, h<=U, w-free, h-free,\n"
      "fix:K=V, energy[<=B] (basis BRDFs conserve energy; SVBRDF inputs). Default: W, H >= 0.\n"
      "In an MPI build, 'mpirun -np N aptk factor ...' splits the rows across N processes (every method but\n"
      "cpca) and writes the same result as one process (docs/scaling.md).\n"
      "Example: aptk factor --method nmf --rank 4 svbrdf.h5 -o nmf.h5\n"
      "Example: aptk factor --method svd --rank 8 T.h5 -o T-svd.h5\n"
      "Example: aptk factor --method acls --rank 4 --constraints sum=1,energy --sparsity 0.1 svbrdf.h5 -o acls.h5");
  std::vector<std::string> names;
  for (const auto& m : kMethods) names.push_back(m.first);
  c->add_option("input", args->input, "IN.h5[:/dataset] (svd, pca: also a transport T.h5)")->required();
  c->add_option("-o,--output", args->output, "Output HDF5 file")->required();
  c->add_option("-m,--method", args->method, method_names())->check(CLI::IsMember(names))->capture_default_str();
  c->add_option("-k,--rank", args->rank, "Rank k (per cluster for cpca; the clusters of k-means without --clusters)")
      ->each([args](const std::string&) { args->rank_given = true; });
  c->add_option("--clusters", args->clusters, "Clusters (k-means, cpca)");
  args->iters_flag = c->add_option("--iters", args->iters, "Maximum iterations (NMF default 200, k-means 300, ACLS 100)");
  args->tol_flag = c->add_option("--tol", args->tol, "Relative-improvement tolerance (NMF and k-means 1e-4, ACLS 1e-6)");
  c->add_option("--time-budget", args->time_budget, "Stop after this many seconds (0 = no limit)");
  c->add_option("--seed", args->seed, "Random seed")->capture_default_str();
  c->add_option("--row-axes", args->row_axes, "Leading axes that form the rows (default: from the axes attribute)");
  c->add_option("--memory", args->memory, "svd, pca, nmf, kmeans: stream the data when it holds more than this, e.g. 2GiB");
  c->add_flag("--no-pictures", args->no_pictures, "Do not write PNG pictures");
  c->add_option("--svd-method", args->svd_method, "SVD backend: auto, exact, lanczos, randomized, krylov (block Krylov)")
      ->check(CLI::IsMember({"auto", "exact", "lanczos", "randomized", "krylov"}))
      ->capture_default_str();
  c->add_option("--oversampling", args->oversampling, "Randomized SVD oversampling p")->capture_default_str();
  c->add_option("--power-iters", args->power_iters, "Randomized SVD power iterations q")->capture_default_str();
  c->add_option("--krylov-iters", args->krylov_iters, "Block Krylov SVD: blocks q after the first")->capture_default_str();
  c->add_option("--krylov-oversampling", args->krylov_oversampling,
                "Block Krylov SVD: block width k + this (the space's growth does what oversampling does)")
      ->capture_default_str();
  c->add_flag("--double-sketches", args->double_sketches,
              "Randomized and block Krylov SVD of float32 data: sum the range finder's products in double "
              "(the float64 copy's result bit for bit) rather than in float chunks");
  c->add_option("--lanczos-iters", args->lanczos_iters, "Lanczos SVD restarts at most")->capture_default_str();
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
  c->add_option("--sparsity", args->sparsity, "ACLS sparsity weight lambda on the rows of W");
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
