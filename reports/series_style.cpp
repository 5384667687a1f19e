#include "reports/series_style.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>

namespace calbench::reports {

namespace {
struct Named {
  std::string_view method;
  const char* colour;
  Marker marker;
};
// Every method calbench fits, in the order `--method all` lists them, then the thermal ones.
constexpr std::array kMethods{
    Named{"datasheet", "#7f7f7f", Marker::cross},
    Named{"linear", "#0072B2", Marker::circle},
    Named{"newton", "#56B4E9", Marker::diamond},
    Named{"piecewise:3", "#009E73", Marker::triangle_up},
    Named{"piecewise:5", "#CC79A7", Marker::triangle_down},
    Named{"piecewise:7", "#E69F00", Marker::plus},
    Named{"full", "#000000", Marker::square},
    Named{"thermal-linear", "#8C510A", Marker::ring},
    Named{"thermal-full", "#5E3C99", Marker::square},
    Named{"thermal-bias", "#B8860B", Marker::diamond},
};
// Other piecewise counts: shades of the piecewise family, each with its own marker.
constexpr std::array<const char*, 4> kOtherPiecewise{"#01665E", "#8E0152", "#7F3B08", "#2D004B"};
constexpr std::array kOtherMarkers{Marker::ring, Marker::cross, Marker::diamond, Marker::circle};

constexpr std::array<const char*, 8> kPalette{"#0072B2", "#E69F00", "#009E73", "#CC79A7",
                                              "#56B4E9", "#000000", "#8C510A", "#7f7f7f"};
constexpr std::array kPaletteMarkers{Marker::circle,        Marker::square, Marker::triangle_up, Marker::diamond,
                                     Marker::triangle_down, Marker::plus,   Marker::ring,        Marker::cross};
}  // namespace

SeriesStyle method_style(std::string_view method) {
  for (const auto& m : kMethods)
    if (m.method == method) return {m.colour, m.marker, false};
  if (method.rfind("piecewise:", 0) == 0) {
    unsigned n = 0;
    const auto digits = method.substr(10);
    std::from_chars(digits.data(), digits.data() + digits.size(), n);
    return {kOtherPiecewise[n % kOtherPiecewise.size()], kOtherMarkers[n % kOtherMarkers.size()], false};
  }
  return {"#444444", Marker::ring, true};
}

SeriesStyle palette_style(std::size_t n) {
  return {kPalette[n % kPalette.size()], kPaletteMarkers[n % kPaletteMarkers.size()], false};
}

SeriesStyle soak_style(std::string_view reached) {
  if (reached == "warming") return {"#E69F00", Marker::triangle_up, false};
  if (reached == "cooling") return {"#0072B2", Marker::triangle_down, false};
  return {"#7f7f7f", Marker::circle, false};
}

SeriesStyle axis_style(int axis) {
  static constexpr std::array<const char*, 3> kAxes{"#D55E00", "#009E73", "#0072B2"};
  static constexpr std::array kAxisMarkers{Marker::circle, Marker::square, Marker::diamond};
  const auto a = static_cast<std::size_t>(axis) % 3;
  return {kAxes[a], kAxisMarkers[a], false};
}

std::string marker_svg(Marker marker, double x, double y, const std::string& colour, double s) {
  switch (marker) {
    case Marker::circle:
      return fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{:.1f}\" fill=\"{}\"/>", x, y, s, colour);
    case Marker::ring:
      return fmt::format(
          "<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{:.1f}\" fill=\"none\" stroke=\"{}\" "
          "stroke-width=\"1.3\"/>",
          x, y, s, colour);
    case Marker::square:
      return fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"{}\"/>", x - s,
                         y - s, 2 * s, 2 * s, colour);
    case Marker::diamond:
      return fmt::format("<path d=\"M{:.1f},{:.1f} L{:.1f},{:.1f} L{:.1f},{:.1f} L{:.1f},{:.1f} Z\" fill=\"{}\"/>", x,
                         y - 1.3 * s, x + 1.3 * s, y, x, y + 1.3 * s, x - 1.3 * s, y, colour);
    case Marker::triangle_up:
      return fmt::format("<path d=\"M{:.1f},{:.1f} L{:.1f},{:.1f} L{:.1f},{:.1f} Z\" fill=\"{}\"/>", x, y - 1.3 * s,
                         x + 1.2 * s, y + s, x - 1.2 * s, y + s, colour);
    case Marker::triangle_down:
      return fmt::format("<path d=\"M{:.1f},{:.1f} L{:.1f},{:.1f} L{:.1f},{:.1f} Z\" fill=\"{}\"/>", x, y + 1.3 * s,
                         x + 1.2 * s, y - s, x - 1.2 * s, y - s, colour);
    case Marker::cross:
      return fmt::format(
          "<path d=\"M{:.1f},{:.1f} L{:.1f},{:.1f} M{:.1f},{:.1f} L{:.1f},{:.1f}\" fill=\"none\" "
          "stroke=\"{}\" stroke-width=\"1.6\"/>",
          x - s, y - s, x + s, y + s, x - s, y + s, x + s, y - s, colour);
    case Marker::plus:
      return fmt::format(
          "<path d=\"M{:.1f},{:.1f} L{:.1f},{:.1f} M{:.1f},{:.1f} L{:.1f},{:.1f}\" fill=\"none\" "
          "stroke=\"{}\" stroke-width=\"1.8\"/>",
          x - 1.2 * s, y, x + 1.2 * s, y, x, y - 1.2 * s, x, y + 1.2 * s, colour);
  }
  return "";
}

const char* marker_glyph(Marker marker) {
  switch (marker) {
    case Marker::circle:
      return "\u25CF";
    case Marker::square:
      return "\u25A0";
    case Marker::diamond:
      return "\u25C6";
    case Marker::triangle_up:
      return "\u25B2";
    case Marker::triangle_down:
      return "\u25BC";
    case Marker::cross:
      return "\u2715";
    case Marker::plus:
      return "\u271A";
    case Marker::ring:
      return "\u25CB";
  }
  return "";
}

std::string method_swatch_svg(std::string_view method) {
  const auto s = method_style(method);
  return fmt::format(
      "<svg class=\"swatch\" width=\"12\" height=\"12\" viewBox=\"0 0 12 12\" aria-hidden=\"true\" "
      "data-colour=\"{}\">{}</svg>",
      s.colour, marker_svg(s.marker, 6, 6, s.colour, 3.6));
}

std::string method_styles_css() {
  std::string css;
  auto rule = [&css](std::string_view method) {
    const auto s = method_style(method);
    css += fmt::format("[data-method=\"{}\"]::before {{ content: \"{} \"; color: {}; }}\n", method,
                       marker_glyph(s.marker), s.colour);
  };
  for (const auto& m : kMethods) rule(m.method);
  return css;
}

}  // namespace calbench::reports
