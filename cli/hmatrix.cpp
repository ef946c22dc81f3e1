// aptk hmatrix build | h2 | info | apply | add | multiply | solve
#include <iostream>
#include <optional>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {

struct BuildArgs {
  std::string dense, points, kernel, output, admissibility = "standard", method = "aca+";
  double eps = 1e-4, eta = 2.0, h = 0.05;
  int leaf = 32;
  long max_rank = 0;
  bool no_coarsen = false, no_pictures = false;
  std::uint64_t seed = 0;
  CommonFlags common;
};

Eigen::MatrixXd read_points(const std::string& spec) {
  const auto file_dataset = h5::parse_dataset_spec(spec);  // no structured binding: clang 16 cannot capture one with OpenMP
  std::string file = file_dataset.first, dataset = file_dataset.second;
  const h5::File f = h5::File::open(file);
  if (dataset.empty()) dataset = default_dataset(f);
  const Eigen::MatrixXd P = f.read_matrix(dataset);  // n x d
  if (P.cols() < 1 || P.cols() > 8)
    throw InputError(f.where(dataset) + ": has shape " + std::to_string(P.rows()) + "x" + std::to_string(P.cols()) +
                     ", expected n points x d coordinates (d = 1..8)");
  return P.transpose();
}

void write_outputs(const HMatrix& H, const std::string& output, Outputs& out, const std::vector<std::string>& inputs,
                   bool picture, const CommonFlags& common, nlohmann::json extra) {
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_hmatrix(f, H);
    write_provenance(f, "/", provenance(inputs));
  });
  const HMatrixStats s = H.stats();
  if (picture) out.map("blocks.png", H.picture(800));
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();
  extra["output"] = output;
  extra["pictures"] = pictures;
  extra["storage"] = s.storage;
  extra["compression"] = s.compression;
  extra["low_rank_blocks"] = s.low_rank_blocks;
  extra["dense_blocks"] = s.dense_blocks;
  extra["max_rank"] = s.max_rank;
  std::string text = s.report() + "\n";
  if (extra.contains("relative_error"))
    text += detail::concat("relative error (", extra["error_from"].get<std::string>(), "): ",
                           extra["relative_error"].get<double>(), "\n");
  text += "wrote " + output + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(common, extra, text);
}

void run_build(const BuildArgs& a) {
  name_flags({{"HMatrixOptions::eps", "--eps"}, {"HMatrixOptions::eta", "--eta"}, {"HMatrixOptions::max_rank", "--max-rank"}});
  Outputs out(a.output, {a.dense, a.points});
  if (a.dense.empty() == a.kernel.empty()) throw InputError("give either --dense M.h5 or --kernel NAME --points P.h5");
  if (a.leaf < 1) throw InputError("--leaf " + std::to_string(a.leaf) + ": must be >= 1");
  HMatrixOptions o;
  o.eps = a.eps;
  o.eta = a.eta;
  o.admissibility = parse_admissibility(a.admissibility);
  o.method = parse_low_rank_method(a.method);
  o.max_rank = a.max_rank;
  o.coarsen = !a.no_coarsen;
  o.seed = a.seed;
  o.threads = a.common.threads;
  o.validate();
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  nlohmann::json j;
  Stopwatch clock;
  HMatrix H;
  if (!a.dense.empty()) {
    const auto file_dataset = h5::parse_dataset_spec(a.dense);  // no structured binding: clang 16 cannot capture one with OpenMP
    std::string file = file_dataset.first, dataset = file_dataset.second;
    const h5::File in = h5::File::open(file);
    if (dataset.empty()) dataset = default_dataset(in);
    const Eigen::MatrixXd A = in.read_matrix(dataset);
    Eigen::MatrixXd rp, cp;
    if (!a.points.empty()) {
      rp = cp = read_points(a.points);
      if (rp.cols() != A.rows() || A.rows() != A.cols())
        throw InputError("--points has " + std::to_string(rp.cols()) + " points but the matrix is " +
                         std::to_string(A.rows()) + "x" + std::to_string(A.cols()));
    } else {  // no geometry: indices on a line
      rp = Eigen::RowVectorXd::LinSpaced(A.rows(), 0, double(A.rows() - 1));
      cp = Eigen::RowVectorXd::LinSpaced(A.cols(), 0, double(A.cols() - 1));
    }
    H = HMatrix::from_dense(A, cluster_points(rp, a.leaf), cluster_points(cp, a.leaf), o);
    bar.finish();
    j["relative_error"] = H.error_against(A).relative_frobenius;
    j["error_from"] = "every entry";
  } else {
    if (a.points.empty()) throw InputError("--kernel needs --points P.h5 (n x d coordinates)");
    const Eigen::MatrixXd P = read_points(a.points);
    const KernelOracle K(P, P, parse_kernel(a.kernel), a.h);
    H = HMatrix::from_oracle(K, cluster_points(P, a.leaf), cluster_points(P, a.leaf), o);
    bar.finish();
    j["relative_error"] = H.error_against(K.as_entries(), 100000, a.seed).relative_frobenius;
    j["error_from"] = "100000 sampled entries";
  }
  j["seconds"] = clock.seconds();
  std::vector<std::string> inputs;
  for (const std::string* spec : {&a.dense, &a.points})
    if (!spec->empty()) inputs.push_back(h5::parse_dataset_spec(*spec).first);
  write_outputs(H, a.output, out, inputs, !a.no_pictures, a.common, j);
}

struct InfoArgs {
  std::string file, picture;
  double h2_eps = 0;
  CommonFlags common;
};

struct H2Args {
  std::string file, output;
  bool no_pictures = false;
  H2Options options;
  CommonFlags common;
};

/// An H- or H²-matrix file, by its kind attribute, as the operator it holds.
std::unique_ptr<LinearOperator> read_hierarchical_matrix(const std::string& path) {
  const h5::File f = h5::File::open(path);
  if (hierarchical_matrix_kind(f) == "h2matrix") return std::make_unique<H2Matrix>(read_h2matrix(f));
  return std::make_unique<HMatrix>(read_hmatrix(f));
}

/// An H²-matrix's storage and ranks, as `info` and `h2` report them.
nlohmann::json h2_stats_json(const H2Stats& st) {
  return {{"storage", st.storage},           {"basis_storage", st.basis_storage},
          {"coupling_storage", st.coupling_storage}, {"near_storage", st.near_storage},
          {"coupling_blocks", st.coupling_blocks},   {"dense_blocks", st.dense_blocks},
          {"max_rank", st.max_rank},                 {"mean_leaf_rank", st.mean_leaf_rank}};
}

/// The H² conversion of H and what `h2` and `info --h2` report of it: its storage and ranks,
/// against H's storage, and its distance from H.
struct H2Conversion {
  H2Matrix A;
  nlohmann::json json;
  std::string text;
};
H2Conversion convert_to_h2(const HMatrix& H, const H2Options& o) {
  H2Conversion c{H2Matrix::from_hmatrix(H, o), {}, {}};
  const H2Stats st = c.A.stats();
  const double difference = c.A.relative_difference(H);
  const double ratio = double(st.storage) / double(std::max<std::size_t>(1, H.storage()));
  c.json = h2_stats_json(st);
  c.json["eps"] = o.eps;
  c.json["storage_over_hmatrix"] = ratio;
  c.json["relative_difference"] = difference;
  c.json["seconds"] = c.A.summary().total_seconds;
  c.text = st.report() + "\n" +
           detail::concat("H² storage ", ratio, " of the H-matrix's, relative difference from it ", difference,
                          " (8 random probes), ", c.A.summary().total_seconds, " s\n");
  return c;
}

struct ApplyArgs {
  std::string file, input, output;
  bool transpose = false;
  CommonFlags common;
};

struct ArithmeticArgs {
  std::string a, b, output;
  double alpha = 1.0, beta = 1.0;
  bool no_pictures = false;
  HArithmeticOptions options;
  CommonFlags common;
};

/// aptk hmatrix add | multiply: the result on A's blocks, written as build writes a matrix.
void run_arithmetic(ArithmeticArgs& a, bool product) {
  a.options.threads = a.common.threads;
  a.options.validate();  // before reading: a bad value costs nothing
  check_writable_output(a.output, {a.a, a.b});
  const HMatrix A = read_hmatrix(h5::File::open(a.a));
  const HMatrix B = a.b == a.a ? A : read_hmatrix(h5::File::open(a.b));
  Stopwatch clock;
  const HMatrix C = product ? multiply(A, B, a.options) : add(a.alpha, A, a.beta, B, a.options);
  nlohmann::json extra;
  extra["operation"] = product ? "multiply" : "add";
  extra["eps"] = a.options.eps;
  extra["seconds"] = clock.seconds();
  Outputs out(a.output, {a.a, a.b});
  write_outputs(C, a.output, out, {a.a, a.b}, !a.no_pictures, a.common, extra);
}

struct SolveArgs {
  std::string file, input, output, method = "gmres";
  HSolveOptions options;
  CommonFlags common;
};

/// A right-hand side (n, or n x p) from FILE.h5[:/dataset], checked against the matrix size.
Eigen::MatrixXd read_rhs(const std::string& spec, Eigen::Index rows, std::string& file) {
  const auto file_dataset = h5::parse_dataset_spec(spec);
  file = file_dataset.first;
  std::string dataset = file_dataset.second;
  const h5::File in = h5::File::open(file);
  if (dataset.empty()) dataset = default_dataset(in);
  Eigen::MatrixXd B = in.read_matrix(dataset);
  if (B.rows() != rows)
    throw InputError(detail::concat("file '", file, "', dataset '", dataset, "': ", B.rows(), " rows, the matrix needs ", rows));
  if (!B.allFinite()) throw InputError(detail::concat("file '", file, "', dataset '", dataset, "': non-finite values"));
  return B;
}

void run_solve(SolveArgs& a) {
  name_flags({{"HSolveOptions::lu_eps", "--lu-eps"},
              {"HSolveOptions::precondition_eps", "--precondition-eps"},
              {"HSolveOptions::shift", "--shift"},
              {"GmresOptions::restart", "--restart"},
              {"GmresOptions::max_iterations", "--max-iterations"},
              {"GmresOptions::tolerance", "--tolerance"},
              {"solve method", "--method"}});
  a.options.method = parse_hsolve_method(a.method);
  check_writable_output(a.output, {a.file, h5::parse_dataset_spec(a.input).first});
  const HMatrix H = read_hmatrix(h5::File::open(a.file));
  std::string rhs_file;
  const Eigen::MatrixXd B = read_rhs(a.input, H.rows(), rhs_file);
  ProgressBar bar(a.common.quiet || a.common.json);
  a.options.progress = bar.callback();
  a.options.threads = a.common.threads;
  const HSolveResult r = hmatrix_solve(H, B, a.options);
  bar.finish();
  require_usable(r.summary);
  if (r.summary.status != Status::Success) warn(a.common, r.summary.message);
  h5::write_atomically(a.output, [&](h5::File& f) {
    f.write_matrix("/X", r.X);
    f.set_attribute("/", "relative_residual", r.relative_residual);
    if (r.log_abs_determinant) {
      f.set_attribute("/", "log_abs_determinant", *r.log_abs_determinant);
      f.set_attribute("/", "determinant_sign", std::int64_t(r.determinant_sign));
    }
    write_summary(f, "/", r.summary);
    write_provenance(f, "/", provenance({a.file, rhs_file}));
  });
  nlohmann::json j = {{"output", a.output},          {"method", a.method},
                      {"relative_residual", r.relative_residual}, {"iterations", r.iterations},
                      {"seconds", r.summary.total_seconds},      {"columns", r.X.cols()},
                      {"status", std::string(to_string(r.summary.status))}};
  std::string text = detail::concat("solved (H + ", a.options.shift, " I) X = B: ", r.summary.brief());
  if (r.log_abs_determinant) {
    j["factor_storage"] = r.factor_storage;
    j["factor_seconds"] = r.factor_seconds;
    j["log_abs_determinant"] = *r.log_abs_determinant;
    j["determinant_sign"] = r.determinant_sign;
    text += detail::concat("\nfactorization: ", r.factor_seconds, " s, ", r.factor_storage, " numbers; log|det| ",
                           *r.log_abs_determinant,
                           a.options.method == HSolveMethod::Gmres ? " (of the preconditioner's loose factors)" : "");
  }
  report(a.common, j, text + detail::concat("\nwrote ", a.output));
}

}  // namespace

void add_hmatrix_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("hmatrix", "H-matrices: build, inspect, apply, add and multiply, solve");
  c->require_subcommand(1);

  auto b = std::make_shared<BuildArgs>();
  CLI::App* bc = c->add_subcommand("build", "Compress a dense matrix or a kernel into an H-matrix");
  bc->footer("Kernels (of the distance r between points, scale h): cauchy 1/(1+r^2/h^2), exponential exp(-r/h),\n"
             "gaussian exp(-r^2/h^2), inverse 1/(r+h). Writes OUT.h5 and OUT-blocks.png (the block structure:\n"
             "low-rank blocks shaded by rank, dense leaves red).");
  bc->add_option("--dense", b->dense, "Matrix M.h5[:/dataset]");
  bc->add_option("--kernel", b->kernel, "Kernel name");
  bc->add_option("--points", b->points, "Points P.h5[:/dataset], n x d");
  bc->add_option("--h", b->h, "Kernel scale")->capture_default_str();
  bc->add_option("--eps", b->eps, "Relative tolerance")->capture_default_str();
  bc->add_option("--eta", b->eta, "Admissibility parameter")->capture_default_str();
  bc->add_option("--leaf", b->leaf, "Cluster-tree leaf size")->capture_default_str();
  bc->add_option("--admissibility", b->admissibility, "standard or weak")->capture_default_str();
  bc->add_option("--method", b->method, "aca+, aca, svd or randomized")->capture_default_str();
  bc->add_option("--max-rank", b->max_rank, "Rank limit (0 = none)")->capture_default_str();
  bc->add_flag("--no-coarsen", b->no_coarsen, "Keep the geometric block structure");
  bc->add_flag("--no-pictures", b->no_pictures, "Do not write the block picture");
  bc->add_option("-o,--output", b->output, "Output H-matrix (HDF5)")->required();
  add_common_flags(bc, b->common);
  bc->callback([b] { run_build(*b); });

  auto h2 = std::make_shared<H2Args>();
  CLI::App* hc = c->add_subcommand("h2", "Convert an H-matrix into an H²-matrix (nested cluster bases) and write it");
  hc->footer("Best from an H-matrix built with --no-coarsen at a few times smaller --eps. Writes OUT.h5 and\n"
             "OUT-blocks.png (couplings shaded by sqrt(k_t k_s) and labelled k_t x k_s, dense blocks red).\n"
             "aptk hmatrix apply and info read the H²-matrix file as they read an H-matrix's.");
  hc->add_option("file", h2->file, "H.h5 (aptk hmatrix build)")->required();
  hc->add_option("--eps", h2->options.eps, "Frobenius error the bases may add, relative to the H-matrix's norm")
      ->capture_default_str();
  hc->add_option("-o,--output", h2->output, "Output H²-matrix (HDF5)")->required();
  hc->add_flag("--no-pictures", h2->no_pictures, "Do not write the block picture");
  add_common_flags(hc, h2->common);
  hc->callback([h2] {
    h2->options.threads = h2->common.threads;
    h2->options.validate();  // before reading: a bad value costs nothing
    check_writable_output(h2->output, {h2->file});
    const HMatrix H = read_hmatrix(h5::File::open(h2->file));
    H2Conversion c = convert_to_h2(H, h2->options);
    Outputs out(h2->output, {h2->file});
    h5::write_atomically(out.result(), [&](h5::File& f) {
      write_h2matrix(f, c.A);
      write_provenance(f, "/", provenance({h2->file}));
    });
    if (!h2->no_pictures) out.map("blocks.png", c.A.picture(800));
    out.commit();
    c.text += "wrote " + h2->output + "\n";
    for (const auto& p : out.siblings()) c.text += "wrote " + p + "\n";
    c.json["output"] = h2->output;
    c.json["pictures"] = out.siblings();
    c.json["message"] = c.A.summary().message;
    report(h2->common, c.json, c.text);
  });

  auto in = std::make_shared<InfoArgs>();
  CLI::App* ic = c->add_subcommand("info", "Statistics of an H-matrix file, and its block picture");
  ic->add_option("file", in->file, "H.h5")->required();
  ic->add_option("--picture", in->picture, "Write the block structure to this PNG");
  add_common_flags(ic, in->common, false);
  CLI::Option* h2_option =
      ic->add_option("--h2", in->h2_eps,
                     "Also convert to an H²-matrix (nested bases) at this relative tolerance and report its storage "
                     "and its distance from the H-matrix (best from an H-matrix built with --no-coarsen)");
  ic->callback([in, h2_option] {
    H2Options o;
    o.eps = in->h2_eps;
    o.threads = in->common.threads;
    if (h2_option->count() > 0) o.validate();  // before reading: a bad value costs nothing
    if (hierarchical_matrix_kind(h5::File::open(in->file)) == "h2matrix") {
      if (h2_option->count() > 0)
        throw InputError("'" + in->file + "' is an H²-matrix already: --h2 needs an H-matrix file");
      const H2Matrix A = read_h2matrix(h5::File::open(in->file));
      if (!in->picture.empty()) {
        require_png_name(in->picture, "--picture");
        check_writable_output(in->picture, {in->file});
        write_map(in->picture, A.picture(800));
      }
      const H2Stats st = A.stats();
      nlohmann::json j = h2_stats_json(st);
      j["kind"] = "h2matrix";
      j["rows"] = A.rows();
      j["cols"] = A.cols();
      j["eps"] = A.eps();
      report(in->common, j,
             detail::concat("H²-matrix ", A.rows(), " x ", A.cols(), " (eps ", A.eps(), ")\n", st.report(), "\n",
                            in->picture.empty() ? std::string() : "wrote " + in->picture + "\n"));
      return;
    }
    const HMatrix H = read_hmatrix(h5::File::open(in->file));
    const HMatrixStats s = H.stats();
    if (!in->picture.empty()) {
      require_png_name(in->picture, "--picture");
      check_writable_output(in->picture, {in->file});
      write_map(in->picture, H.picture(800));
    }
    nlohmann::json j{{"rows", s.rows}, {"cols", s.cols}, {"storage", s.storage}, {"compression", s.compression},
                     {"low_rank_blocks", s.low_rank_blocks}, {"dense_blocks", s.dense_blocks}, {"max_rank", s.max_rank},
                     {"mean_rank", s.mean_rank}, {"blocks_per_level", s.blocks_per_level},
                     {"rank_histogram", s.rank_histogram}, {"eps", H.options().eps}};
    std::string text = s.report() + "\n";
    if (h2_option->count() > 0) {
      const H2Conversion c = convert_to_h2(H, o);
      j["h2"] = c.json;
      text += c.text;
    }
    if (!in->picture.empty()) text += "wrote " + in->picture + "\n";
    report(in->common, j, text);
  });

  auto ap = std::make_shared<ApplyArgs>();
  CLI::App* pc = c->add_subcommand("apply", "Y = H X (or H^T X) for a vector or a block of vectors");
  pc->add_option("file", ap->file, "H.h5 (an H-matrix, or an H²-matrix from aptk hmatrix h2)")->required();
  pc->add_option("input", ap->input, "X.h5[:/dataset]: a vector (n) or n x p")->required();
  pc->add_flag("--transpose", ap->transpose, "Multiply by the transpose");
  pc->add_option("-o,--output", ap->output, "Output HDF5 (/Y)")->required();
  add_common_flags(pc, ap->common);
  pc->callback([ap] {
    check_writable_output(ap->output, {ap->file, h5::parse_dataset_spec(ap->input).first});
    ThreadScope threads(ap->common.threads);
    const std::unique_ptr<LinearOperator> H = read_hierarchical_matrix(ap->file);
    std::string file;
    // The rows and the values checked as for solve: NaN in X would give NaN in Y, without a word.
    const Eigen::MatrixXd X = read_rhs(ap->input, ap->transpose ? H->rows() : H->cols(), file);
    Stopwatch clock;
    Eigen::MatrixXd Y;
    if (ap->transpose) H->apply_transpose(X, Y);
    else H->apply(X, Y);
    const double seconds = clock.seconds();
    h5::write_atomically(ap->output, [&](h5::File& f) {
      f.write_matrix("/Y", Y);
      write_provenance(f, "/", provenance({ap->file, file}));
    });
    report(ap->common, {{"output", ap->output}, {"rows", Y.rows()}, {"cols", Y.cols()}, {"seconds", seconds}},
           detail::concat("wrote ", ap->output, " (", Y.rows(), "x", Y.cols(), ", ", seconds, " s)"));
  });

  for (const bool product : {false, true}) {
    auto ar = std::make_shared<ArithmeticArgs>();
    CLI::App* ac = product ? c->add_subcommand("multiply", "C = A B in H-arithmetic, on A's blocks, truncated to --eps")
                           : c->add_subcommand("add", "C = alpha A + beta B in H-arithmetic, on A's blocks, truncated to --eps");
    ac->footer("A and B from aptk hmatrix build (or acquire). Their cluster trees must agree: for add, A's and\n"
               "B's rows and columns; for multiply, A's columns with B's rows and with B's columns. Every\n"
               "block sum is recompressed to --eps relative to the block; a product's error grows with the\n"
               "depth of the block tree. Writes OUT.h5 and OUT-blocks.png.");
    ac->add_option("a", ar->a, "A.h5 (an H-matrix)")->required();
    ac->add_option("b", ar->b, "B.h5 (an H-matrix; the same file for A A)")->required();
    if (!product) {
      ac->add_option("--alpha", ar->alpha, "Factor of A")->capture_default_str();
      ac->add_option("--beta", ar->beta, "Factor of B")->capture_default_str();
    }
    ac->add_option("--eps", ar->options.eps, "Relative truncation tolerance of every block sum")->capture_default_str();
    ac->add_option("-o,--output", ar->output, "Output H-matrix (HDF5)")->required();
    ac->add_flag("--no-pictures", ar->no_pictures, "Do not write the block picture");
    add_common_flags(ac, ar->common);
    ac->callback([ar, product] { run_arithmetic(*ar, product); });
  }

  auto so = std::make_shared<SolveArgs>();
  CLI::App* sc = c->add_subcommand("solve", "X = (H + shift I)^-1 B by H-LU, H-Cholesky, or GMRES preconditioned by a loose H-LU");
  sc->add_option("file", so->file, "H.h5 (square, one cluster tree: aptk hmatrix build, a symmetric transport)")->required();
  sc->add_option("input", so->input, "B.h5[:/dataset]: a vector (n) or n x p")->required();
  sc->add_option("--method", so->method, "gmres, lu (direct) or cholesky (direct, symmetric positive definite)")
      ->capture_default_str();
  sc->add_option("--shift", so->options.shift, "Solve with H + shift I")->capture_default_str();
  sc->add_option("--lu-eps", so->options.lu_eps, "Truncation tolerance of a direct factorization")->capture_default_str();
  sc->add_option("--precondition-eps", so->options.precondition_eps,
                 "Truncation tolerance of GMRES's H-LU preconditioner (0: none)")
      ->capture_default_str();
  sc->add_option("--tolerance", so->options.gmres.tolerance, "GMRES: relative residual to reach")->capture_default_str();
  sc->add_option("--max-iterations", so->options.gmres.max_iterations, "GMRES: iterations at most")->capture_default_str();
  sc->add_option("--restart", so->options.gmres.restart, "GMRES: Krylov vectors before a restart")->capture_default_str();
  sc->add_option("-o,--output", so->output, "Output HDF5 (/X)")->required();
  add_common_flags(sc, so->common);
  sc->callback([so] { run_solve(*so); });
}

}  // namespace aptk::cli
