// make_dem: writes a synthetic terrain as a PNG16 DEM (OUT_PREFIX.png) and its
// descriptor (OUT_PREFIX.dem.json), centred on the site origin.
//
//   make_dem OUT_PREFIX --size N --cell M --kind {plane,hills,crater}
//            [--slope-deg D] [--seed S]
//
// plane:  a plane rising towards +x (east) at D degrees (default 0).
// hills:  a sum of smooth random bumps, scaled so the steepest slope is D
//         degrees (default 8).
// crater: gentle hills (a third of D) plus a bowl with a raised rim at the
//         centre whose steepest slope is D degrees (default 15).
// The bundled default terrain: make_dem site --size 401 --cell 0.1 --kind crater --slope-deg 15
#include "assets/dem_write.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;

int usage(const char* why) {
    if (why) std::fprintf(stderr, "make_dem: %s\n", why);
    std::fprintf(stderr,
                 "usage: make_dem OUT_PREFIX --size N --cell M --kind {plane,hills,crater} "
                 "[--slope-deg D] [--seed S]\n");
    return 2;
}

bool parse_double(const char* s, double* out) {
    char* end = nullptr;
    *out = std::strtod(s, &end);
    return end != s && *end == '\0' && std::isfinite(*out);
}

// Steepest slope of a grid in degrees (central differences).
double max_slope_deg(const traverse::DemGrid& g) {
    double worst = 0.0;
    for (int r = 1; r + 1 < g.height; ++r) {
        for (int c = 1; c + 1 < g.width; ++c) {
            auto z = [&](int rr, int cc) { return g.heights_m[size_t(rr) * size_t(g.width) + size_t(cc)]; };
            const double gx = (z(r, c + 1) - z(r, c - 1)) / (2 * g.cell_m);
            const double gy = (z(r - 1, c) - z(r + 1, c)) / (2 * g.cell_m);
            worst = std::max(worst, std::atan(std::hypot(gx, gy)) * 180.0 / kPi);
        }
    }
    return worst;
}

// Rescales heights about their minimum so the steepest slope is target_deg.
void scale_to_slope(traverse::DemGrid& g, double target_deg) {
    const double now = max_slope_deg(g);
    if (now <= 1e-9) return;
    const double k = std::tan(target_deg * kPi / 180.0) / std::tan(now * kPi / 180.0);
    for (double& z : g.heights_m) z *= k;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || argv[1][0] == '-') return usage("missing OUT_PREFIX");
    const std::string prefix = argv[1];
    int size = 0;
    double cell_m = 0.0, slope_deg = -1.0;
    unsigned seed = 1;
    std::string kind;
    for (int i = 2; i < argc; ++i) {
        const std::string a = argv[i];
        if (i + 1 >= argc) return usage(("missing value after " + a).c_str());
        const char* v = argv[++i];
        double d = 0.0;
        if (a == "--size" && parse_double(v, &d) && d >= 2 && d <= 30000 && d == std::floor(d)) size = int(d);
        else if (a == "--cell" && parse_double(v, &d) && d > 0) cell_m = d;
        else if (a == "--slope-deg" && parse_double(v, &d) && d >= 0 && d < 89) slope_deg = d;
        else if (a == "--seed" && parse_double(v, &d) && d >= 0 && d == std::floor(d)) seed = unsigned(d);
        else if (a == "--kind") kind = v;
        else return usage(("bad option or value: " + a + " " + v).c_str());
    }
    if (size == 0) return usage("--size N (2..30000) is required");
    if (cell_m <= 0) return usage("--cell M (metres, > 0) is required");
    if (kind != "plane" && kind != "hills" && kind != "crater") return usage("--kind must be plane, hills or crater");
    if (slope_deg < 0) slope_deg = kind == "plane" ? 0.0 : kind == "hills" ? 8.0 : 15.0;

    traverse::DemGrid g;
    g.width = g.height = size;
    g.cell_m = cell_m;
    const double half = 0.5 * (size - 1) * cell_m;
    g.origin_m = {-half, -half};
    g.heights_m.assign(size_t(size) * size_t(size), 0.0);
    auto x_of = [&](int c) { return -half + c * cell_m; };
    auto y_of = [&](int r) { return half - r * cell_m; };  // row 0 = north

    if (kind == "plane") {
        const double k = std::tan(slope_deg * kPi / 180.0);
        for (int r = 0; r < size; ++r)
            for (int c = 0; c < size; ++c) g.heights_m[size_t(r) * size_t(size) + size_t(c)] = k * x_of(c);
    } else {
        // Smooth random bumps with wavelengths of 1/8 to 1/2 of the site.
        std::mt19937 rng(seed);
        std::uniform_real_distribution<double> u(0.0, 1.0);
        const double extent = 2 * half;
        struct Bump {
            double x, y, sigma, amp;
        };
        std::vector<Bump> bumps;
        for (int i = 0; i < 24; ++i)
            bumps.push_back({(u(rng) - 0.5) * extent * 1.2, (u(rng) - 0.5) * extent * 1.2,
                             extent * (0.06 + 0.16 * u(rng)), u(rng) * 2.0 - 0.7});
        for (int r = 0; r < size; ++r) {
            for (int c = 0; c < size; ++c) {
                double z = 0.0;
                for (const Bump& b : bumps) {
                    const double d2 = (x_of(c) - b.x) * (x_of(c) - b.x) + (y_of(r) - b.y) * (y_of(r) - b.y);
                    z += b.amp * std::exp(-d2 / (2 * b.sigma * b.sigma));
                }
                g.heights_m[size_t(r) * size_t(size) + size_t(c)] = z;
            }
        }
        scale_to_slope(g, kind == "hills" ? slope_deg : slope_deg / 3.0);
        if (kind == "crater") {
            // Bowl of radius R (a sixth of the site) with a rim: a profile
            // depth * (rho^2 - 1) inside, decaying exponentially outside, then
            // scaled so its steepest slope is slope_deg.
            const double R = extent / 6.0;
            std::vector<double> crater(g.heights_m.size());
            for (int r = 0; r < size; ++r) {
                for (int c = 0; c < size; ++c) {
                    const double rho = std::hypot(x_of(c), y_of(r)) / R;
                    crater[size_t(r) * size_t(size) + size_t(c)] =
                        rho < 1.0 ? rho * rho - 1.0 + 0.35 : 0.35 * std::exp(-3.0 * (rho - 1.0));
                }
            }
            traverse::DemGrid cg = g;
            cg.heights_m = crater;
            scale_to_slope(cg, slope_deg);
            for (size_t i = 0; i < g.heights_m.size(); ++i) g.heights_m[i] += cg.heights_m[i];
        }
    }

    std::string error;
    if (!traverse::write_dem(prefix, g, &error)) {
        std::fprintf(stderr, "make_dem: %s\n", error.c_str());
        return 1;
    }
    const auto [lo, hi] = std::minmax_element(g.heights_m.begin(), g.heights_m.end());
    std::printf("wrote %s.png and %s.dem.json: %d x %d cells of %.3g m (%.1f x %.1f m), z %.2f..%.2f m, "
                "steepest slope %.1f deg\n",
                prefix.c_str(), prefix.c_str(), size, size, cell_m, 2 * half, 2 * half, *lo, *hi, max_slope_deg(g));
    return 0;
}
