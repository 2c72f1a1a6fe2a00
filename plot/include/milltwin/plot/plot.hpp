// milltwin::plot — figures for people, as standalone SVG files: line, point, bar and band
// series on linear or logarithmic axes with round ticks (1, 2 or 5 × 10^k), a grid, axis
// labels with units and a legend; several panels stacked one above the other share a
// figure. Knows nothing of mills, bursts, files' meaning or the store: it draws numbers.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace milltwin::plot {

// Round tick values covering [lo, hi]: multiples of a step 1, 2 or 5 × 10^k chosen so that
// about `target` ticks fall in the range (at least 2 when lo < hi). The first tick is at or
// below lo and the last at or above hi, so the axis can end on them.
std::vector<double> linear_ticks(double lo, double hi, int target = 6);
// Ticks of a logarithmic axis over [lo, hi] (0 < lo < hi): from the decade at or below lo to
// the one at or above hi; with 2 and 5 × 10^k between them when the range spans fewer than
// three decades; every other decade when it spans more than ten.
std::vector<double> log_ticks(double lo, double hi);
// A tick's text: plain decimals with as many digits as the step needs ("0.05", "16000"),
// or m×10ⁿ with a superscript exponent for very large or small magnitudes.
std::string tick_label(double value, double step);

enum class Scale {
  linear,
  log,
  automatic,  // log when every value is > 0 and they span at least three decades
};

struct Axis {
  std::string label;  // with the unit: "dissipated power, W"
  Scale scale = Scale::linear;
  std::optional<double> min, max;  // fixed ends; otherwise from the data, widened to ticks
  bool include_zero = false;       // linear: the range reaches 0
};

enum class Style {
  line,    // a polyline through (x, y); a NaN y breaks it
  points,  // a dot per (x, y)
  bars,    // a histogram: x holds n + 1 bin edges, y the n heights (zero heights not drawn)
  band,    // a filled band between y (low) and y_high along x
};

struct Series {
  std::string label;   // legend entry; empty: not in the legend
  Style style = Style::line;
  std::vector<double> x, y, y_high;
  std::string colour;  // CSS colour; empty: the next of the palette
  double width = 1.5;  // line width, or a dot's radius
  bool dashed = false;
  double opacity = 1.0;
};

// A labelled straight line across the plot: at x = at (vertical) or y = at.
struct Marker {
  bool vertical = true;
  double at = 0;
  std::string label;
  std::string colour = "#d62728";
};

// A shaded range of x (a gap in the data), in the legend once per label.
struct Span {
  double x0 = 0, x1 = 0;
  std::string label;
  std::string colour = "#d62728";
};

struct Panel {
  std::string title;
  Axis x, y;
  std::vector<Series> series;
  std::vector<Marker> markers;
  std::vector<Span> spans;
  std::vector<std::string> notes;  // lines of text in the plot's top left corner
};

struct Figure {
  std::string title;
  std::vector<Panel> panels;  // stacked top to bottom
  double width_px = 760;
  double panel_height_px = 330;
};

std::string to_svg(const Figure& figure);
// Writes to_svg(figure) to path; returns "" or the error ("PATH: cannot write").
std::string write_svg(const Figure& figure, const std::string& path);

}  // namespace milltwin::plot
