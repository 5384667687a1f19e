#pragma once
// How a plotted series looks: a colour and a marker shape, and whether its line
// is dashed. Each calibration method has one style wherever it appears — every
// plot of the report, the tables' method names, the fleet page and the station
// page — so that "full" is the same black square in the angle plot and in the
// rate plot. Colours are the Okabe–Ito colour-blind-safe set and its darker
// neighbours; none is a signal red (red is kept for what needs action).
#include <string>
#include <string_view>

namespace calbench::reports {

enum class Marker { circle, square, diamond, triangle_up, triangle_down, cross, plus, ring };

struct SeriesStyle {
  std::string colour;  // "#rrggbb"
  Marker marker = Marker::circle;
  bool dashed = false;
};

// The style of a method by its name (`full`, `piecewise:5`, `thermal-bias`…).
// A piecewise count outside the built-in ones still gets a style of its own.
SeriesStyle method_style(std::string_view method);

// The n-th of the palette, for series that are not methods (nodes, axes, parameters).
SeriesStyle palette_style(std::size_t n);

// The style of a temperature soak by how it was reached: the first soak, one
// reached by warming, one reached by cooling — distinct colours and markers, so
// a hysteresis shows.
SeriesStyle soak_style(std::string_view reached);

// The style of an axis x, y or z (0, 1, 2): the usual x-y-z colours in the
// colour-blind-safe set.
SeriesStyle axis_style(int axis);

// An SVG marker centred at (x, y), `size` its half-width.
std::string marker_svg(Marker marker, double x, double y, const std::string& colour, double size = 3.0);

// The glyph of a marker (●, ■, ◆, ▲, ▼, ✕, ✚, ○), for text beside a method's name.
const char* marker_glyph(Marker marker);

// A small inline SVG of the method's marker in its colour, to stand before its
// name in a table cell.
std::string method_swatch_svg(std::string_view method);

// CSS that draws the method's marker before an element with `data-method="…"`
// (the station page's tables), for the built-in methods.
std::string method_styles_css();

}  // namespace calbench::reports
