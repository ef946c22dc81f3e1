// A shade tree in aptk view: its curves, lit spheres, relit sample and weight maps after the
// page's edits, and the edited tree saved atomically. The edits are ShadeTreeEdit values
// applied by apply_edits, as aptk tree edit applies its flags.
#include <cmath>
#include <filesystem>
#include <numbers>

#include "aptk/algorithms/shade_tree_edit.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/core/pictures.h"
#include "aptk/core/provenance.h"
#include "contents.h"

namespace aptk::view {

using detail::concat;
using nlohmann::json;

namespace {

Eigen::VectorXd json_values(const json& j, const char* what) {
  if (!j.is_array()) throw InputError(concat("edit: '", what, "' must be an array of numbers"));
  Eigen::VectorXd v(Eigen::Index(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>()))
      throw InputError(concat("edit: ", what, "[", i, "] is not a finite number"));
    v(Eigen::Index(i)) = j[i].get<double>();
  }
  return v;
}

int json_int(const json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number_integer()) throw InputError(concat("edit: '", key, "' must be an integer"));
  return j[key].get<int>();
}

ShadeTreeEdit edit_from_json(const json& j) {
  if (!j.is_object() || !j.contains("kind") || !j["kind"].is_string())
    throw InputError("edit: expected an object with a 'kind' (curve, shinier, weights or swap)");
  const std::string kind = j["kind"];
  ShadeTreeEdit e;
  e.material = json_int(j, "material");
  if (kind == "curve") {
    e.kind = ShadeTreeEdit::Kind::Curve;
    e.term = json_int(j, "term");
    if (j.contains("curve") && j["curve"] == "h")
      e.curve_term = -1;
    else
      e.curve_term = json_int(j, "curve");
    e.values = json_values(j.value("values", json()), "values");
  } else if (kind == "shinier") {
    e.kind = ShadeTreeEdit::Kind::Shinier;
    if (!j.contains("factor") || !j["factor"].is_number()) throw InputError("edit: shinier needs a number 'factor'");
    e.factor = j["factor"].get<double>();
  } else if (kind == "weights") {
    e.kind = ShadeTreeEdit::Kind::Weights;
    e.values = json_values(j.value("values", json()), "values");
  } else if (kind == "swap") {
    e.kind = ShadeTreeEdit::Kind::Swap;
    e.other = json_int(j, "other");
  } else {
    throw InputError(concat("edit: kind '", kind, "' is unknown; expected curve, shinier, weights or swap"));
  }
  return e;
}

json edit_to_json(const ShadeTreeEdit& e) {
  const std::vector<double> values(e.values.data(), e.values.data() + e.values.size());
  switch (e.kind) {
    case ShadeTreeEdit::Kind::Curve:
      return {{"kind", "curve"}, {"material", e.material}, {"term", e.term},
              {"curve", e.curve_term < 0 ? json("h") : json(e.curve_term)}, {"values", values}};
    case ShadeTreeEdit::Kind::Shinier: return {{"kind", "shinier"}, {"material", e.material}, {"factor", e.factor}};
    case ShadeTreeEdit::Kind::Weights: return {{"kind", "weights"}, {"material", e.material}, {"values", values}};
    case ShadeTreeEdit::Kind::Swap: return {{"kind", "swap"}, {"material", e.material}, {"other", e.other}};
  }
  return {};
}

Eigen::Vector3d direction(double theta_deg, double phi_deg) {
  const double t = theta_deg * std::numbers::pi / 180, p = phi_deg * std::numbers::pi / 180;
  return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}

class ShadeTreeContent final : public Content {
 public:
  ShadeTreeContent(std::string path, ShadeTree tree) : path_(std::move(path)), original_(std::move(tree)), tree_(original_) {}

  std::string kind() const override { return "shade_tree"; }

  json info() const override {
    const TreeShape& s = original_.shape;
    const std::filesystem::path p(path_);
    return {{"materials", s.materials}, {"terms", s.terms}, {"curve_terms", s.curve_terms},
            {"theta_h_bins", s.theta_h_bins}, {"theta_d_bins", s.theta_d_bins},
            {"width", original_.width}, {"height", original_.height},
            {"save_as", (p.parent_path() / (p.stem().string() + "-edited.h5")).string()}};
  }

  Response handle(const Request& r) override {
    if (r.method == "GET" && r.path == "tree/curves") return curves();
    if (r.method == "GET" && r.path == "tree/edits") return Response::json(edits_json());
    if (r.method == "POST" && r.path == "tree/edits") return set_edits(r.body);
    if (r.method == "GET" && r.path == "tree/spheres.png") {
      const int size = r.integer("size", 160);
      if (size < 16 || size > 1024) throw InputError(concat("spheres: size ", size, ", expected 16..1024 pixels"));
      return Response::png(encode_picture_png(shade_tree_spheres(tree_, size, r.number("exposure", 1.0))));
    }
    if (r.method == "GET" && r.path == "tree/sample.png") {
      Image img = tree_.render(direction(r.number("theta", 30), r.number("phi", 0)), Eigen::Vector3d(0, 0, 1));
      const double e = r.number("exposure", 1.0);
      for (float& v : img.pixels) v = float(v * e);
      return Response::png(encode_picture_png(img));
    }
    if (r.method == "GET" && r.path == "tree/weights.png")
      return Response::png(encode_png(shade_tree_weight_map(tree_, r.integer("material", 0))));
    if (r.method == "GET" && r.path == "tree/weights") {
      const int k = r.integer("material", 0);
      if (k < 0 || k >= tree_.weights.cols()) throw InputError(concat("weights: material ", k, " out of range"));
      Response out;
      out.content_type = "application/octet-stream";
      out.body.resize(std::size_t(tree_.weights.rows()) * sizeof(float));
      for (Eigen::Index i = 0; i < tree_.weights.rows(); ++i) {
        const float x = float(tree_.weights(i, k));
        std::memcpy(out.body.data() + std::size_t(i) * sizeof(float), &x, sizeof(float));
      }
      return out;
    }
    if (r.method == "POST" && r.path == "tree/save") return save(r.body);
    return not_found(r);
  }

 private:
  Response curves() const {
    const TreeShape& s = tree_.shape;
    json th = json::array(), td = json::array(), materials = json::array();
    for (int i = 0; i < s.theta_h_bins; ++i) {
      const double u = (i + 0.5) / s.theta_h_bins;
      th.push_back(u * u * 90.0);  // the square-root axis
    }
    for (int i = 0; i < s.theta_d_bins; ++i) td.push_back((i + 0.5) / s.theta_d_bins * 90.0);
    for (const auto& terms : tree_.basis) {
      json m = json::array();
      for (const TreeTerm& t : terms) {
        json d = json::array();
        for (const Eigen::VectorXd& a : t.theta_d) d.push_back(std::vector<double>(a.data(), a.data() + a.size()));
        m.push_back({{"theta_h", std::vector<double>(t.theta_h.data(), t.theta_h.data() + t.theta_h.size())}, {"theta_d", d}});
      }
      materials.push_back(m);
    }
    return Response::json({{"theta_h_degrees", th}, {"theta_d_degrees", td}, {"materials", materials}});
  }

  json edits_json() const {
    json j = json::array();
    for (const ShadeTreeEdit& e : edits_) j.push_back(edit_to_json(e));
    return j;
  }

  json described() const {
    json j = json::array();
    for (const ShadeTreeEdit& e : edits_) j.push_back(e.describe());
    return j;
  }

  /// The page's whole list of edits, applied to the original tree: all or none.
  Response set_edits(const std::string& body) {
    const json j = json::parse(body, nullptr, false);
    if (j.is_discarded() || !j.is_array()) throw InputError("edits: expected a JSON array of edits");
    std::vector<ShadeTreeEdit> edits;
    for (const json& e : j) edits.push_back(edit_from_json(e));
    tree_ = apply_edits(original_, edits);
    edits_ = std::move(edits);
    return Response::json({{"edits", described()}});
  }

  Response save(const std::string& body) {
    const json j = json::parse(body, nullptr, false);
    if (j.is_discarded() || !j.contains("path") || !j["path"].is_string() || j["path"].get<std::string>().empty())
      throw InputError("save: expected {\"path\": \"FILE.h5\"}");
    const std::string out = j["path"];
    if (out.find('\0') != std::string::npos) throw InputError("save: the path holds a NUL character");
    if (std::filesystem::path(out).extension() != ".h5") throw InputError(concat("save '", out, "': expected a .h5 file"));
    std::error_code ec;
    if (std::filesystem::exists(out) && std::filesystem::equivalent(out, path_, ec))
      throw InputError(concat("save '", out, "': is the tree being edited; choose another file"));
    const std::filesystem::path parent = std::filesystem::absolute(out).parent_path();
    if (!std::filesystem::is_directory(parent)) throw InputError(concat("save '", out, "': the folder does not exist"));
    std::string command = "aptk view " + path_;
    for (const ShadeTreeEdit& e : edits_) command += " [" + e.describe() + "]";
    save_edited_shade_tree(out, tree_, path_, make_provenance(command, {path_}));
    return Response::json({{"output", out}, {"edits", described()}});
  }

  std::string path_;
  ShadeTree original_, tree_;
  std::vector<ShadeTreeEdit> edits_;
};

}  // namespace

std::unique_ptr<Content> shade_tree_content(const h5::File& file) {
  return std::make_unique<ShadeTreeContent>(file.path(), read_shade_tree(file));
}

}  // namespace aptk::view
