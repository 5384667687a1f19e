#pragma once
// Small self-contained SVG line and scatter plots for the HTML report: axes
// with round-numbered ticks, a colour and marker per series (reports/series_style.hpp:
// a method looks the same in every plot), a legend. The axes are padded so that
// no point sits on the frame. Every label is escaped; no script, no external resource.
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "reports/series_style.hpp"

namespace calbench::reports {

struct PlotSeries {
  std::string name;
  std::vector<std::pair<double, double>> points;
  bool line = true;  // joined in x order; otherwise markers only
  bool markers = true;
  std::optional<SeriesStyle> style;  // unset: the palette's entry at the series' position
  int marker_every = 1;              // a line's marker on every n-th point only (a dense line stays a line)

  static PlotSeries markers_only(std::string name, std::optional<SeriesStyle> style = {}) {
    return {std::move(name), {}, false, true, std::move(style), 1};
  }
  static PlotSeries line_only(std::string name, std::optional<SeriesStyle> style = {}) {
    return {std::move(name), {}, true, false, std::move(style), 1};
  }
  static PlotSeries line_with_markers(std::string name, std::optional<SeriesStyle> style = {}, int every = 1) {
    return {std::move(name), {}, true, true, std::move(style), every};
  }
};

struct Plot {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  std::string note;  // under the plot (e.g. what is off scale)
  int width = 640, height = 300;
  double x_tick_step = 0;  // the x ticks' spacing (30 for angles); 0: round numbers about 5 ticks apart
  // Logarithmic axes (an Allan deviation's log–log): points with a value ≤ 0 there are left out, the
  // ticks are the decades (1, 10, 100 …; within one decade, round numbers of it).
  bool log_x = false, log_y = false;
  // In a node's section, the title of the table it is drawn after; "": the methods' plots' own
  // place (the accelerometer's after its table, the rest after the gyroscope's).
  std::string follows{};
};

std::string render_svg(const Plot& plot);
// The report's CSS, which the plots are drawn for (a page of its own that shows them uses it too).
const char* report_stylesheet();

// "&", "<", ">", '"' and "'" as entities: for text and attribute values alike.
std::string escape_html(const std::string& text);

// Round tick positions covering [lo, hi], about `count` of them.
std::vector<double> nice_ticks(double lo, double hi, int count = 5);
// Multiples of `step` in [lo, hi].
std::vector<double> ticks_every(double lo, double hi, double step);

}  // namespace calbench::reports
