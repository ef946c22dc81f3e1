#include "aptk/core/neural_brdf.h"

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Json = nlohmann::ordered_json;

namespace {
void require_shape(const std::string& name, const char* what, Eigen::Index rows, Eigen::Index cols,
                   Eigen::Index want_rows, Eigen::Index want_cols) {
  if (rows != want_rows || cols != want_cols)
    throw InputError(concat("neural BRDF '", name, "': ", what, " is ", rows, " x ", cols, ", expected ", want_rows,
                            " x ", want_cols));
}

Eigen::VectorXd relu(Eigen::VectorXd v) { return v.cwiseMax(0.0); }

Eigen::MatrixXd matrix_of(const Json& j, const std::string& where) {
  if (!j.is_array() || j.empty() || !j.front().is_array())
    throw InputError(concat(where, ": expected a matrix (an array of rows)"));
  const Eigen::Index rows = Eigen::Index(j.size()), cols = Eigen::Index(j.front().size());
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Json& row = j[std::size_t(r)];
    if (!row.is_array() || Eigen::Index(row.size()) != cols)
      throw InputError(concat(where, ": row ", r, " has ", row.is_array() ? row.size() : 0, " entries, expected ", cols));
    for (Eigen::Index c = 0; c < cols; ++c) {
      const Json& v = row[std::size_t(c)];
      if (!v.is_number()) throw InputError(concat(where, ": entry (", r, ", ", c, ") is not a number"));
      m(r, c) = v.get<double>();
    }
  }
  return m;
}

Eigen::VectorXd vector_of(const Json& j, const std::string& where) {
  if (!j.is_array() || j.empty()) throw InputError(concat(where, ": expected an array of numbers"));
  Eigen::VectorXd v(Eigen::Index(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) {
    if (!j[i].is_number()) throw InputError(concat(where, ": entry ", i, " is not a number"));
    v(Eigen::Index(i)) = j[i].get<double>();
  }
  return v;
}

const Json& member(const Json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw InputError(concat(where, ": has no '", key, "'"));
  return j.at(key);
}
}  // namespace

NeuralBrdf::NeuralBrdf(std::string name, Eigen::MatrixXd W1, Eigen::VectorXd b1, Eigen::MatrixXd W2,
                       Eigen::VectorXd b2, Eigen::MatrixXd W3, Eigen::VectorXd b3)
    : name_(std::move(name)) {
  const Eigen::Index h1 = W1.cols(), h2 = W2.cols();
  require_shape(name_, "W1", W1.rows(), W1.cols(), 6, h1);
  require_shape(name_, "b1", b1.size(), 1, h1, 1);
  require_shape(name_, "W2", W2.rows(), W2.cols(), h1, h2);
  require_shape(name_, "b2", b2.size(), 1, h2, 1);
  require_shape(name_, "W3", W3.rows(), W3.cols(), h2, 3);
  require_shape(name_, "b3", b3.size(), 1, 3, 1);
  if (h1 < 1 || h2 < 1) throw InputError(concat("neural BRDF '", name_, "': a hidden layer has no units"));
  W1t_ = W1.transpose();
  W2t_ = W2.transpose();
  W3t_ = W3.transpose();
  b1_ = std::move(b1);
  b2_ = std::move(b2);
  b3_ = std::move(b3);
}

Eigen::Vector3d NeuralBrdf::forward(const Eigen::Matrix<double, 6, 1>& x) const {
  const Eigen::VectorXd a1 = relu(W1t_ * x + b1_);
  const Eigen::VectorXd a2 = relu(W2t_ * a1 + b2_);
  const Eigen::Vector3d z = W3t_ * a2 + b3_;
  return z.array().exp() - 1.0;
}

Eigen::Vector3d NeuralBrdf::network(const HalfDiff& hd) const {
  Eigen::Matrix<double, 6, 1> x;
  x << std::sin(hd.theta_h), 0.0, std::cos(hd.theta_h), std::sin(hd.theta_d) * std::cos(hd.phi_d),
      std::sin(hd.theta_d) * std::sin(hd.phi_d), std::cos(hd.theta_d);
  return forward(x);
}

Eigen::Vector3d NeuralBrdf::eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const {
  if (!(wi.z() > 0) || !(wo.z() > 0)) return Eigen::Vector3d::Zero();
  if (!((wi + wo).norm() > 1e-12)) return Eigen::Vector3d::Zero();
  return network(to_half_diff(wi, wo)).cwiseMax(0.0);
}

std::vector<NamedNeuralBrdf> read_neural_brdfs(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw IoError(concat("cannot open neural BRDF file '", path, "'"));
  Json j;
  try {
    j = Json::parse(in);
  } catch (const Json::parse_error& e) {
    throw InputError(concat("neural BRDF file '", path, "': not JSON (", e.what(), ")"));
  }
  const Json& sets = member(j, "sets", concat("neural BRDF file '", path, "'"));
  if (!sets.is_object() || sets.empty())
    throw InputError(concat("neural BRDF file '", path, "': 'sets' is not an object of sets of materials"));
  std::vector<NamedNeuralBrdf> out;
  for (const auto& [set, materials] : sets.items()) {
    if (!materials.is_object())
      throw InputError(concat("neural BRDF file '", path, "': set '", set, "' is not an object of materials"));
    for (const auto& [material, w] : materials.items()) {
      const std::string where = concat(path, ": ", set, "/", material);
      auto net = std::make_shared<NeuralBrdf>(
          material, matrix_of(member(w, "W1", where), where + "/W1"), vector_of(member(w, "b1", where), where + "/b1"),
          matrix_of(member(w, "W2", where), where + "/W2"), vector_of(member(w, "b2", where), where + "/b2"),
          matrix_of(member(w, "W3", where), where + "/W3"), vector_of(member(w, "b3", where), where + "/b3"));
      out.push_back({set, material, std::move(net)});
    }
  }
  if (out.empty()) throw InputError(concat("neural BRDF file '", path, "': holds no materials"));
  return out;
}

std::shared_ptr<const NeuralBrdf> read_neural_brdf(const std::string& path, const std::string& name) {
  const std::vector<NamedNeuralBrdf> all = read_neural_brdfs(path);
  std::vector<const NamedNeuralBrdf*> hits;
  for (const auto& m : all)
    if (name == m.material || name == m.set + "/" + m.material) hits.push_back(&m);
  if (hits.size() == 1) return hits.front()->brdf;
  std::string list;
  for (std::size_t i = 0; i < all.size() && i < 8; ++i) list += (i ? ", " : "") + all[i].set + "/" + all[i].material;
  if (all.size() > 8) list += concat(", ... (", all.size(), " in all)");
  if (hits.empty()) throw InputError(concat("neural BRDF file '", path, "': no material '", name, "'; it holds ", list));
  throw InputError(concat("neural BRDF file '", path, "': '", name, "' is in ", hits.size(),
                          " sets; name it as SET/MATERIAL (", hits[0]->set, "/", name, ")"));
}

}  // namespace aptk
