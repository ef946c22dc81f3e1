// Plots the tables the bench scripts print: lines of "series x y" on stdin into a
// PNG. A series named "name (formula)" is drawn dashed in name's colour, without
// markers or a legend entry of its own.
//
//   plot_table OUT.png "title" "x label" "y label" [--log-x] [--log-y] < table.txt
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/core/plot.h"

int main(int argc, char** argv) try {
  if (argc < 5) {
    std::cerr << "usage: plot_table OUT.png TITLE X_LABEL Y_LABEL [--log-x] [--log-y] < lines of 'series x y'\n";
    return 2;
  }
  aptk::PlotOptions o;
  o.title = argv[2];
  o.x_label = argv[3];
  o.y_label = argv[4];
  for (int i = 5; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--log-x") o.log_x = true;
    else if (flag == "--log-y") o.log_y = true;
    else throw aptk::InputError("plot_table: unknown flag '" + flag + "'");
  }
  std::vector<aptk::PlotSeries> series;
  std::map<std::string, std::size_t> index, colours;  // a formula shares its measured series' colour
  std::string line;
  for (int n = 1; std::getline(std::cin, line); ++n) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    std::string name;
    double x = 0, y = 0;
    if (!(in >> name >> x >> y))
      throw aptk::InputError("plot_table: line " + std::to_string(n) + " is '" + line + "', expected 'series x y'");
    for (char& c : name)
      if (c == '_') c = ' ';
    auto [it, added] = index.try_emplace(name, series.size());
    if (added) {
      aptk::PlotSeries s;
      const std::size_t cut = name.find(" (formula)");
      const bool formula = cut != std::string::npos;
      if (!formula) s.label = name;
      s.dashed = formula;
      s.markers = !formula;
      const auto colour = colours.try_emplace(name.substr(0, cut), colours.size()).first->second;
      s.color = aptk::palette_color(colour);
      series.push_back(s);
    }
    series[it->second].x.push_back(x);
    series[it->second].y.push_back(y);
  }
  // Headroom above the data for the legend (top right): an invisible point.
  double lo = 0, hi = 0, x0 = 0;
  bool first = true;
  for (const auto& s : series)
    for (std::size_t i = 0; i < s.y.size(); ++i) {
      if (first || s.y[i] > hi) hi = s.y[i];
      if (first || s.y[i] < lo) lo = s.y[i];
      if (first || s.x[i] < x0) x0 = s.x[i];
      first = false;
    }
  if (!first) {
    aptk::PlotSeries room;
    room.line = false;
    room.color = {1, 1, 1};  // white: drawn, but not seen
    room.x = {x0};
    room.y = {o.log_y ? hi * std::pow(hi / std::max(lo, 1e-300), 0.4) : hi + 0.4 * (hi - std::min(lo, 0.0))};
    series.push_back(room);
  }
  aptk::write_png(argv[1], aptk::plot(series, o));
  return 0;
} catch (const std::exception& e) {
  std::cerr << "plot_table: " << e.what() << "\n";
  return 1;
}
