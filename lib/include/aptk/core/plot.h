// Small raster plots and text labels for the pictures aptk writes
// (convergence curves, singular-value spectra, images-versus-resolution).
#pragma once

#include <string>
#include <vector>

#include "aptk/core/image.h"

namespace aptk {

struct Color {
  float r = 0, g = 0, b = 0;
};

struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
  bool line = true;
  bool markers = false;
  bool dashed = false;
  /// Negative components: pick the next colour of the palette.
  Color color{-1, -1, -1};
};

struct PlotOptions {
  int width = 720;
  int height = 440;
  std::string title;
  std::string x_label;
  std::string y_label;
  bool log_x = false;
  bool log_y = false;
};

/// The i-th colour of the palette plot() cycles through (series without a colour).
Color palette_color(std::size_t i);

/// Line/marker plot on white with axes, ticks, labels and a legend. Points
/// that cannot be shown (non-finite, or <= 0 on a log axis) are skipped.
Image plot(const std::vector<PlotSeries>& series, const PlotOptions& options);

/// Draws text with the built-in 7 x 13 bitmap font; (x, y) is the top-left
/// corner. `scale` enlarges each font pixel.
void draw_text(Image& image, int x, int y, const std::string& text, Color color, int scale = 1);
/// Width in pixels of text drawn at `scale`.
int text_width(const std::string& text, int scale = 1);
constexpr int kTextHeight = 13;

/// Adds a caption strip above an image (the image is converted to RGB).
Image with_caption(const Image& image, const std::string& caption, int scale = 1);

}  // namespace aptk
