// Edits of an inverse shade tree, as values: what `aptk tree edit` parses from its flags and
// `aptk view` receives from its page, applied by one function so that both make the same tree.
#pragma once

#include <string>
#include <vector>

#include "aptk/algorithms/shade_tree.h"
#include "aptk/core/image.h"
#include "aptk/core/provenance.h"

namespace aptk {

struct ShadeTreeEdit {
  enum class Kind {
    Curve,    ///< replace f_KJ(theta_h) (curve_term < 0) or a_KJL(theta_d) (curve_term = L) by `values`
    Shinier,  ///< warp material K's highlight by `factor` (ShadeTree::warp_highlight)
    Weights,  ///< replace material K's weight map by `values` (one per texel, >= 0)
    Swap,     ///< exchange the weight maps of materials K and `other`
  };
  Kind kind = Kind::Curve;
  int material = 0;
  int term = 0;          ///< Curve: J
  int curve_term = -1;   ///< Curve: L of a theta_d curve; -1 for the theta_h curve
  int other = 0;         ///< Swap: the second material
  double factor = 1.0;   ///< Shinier
  Eigen::VectorXd values;

  /// "curve 1/0/h", "material 2 shinier x1.5", "weights 0", "swapped weights 0,1".
  std::string describe() const;
};

/// Applies one edit; InputError naming the edit when it does not fit the tree.
void apply_edit(ShadeTree& tree, const ShadeTreeEdit& edit);
/// The tree after `edits`, in order. Its level errors are cleared: they measured the unedited
/// tree against its data.
ShadeTree apply_edits(ShadeTree tree, const std::vector<ShadeTreeEdit>& edits);

/// An edited tree's file, written atomically: the tree, `edited_from` and provenance.
void save_edited_shade_tree(const std::string& path, const ShadeTree& tree, const std::string& edited_from,
                            const Provenance& provenance);

/// Lit spheres of every basis material, captioned (linear radiance: write with sRGB).
Image shade_tree_spheres(const ShadeTree& tree, int size, double exposure);
/// The highlight fall-off of every material: its theta_h curves weighted by the size of the
/// 2D factor they scale, against theta_h in degrees (a display-ready plot).
Image shade_tree_curve_plot(const ShadeTree& tree);
/// Weight map of material k on the texel grid, gray (display-ready).
Image shade_tree_weight_map(const ShadeTree& tree, int k);

}  // namespace aptk
