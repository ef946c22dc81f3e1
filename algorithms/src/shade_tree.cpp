#include "aptk/algorithms/shade_tree.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <numbers>

#include "aptk/algorithms/brdf_fit.h"
#include "aptk/algorithms/nnls.h"
#include "aptk/core/brdf_table.h"
#include "aptk/core/error.h"
#include "aptk/core/frame.h"
#include "shade_tree_fit.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// ---------------------------------------------------------------------------
// Shape

void TreeShape::validate() const {
  auto positive = [](int v, const char* name) {
    if (v < 1) throw InputError(concat("TreeShape::", name, " = ", v, ": must be >= 1"));
  };
  positive(materials, "materials");
  positive(terms, "terms");
  positive(curve_terms, "curve_terms");
  positive(theta_h_bins, "theta_h_bins");
  positive(theta_d_bins, "theta_d_bins");
  positive(phi_d_bins, "phi_d_bins");
  positive(iterations, "iterations");
  if (!(sparsity >= 0)) throw InputError(concat("TreeShape::sparsity = ", sparsity, ": must be >= 0"));
  if (!(curve_ridge >= 0)) throw InputError(concat("TreeShape::curve_ridge = ", curve_ridge, ": must be >= 0"));
  if (terms > theta_h_bins) throw InputError(concat("TreeShape::terms = ", terms, " exceeds theta_h_bins = ", theta_h_bins));
  if (curve_terms > theta_d_bins)
    throw InputError(concat("TreeShape::curve_terms = ", curve_terms, " exceeds theta_d_bins = ", theta_d_bins));
}

TreeShape TreeShape::from_json(const std::string& text, const std::string& where) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // Say where, in the user's text, not nlohmann's "[json.exception.parse_error.101]".
    const std::size_t at = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    const std::size_t from = at > 12 ? at - 12 : 0;
    const std::string place = at >= text.size() ? concat("ends too early, after ", text.size(), " characters")
                                                : concat("is not valid at character ", at + 1, " of ", text.size());
    throw InputError(concat(where, ": the JSON ", place, " (near '", text.substr(from, at - from + 1),
                            "'); expected an object such as {\"materials\": 2}"));
  }
  if (!j.is_object()) throw InputError(concat(where, ": expected a JSON object such as {\"materials\": 2}"));
  TreeShape s;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const auto wrong = [&](const char* expected) {
      return InputError(concat(where, ": key '", k, "' is ", it->dump(), " (", it->type_name(), "), expected ", expected));
    };
    const auto integer = [&] {
      const bool fits = it->is_number_unsigned() ? it->get<std::uint64_t>() <= std::uint64_t(INT32_MAX)
                        : it->is_number_integer() && it->get<std::int64_t>() >= INT32_MIN &&
                              it->get<std::int64_t>() <= INT32_MAX;
      if (!fits) throw wrong("an integer");
      return int(it->get<std::int64_t>());
    };
    const auto number = [&] {
      if (!it->is_number()) throw wrong("a number");
      return it->get<double>();
    };
    const auto boolean = [&] {
      if (!it->is_boolean()) throw wrong("true or false");
      return it->get<bool>();
    };
    if (k == "materials") s.materials = integer();
    else if (k == "terms") s.terms = integer();
    else if (k == "curve_terms") s.curve_terms = integer();
    else if (k == "theta_h_bins") s.theta_h_bins = integer();
    else if (k == "theta_d_bins") s.theta_d_bins = integer();
    else if (k == "phi_d_bins") s.phi_d_bins = integer();
    else if (k == "monotone_theta_h") s.monotone_theta_h = boolean();
    else if (k == "sparsity") s.sparsity = number();
    else if (k == "energy_conservation") s.energy_conservation = boolean();
    else if (k == "iterations") s.iterations = integer();
    else if (k == "curve_ridge") s.curve_ridge = number();
    else if (k == "weight_sum") {
      if (!it->is_string()) throw wrong("\"equal\", \"at_most\" or \"none\"");
      const std::string v = it->get<std::string>();
      if (v == "equal") s.weight_sum = SumConstraint::Equal;
      else if (v == "at_most") s.weight_sum = SumConstraint::AtMost;
      else if (v == "none") s.weight_sum = SumConstraint::None;
      else throw InputError(concat(where, ": weight_sum '", v, "', expected equal, at_most or none"));
    } else
      throw InputError(concat(where, ": unknown key '", k, "'; the keys are materials, terms, curve_terms, "
                              "theta_h_bins, theta_d_bins, phi_d_bins, monotone_theta_h, weight_sum, sparsity, "
                              "energy_conservation, iterations, curve_ridge"));
  }
  s.validate();
  return s;
}

std::string TreeShape::to_json() const {
  nlohmann::json j = {{"materials", materials},       {"terms", terms},
                      {"curve_terms", curve_terms},   {"theta_h_bins", theta_h_bins},
                      {"theta_d_bins", theta_d_bins}, {"phi_d_bins", phi_d_bins},
                      {"monotone_theta_h", monotone_theta_h},
                      {"weight_sum", weight_sum == SumConstraint::Equal    ? "equal"
                                     : weight_sum == SumConstraint::AtMost ? "at_most"
                                                                          : "none"},
                      {"sparsity", sparsity},         {"energy_conservation", energy_conservation},
                      {"iterations", iterations},     {"curve_ridge", curve_ridge}};
  return j.dump(2);
}

// ---------------------------------------------------------------------------
// Evaluation

namespace {

class TreeBasisBrdf final : public Brdf {
 public:
  TreeBasisBrdf(const ShadeTree& t, int k) : tree_(t), k_(k) {}
  std::string name() const override { return "shade-tree material " + std::to_string(k_); }
  Eigen::Vector3d eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const override {
    return tree_.eval_basis(k_, wi, wo);
  }
  using Brdf::eval;
  bool reciprocal() const override { return true; }

 private:
  const ShadeTree& tree_;
  int k_;
};

}  // namespace

Eigen::Vector3d ShadeTree::eval_basis(int k, const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const {
  if (!(wi.z() > 0) || !(wo.z() > 0) || (wi + wo).norm() < 1e-12) return Eigen::Vector3d::Zero();
  const detail::TreeCoordinates c = detail::tree_coordinates(shape, wi, wo);
  Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
  for (const TreeTerm& t : basis[std::size_t(k)]) {
    const double f = detail::interp(t.theta_h, c.h);
    for (std::size_t l = 0; l < t.theta_d.size(); ++l) {
      const double a = detail::interp(t.theta_d[l], c.d);
      for (int ch = 0; ch < 3; ++ch) rgb[ch] += f * a * detail::interp(t.phi_d[l].col(ch), c.p);
    }
  }
  return rgb;
}

Eigen::Vector3d ShadeTree::eval(Index texel, const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const {
  Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
  for (int k = 0; k < int(basis.size()); ++k)
    if (weights(texel, k) != 0) rgb += weights(texel, k) * eval_basis(k, wi, wo);
  return rgb;
}

BrdfPtr ShadeTree::basis_brdf(int k) const { return std::make_shared<TreeBasisBrdf>(*this, k); }

Image ShadeTree::render(const Eigen::Vector3d& light, const Eigen::Vector3d& view) const {
  const Eigen::Vector3d L = light.normalized(), V = view.normalized();
  std::vector<Eigen::Vector3d> rho(basis.size());
  for (int k = 0; k < int(basis.size()); ++k) rho[std::size_t(k)] = eval_basis(k, L, V);
  Image img(width, height, 3);
  const double shade = std::max(0.0, L.z()) * std::numbers::pi;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int k = 0; k < int(basis.size()); ++k) c += weights(Index(y) * width + x, k) * rho[std::size_t(k)];
      for (int ch = 0; ch < 3; ++ch) img.at(x, y, ch) = float(c[ch] * shade);
    }
  return img;
}

void ShadeTree::set_curve(int k, int j, int l, const std::string& which, const VectorXd& values) {
  if (k < 0 || k >= int(basis.size()) || j < 0 || j >= int(basis[std::size_t(k)].size()))
    throw InputError(concat("curve ", k, "/", j, "/", l, ": material or term out of range (", basis.size(),
                            " materials, ", basis.empty() ? 0 : basis[0].size(), " terms)"));
  TreeTerm& t = basis[std::size_t(k)][std::size_t(j)];
  if (!values.allFinite() || (values.size() && values.minCoeff() < 0))
    throw InputError("curve values must be finite and >= 0 (a non-negative, physically valid factor)");
  if (which == "theta_h") {
    if (values.size() != t.theta_h.size())
      throw InputError(concat("theta_h curve of ", values.size(), " values, the tree has ", t.theta_h.size(), " bins"));
    t.theta_h = values;
  } else if (which == "theta_d") {
    if (l < 0 || l >= int(t.theta_d.size())) throw InputError(concat("curve term ", l, " out of range"));
    if (values.size() != t.theta_d[std::size_t(l)].size())
      throw InputError(concat("theta_d curve of ", values.size(), " values, the tree has ",
                              t.theta_d[std::size_t(l)].size(), " bins"));
    t.theta_d[std::size_t(l)] = values;
  } else {
    throw InputError("curve axis '" + which + "', expected theta_h or theta_d");
  }
}

void ShadeTree::warp_highlight(int k, double factor) {
  if (k < 0 || k >= int(basis.size())) throw InputError(concat("material ", k, " out of range"));
  if (!(factor > 0)) throw InputError(concat("highlight warp factor ", factor, ", must be > 0"));
  for (TreeTerm& t : basis[std::size_t(k)]) {
    const VectorXd old = t.theta_h;
    const Index n = old.size();
    // f'(theta_h) = f(theta_h * factor) on the square-root axis: u' = u sqrt(factor).
    for (Index i = 0; i < n; ++i) t.theta_h(i) = detail::interp(old, (double(i) + 0.5) * std::sqrt(factor) - 0.5);
    // Keep the energy of the lobe above its floor, int (f - floor) sin(theta_h) dtheta_h,
    // so that a narrower highlight is also a brighter one and the floor (diffuse) stays.
    const double floor = old.minCoeff();
    double before = 0, after = 0;
    for (Index i = 0; i < n; ++i) {
      const double u = (double(i) + 0.5) / double(n), theta = u * u * std::numbers::pi / 2;
      const double measure = std::sin(theta) * u;  // dtheta = pi u du
      before += (old(i) - floor) * measure;
      after += (t.theta_h(i) - floor) * measure;
    }
    if (after > 0)
      for (Index i = 0; i < n; ++i) t.theta_h(i) = floor + (t.theta_h(i) - floor) * (before / after);
  }
}

void ShadeTree::set_weights(int k, const VectorXd& map) {
  if (k < 0 || k >= weights.cols()) throw InputError(concat("material ", k, " out of range"));
  if (map.size() != weights.rows())
    throw InputError(concat("weight map of ", map.size(), " texels, the tree has ", weights.rows()));
  weights.col(k) = map.cwiseMax(0.0);
}

void ShadeTree::swap_weights(int k1, int k2) {
  for (int k : {k1, k2})
    if (k < 0 || k >= weights.cols())
      throw InputError(concat("swap of materials ", k1, ",", k2, ": the tree has materials 0..", weights.cols() - 1));
  weights.col(k1).swap(weights.col(k2));
}

// ---------------------------------------------------------------------------
// Construction

AclsOptions shade_tree_level1_options(const MatrixXd& V, const TreeShape& s,
                                      const std::optional<EnergyConservation>& energy) {
  AclsOptions o;
  o.rank = s.materials;
  o.w.sum = s.weight_sum;
  o.sparsity = s.sparsity * V.squaredNorm() / double(std::max<Index>(V.rows(), 1));
  o.sparsity_form = s.weight_sum == SumConstraint::Equal ? SparsityForm::PairwiseProducts : SparsityForm::L1;
  if (s.energy_conservation) o.energy = energy;
  o.stop.max_iterations = s.iterations;
  o.stop.tolerance = 1e-7;
  return o;
}

ShadeTree build_shade_tree(const MatrixXd& V, const Eigen::Matrix3Xd& lights, const Eigen::Matrix3Xd& views,
                           int height, int width, const ShadeTreeOptions& options) {
  if (V.cols() != lights.cols() * views.cols() * 3)
    throw InputError(concat("shade tree: the data have ", V.cols(), " columns, expected lights x views x 3 = ",
                            lights.cols() * views.cols() * 3));
  Eigen::Matrix3Xd wi, wo;
  svbrdf_sample_directions(lights, views, wi, wo);
  return build_shade_tree(V, wi, wo, height, width, options, svbrdf_energy_groups(lights, views));
}

ShadeTree build_shade_tree(const MatrixXd& V, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, int height,
                           int width, const ShadeTreeOptions& options, const std::optional<EnergyConservation>& energy) {
  const TreeShape& s = options.shape;
  const ProgressCallback& progress = options.progress;
  s.validate();
  const Index S = wi.cols();
  if (wo.cols() != S || V.cols() != S * 3)
    throw InputError(concat("shade tree: the data have ", V.cols(), " columns for ", wi.cols(), " and ", wo.cols(),
                            " directions, expected 3 per direction pair"));
  if (V.rows() != Index(height) * width)
    throw InputError(concat("shade tree: ", V.rows(), " texels for a ", width, "x", height, " grid"));
  if (s.materials > std::min(V.rows(), V.cols()))
    throw InputError(concat("TreeShape::materials = ", s.materials, " exceeds what the data support (",
                            std::min(V.rows(), V.cols()), ")"));
  if (s.energy_conservation && !energy)
    throw InputError("TreeShape::energy_conservation = true: needs the energy groups of the samples (lights x views)");
  ThreadScope scope(options.threads);
  Stopwatch clock;

  ShadeTree tree;
  tree.shape = s;
  tree.height = height;
  tree.width = width;

  // Level 1: basis BRDFs and blending weights.
  AclsOptions o = shade_tree_level1_options(V, s, energy);
  o.progress = progress;
  const Factorization f1 = acls(V, o);
  if (!f1.summary.usable()) {  // cancelled, or a numerical failure: nothing to build the curves from
    tree.summary = f1.summary;
    tree.summary.method = "shade-tree";
    tree.summary.message = "level 1: " + f1.summary.message;
    return tree;
  }
  tree.weights = f1.W;
  tree.level_errors.push_back(f1.relative_error(V));
  ProgressReporter rep(progress, "shade tree curves", std::size_t(s.materials));

  // Level 2 and 3, per basis BRDF.
  std::vector<detail::TreeCoordinates> coords;
  std::vector<Index> samples;  // direction pairs with a half vector
  for (Index j = 0; j < S; ++j)
    if ((wi.col(j) + wo.col(j)).norm() >= 1e-9) {
      coords.push_back(detail::tree_coordinates(s, wi.col(j), wo.col(j)));
      samples.push_back(j);
    }
  tree.basis.resize(std::size_t(s.materials));
  for (int k = 0; k < s.materials; ++k) {
    MatrixXd y(Index(samples.size()), 3);
    for (std::size_t j = 0; j < samples.size(); ++j)
      for (int ch = 0; ch < 3; ++ch) y(Index(j), ch) = f1.H(k, samples[j] * 3 + ch);
    const detail::Level2Fit fit = detail::fit_level2(coords, y, s);
    const MatrixXd& F = fit.F;
    const MatrixXd& G = fit.G;
    const auto& seen_h = fit.seen_h;
    const auto& seen_d = fit.seen_d;
    const auto& seen_p = fit.seen_p;
    for (int j = 0; j < s.terms; ++j) {
      TreeTerm term;
      term.theta_h = F.col(j);
      detail::fill_unobserved(term.theta_h, seen_h);
      // Level 3: g_j as theta_d x (phi_d, channel).
      MatrixXd Gj(s.theta_d_bins, Index(s.phi_d_bins) * 3), Cj(s.theta_d_bins, Index(s.phi_d_bins) * 3);
      for (int d = 0; d < s.theta_d_bins; ++d)
        for (Index q = 0; q < Index(s.phi_d_bins) * 3; ++q) {
          Gj(d, q) = G(j, Index(d) * s.phi_d_bins * 3 + q);
          Cj(d, q) = seen_d[std::size_t(d)] && seen_p[std::size_t(q / 3)] ? 1.0 : 0.0;
        }
      const int Lt = std::min<int>(s.curve_terms, int(std::min(Gj.rows(), Gj.cols())));
      if (Gj.maxCoeff() <= 0) {  // an empty term: zero curves
        term.theta_d.assign(std::size_t(Lt), VectorXd::Zero(s.theta_d_bins));
        term.phi_d.assign(std::size_t(Lt), MatrixXd::Zero(s.phi_d_bins, 3));
      } else {
        AclsOptions o3;
        o3.rank = Lt;
        o3.confidence = Cj;
        o3.init = AclsInit::Nndsvd;
        o3.stop.max_iterations = s.iterations;
        o3.stop.tolerance = 1e-9;
        const Factorization f3 = acls(Gj, o3);
        for (int l = 0; l < Lt; ++l) {
          VectorXd a = f3.W.col(l);
          detail::fill_unobserved(a, seen_d);
          term.theta_d.push_back(a);
          MatrixXd b = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
              VectorXd(f3.H.row(l).transpose()).data(), s.phi_d_bins, 3);
          for (int ch = 0; ch < 3; ++ch) {
            VectorXd col = b.col(ch);
            detail::fill_unobserved(col, seen_p);
            b.col(ch) = col;
          }
          term.phi_d.push_back(b);
        }
      }
      tree.basis[std::size_t(k)].push_back(std::move(term));
    }
    if (!rep.update(std::size_t(k + 1), concat("material ", k))) {
      tree.summary.method = "shade-tree";
      tree.summary.status = Status::Cancelled;
      tree.summary.message = "cancelled by the progress callback";
      return tree;
    }
  }
  // Errors of the whole tree against the data.
  const MatrixXd R = reconstruct_svbrdf(tree, wi, wo);
  tree.level_errors.push_back((R - V).norm() / V.norm());
  tree.summary.method = "shade-tree";
  tree.summary.status = f1.summary.status;  // level 1 stopped by its budget: NoConvergence
  tree.summary.iterations = f1.summary.iterations;
  tree.summary.total_seconds = clock.seconds();
  tree.summary.threads_requested = options.threads;
  tree.summary.threads_used = ThreadScope::current();
  tree.summary.message = concat("relative error: level 1 ", tree.level_errors[0], ", whole tree ", tree.level_errors[1],
                                "; level 1: ", f1.summary.message);
  tree.summary.options = {{"shape", s.to_json()}};
  return tree;
}

MatrixXd reconstruct_svbrdf(const ShadeTree& tree, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo) {
  const Index S = wi.cols(), K = Index(tree.basis.size());
  MatrixXd B(K, S * 3);  // every basis BRDF at every sample
#pragma omp parallel for schedule(static)
  for (Index j = 0; j < S; ++j)
    for (Index k = 0; k < K; ++k) {
      const Eigen::Vector3d rgb = tree.eval_basis(int(k), wi.col(j), wo.col(j));
      for (int c = 0; c < 3; ++c) B(k, j * 3 + c) = rgb[c];
    }
  return tree.weights * B;
}

void write_shade_tree(h5::File& f, const ShadeTree& t) {
  Tensor<double> w({std::size_t(t.height), std::size_t(t.width), std::size_t(t.weights.cols())}, {"y", "x", "material"});
  w.matrix(2) = t.weights;
  f.write("/weights", w);
  for (std::size_t k = 0; k < t.basis.size(); ++k)
    for (std::size_t j = 0; j < t.basis[k].size(); ++j) {
      const std::string g = "/basis/" + std::to_string(k) + "/" + std::to_string(j);
      const TreeTerm& term = t.basis[k][j];
      f.write_vector(g + "/theta_h", term.theta_h);
      for (std::size_t l = 0; l < term.theta_d.size(); ++l) {
        f.write_vector(g + "/theta_d/" + std::to_string(l), term.theta_d[l]);
        f.write_matrix(g + "/phi_d/" + std::to_string(l), term.phi_d[l]);
      }
    }
  write_summary(f, "/", t.summary);
  f.set_attribute("/", "kind", "shade-tree");
  f.set_attribute("/", "shape", t.shape.to_json());
  if (!t.level_errors.empty()) f.set_attribute("/", "level_errors", t.level_errors);  // none after edits
  f.set_attribute("/", "theta_h_mapping", "sqrt");
}

ShadeTree read_shade_tree(const h5::File& f) {
  if (f.string_attribute("/", "kind").value_or("") != "shade-tree")
    throw InputError(concat("file '", f.path(), "' is not a shade tree (no kind = shade-tree attribute)"));
  ShadeTree t;
  t.summary = read_summary(f, "/");
  t.shape = TreeShape::from_json(f.string_attribute("/", "shape").value_or("{}"), f.path() + " (shape)");
  const Tensor<double> w = f.read<double>("/weights");
  if (w.order() != 3 || int(w.dim(2)) != t.shape.materials)
    throw InputError(concat(f.where("/weights"), ": shape ", w.shape_string(), ", expected y x x x ", t.shape.materials));
  t.height = int(w.dim(0));
  t.width = int(w.dim(1));
  t.weights = w.matrix(2);
  t.basis.resize(std::size_t(t.shape.materials));
  for (int k = 0; k < t.shape.materials; ++k)
    for (int j = 0; j < t.shape.terms; ++j) {
      const std::string g = "/basis/" + std::to_string(k) + "/" + std::to_string(j);
      TreeTerm term;
      term.theta_h = f.read_vector(g + "/theta_h");
      if (term.theta_h.size() != t.shape.theta_h_bins)
        throw InputError(concat(f.where(g + "/theta_h"), ": ", term.theta_h.size(), " bins, the shape says ",
                                t.shape.theta_h_bins));
      for (int l = 0; f.exists(g + "/theta_d/" + std::to_string(l)); ++l) {
        term.theta_d.push_back(f.read_vector(g + "/theta_d/" + std::to_string(l)));
        term.phi_d.push_back(f.read_matrix(g + "/phi_d/" + std::to_string(l)));
        if (term.theta_d.back().size() != t.shape.theta_d_bins || term.phi_d.back().rows() != t.shape.phi_d_bins ||
            term.phi_d.back().cols() != 3)
          throw InputError(concat("file '", f.path(), "': curves of ", g, " do not match the shape's bins"));
      }
      t.basis[std::size_t(k)].push_back(std::move(term));
    }
  if (auto e = f.numbers_attribute("/", "level_errors")) t.level_errors = *e;
  return t;
}

}  // namespace aptk
