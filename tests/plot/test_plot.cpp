// milltwin::plot: ticks are round numbers, labels say them, the SVG holds what was drawn.
#include <gtest/gtest.h>

#include <cmath>

#include "milltwin/plot/plot.hpp"

namespace plot = milltwin::plot;

namespace {
// step = m x 10^k with m in {1, 2, 5}
bool round_step(double step) {
  const double k = std::floor(std::log10(step) + 1e-9), m = step / std::pow(10.0, k);
  return std::abs(m - 1) < 1e-9 || std::abs(m - 2) < 1e-9 || std::abs(m - 5) < 1e-9;
}
}  // namespace

TEST(PlotTicks, LinearTicksAreMultiplesOfOneTwoOrFive) {
  // the ranges the old plots cut into fifths (ticks 0.3008, 1.652e+04)
  for (auto [lo, hi] : std::vector<std::pair<double, double>>{
           {0.3008, 0.7}, {0, 16520}, {-0.0031, 0.0042}, {398.2, 401.7}, {1e-7, 3e-7}, {-5, 5}, {12, 13}}) {
    const auto t = plot::linear_ticks(lo, hi, 6);
    ASSERT_GE(t.size(), 3u) << lo << " " << hi;
    ASSERT_LE(t.size(), 12u) << lo << " " << hi;
    const double step = t[1] - t[0];
    EXPECT_TRUE(round_step(step)) << step;
    EXPECT_LE(t.front(), lo);
    EXPECT_GE(t.back(), hi);
    for (double v : t) EXPECT_NEAR(v / step, std::round(v / step), 1e-9) << v;
  }
  const auto t = plot::linear_ticks(0, 16520, 6);
  EXPECT_DOUBLE_EQ(t[1] - t[0], 5000);
  EXPECT_DOUBLE_EQ(t.back(), 20000);
}

TEST(PlotTicks, LogTicksAreDecadesOrOneTwoFive) {
  EXPECT_EQ(plot::log_ticks(1, 1e4), (std::vector<double>{1, 10, 100, 1000, 10000}));
  const auto few = plot::log_ticks(0.1, 10);  // two decades: 1, 2, 5 in each
  EXPECT_EQ(few.size(), 7u);
  EXPECT_DOUBLE_EQ(few[1], 0.2);
  EXPECT_DOUBLE_EQ(few[2], 0.5);
  const auto many = plot::log_ticks(1e-12, 1e2);  // fourteen decades: every other
  EXPECT_EQ(many.size(), 8u);
}

TEST(PlotTicks, LabelsSayTheValue) {
  EXPECT_EQ(plot::tick_label(0.05, 0.05), "0.05");
  EXPECT_EQ(plot::tick_label(0.3, 0.1), "0.3");
  EXPECT_EQ(plot::tick_label(15000, 5000), "15000");
  EXPECT_EQ(plot::tick_label(0, 0.5), "0");
  EXPECT_EQ(plot::tick_label(-2.5, 0.5), "-2.5");
  EXPECT_EQ(plot::tick_label(1e-5, 1e-5), "10⁻⁵");
  EXPECT_EQ(plot::tick_label(2e6, 2e6), "2×10⁶");
  EXPECT_EQ(plot::tick_label(1000, 1000), "1000");
}

TEST(PlotSvg, DrawsSeriesMarkersSpansAndLegend) {
  plot::Figure f;
  f.title = "a & b";
  plot::Panel p;
  p.x = {"time, s", plot::Scale::linear, std::nullopt, std::nullopt, false};
  p.y = {"force, N", plot::Scale::log, std::nullopt, std::nullopt, false};
  plot::Series line{"samples", plot::Style::line, {}, {}, {}, "", 1, false, 1};
  for (int i = 0; i < 20000; ++i) {  // far more points than pixels: thinned
    line.x.push_back(i * 1e-3);
    line.y.push_back(1 + 1000 * (i % 7 == 0));
  }
  plot::Series bars{"events", plot::Style::bars, {1, 2, 4}, {10, 0}, {}, "", 1, false, 1};
  p.series = {line, bars};
  p.markers.push_back({true, 5, "threshold 5 s", "#000"});
  p.spans.push_back({3, 4, "gap", "#d62728"});
  f.panels.push_back(p);
  const std::string svg = plot::to_svg(f);
  EXPECT_NE(svg.find("a &amp; b"), std::string::npos);
  EXPECT_NE(svg.find("<polyline"), std::string::npos);
  EXPECT_NE(svg.find("class=\"marker\""), std::string::npos);
  EXPECT_NE(svg.find("threshold 5 s"), std::string::npos);
  EXPECT_NE(svg.find("class=\"span\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"legend\""), std::string::npos);
  EXPECT_NE(svg.find("data-value=\"1000\""), std::string::npos);  // a log tick
  EXPECT_LT(svg.size(), 200000u);  // 20000 points thinned to a few per pixel column
  // one bar: the zero-height bin is not drawn
  std::size_t bars_drawn = 0;
  for (std::size_t at = svg.find("class=\"bar\""); at != std::string::npos; at = svg.find("class=\"bar\"", at + 1))
    ++bars_drawn;
  EXPECT_EQ(bars_drawn, 1u);
}
