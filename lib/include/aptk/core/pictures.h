// Pictures of results: light images, weight maps and label maps, scaled for display.
// What the CLI writes beside its results and what `aptk view` sends to the page, so both
// show the same picture of the same values.
#pragma once

#include <string>
#include <vector>

#include "aptk/core/eigen.h"
#include "aptk/core/image.h"

namespace aptk {

/// The q-quantile (q in [0, 1]) of the positive finite values of v; 0 when it has none. Pictures
/// scale to it rather than to the maximum, so that a few bright pixels do not darken the rest.
double positive_quantile(const Eigen::VectorXd& v, double q);
/// The scale that maps a light image's 99.5th percentile of positive values to 1 (1 when it
/// has none): primal and dual pictures are normalized alike, a few hot pixels clipping.
double display_scale(const Eigen::VectorXd& v);
/// A light image (one value per pixel, rows first) as a gray RGB picture, scaled by `exposure`.
/// Negative values (an approximate transport's error) stay: linear PFM/EXR keep them, PNG clips.
Image gray_image(const Eigen::VectorXd& v, int width, int height, double exposure);
/// A light image of `channels` planes (1: gray, 3: R, G and B planes one after the other, as
/// colour transports give them) as an RGB picture, scaled by `exposure`; negative values stay.
Image light_image(const Eigen::VectorXd& planes, int width, int height, int channels, double exposure);
/// Pictures of small images, enlarged by whole pixels to at least 256 wide.
Image enlarged(const Image& img);

/// One picture per column of W reshaped to the grid, captioned and tiled.
/// signed_maps: green/red for signed factors (PCA), else grayscale scaled to each map's max.
/// columns = 0: up to 4 per row. captions, when given, replace prefix + index.
Image weight_map_montage(const Eigen::MatrixXd& W, int height, int width, bool signed_maps,
                         const std::string& caption_prefix = "k=", int columns = 0,
                         const std::vector<std::string>& captions = {});
/// Labels as a colour map (viridis over the label range).
Image label_map(const std::vector<int>& labels, int clusters, int height, int width);

/// A rendered picture (linear radiance) as sRGB PNG bytes.
std::string encode_picture_png(const Image& img);

}  // namespace aptk
