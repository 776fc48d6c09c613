// Plots as PNG files (model vs measurement over time, error histories) drawn
// by PLplot's pngcairo device: plain structs in, a picture out, no PLplot
// types here. Link `traverse_plot` (render/CMakeLists.txt); programs that do
// not plot do not need PLplot.
//
// PLplot is a C library with global state: write_plot_png serialises calls
// with a process-wide mutex, opens a fresh PLplot stream per call and always
// ends it, so calls may come from any thread, any number of times, and an
// error in one plot does not affect the next. It needs no display and no
// HOME, and prints nothing on success.
#pragma once

#include "render/rgba.hpp"

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// One curve. Non-finite x or y values are skipped (a line breaks there).
struct PlotSeries {
    enum class Style { Line, Points, LinePoints };
    std::string label;                   // legend text; "" = not in the legend
    std::vector<double> x, y;            // same size (the shorter one wins)
    Rgba colour{0.10f, 0.35f, 1.00f, 1.0f};
    Style style = Style::Line;
    double width = 1.5;                  // line width (PLplot units, ~pixels at 1600x1000)
    bool dashed = false;
};

// A vertical line across the panel (e.g. a command boundary) with a small label at its top.
struct PlotMarker {
    double x = 0.0;
    std::string label;
};

// A bar chart over categories (e.g. "error after each step": x = "no slip",
// "+ downslope_slide", ...; y = RMS position error). Bar i is centred at x = i,
// so series drawn in the same panel use the bar index as x.
struct PlotBars {
    std::vector<std::string> labels;     // one per bar, under the axis
    std::vector<double> values;          // one per bar; non-finite = no bar, labelled "n/a"
    Rgba colour{0.30f, 0.50f, 0.75f, 1.0f};
    bool value_labels = true;            // the value written above each bar
};

struct PlotPanel {
    std::string title, x_label, y_label;
    std::vector<PlotSeries> series;
    std::vector<PlotMarker> vlines;
    PlotBars bars;                       // drawn when bars.values is not empty (categorical x axis)
    bool legend = true;                  // when at least one series has a label
    std::optional<double> x_min, x_max;  // default: the data's range
    std::optional<double> y_min, y_max;
    bool grid = true;                    // light grid lines at the major ticks
};

// Panels fill a columns x rows grid row by row, from the top left.
struct PlotPage {
    std::string title;
    int columns = 1, rows = 1;
    std::vector<PlotPanel> panels;       // at most columns * rows
    int width_px = 1600, height_px = 1000;
};

// A panel's plot area (inside its axes) in pixels, top-left origin, x1/y1
// exclusive; nullopt for a bad page or panel index. For tests and for mapping
// a mouse position to data in the editor.
struct PlotRect {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};
std::optional<PlotRect> plot_area_px(const PlotPage& page, size_t panel);

// Writes the page as a PNG of exactly width_px x height_px. Returns "" or an
// error sentence naming the file (bad page layout, size, unwritable path,
// PLplot's cairo driver missing). Empty or all-NaN panels are drawn with
// their axes and a "no data" note, never an error; a constant series gets a
// non-zero axis range.
std::string write_plot_png(const std::string& path, const PlotPage& page);

}  // namespace traverse
