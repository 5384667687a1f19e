#include "reports/svg_plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace calbench::reports {

std::string escape_html(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::vector<double> nice_ticks(double lo, double hi, int count) {
  if (!(hi > lo)) {
    const double pad = std::max(1e-9, std::abs(lo) * 0.1 + (lo == 0 ? 1 : 0));
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / std::max(1, count);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  // Integer multiples of the step, so that ticks do not collect rounding error.
  for (auto k = static_cast<long>(std::floor(lo / step + 1e-9)); static_cast<double>(k) * step <= hi + step * 1e-9; ++k)
    t.push_back(static_cast<double>(k) * step);
  return t;
}

std::vector<double> ticks_every(double lo, double hi, double step) {
  std::vector<double> t;
  for (auto k = static_cast<long>(std::ceil(lo / step - 1e-9)); static_cast<double>(k) * step <= hi + step * 1e-9; ++k)
    t.push_back(static_cast<double>(k) * step);
  return t;
}

namespace {
std::string tick_label(double v) {
  return fmt::format("{:.6g}", v);
}

// The plot with its log axes' values as their log10 (values ≤ 0 left out).
Plot in_log_space(const Plot& p) {
  Plot q = p;
  for (auto& s : q.series) {
    std::vector<std::pair<double, double>> kept;
    for (const auto& [x, y] : s.points) {
      if ((p.log_x && !(x > 0)) || (p.log_y && !(y > 0))) continue;
      kept.emplace_back(p.log_x ? std::log10(x) : x, p.log_y ? std::log10(y) : y);
    }
    s.points = std::move(kept);
  }
  return q;
}
}  // namespace

std::string render_svg(const Plot& original) {
  const bool any_log = original.log_x || original.log_y;
  const Plot logged = any_log ? in_log_space(original) : Plot{};
  const Plot& p = any_log ? logged : original;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : p.series)
    for (const auto& [x, y] : s.points) {
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  const bool empty = !std::isfinite(x0);
  if (empty) {
    x0 = 0;
    x1 = 1;
    y0 = 0;
    y1 = 1;
  }
  // Pad each range by 5 % of its span (or of its value, when every point has one value), so that
  // no marker is cut in half by the frame.
  auto pad = [](double& lo, double& hi) {
    const double span = hi - lo, d = span > 0 ? 0.05 * span : std::max(1e-9, 0.05 * std::abs(lo) + (lo == 0 ? 1 : 0));
    lo -= d;
    hi += d;
  };
  pad(x0, x1);
  pad(y0, y1);
  // A given step, unless it would crowd the axis.
  const bool stepped = p.x_tick_step > 0 && (x1 - x0) / p.x_tick_step <= 12;
  // A log axis: a tick at every decade it spans (round numbers of the decade when it spans less than two).
  const auto log_ticks = [](double lo, double hi) {
    auto t = ticks_every(lo, hi, 1);
    return t.size() >= 2 ? t : nice_ticks(lo, hi);
  };
  const auto xt_all = p.log_x   ? log_ticks(x0, x1)
                      : stepped ? ticks_every(x0, x1, p.x_tick_step)
                                : nice_ticks(x0, x1),
             yt_all = p.log_y ? log_ticks(y0, y1) : nice_ticks(y0, y1);
  const auto x_tick = [&](double t) { return p.log_x ? fmt::format("{:g}", std::pow(10.0, t)) : tick_label(t); };
  const auto y_tick = [&](double t) { return p.log_y ? fmt::format("{:g}", std::pow(10.0, t)) : tick_label(t); };
  // Only the ticks inside the padded range are drawn; the frame is the padded range.
  auto inside = [](const std::vector<double>& t, double lo, double hi) {
    std::vector<double> in;
    const double eps = (hi - lo) * 1e-9;
    for (double v : t)
      if (v >= lo - eps && v <= hi + eps) in.push_back(v);
    return in;
  };
  const auto xt = inside(xt_all, x0, x1), yt = inside(yt_all, y0, y1);
  const int legend_w = 170, left = 70, right = legend_w + 10, top = 30, bottom = 45;
  const double pw = p.width - left - right, ph = p.height - top - bottom;
  auto sx = [&](double x) { return left + (x1 > x0 ? (x - x0) / (x1 - x0) : 0.5) * pw; };
  auto sy = [&](double y) { return top + ph - (y1 > y0 ? (y - y0) / (y1 - y0) : 0.5) * ph; };
  // A legend longer than the plot is tall makes the picture taller, not run off its foot.
  const auto rows = static_cast<int>(
      std::count_if(p.series.begin(), p.series.end(), [](const PlotSeries& s) { return !s.name.empty(); }));
  const int height = std::max(p.height, top + 8 + 16 * std::max(rows - 1, 0) + 12);
  std::string o = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" "
      "role=\"img\" "
      "aria-label=\"{}\">\n",
      p.width, height, p.width, height, escape_html(p.title));
  o += fmt::format("<text x=\"{}\" y=\"18\" class=\"plot-title\">{}</text>\n", left, escape_html(p.title));
  for (double t : xt) {
    o += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" class=\"grid\"/>", sx(t), top,
                     top + ph);
    o += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\" class=\"tick\">{}</text>\n", sx(t),
                     top + ph + 15, x_tick(t));
  }
  for (double t : yt) {
    o += fmt::format("<line x1=\"{0}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" class=\"grid\"/>", left, sy(t),
                     left + pw);
    o += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\" class=\"tick\">{}</text>\n", left - 6, sy(t) + 4,
                     y_tick(t));
  }
  if (y0 < 0 && y1 > 0 && !p.log_y)
    o += fmt::format("<line x1=\"{0}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" class=\"zero\"/>\n", left, sy(0),
                     left + pw);
  o += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{:.1f}\" height=\"{:.1f}\" class=\"frame\"/>\n", left, top, pw, ph);
  o += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\" class=\"axis-label\">{}</text>\n", left + pw / 2,
                   p.height - 8, escape_html(p.x_label));
  o += fmt::format(
      "<text transform=\"translate(16 {:.1f}) rotate(-90)\" text-anchor=\"middle\" class=\"axis-label\">{}</text>\n",
      top + ph / 2, escape_html(p.y_label));
  std::size_t legend_row = 0;
  for (std::size_t k = 0; k < p.series.size(); ++k) {
    const auto& s = p.series[k];
    const SeriesStyle style = s.style ? *s.style : palette_style(k);
    const std::string& colour = style.colour;
    auto pts = s.points;
    pts.erase(std::remove_if(pts.begin(), pts.end(),
                             [](const auto& q) { return !std::isfinite(q.first) || !std::isfinite(q.second); }),
              pts.end());
    if (s.line && pts.size() > 1) {
      std::sort(pts.begin(), pts.end());
      std::string d;
      for (const auto& [x, y] : pts) d += fmt::format("{}{:.1f},{:.1f}", d.empty() ? "M" : " L", sx(x), sy(y));
      o += fmt::format("<path d=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.6\"{}/>\n", d, colour,
                       style.dashed ? " stroke-dasharray=\"5 3\"" : "");
    }
    // Each series is a group that says what it shows, so that a reader (or a test) can tell them apart.
    o += fmt::format("<g class=\"markers\" data-series=\"{}\" data-colour=\"{}\" data-marker=\"{}\">",
                     escape_html(s.name), colour, marker_glyph(style.marker));
    if (s.markers)
      for (std::size_t i = 0; i < pts.size(); ++i)
        if (s.marker_every <= 1 || i % static_cast<std::size_t>(s.marker_every) == 0)
          o += marker_svg(style.marker, sx(pts[i].first), sy(pts[i].second), colour, 2.8);
    o += "</g>";
    if (s.name.empty()) continue;  // drawn with the series before it (a band's other edge): no legend entry
    const double ly = top + 8 + 16.0 * static_cast<double>(legend_row++);
    const double lx = p.width - legend_w + 4;
    if (s.line)
      o += fmt::format(
          "\n<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"2\"{}/>", lx,
          ly, lx + 18, ly, colour, style.dashed ? " stroke-dasharray=\"5 3\"" : "");
    if (s.markers || !s.line) o += "\n" + marker_svg(style.marker, lx + 9, ly, colour, 3.2);
    o += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" class=\"legend\">{}</text>\n", lx + 24, ly + 4,
                     escape_html(s.name));
  }
  if (empty)
    o += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\" class=\"tick\">no data</text>\n",
                     left + pw / 2, top + ph / 2);
  o += "</svg>\n";
  if (!p.note.empty()) o += fmt::format("<p class=\"plot-note\">{}</p>\n", escape_html(p.note));
  return o;
}

}  // namespace calbench::reports
