#include "aptk/core/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace aptk {
namespace {
#include "font_data.inc"

constexpr Color kPalette[] = {{0.122f, 0.467f, 0.706f}, {1.000f, 0.498f, 0.055f}, {0.173f, 0.627f, 0.173f},
                              {0.839f, 0.153f, 0.157f}, {0.580f, 0.404f, 0.741f}, {0.549f, 0.337f, 0.294f},
                              {0.890f, 0.467f, 0.761f}, {0.498f, 0.498f, 0.498f}, {0.737f, 0.741f, 0.133f},
                              {0.090f, 0.745f, 0.812f}};

void blend(Image& img, int x, int y, Color c, float a) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height || a <= 0) return;
  a = std::min(a, 1.0f);
  float* p = &img.pixels[(std::size_t(y) * img.width + x) * img.channels];
  p[0] += a * (c.r - p[0]);
  p[1] += a * (c.g - p[1]);
  p[2] += a * (c.b - p[2]);
}

void fill_rect(Image& img, int x0, int y0, int x1, int y1, Color c) {
  for (int y = std::max(0, y0); y < std::min(img.height, y1); ++y)
    for (int x = std::max(0, x0); x < std::min(img.width, x1); ++x) blend(img, x, y, c, 1.0f);
}

/// Anti-aliased segment of the given width: coverage from the distance to the segment.
void draw_segment(Image& img, double x0, double y0, double x1, double y1, Color c, double width) {
  const double r = width / 2;
  const int xa = int(std::floor(std::min(x0, x1) - r - 1)), xb = int(std::ceil(std::max(x0, x1) + r + 1));
  const int ya = int(std::floor(std::min(y0, y1) - r - 1)), yb = int(std::ceil(std::max(y0, y1) + r + 1));
  const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
  for (int y = std::max(ya, 0); y <= std::min(yb, img.height - 1); ++y)
    for (int x = std::max(xa, 0); x <= std::min(xb, img.width - 1); ++x) {
      double t = len2 > 0 ? ((x - x0) * dx + (y - y0) * dy) / len2 : 0;
      t = std::clamp(t, 0.0, 1.0);
      const double ex = x - (x0 + t * dx), ey = y - (y0 + t * dy);
      const double d = std::sqrt(ex * ex + ey * ey);
      blend(img, x, y, c, float(std::clamp(r + 0.5 - d, 0.0, 1.0)));
    }
}

void draw_glyph(Image& img, int x, int y, char ch, Color c, int scale, bool vertical) {
  if (ch < 32 || ch > 126) ch = '?';
  const unsigned char* rows = kGlyphRows[ch - 32];
  for (int gy = 0; gy < kGlyphHeight; ++gy)
    for (int gx = 0; gx < kGlyphWidth; ++gx) {
      if (!((rows[gy] >> (kGlyphWidth - 1 - gx)) & 1)) continue;
      for (int sy = 0; sy < scale; ++sy)
        for (int sx = 0; sx < scale; ++sx) {
          const int px = gx * scale + sx, py = gy * scale + sy;
          if (vertical)  // rotated 90 degrees counter-clockwise: reads bottom to top
            blend(img, x + py, y - px, c, 1.0f);
          else
            blend(img, x + px, y + py, c, 1.0f);
        }
    }
}

std::string format_tick(double v, bool log_axis) {
  char buf[32];
  if (v == 0) return "0";
  const double a = std::fabs(v);
  if (log_axis || a >= 1e5 || a < 1e-3) {
    const int e = int(std::lround(std::log10(a)));
    if (std::fabs(a - std::pow(10.0, e)) < 1e-9 * a) {
      std::snprintf(buf, sizeof buf, "%s1e%d", v < 0 ? "-" : "", e);
      return buf;
    }
    std::snprintf(buf, sizeof buf, "%.2g", v);
    return buf;
  }
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

struct Axis {
  double lo = 0, hi = 1;
  bool log = false;
  double map(double v) const {  // to [0, 1]
    if (log) return (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo));
    return (v - lo) / (hi - lo);
  }
  std::vector<double> ticks() const {
    std::vector<double> t;
    if (log) {
      const int e0 = int(std::floor(std::log10(lo) + 1e-9)), e1 = int(std::ceil(std::log10(hi) - 1e-9));
      const bool few = e1 - e0 <= 2;
      for (int e = e0; e <= e1; ++e)
        for (double m : few ? std::vector<double>{1, 2, 5} : std::vector<double>{1}) {
          const double v = m * std::pow(10.0, e);
          if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) t.push_back(v);
        }
      if (e1 - e0 > 10) {  // thin out: every other decade
        std::vector<double> thin;
        for (std::size_t i = 0; i < t.size(); i += 2) thin.push_back(t[i]);
        t = thin;
      }
      return t;
    }
    const double raw = (hi - lo) / 5;
    const double mag = std::pow(10.0, std::floor(std::log10(raw)));
    const double norm = raw / mag;
    const double step = (norm < 1.5 ? 1 : norm < 3.5 ? 2 : norm < 7.5 ? 5 : 10) * mag;
    for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step)
      t.push_back(std::fabs(v) < 1e-12 * step ? 0.0 : v);
    return t;
  }
};

Axis make_axis(const std::vector<PlotSeries>& series, bool x, bool log) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& s : series)
    for (double v : x ? s.x : s.y) {
      if (!std::isfinite(v) || (log && v <= 0)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  Axis a;
  a.log = log;
  if (!(lo <= hi)) {
    lo = log ? 1 : 0;
    hi = log ? 10 : 1;
  }
  if (log) {
    if (hi <= lo) {
      lo /= 2;
      hi *= 2;
    }
    a.lo = std::pow(10.0, std::floor(std::log10(lo) + 1e-9));
    a.hi = std::pow(10.0, std::ceil(std::log10(hi) - 1e-9));
    if (a.hi <= a.lo) a.hi = a.lo * 10;
  } else {
    if (hi <= lo) {
      lo -= 0.5;
      hi += 0.5;
    }
    const double pad = 0.04 * (hi - lo);
    a.lo = lo - pad;
    a.hi = hi + pad;
    if (lo >= 0 && a.lo < 0 && lo < 0.2 * (hi - lo)) a.lo = 0;
  }
  return a;
}
}  // namespace

int text_width(const std::string& text, int scale) { return int(text.size()) * kGlyphWidth * scale; }

void draw_text(Image& image, int x, int y, const std::string& text, Color color, int scale) {
  for (std::size_t i = 0; i < text.size(); ++i)
    draw_glyph(image, x + int(i) * kGlyphWidth * scale, y, text[i], color, scale, false);
}

Image with_caption(const Image& image, const std::string& caption, int scale) {
  const Image rgb = to_rgb(image);
  const int strip = kTextHeight * scale + 6;
  const int width = std::max(rgb.width, text_width(caption, scale) + 6);
  Image out(width, rgb.height + strip, 3, 1.0f);
  for (int y = 0; y < rgb.height; ++y)
    for (int x = 0; x < rgb.width; ++x)
      for (int k = 0; k < 3; ++k) out.at(x, y + strip, k) = rgb.at(x, y, k);
  draw_text(out, 3, 3, caption, Color{0, 0, 0}, scale);
  return out;
}

Color palette_color(std::size_t i) { return kPalette[i % std::size(kPalette)]; }

Image plot(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  Image img(options.width, options.height, 3, 1.0f);
  const Color black{0, 0, 0}, grid{0.88f, 0.88f, 0.88f};
  const int left = 78, right = 18, top = options.title.empty() ? 16 : 34, bottom = 52;
  const int pw = options.width - left - right, ph = options.height - top - bottom;
  const Axis ax = make_axis(series, true, options.log_x), ay = make_axis(series, false, options.log_y);
  auto px = [&](double v) { return left + ax.map(v) * pw; };
  auto py = [&](double v) { return top + (1 - ay.map(v)) * ph; };

  for (double t : ax.ticks()) {
    const int x = int(std::lround(px(t)));
    fill_rect(img, x, top, x + 1, top + ph, grid);
    fill_rect(img, x, top + ph, x + 1, top + ph + 5, black);
    const std::string s = format_tick(t, ax.log);
    draw_text(img, x - text_width(s) / 2, top + ph + 8, s, black);
  }
  for (double t : ay.ticks()) {
    const int y = int(std::lround(py(t)));
    fill_rect(img, left, y, left + pw, y + 1, grid);
    fill_rect(img, left - 5, y, left, y + 1, black);
    const std::string s = format_tick(t, ay.log);
    draw_text(img, left - 8 - text_width(s), y - kTextHeight / 2, s, black);
  }
  fill_rect(img, left, top, left + pw, top + 1, black);
  fill_rect(img, left, top + ph, left + pw + 1, top + ph + 1, black);
  fill_rect(img, left, top, left + 1, top + ph, black);
  fill_rect(img, left + pw, top, left + pw + 1, top + ph, black);
  if (!options.title.empty())
    draw_text(img, left + (pw - text_width(options.title)) / 2, 10, options.title, black);
  if (!options.x_label.empty())
    draw_text(img, left + (pw - text_width(options.x_label)) / 2, options.height - 20, options.x_label, black);
  if (!options.y_label.empty()) {
    const int len = text_width(options.y_label);
    for (std::size_t i = 0; i < options.y_label.size(); ++i)
      draw_glyph(img, 6, top + (ph + len) / 2 - int(i) * kGlyphWidth, options.y_label[i], black, 1, true);
  }

  // Clip drawing to the plot area by drawing into a copy and pasting back.
  Image area = img;
  const Image background = img;  // what the legend may cover without hiding data
  std::size_t palette = 0;
  std::vector<std::pair<std::string, Color>> legend;
  for (const auto& s : series) {
    Color c = s.color;
    if (c.r < 0) c = palette_color(palette++);
    if (!s.label.empty()) legend.push_back({s.label, c});
    auto ok = [&](std::size_t i) {
      return i < s.x.size() && i < s.y.size() && std::isfinite(s.x[i]) && std::isfinite(s.y[i]) &&
             (!ax.log || s.x[i] > 0) && (!ay.log || s.y[i] > 0);
    };
    const std::size_t n = std::min(s.x.size(), s.y.size());
    if (s.line) {
      double run = 0;
      for (std::size_t i = 1; i < n; ++i) {
        if (!ok(i - 1) || !ok(i)) continue;
        const double x0 = px(s.x[i - 1]), y0 = py(s.y[i - 1]), x1 = px(s.x[i]), y1 = py(s.y[i]);
        if (s.dashed) {
          const double len = std::hypot(x1 - x0, y1 - y0);
          for (double t = 0; t < len; t += 2) {
            const double u = std::min(t + 2, len);
            if (std::fmod(run + t, 12.0) < 7)
              draw_segment(area, x0 + (x1 - x0) * t / len, y0 + (y1 - y0) * t / len, x0 + (x1 - x0) * u / len,
                           y0 + (y1 - y0) * u / len, c, 2.0);
          }
          run += len;
        } else {
          draw_segment(area, x0, y0, x1, y1, c, 2.0);
        }
      }
    }
    if (s.markers || n == 1)
      for (std::size_t i = 0; i < n; ++i)
        if (ok(i)) draw_segment(area, px(s.x[i]), py(s.y[i]), px(s.x[i]), py(s.y[i]), c, 6.0);
  }
  for (int y = top + 1; y < top + ph; ++y)
    for (int x = left + 1; x < left + pw; ++x)
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = area.at(x, y, k);

  if (!legend.empty()) {
    int w = 0;
    for (const auto& [label, c] : legend) w = std::max(w, text_width(label));
    const int bw = w + 40, bh = int(legend.size()) * 17 + 8;
    // The corner whose box hides the fewest drawn data pixels (top right on a tie).
    auto covered = [&](int x0, int y0) {
      int n = 0;
      for (int y = std::max(y0, top + 1); y < std::min(y0 + bh, top + ph); ++y)
        for (int x = std::max(x0, left + 1); x < std::min(x0 + bw, left + pw); ++x)
          n += area.at(x, y, 0) != background.at(x, y, 0) || area.at(x, y, 1) != background.at(x, y, 1) ||
               area.at(x, y, 2) != background.at(x, y, 2);
      return n;
    };
    const int corners[4][2] = {{left + pw - bw - 8, top + 8}, {left + 8, top + 8},
                               {left + pw - bw - 8, top + ph - bh - 8}, {left + 8, top + ph - bh - 8}};
    int bx = corners[0][0], by = corners[0][1], least = covered(bx, by);
    for (const auto& c : corners)
      if (const int n = covered(c[0], c[1]); n < least) {
        least = n;
        bx = c[0];
        by = c[1];
      }
    fill_rect(img, bx, by, bx + bw, by + bh, Color{1, 1, 1});
    fill_rect(img, bx, by, bx + bw, by + 1, grid);
    fill_rect(img, bx, by + bh, bx + bw, by + bh + 1, grid);
    for (std::size_t i = 0; i < legend.size(); ++i) {
      const int y = by + 6 + int(i) * 17;
      draw_segment(img, bx + 6, y + 6, bx + 28, y + 6, legend[i].second, 2.5);
      draw_text(img, bx + 34, y, legend[i].first, black);
    }
  }
  return img;
}

}  // namespace aptk
