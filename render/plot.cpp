#include "render/plot.hpp"

#include <plplot.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>

namespace traverse {

namespace {

// PLplot keeps its streams, colour maps and handlers in globals: one plot at a time.
std::mutex g_plot_mutex;
std::string* g_abort_message = nullptr;  // where plabort() messages go while a plot is drawn

void on_plplot_abort(const char* message) {
    if (g_abort_message && g_abort_message->empty() && message) *g_abort_message = message;
}

// cmap0 slots (index 0 is the background).
constexpr int kInk = 1, kGrid = 2, kMarker = 3, kBarEdge = 4, kFirstSeries = 5;

// Text as PLplot wants it: UTF-8 (invalid bytes become '?'), no control
// characters, and its escape character '#' doubled ("##" prints one '#').
std::string plot_text(const std::string& s) {
    std::string out;
    out.reserve(s.size() + 4);
    for (size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        if (c < 0x80) {
            if (c == '#') out += "##";
            else out += (c < 32 || c == 127) ? ' ' : char(c);
            ++i;
            continue;
        }
        const int len = (c & 0xE0) == 0xC0 ? 2 : (c & 0xF0) == 0xE0 ? 3 : (c & 0xF8) == 0xF0 ? 4 : 0;
        bool ok = len > 0 && i + len <= s.size() && c >= 0xC2 && c <= 0xF4;
        for (int k = 1; ok && k < len; ++k) ok = (static_cast<unsigned char>(s[i + k]) & 0xC0) == 0x80;
        if (ok) {
            out.append(s, i, len);
            i += len;
        } else {
            out += '?';
            ++i;
        }
    }
    return out;
}

// Code points, for a rough text width (PLplot 5.15 has no public text-extent query).
size_t text_length(const std::string& s) {
    size_t n = 0;
    for (unsigned char c : s) n += (c & 0xC0) != 0x80;
    return n;
}

void set_colour(int index, const Rgba& c) {
    auto b = [](float v) { return PLINT(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); };
    plscol0a(index, b(c.r), b(c.g), b(c.b), std::clamp(double(c.a), 0.0, 1.0));
}

struct Window {
    double x0, x1, y0, y1;
};

// A data range from the finite values, widened so the axis is never empty.
struct Range {
    double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
    void add(double v) {
        // Beyond ~1e300 PLplot's tick arithmetic overflows: such values count as missing.
        if (!std::isfinite(v) || std::abs(v) > 1e300) return;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    bool empty() const { return !(lo <= hi); }
};

// The axis range: explicit limits win; otherwise the data's, padded by `pad`
// of its span, and a constant (or missing) range opened to a non-zero width.
std::pair<double, double> axis_range(Range r, std::optional<double> min, std::optional<double> max, double pad) {
    if (r.empty()) { r.lo = 0.0; r.hi = 1.0; }
    double lo = min.value_or(r.lo), hi = max.value_or(r.hi);
    if (!(hi > lo) || hi - lo < 1e-12 * std::max(std::abs(lo), std::abs(hi))) {
        const double half = lo == 0.0 ? 0.5 : 0.05 * std::abs(lo);
        if (min && !max) hi = lo + 2 * half;
        else if (max && !min) lo = hi - 2 * half;
        else { const double c = 0.5 * (lo + hi); lo = c - half; hi = c + half; }
        return {lo, hi};
    }
    const double span = hi - lo;
    if (!min) lo -= pad * span;
    if (!max) hi += pad * span;
    return {lo, hi};
}

// Liang-Barsky: clips the segment a-b to the window; false when nothing is left.
bool clip(const Window& w, double& ax, double& ay, double& bx, double& by) {
    double t0 = 0.0, t1 = 1.0;
    const double dx = bx - ax, dy = by - ay;
    const double p[4] = {-dx, dx, -dy, dy};
    const double q[4] = {ax - w.x0, w.x1 - ax, ay - w.y0, w.y1 - ay};
    for (int i = 0; i < 4; ++i) {
        if (p[i] == 0.0) {
            if (q[i] < 0.0) return false;
            continue;
        }
        const double t = q[i] / p[i];
        if (p[i] < 0.0) t0 = std::max(t0, t);
        else t1 = std::min(t1, t);
        if (t0 > t1) return false;
    }
    const double x0 = ax + t0 * dx, y0 = ay + t0 * dy;
    bx = ax + t1 * dx;
    by = ay + t1 * dy;
    ax = x0;
    ay = y0;
    return true;
}

bool usable(double v) { return std::isfinite(v) && std::abs(v) <= 1e300; }

// The polyline through consecutive usable points, clipped to the window
// (PLplot converts world coordinates to integer device units, so a point far
// off the window must never reach it).
void draw_line(const PlotSeries& s, size_t n, const Window& w) {
    std::vector<PLFLT> rx, ry;
    auto flush = [&] {
        if (rx.size() >= 2) plline(PLINT(rx.size()), rx.data(), ry.data());
        rx.clear();
        ry.clear();
    };
    for (size_t i = 0; i + 1 < n; ++i) {
        double ax = s.x[i], ay = s.y[i], bx = s.x[i + 1], by = s.y[i + 1];
        if (!usable(ax) || !usable(ay) || !usable(bx) || !usable(by) || !clip(w, ax, ay, bx, by)) {
            flush();
            continue;
        }
        if (rx.empty() || rx.back() != ax || ry.back() != ay) {
            flush();
            rx.push_back(ax);
            ry.push_back(ay);
        }
        rx.push_back(bx);
        ry.push_back(by);
    }
    flush();
}

// Markers at the usable points inside the window; `isolated_only`: just those
// with no usable neighbour (a line cannot show them).
void draw_points(const PlotSeries& s, size_t n, const Window& w, bool isolated_only) {
    std::vector<PLFLT> px, py;
    auto ok = [&](size_t i) { return i < n && usable(s.x[i]) && usable(s.y[i]); };
    for (size_t i = 0; i < n; ++i) {
        if (!ok(i)) continue;
        if (isolated_only && ((i > 0 && ok(i - 1)) || ok(i + 1))) continue;
        if (s.x[i] < w.x0 || s.x[i] > w.x1 || s.y[i] < w.y0 || s.y[i] > w.y1) continue;
        px.push_back(s.x[i]);
        py.push_back(s.y[i]);
    }
    if (!px.empty()) plstring(PLINT(px.size()), px.data(), py.data(), "•");
}

std::string fmt_g(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

// A tick value as a driver reads it: plain decimals with as few digits as
// the value needs ("-3900.5", "0.25", "12"), scientific only when huge or
// tiny. (PLplot's default would write "-3.9005" with "x10^3" at the axis end.)
std::string tick_text(double v) {
    const double a = std::abs(v);
    char buf[48];
    if (a >= 1e7 || (a < 1e-4 && a != 0.0)) {
        std::snprintf(buf, sizeof buf, "%.3g", v);
        return buf;
    }
    int decimals = 0;
    while (decimals < 6 && std::abs(std::round(v * std::pow(10.0, decimals)) - v * std::pow(10.0, decimals)) >
                               1e-6 * std::max(1.0, a * std::pow(10.0, decimals)))
        ++decimals;
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    if (std::string(buf) == "-0") return "0";
    return buf;
}

// PLplot's label callback: formats every tick and remembers the widest y label.
struct TickLabels {
    size_t widest_y = 0;
};
void tick_label(PLINT axis, PLFLT value, char* out, PLINT length, PLPointer data) {
    const std::string t = tick_text(value);
    std::snprintf(out, size_t(std::max<PLINT>(1, length)), "%s", t.c_str());
    if (axis == PL_Y_AXIS && data) {
        auto* labels = static_cast<TickLabels*>(data);
        labels->widest_y = std::max(labels->widest_y, t.size());
    }
}

// The panel's axis ranges: bars fix a categorical x axis; series add to y.
struct PanelWindow {
    Window w;
    bool any_data = false;
};

PanelWindow panel_window(const PlotPanel& pn) {
    Range xr, yr;
    const bool bars = !pn.bars.values.empty();
    const size_t nbars = pn.bars.values.size();
    bool any_data = false;
    for (const PlotSeries& s : pn.series) {
        const size_t n = std::min(s.x.size(), s.y.size());
        for (size_t i = 0; i < n; ++i)
            if (usable(s.x[i]) && usable(s.y[i])) {
                xr.add(s.x[i]);
                yr.add(s.y[i]);
                any_data = true;
            }
    }
    if (bars) {
        xr = Range{};
        xr.add(-0.6);
        xr.add(double(nbars) - 0.4);
        yr.add(0.0);
        for (double v : pn.bars.values)
            if (usable(v)) { yr.add(v); any_data = true; }
    }
    const auto [x0, x1] = axis_range(xr, pn.x_min, pn.x_max, 0.0);
    auto [y0, y1] = axis_range(yr, pn.y_min, pn.y_max, 0.05);
    if (bars) {  // bars stand on the axis: no padding below zero
        if (!pn.y_min && yr.lo >= 0.0) y0 = 0.0;
        if (!pn.y_max && yr.hi <= 0.0) y1 = 0.0;
        if (!(y1 > y0)) y1 = y0 + 1.0;  // every bar zero: an axis from 0 to 1, not an empty one
        if (pn.bars.value_labels && !pn.y_max) y1 += 0.07 * (y1 - y0);  // room for the value labels
    }
    return {{x0, x1, y0, y1}, any_data};
}

// About how many characters the widest y tick label has (PLplot picks ticks
// at 1, 2 or 5 x 10^k, about six over the axis).
size_t y_label_chars(const Window& w) {
    const double step = std::pow(10.0, std::floor(std::log10((w.y1 - w.y0) / 6.0)));
    size_t n = 1;
    for (double v : {w.y0, w.y1, 0.5 * (w.y0 + w.y1)}) n = std::max(n, tick_text(std::round(v / step) * step).size());
    return n;
}

// Page geometry in pixels; PLplot's character height is set from it so the
// layout (plot_area_px) is plain arithmetic, the same with or without PLplot.
struct Layout {
    double char_px;    // text height
    double title_px;   // band for the page title
};

Layout page_layout(const PlotPage& p) {
    Layout L;
    L.char_px = std::clamp(std::min(p.height_px / 62.0, p.width_px / 95.0), 8.0, 40.0);
    L.title_px = p.title.empty() ? 0.0 : 2.6 * L.char_px;
    return L;
}

PlotRect area_px(const PlotPage& p, const Layout& L, size_t i) {
    const int cols = std::max(1, p.columns), rows = std::max(1, p.rows);
    const double cw = double(p.width_px) / cols, chh = (p.height_px - L.title_px) / rows;
    const double cx = double(i % cols) * cw, cy = L.title_px + double(i / cols) * chh;
    const PlotPanel& pn = p.panels[i];
    const double c = L.char_px;
    const double left = (0.62 * double(y_label_chars(panel_window(pn).w)) + 3.4) * c, right = 1.5 * c, top = pn.title.empty() ? 1.2 * c : 3.0 * c;
    const double bottom = (pn.bars.values.empty() ? 4.4 : 6.0) * c;
    PlotRect r;
    r.x0 = int(std::lround(cx + left));
    r.x1 = int(std::lround(cx + cw - right));
    r.y0 = int(std::lround(cy + top));
    r.y1 = int(std::lround(cy + chh - bottom));
    return r;
}

std::string check_page(const std::string& path, const PlotPage& p) {
    const std::string where = path + ": ";
    if (p.width_px < 64 || p.height_px < 64 || p.width_px > 8192 || p.height_px > 8192)
        return where + "plot size " + std::to_string(p.width_px) + "x" + std::to_string(p.height_px) +
               " is outside 64 to 8192 pixels per side";
    if (p.columns < 1 || p.rows < 1 || p.columns > 16 || p.rows > 16)
        return where + "a plot page needs 1 to 16 columns and rows (got " + std::to_string(p.columns) + "x" +
               std::to_string(p.rows) + ")";
    if (p.panels.size() > size_t(p.columns) * size_t(p.rows))
        return where + std::to_string(p.panels.size()) + " panels do not fit a " + std::to_string(p.columns) +
               "x" + std::to_string(p.rows) + " page";
    const Layout L = page_layout(p);
    for (size_t i = 0; i < p.panels.size(); ++i) {
        const PlotPanel& pn = p.panels[i];
        const std::string panel = where + "panel " + std::to_string(i + 1) + ": ";
        for (const auto& [lo, hi, axis] : {std::tuple{pn.x_min, pn.x_max, "x"}, std::tuple{pn.y_min, pn.y_max, "y"}}) {
            if ((lo && !usable(*lo)) || (hi && !usable(*hi)))
                return panel + axis + " axis limits must be finite numbers";
            if (lo && hi && !(*hi > *lo))
                return panel + axis + "_min (" + fmt_g(*lo) + ") must be below " + axis + "_max (" + fmt_g(*hi) + ")";
        }
        if (pn.bars.labels.size() > pn.bars.values.size() || pn.bars.values.size() > 1000)
            return panel + "a bar chart needs one value per label (at most 1000 bars)";
        for (const PlotSeries& s : pn.series)
            if (!usable(s.width) || s.width <= 0.0 || s.width > 50.0)
                return panel + "series '" + s.label + "': line width must be between 0 and 50";
        const PlotRect r = area_px(p, L, i);
        if (r.x1 - r.x0 < 8 || r.y1 - r.y0 < 8)
            return panel + "too small to draw (make the page larger or use fewer panels)";
    }
    return "";
}

// Is PLplot's pngcairo device installed? plinit() on a missing device exits
// the process, so ask the driver table first (once).
bool have_pngcairo() {
    static const bool found = [] {
        const char* menus[256] = {};
        const char* names[256] = {};
        const char** menu_list = menus;
        const char** name_list = names;
        int n = 256;
        plgDevs(&menu_list, &name_list, &n);
        for (int i = 0; i < n; ++i)
            if (names[i] && std::string(names[i]) == "pngcairo") return true;
        return false;
    }();
    return found;
}

// The inside corner where the legend hides the least: fewest data points and
// marker labels under its (estimated) box; top right when it does not matter.
PLINT legend_corner(const PlotPanel& pn, const Window& w, const PlotRect& r, const Layout& L,
                    const std::vector<std::string>& texts) {
    size_t chars = 0;
    for (const std::string& t : texts) chars = std::max(chars, text_length(t));
    const double vw = r.x1 - r.x0, vh = r.y1 - r.y0;
    const double box_w = (0.06 + 0.02) * vw + (0.62 * 0.85 * double(chars) + 2.0) * L.char_px;
    const double box_h = (1.9 * 0.85 * double(texts.size()) + 1.0) * L.char_px + 0.02 * vh;
    const PLINT corners[4] = {PL_POSITION_TOP | PL_POSITION_RIGHT, PL_POSITION_TOP | PL_POSITION_LEFT,
                              PL_POSITION_BOTTOM | PL_POSITION_RIGHT, PL_POSITION_BOTTOM | PL_POSITION_LEFT};
    double cost[4] = {0, 0, 0, 0};
    auto px = [&](double x) { return (x - w.x0) / (w.x1 - w.x0) * vw; };
    auto py = [&](double y) { return (w.y1 - y) / (w.y1 - w.y0) * vh; };  // from the top
    auto add = [&](double x, double y, double weight) {
        const bool right = x > vw - box_w, left = x < box_w, top = y < box_h, bottom = y > vh - box_h;
        cost[0] += weight * (top && right);
        cost[1] += weight * (top && left);
        cost[2] += weight * (bottom && right);
        cost[3] += weight * (bottom && left);
    };
    for (const PlotSeries& s : pn.series) {
        const size_t n = std::min(s.x.size(), s.y.size());
        const size_t stride = std::max<size_t>(1, n / 2000);
        for (size_t i = 0; i < n; i += stride)
            if (usable(s.x[i]) && usable(s.y[i])) add(px(s.x[i]), py(s.y[i]), double(stride));
    }
    for (const PlotMarker& m : pn.vlines)  // a marker's label runs down from the top
        if (usable(m.x) && !m.label.empty()) add(px(m.x), 0.5 * L.char_px, 50.0);
    for (size_t b = 0; b < pn.bars.values.size(); ++b)
        if (usable(pn.bars.values[b])) {
            const double top = py(std::max(pn.bars.values[b], 0.0)) - 1.5 * L.char_px;
            for (double y = std::max(0.0, top); y < vh; y += 0.05 * vh) add(px(double(b)), y, 20.0);
        }
    int best = 0;
    for (int k = 1; k < 4; ++k)
        if (cost[k] < cost[best] - 1e-9) best = k;
    return corners[best];
}

void draw_panel(const PlotPage& page, const Layout& L, size_t index, double mm_per_px) {
    const PlotPanel& pn = page.panels[index];
    const PlotRect r = area_px(page, L, index);
    plvpor(double(r.x0) / page.width_px, double(r.x1) / page.width_px, 1.0 - double(r.y1) / page.height_px,
           1.0 - double(r.y0) / page.height_px);

    const PanelWindow pw = panel_window(pn);
    const Window& w = pw.w;
    const double x0 = w.x0, x1 = w.x1, y0 = w.y0, y1 = w.y1;
    const bool bars = !pn.bars.values.empty();
    const size_t nbars = pn.bars.values.size();
    const bool any_data = pw.any_data;
    plwind(x0, x1, y0, y1);
    const double line_scale = std::max(1.0, L.char_px / 14.0);
    if (pn.grid) {
        plcol0(kGrid);
        plwidth(0.6 * line_scale);
        pllsty(1);
        plbox(bars ? "" : "g", 0.0, 0, "g", 0.0, 0);
    }

    if (bars) {
        set_colour(kFirstSeries, pn.bars.colour);
        for (size_t i = 0; i < nbars; ++i) {
            const double v = pn.bars.values[i];
            if (!usable(v)) continue;
            const double c = double(i), h = 0.36;
            const double base = std::clamp(0.0, y0, y1), top = std::clamp(v, y0, y1);
            PLFLT bx[4] = {c - h, c + h, c + h, c - h}, by[4] = {base, base, top, top};
            plcol0(kFirstSeries);
            plfill(4, bx, by);
            plcol0(kBarEdge);
            plwidth(line_scale);
            PLFLT ex[5] = {c - h, c - h, c + h, c + h, c - h}, ey[5] = {base, top, top, base, base};
            plline(5, ex, ey);
        }
    }

    // Vertical markers: dashed, their labels written upwards just right of the line, at the top.
    if (!pn.vlines.empty()) {
        plcol0(kMarker);
        plwidth(line_scale);
        pllsty(2);
        for (const PlotMarker& m : pn.vlines) {
            if (!usable(m.x) || m.x < x0 || m.x > x1) continue;
            PLFLT mx[2] = {m.x, m.x}, my[2] = {y0, y1};
            plline(2, mx, my);
        }
        pllsty(1);
        plschr(L.char_px * mm_per_px, 0.75);
        const double dx_world = 0.5 * L.char_px / std::max(1, r.x1 - r.x0) * (x1 - x0);
        const double dy_world = 0.4 * L.char_px / std::max(1, r.y1 - r.y0) * (y1 - y0);
        // Markers closer than a character share one label ("4,5"), written once.
        std::vector<PlotMarker> labelled;
        for (const PlotMarker& m : pn.vlines)
            if (usable(m.x) && m.x >= x0 && m.x <= x1 && !m.label.empty()) labelled.push_back(m);
        std::stable_sort(labelled.begin(), labelled.end(),
                         [](const PlotMarker& a, const PlotMarker& b) { return a.x < b.x; });
        const double merge_world = 0.9 * L.char_px / std::max(1, r.x1 - r.x0) * (x1 - x0);
        for (size_t i = 0; i < labelled.size();) {
            std::string text = labelled[i].label;
            size_t j = i + 1;
            for (; j < labelled.size() && labelled[j].x - labelled[j - 1].x < merge_world; ++j)
                text += "," + labelled[j].label;
            plptex(labelled[i].x + dx_world, y1 - dy_world, 0.0, 1.0, 1.0, plot_text(text).c_str());
            i = j;
        }
        plschr(L.char_px * mm_per_px, 1.0);
    }

    // Series, in their own colours (cmap0 slots from kFirstSeries + 1).
    std::vector<const PlotSeries*> legend;
    std::vector<PLINT> legend_colour;
    for (size_t k = 0; k < pn.series.size(); ++k) {
        const PlotSeries& s = pn.series[k];
        const int col = kFirstSeries + 1 + int(k);
        set_colour(col, s.colour);
        plcol0(col);
        plwidth(s.width * line_scale);
        pllsty(s.dashed ? 2 : 1);
        const size_t n = std::min(s.x.size(), s.y.size());
        const bool line = s.style != PlotSeries::Style::Points;
        if (line) draw_line(s, n, w);
        plssym(0.0, std::max(0.5, 0.5 * s.width) * line_scale);
        draw_points(s, n, w, /*isolated_only=*/s.style == PlotSeries::Style::Line);
        pllsty(1);
        if (!s.label.empty()) {
            legend.push_back(&s);
            legend_colour.push_back(col);
        }
    }

    // Axes and labels on top; tick labels horizontal, in tick_text's format.
    plcol0(kInk);
    plwidth(line_scale);
    TickLabels ticks;
    plslabelfunc(tick_label, &ticks);
    plbox(bars ? "bc" : "bcnsto", 0.0, 0, "bcnstvo", 0.0, 0);
    plslabelfunc(nullptr, nullptr);
    double x_label_disp = 3.2;
    if (bars) {
        // Category labels under the bars; staggered on two rows when they would collide.
        const double slot_px = double(r.x1 - r.x0) / (x1 - x0);
        size_t longest = 0;
        for (const std::string& s : pn.bars.labels) longest = std::max(longest, text_length(s));
        const double char_w_px = 0.62 * L.char_px;
        const bool stagger = double(longest) * char_w_px > 0.95 * slot_px && nbars > 1;
        const double shrink =
            std::clamp(slot_px * (stagger ? 1.9 : 0.95) / std::max(1.0, double(longest) * char_w_px), 0.55, 1.0);
        plschr(L.char_px * mm_per_px, shrink);
        for (size_t i = 0; i < nbars; ++i) {
            const double pos = (double(i) - x0) / (x1 - x0);
            const std::string label = i < pn.bars.labels.size() ? pn.bars.labels[i] : std::string();
            plmtex("b", ((stagger && i % 2) ? 2.9 : 1.5) / shrink, pos, 0.5, plot_text(label).c_str());
        }
        plschr(L.char_px * mm_per_px, 0.85);
        if (pn.bars.value_labels) {
            const double char_world = L.char_px / std::max(1, r.y1 - r.y0) * (y1 - y0);
            for (size_t i = 0; i < nbars; ++i) {
                const double v = pn.bars.values[i];
                const double top = std::clamp(usable(v) ? std::max(v, 0.0) : 0.0, y0, y1);
                plptex(double(i), top + 0.8 * char_world, 1.0, 0.0, 0.5, usable(v) ? fmt_g(v).c_str() : "n/a");
            }
        }
        plschr(L.char_px * mm_per_px, 1.0);
        x_label_disp = stagger ? 4.6 : 3.4;
    }
    plmtex("b", x_label_disp, 0.5, 0.5, plot_text(pn.x_label).c_str());
    plmtex("l", 0.62 * double(std::max<size_t>(1, ticks.widest_y)) + 1.6, 0.5, 0.5, plot_text(pn.y_label).c_str());
    plmtex("t", 1.2, 0.5, 0.5, plot_text(pn.title).c_str());
    if (!any_data) {
        plschr(L.char_px * mm_per_px, 1.2);
        plmtex("t", -3.0, 0.5, 0.5, "no data");
        plschr(L.char_px * mm_per_px, 1.0);
    }

    if (pn.legend && !legend.empty()) {
        const PLINT n = PLINT(legend.size());
        std::vector<std::string> texts;
        for (const PlotSeries* s : legend) texts.push_back(plot_text(s->label));
        std::vector<const char*> text_ptr, symbols;
        std::vector<PLINT> opts, ink(n, kInk), styles, box_col(n, 0), box_pat(n, 0), nsym(n, 3);
        std::vector<PLFLT> widths, box_scale(n, 1.0), box_width(n, 1.0), sym_scale;
        for (PLINT k = 0; k < n; ++k) {
            const PlotSeries& s = *legend[k];
            text_ptr.push_back(texts[k].c_str());
            symbols.push_back("•");
            opts.push_back((s.style != PlotSeries::Style::Points ? PL_LEGEND_LINE : 0) |
                           (s.style != PlotSeries::Style::Line ? PL_LEGEND_SYMBOL : 0));
            styles.push_back(s.dashed ? 2 : 1);
            widths.push_back(s.width * line_scale);
            sym_scale.push_back(std::max(0.5, 0.5 * s.width) * line_scale);
        }
        PLFLT lw = 0, lh = 0;
        plschr(L.char_px * mm_per_px, 1.0);
        pllegend(&lw, &lh, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
                 legend_corner(pn, w, r, L, texts) | PL_POSITION_INSIDE | PL_POSITION_VIEWPORT, 0.01, 0.02, 0.06,
                 0, kInk, 1, 0, 0, n, opts.data(), 0.8, 0.85, 1.9, 0.0, ink.data(), text_ptr.data(), box_col.data(),
                 box_pat.data(), box_scale.data(), box_width.data(), legend_colour.data(), styles.data(),
                 widths.data(), legend_colour.data(), sym_scale.data(), nsym.data(), symbols.data());
    }
}

// One page on the current (fresh) stream, from plinit to the last panel.
void draw_page(const std::string& path, const PlotPage& page) {
    plsdev("pngcairo");
    plsfnam(path.c_str());
    const std::string geometry = std::to_string(page.width_px) + "x" + std::to_string(page.height_px);
    plsetopt("geometry", geometry.c_str());
    plscmap0n(kFirstSeries + 1 + int([&] {
                  size_t n = 0;
                  for (const PlotPanel& p : page.panels) n = std::max(n, p.series.size());
                  return n;
              }()));
    plscolbg(255, 255, 255);
    plinit();
    // Colours after plinit (it loads the default map 0): 15 is white by default, which on white paper is invisible.
    plscol0(kInk, 20, 20, 26);
    plscol0(kGrid, 222, 222, 226);
    plscol0(kMarker, 120, 120, 128);
    plscol0(kBarEdge, 40, 50, 70);
    pladv(0);
    PLFLT mm_x0 = 0, mm_x1 = 0, mm_y0 = 0, mm_y1 = 0;
    plgspa(&mm_x0, &mm_x1, &mm_y0, &mm_y1);
    const double mm_per_px = (mm_x1 - mm_x0) / page.width_px;
    const Layout L = page_layout(page);
    plschr(L.char_px * mm_per_px, 1.0);
    if (!page.title.empty()) {
        plvpor(0.0, 1.0, 0.0, 1.0);
        plcol0(kInk);
        plschr(L.char_px * mm_per_px, 1.25);
        const double disp = -(L.title_px * 0.62) / (1.25 * L.char_px);
        plmtex("t", disp, 0.5, 0.5, plot_text(page.title).c_str());
        plschr(L.char_px * mm_per_px, 1.0);
    }
    for (size_t i = 0; i < page.panels.size(); ++i) draw_panel(page, L, i, mm_per_px);
}

}  // namespace

std::optional<PlotRect> plot_area_px(const PlotPage& page, size_t panel) {
    if (panel >= page.panels.size() || !check_page("", page).empty()) return std::nullopt;
    return area_px(page, page_layout(page), panel);
}

std::string write_plot_png(const std::string& path, const PlotPage& page) {
    if (path.empty()) return "plot: no output file named";
    if (std::string e = check_page(path, page); !e.empty()) return e;

    const std::lock_guard<std::mutex> lock(g_plot_mutex);
    if (!have_pngcairo())
        return path + ": PLplot's pngcairo device is missing (install Debian's plplot-driver-cairo)";
    // PLplot asks on stdin for another name when it cannot open the file, then
    // exits the process: open it here first so that never happens.
    if (std::FILE* f = std::fopen(path.c_str(), "wb")) std::fclose(f);
    else return path + ": cannot write the plot (does the folder exist and is it writable?)";

    std::string abort_message;
    // Whatever happens below (even an exception), the stream is ended and the handlers restored.
    struct StreamGuard {
        explicit StreamGuard(std::string* sink) {
            g_abort_message = sink;
            plsabort(on_plplot_abort);
            PLINT stream = 0;
            plmkstrm(&stream);
        }
        ~StreamGuard() {
            plend1();  // writes the file and frees the stream
            plsabort(nullptr);
            g_abort_message = nullptr;
        }
        StreamGuard(const StreamGuard&) = delete;
        StreamGuard& operator=(const StreamGuard&) = delete;
    };
    {
        const StreamGuard guard(&abort_message);
        draw_page(path, page);
    }
    if (!abort_message.empty()) return path + ": PLplot could not draw the plot: " + abort_message;
    return "";
}

}  // namespace traverse
