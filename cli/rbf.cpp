// aptk rbf fit|eval: scattered-data RBF interpolation of HDF5 point sets.
#include <sstream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "verbs.h"

namespace aptk::cli {

namespace {

struct FitArgs {
  std::string points, values, output, kernel = "thin_plate_spline", scale;
  RbfOptions options;
  CommonFlags common;
};

struct EvalArgs {
  std::string model, queries, output, truth;
  CommonFlags common;
};

std::string concat_solve(int neighbors) { return detail::concat("local solves over ", neighbors, " neighbours"); }

Eigen::VectorXd parse_scale(const std::string& text) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError("--scale '" + text + "': '" + item + "' is not a number");
    }
  }
  return Eigen::Map<const Eigen::VectorXd>(v.data(), Eigen::Index(v.size()));
}

const std::initializer_list<std::pair<std::string_view, std::string_view>> kRbfFlags = {
    {"RbfOptions::epsilon", "--epsilon"},     {"RbfOptions::degree", "--degree"}, {"RbfOptions::smoothing", "--smoothing"},
    {"RbfOptions::neighbors", "--neighbors"}, {"RbfOptions::axis_scale", "--scale"}};

void run_fit(FitArgs& a) {
  name_flags(kRbfFlags);
  check_writable_output(a.output, {a.points, a.values});
  const Eigen::MatrixXd Y = read_matrix_spec(a.points, "points", "/sites");
  const std::string values = a.values.empty() ? h5::parse_dataset_spec(a.points).first + ":/values" : a.values;
  Eigen::MatrixXd F = read_matrix_spec(values, "--values");
  if (F.rows() == 1 && F.cols() == Y.rows()) F.transposeInPlace();  // a row vector of values
  a.options.kernel = parse_rbf_kernel(a.kernel);
  if (!a.scale.empty()) a.options.axis_scale = parse_scale(a.scale);
  a.options.threads = a.common.threads;
  Stopwatch clock;
  const RbfInterpolator rbf(Y, F, a.options);
  const double seconds = clock.seconds();
  require_usable(rbf.summary());
  if (rbf.reciprocal_condition() < 1e-12)
    warn(a.common, detail::concat("the RBF system is ill-conditioned (reciprocal condition ", rbf.reciprocal_condition(),
                                  "); consider --smoothing or another --epsilon"));
  h5::write_atomically(a.output, [&](h5::File& f) {
    write_rbf(f, rbf);
    write_provenance(f, "/", provenance({h5::parse_dataset_spec(a.points).first}));
  });
  const std::string solve = a.options.neighbors > 0 ? concat_solve(a.options.neighbors) : "global solve";
  report(a.common,
         {{"output", a.output}, {"centers", Y.rows()}, {"dim", Y.cols()}, {"channels", F.cols()}, {"kernel", a.kernel},
          {"degree", a.options.tail_degree()}, {"solve", solve}, {"seconds", seconds}},
         detail::concat("rbf ", to_string(a.options.kernel), " over ", Y.rows(), " centres in ", Y.cols(), "D, ", F.cols(),
                        " channel(s), degree-", a.options.tail_degree(), " tail, ", solve, ", ", seconds, " s\nwrote ",
                        a.output));
}

void run_eval(const EvalArgs& a) {
  name_flags(kRbfFlags);
  check_writable_output(a.output, {a.model, a.queries, a.truth});
  const RbfInterpolator rbf = read_rbf(h5::File::open(a.model));
  require_usable(rbf.summary());
  const Eigen::MatrixXd X = read_matrix_spec(a.queries, "queries", "/queries");
  Stopwatch clock;
  Summary evaluation;
  const Eigen::MatrixXd V = rbf.evaluate(X, &evaluation);
  const double seconds = clock.seconds();
  if (!evaluation.usable()) warn(a.common, evaluation.message);
  nlohmann::json j = {{"output", a.output}, {"queries", X.rows()}, {"seconds", seconds}};
  if (!a.truth.empty()) {
    Eigen::MatrixXd T = read_matrix_spec(a.truth, "--truth");
    if (T.rows() == 1 && T.cols() == V.rows()) T.transposeInPlace();
    if (T.rows() != V.rows() || T.cols() != V.cols())
      throw InputError(detail::concat("--truth '", a.truth, "' is ", T.rows(), "x", T.cols(), ", the values are ",
                                      V.rows(), "x", V.cols()));
    j["rms_error"] = std::sqrt((V - T).squaredNorm() / double(V.size()));
  }
  h5::write_atomically(a.output, [&](h5::File& f) {
    f.write_matrix("/values", V);
    write_provenance(f, "/", provenance({a.model, h5::parse_dataset_spec(a.queries).first}));
  });
  std::string text = detail::concat("evaluated ", X.rows(), " queries in ", seconds, " s");
  if (j.contains("rms_error")) text += detail::concat(", RMS error ", j["rms_error"].get<double>());
  report(a.common, j, text + "\nwrote " + a.output);
}

}  // namespace

void add_rbf_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("rbf", "Scattered-data interpolation with radial basis functions");
  c->require_subcommand(1);
  auto f = std::make_shared<FitArgs>();
  CLI::App* fit = c->add_subcommand("fit", "Fit an RBF interpolant to points and values");
  fit->add_option("points", f->points, "POINTS.h5[:/dataset], N x d (default /sites)")->required();
  fit->add_option("--values", f->values, "VALUES.h5:/dataset, N or N x c (default: the points' file, /values)");
  fit->add_option("-o,--output", f->output, "Output RBF.h5")->required();
  fit->add_option("--kernel", f->kernel,
                  "linear, thin_plate_spline (tps), cubic, quintic, multiquadric, inverse_multiquadric, "
                  "inverse_quadratic, gaussian, wendland")
      ->capture_default_str();
  fit->add_option("--epsilon", f->options.epsilon, "Shape parameter: phi(epsilon r)")->capture_default_str();
  fit->add_option("--degree", f->options.degree, "Polynomial tail degree (-2 = the kernel's minimum or 0, -1 = none)")
      ->capture_default_str();
  fit->add_option("--smoothing", f->options.smoothing, "Added to the diagonal: 0 interpolates")->capture_default_str();
  fit->add_option("--neighbors", f->options.neighbors, "0 = one global solve; k = local solves over k nearest")
      ->capture_default_str();
  fit->add_option("--scale", f->scale, "Per-axis weights, comma separated (default all 1)");
  add_common_flags(fit, f->common);
  fit->footer("Example: aptk rbf fit samples.h5:/sites --values samples.h5:/values --neighbors 50 -o rbf.h5");
  fit->callback([f] { run_fit(*f); });

  auto e = std::make_shared<EvalArgs>();
  CLI::App* ev = c->add_subcommand("eval", "Evaluate an RBF at query points");
  ev->add_option("model", e->model, "RBF.h5 from aptk rbf fit")->required();
  ev->add_option("queries", e->queries, "QUERIES.h5[:/dataset], Q x d (default /queries)")->required();
  ev->add_option("-o,--output", e->output, "Output HDF5 (/values, Q x c)")->required();
  ev->add_option("--truth", e->truth, "TRUTH.h5:/dataset: report the RMS error against it");
  add_common_flags(ev, e->common);
  ev->callback([e] { run_eval(*e); });
}

}  // namespace aptk::cli
