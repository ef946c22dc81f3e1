#include "aptk/algorithms/shade_tree_edit.h"

#include <algorithm>

#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/plot.h"
#include "aptk/core/render.h"

namespace aptk {

using detail::concat;

std::string ShadeTreeEdit::describe() const {
  switch (kind) {
    case Kind::Curve:
      return curve_term < 0 ? concat("curve ", material, "/", term, "/h") : concat("curve ", material, "/", term, "/", curve_term);
    case Kind::Shinier: return concat("material ", material, " shinier x", factor);
    case Kind::Weights: return concat("weights ", material);
    case Kind::Swap: return concat("swapped weights ", material, ",", other);
  }
  return "edit";
}

void apply_edit(ShadeTree& tree, const ShadeTreeEdit& e) {
  try {
    switch (e.kind) {
      case ShadeTreeEdit::Kind::Curve:
        if (e.curve_term < 0)
          tree.set_curve(e.material, e.term, 0, "theta_h", e.values);
        else
          tree.set_curve(e.material, e.term, e.curve_term, "theta_d", e.values);
        break;
      case ShadeTreeEdit::Kind::Shinier: tree.warp_highlight(e.material, e.factor); break;
      case ShadeTreeEdit::Kind::Weights: tree.set_weights(e.material, e.values); break;
      case ShadeTreeEdit::Kind::Swap: tree.swap_weights(e.material, e.other); break;
    }
  } catch (const InputError& err) {
    throw InputError(concat("edit '", e.describe(), "': ", err.what()));
  }
}

ShadeTree apply_edits(ShadeTree tree, const std::vector<ShadeTreeEdit>& edits) {
  for (const ShadeTreeEdit& e : edits) apply_edit(tree, e);
  tree.level_errors.clear();
  return tree;
}

void save_edited_shade_tree(const std::string& path, const ShadeTree& tree, const std::string& edited_from,
                            const Provenance& provenance) {
  h5::write_atomically(path, [&](h5::File& f) {
    write_shade_tree(f, tree);
    f.set_attribute("/", "edited_from", edited_from);
    write_provenance(f, "/", provenance);
  });
}

Image shade_tree_spheres(const ShadeTree& t, int size, double exposure) {
  std::vector<Image> tiles;
  for (int k = 0; k < int(t.basis.size()); ++k) {
    SphereOptions so;
    so.size = size;
    so.exposure = exposure;
    tiles.push_back(with_caption(render_sphere(*t.basis_brdf(k), so), concat("material ", k)));
  }
  return montage(tiles, int(tiles.size()));
}

Image shade_tree_curve_plot(const ShadeTree& t) {
  std::vector<PlotSeries> series;
  const int nh = t.shape.theta_h_bins;
  for (int k = 0; k < int(t.basis.size()); ++k) {
    PlotSeries s;
    s.label = concat("material ", k);
    for (int i = 0; i < nh; ++i) {
      const double u = (i + 0.5) / nh;
      s.x.push_back(u * u * 90.0);  // the square-root axis
      double v = 0;
      for (const TreeTerm& term : t.basis[std::size_t(k)]) {
        double g = 0;
        for (std::size_t l = 0; l < term.theta_d.size(); ++l) g += term.theta_d[l].mean() * term.phi_d[l].mean();
        v += term.theta_h(i) * g;
      }
      s.y.push_back(v);
    }
    series.push_back(std::move(s));
  }
  PlotOptions po;
  po.title = "highlight fall-off of each material: its theta-h curves, weighted";
  po.x_label = "half-vector angle theta-h (degrees)";
  po.y_label = "reflectance (1/sr)";
  po.log_y = true;
  return plot(series, po);
}

Image shade_tree_weight_map(const ShadeTree& t, int k) {
  if (k < 0 || k >= t.weights.cols()) throw InputError(concat("material ", k, ": the tree has materials 0..", t.weights.cols() - 1));
  Image img(t.width, t.height, 1);
  for (Eigen::Index i = 0; i < t.weights.rows(); ++i) img.pixels[std::size_t(i)] = float(std::clamp(t.weights(i, k), 0.0, 1.0));
  return img;
}

}  // namespace aptk
