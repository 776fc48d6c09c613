// make_truth: a synthetic "truth" generator. It drives a MER-class
// rocker-bogie rover through an ARC / TURN sequence over a terrain with chosen
// (hidden) physical effects and visual-odometry noise, and writes a scenario,
// its terrain and the telemetry a rover would have reported, so that
// `traverse compare / diagnose / fit` can be proven on data whose effects the
// code under test never saw.
//
//   make_truth CASE.json --out DIR [--seed N] [--quiet]
//
// Outputs (formats: ../shared/spec/formats.md):
//   DIR/scenario.json       rover "mer", start, terrain, sequence, materials (no "model")
//   DIR/terrain.dem.json    + DIR/heights.png: a PNG16 DEM (synthetic kinds), or the
//                           scenario points at the case's GeoTIFF itself
//   DIR/drive.seq           the sequence
//   DIR/materials.geojson   when the case has materials
//   DIR/telemetry.csv       measured poses (noise and outliers added)
//   DIR/truth.csv           the same rows without noise or outliers
//   DIR/truth.json          the injected effects and noise, the noise-free end of every command
//
// INDEPENDENCE. This is deliberately a second implementation of the rover
// kinematics, sharing no physics with sim/ (no effects, settle or rehearsal
// code): its own terrain heights, its own rover pose model, its own
// integrator and step sizes (5 mm, 0.25 deg against Traverse's 1 cm, 0.5 deg),
// its own command parser. It uses only the PNG16 writer (assets/dem_write),
// nlohmann-json, Eigen (a 3 x 3 solve) and GDAL (reading a GeoTIFF).
//
// THE ROVER. MER geometry from assets/data/rovers/mer.json, read here with
// nlohmann-json: the six wheel centres in the rover frame, the wheel radius,
// the drive speed and the turn rate. The pose for a horizontal (x, y, yaw):
// the ground heights under the six wheels (at the wheel centres' horizontal
// positions moved by r * n_xy, where a spherical wheel of radius r touches a
// plane of normal n), a least-squares plane z = a + gx (X - x) + gy (Y - y)
// through those six contact points, the chassis z axis its normal; pitch =
// elevation of the chassis x axis (nose up +), roll from the chassis y axis
// (right side down +), intrinsic Z-Y-X as formats.md; the rover frame origin
// (midway between the middle wheel centres) at the plane height plus
// r / cos(tilt) (the wheel-centre plane). The wheel positions depend on the
// attitude, so the fit is iterated to a fixed point. There is no rocker or
// bogie: on curved ground this plane differs slightly from a settled
// rocker-bogie's chassis (the kinematic-agreement test measures how much).
//
// THE MOTION. ARC length L (radius R, + = left): the wheels drive L along the
// surface. Per step of commanded wheel distance ds: a turn of dir * ds / R about
// the chassis normal (the radius is in the rover's plane), i.e. a heading change
// dyaw with cos(roll) cos(pitch) dyaw + sin(roll) dpitch = dir * ds / R (on a
// plane dir * ds / R * cos(roll) / cos(pitch); a straight ARC keeps its heading),
// horizontal advance ds * cos(slope along the heading) (pitch), as a chord of
// the step's circle in the mid-step heading. TURN by=a rotates in place about
// the rover origin by a; TURN heading=h turns the shortest way to h and ends
// exactly there whatever the turn slip (the rover closes the loop on its IMU
// heading). Integration: the explicit midpoint rule (the step's motion is
// evaluated at the half-step state), ds <= 5 mm, turn steps <= 0.25 deg, steps
// ending exactly on every telemetry row.
//
// THE EFFECTS (parameters named as in docs/effects.md). Per step, first the
// scale factors (what the wheels achieve), then the additive terms:
//   odometry_scale {scale}      ARC: distance and heading change x scale
//   material_slip {<mat>: loss} ARC: x (1 - loss) while the rover origin is in a
//                               polygon of that material (later polygons win;
//                               outside all: "default")
//   wheel_slip {alpha}          ARC: x (1 - alpha * sigma(theta)), theta the slope
//                               along the direction of travel (uphill +, deg),
//                               sigma(t) = S(0) + sign(t) (S(|t|) - S(0))
//   turn_slip {fraction, per_deg} TURN: each step achieves (1 - fraction - per_deg * tilt_deg)
//   rate target=turn            TURN: each step x (1 + k * variable)
//   downslope_slide {beta}      ARC and TURN: a slide of beta * S(tilt) m per m of
//                               wheel travel down the fall line of the wheel
//                               plane, in that plane: horizontally
//                               beta * S(tilt) * cos(tilt) * travel along the
//                               horizontal down-slope direction. Wheel travel in
//                               a turn: |angle| x mean horizontal wheel distance
//                               from the rover origin.
//   yaw_drift {k}               ARC: heading change k * side_deg * |ds| * dir degrees,
//                               side_deg = side-slope angle, + when the down-slope
//                               side is on the rover's left (the leading end
//                               swings downhill for k > 0)
//   rate target=along|lateral|yaw  ARC: + k * variable * |ds| along the direction of
//                               travel (m) / to the left (m) / CCW heading (rad)
// S is the slip table (default {0,5,10,15,20,25,30} deg -> {0,.03,.10,.15,.20,.30,.45},
// linear, clamped); an effect may give its own "table". Slopes come from the
// wheel plane's gradient g: tilt = atan|g|, slope along a horizontal unit u =
// atan(g . u), slope_across = atan(g . left) (+ = left side higher).
//
// THE CASE FILE (JSON; unknown keys are errors):
//   {"terrain": {"kind": "flat|ramp|crater|plains|hills", ...} | {"geotiff": "dem.tif", "crop_m": [x0,y0,x1,y1]},
//    "start": {"x": 0, "y": 0, "yaw_deg": 0},
//    "sequence": ["ARC length=5", "ARC length=3 radius=-4", "TURN by=30", "TURN heading=90"],
//    "materials": [{"material": "sand", "polygon": [[x,y], ...]}],
//    "effects": [{"effect": "downslope_slide", "params": {"beta": 0.5}}, ...,
//                {"effect": "rate", "target": "yaw", "variable": "curvature", "k": -0.2}],
//    "noise": {"position_m": 0.01, "heading_deg": 0.15, "attitude_deg": 0, "seed": 7},
//    "row_spacing_m": 0.1, "row_spacing_deg": 2,
//    "outliers": [{"row": 120, "offset_m": [1000, 0, 0], "offset_deg": 0}]}
// Terrain parameters and defaults: docs/truth-generator.md.
//
// Exit codes: 0 written, 2 bad usage, a bad case file or a drive the terrain
// cannot carry (errors name the case file and the JSON path), 1 an output
// could not be written.
#include "assets/dem_write.hpp"

#include <Eigen/Dense>
#include <cpl_error.h>
#include <gdal.h>
#include <nlohmann/json.hpp>
#include <ogr_srs_api.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#ifndef TRAVERSE_ASSETS_DIR
#define TRAVERSE_ASSETS_DIR "assets/data"
#endif

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kStepM = 0.005;                 // integration step along the surface
constexpr double kStepRad = 0.25 / kDegPerRad;   // integration step of a turn
constexpr double kMaxArcM = 1000.0;
constexpr double kMaxTurnDeg = 3600.0;
constexpr int kMaxGridSide = 4000;  // cells per side: 16M cells, within what Traverse loads (8 GiB)

double deg2rad(double d) { return d / kDegPerRad; }
double rad2deg(double r) { return r * kDegPerRad; }
double wrap_rad(double a) {
    a = std::remainder(a, 2.0 * kPi);
    return a <= -kPi ? a + 2.0 * kPi : a;
}

// A problem with the case (or the drive it asks for): the JSON path and a sentence.
struct CaseError {
    std::string where;    // JSON pointer, "" when about the case as a whole
    std::string message;
};

[[noreturn]] void fail(std::string where, std::string message) { throw CaseError{std::move(where), std::move(message)}; }

// ------------------------------------------------------------------ JSON ----

std::string type_name(const Json& j) {
    if (j.is_null()) return "null";
    if (j.is_boolean()) return "a boolean";
    if (j.is_number()) return "a number";
    if (j.is_string()) return "a string";
    if (j.is_array()) return "an array";
    return "an object";
}

double number_at(const Json& j, const std::string& where, const char* what) {
    if (!j.is_number() || !std::isfinite(j.get<double>()))
        fail(where, std::string("expected ") + what + ", found " + (j.is_number() ? j.dump() : type_name(j)));
    return j.get<double>();
}

double number_in(const Json& j, const std::string& where, double lo, double hi, const char* what) {
    const double v = number_at(j, where, what);
    if (v < lo || v > hi) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "%s must be in %g..%g, got %g", what, lo, hi, v);
        fail(where, buf);
    }
    return v;
}

void only_keys(const Json& obj, const std::string& where, std::initializer_list<const char*> known) {
    if (!obj.is_object()) fail(where.empty() ? "/" : where, "expected a JSON object, found " + type_name(obj));
    for (const auto& item : obj.items()) {
        bool ok = false;
        std::string list;
        for (const char* k : known) {
            ok = ok || item.key() == k;
            list += std::string(list.empty() ? "" : ", ") + k;
        }
        if (!ok) fail(where + "/" + item.key(), "unknown key '" + item.key() + "' (expected one of: " + list + ")");
    }
}

std::array<double, 2> point_at(const Json& j, const std::string& where) {
    if (!j.is_array() || j.size() != 2) fail(where, "expected a point [x, y] in metres, found " + j.dump());
    return {number_at(j[0], where + "/0", "a number (metres)"), number_at(j[1], where + "/1", "a number (metres)")};
}

// ----------------------------------------------------------------- rover ----

// The MER geometry this generator needs (rover frame: x forward, y left, z up).
struct RoverGeometry {
    std::array<Eigen::Vector3d, 6> wheel_centre_m;  // lf, lm, lr, rf, rm, rr at rest
    double wheel_radius_m = 0.0;
    double drive_speed_mps = 0.0;
    double turn_rate_radps = 0.0;
};

RoverGeometry load_mer(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open the MER rover file");
    Json j;
    try {
        j = Json::parse(in);
        RoverGeometry g;
        const Json& wheels = j.at("wheels");
        if (!wheels.is_array() || wheels.size() != 6) throw std::runtime_error("expected 6 wheels");
        for (size_t i = 0; i < 6; ++i) {
            const Json& c = wheels[i].at("centre_m");
            g.wheel_centre_m[i] = {c.at(0).get<double>(), c.at(1).get<double>(), c.at(2).get<double>()};
        }
        g.wheel_radius_m = j.at("wheel_radius_m").get<double>();
        g.drive_speed_mps = j.at("drive_speed_mps").get<double>();
        g.turn_rate_radps = deg2rad(j.at("turn_rate_deg_s").get<double>());
        if (!(g.wheel_radius_m > 0 && g.drive_speed_mps > 0 && g.turn_rate_radps > 0))
            throw std::runtime_error("non-positive radius, speed or turn rate");
        return g;
    } catch (const std::exception& e) {
        throw std::runtime_error(path + ": cannot read the MER geometry: " + e.what());
    }
}

// --------------------------------------------------------------- terrain ----

// A height field: z(x, y) or nothing (off the terrain or a hole).
class Surface {
public:
    virtual ~Surface() = default;
    virtual std::optional<double> height_m(double x_m, double y_m) const = 0;
};

// The synthetic kinds, analytic.
class AnalyticSurface : public Surface {
public:
    explicit AnalyticSurface(std::function<double(double, double)> f) : f_(std::move(f)) {}
    std::optional<double> height_m(double x_m, double y_m) const override { return f_(x_m, y_m); }

private:
    std::function<double(double, double)> f_;
};

// A raster of cell-centre heights, x(c) = x0 + c dx, y(r) = y0 + r dy (row 0
// first), NaN = missing; heights between centres by bilinear interpolation.
class GridSurface : public Surface {
public:
    int cols = 0, rows = 0;
    double x0_m = 0, y0_m = 0, dx_m = 1, dy_m = -1;
    std::vector<double> z_m;

    std::optional<double> height_m(double x_m, double y_m) const override {
        const double u = (x_m - x0_m) / dx_m, v = (y_m - y0_m) / dy_m;
        if (!(u >= 0 && v >= 0 && u <= cols - 1 && v <= rows - 1)) return std::nullopt;
        const int c = std::min(int(u), cols - 2), r = std::min(int(v), rows - 2);
        const double fu = u - c, fv = v - r;
        const double z00 = at(r, c), z01 = at(r, c + 1), z10 = at(r + 1, c), z11 = at(r + 1, c + 1);
        const double z = (1 - fv) * ((1 - fu) * z00 + fu * z01) + fv * ((1 - fu) * z10 + fu * z11);
        if (std::isnan(z)) return std::nullopt;
        return z;
    }

private:
    double at(int r, int c) const { return z_m[size_t(r) * size_t(cols) + size_t(c)]; }
};

// Deterministic uniform [0, 1) from a 64-bit engine (the std distributions
// are not specified bit-identically across libraries).
double uniform01(std::mt19937_64& rng) { return double(rng() >> 11) * 0x1.0p-53; }

struct Wave {
    double kx, ky, amp_m, phase;
};

// Sum of n plane waves with wavelengths in [lo, hi], random directions and
// phases, equal slope amplitudes, scaled so that the steepest slope within
// 50 m of the site origin (sampled every 0.25 m) is slope_deg.
std::vector<Wave> waves(int n, double lo_m, double hi_m, double slope_deg, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<Wave> w;
    for (int i = 0; i < n; ++i) {
        const double lambda = lo_m + (hi_m - lo_m) * uniform01(rng);
        const double dir = 2 * kPi * uniform01(rng);
        const double phase = 2 * kPi * uniform01(rng);
        const double k = 2 * kPi / lambda;
        w.push_back({k * std::cos(dir), k * std::sin(dir), 1.0 / k, phase});
    }
    double steepest = 0;
    for (double y = -50; y <= 50; y += 0.25)
        for (double x = -50; x <= 50; x += 0.25) {
            double gx = 0, gy = 0;
            for (const Wave& v : w) {
                const double c = v.amp_m * std::cos(v.kx * x + v.ky * y + v.phase);
                gx += c * v.kx;
                gy += c * v.ky;
            }
            steepest = std::max(steepest, std::hypot(gx, gy));
        }
    const double scale = steepest > 0 ? std::tan(deg2rad(slope_deg)) / steepest : 0.0;
    for (Wave& v : w) v.amp_m *= scale;
    return w;
}

// What the case says about the terrain.
struct TerrainSpec {
    std::string kind;  // flat, ramp, crater, plains, hills, geotiff
    Json params;       // the case's terrain object, defaults filled in (for truth.json)
    std::function<double(double, double)> analytic;
    double cell_m = 0.05;
    double margin_m = 3.0;
    std::optional<std::array<double, 4>> extent_m;  // x0, y0, x1, y1
    std::string geotiff_path;                       // absolute
    std::unique_ptr<GridSurface> geotiff;
};

// The crater's radial slope profile: 0 on the floor, a cosine taper up to
// tan(wall) over taper_m, constant over the wall band, a taper down, 0 outside.
// Returns the height (integral of the slope from the centre).
struct CraterProfile {
    double a_m, t_m, w_m, tan_wall;  // floor edge, taper width, band width, wall gradient

    double z_of_r(double r) const {
        // Integral of a rising taper over [0, s]: T/2 (s - t/pi sin(pi s / t)).
        auto rise = [&](double s) { return 0.5 * tan_wall * (s - t_m / kPi * std::sin(kPi * s / t_m)); };
        auto fall = [&](double s) { return 0.5 * tan_wall * (s + t_m / kPi * std::sin(kPi * s / t_m)); };
        double s = r - a_m;
        if (s <= 0) return 0.0;
        if (s < t_m) return rise(s);
        double z = rise(t_m);
        s -= t_m;
        if (s < w_m) return z + tan_wall * s;
        z += tan_wall * w_m;
        s -= w_m;
        if (s < t_m) return z + fall(s);
        return z + fall(t_m);
    }
};

TerrainSpec parse_terrain(const Json& t, const fs::path& case_dir) {
    TerrainSpec spec;
    const std::string W = "/terrain";
    if (!t.is_object()) fail(W, "expected an object {\"kind\": ...} or {\"geotiff\": ...}, found " + type_name(t));
    auto num = [&](const char* key, double def, double lo, double hi, const char* what) {
        if (!t.contains(key)) {
            spec.params[key] = def;
            return def;
        }
        const double v = number_in(t[key], W + "/" + key, lo, hi, what);
        spec.params[key] = v;
        return v;
    };
    auto grid_options = [&] {
        spec.cell_m = num("cell_m", 0.05, 0.005, 1.0, "the DEM cell size (metres)");
        spec.margin_m = num("margin_m", 3.0, 1.5, 100.0, "the margin around the drive (metres)");
        if (t.contains("extent_m")) {
            const Json& e = t["extent_m"];
            if (!e.is_array() || e.size() != 4) fail(W + "/extent_m", "expected [x0, y0, x1, y1] in metres, found " + e.dump());
            std::array<double, 4> v{};
            for (size_t i = 0; i < 4; ++i) v[i] = number_at(e[i], W + "/extent_m/" + std::to_string(i), "a number (metres)");
            if (!(v[0] < v[2] && v[1] < v[3])) fail(W + "/extent_m", "expected x0 < x1 and y0 < y1, got " + e.dump());
            spec.extent_m = v;
            spec.params["extent_m"] = e;
        }
    };

    if (t.contains("geotiff")) {
        only_keys(t, W, {"geotiff", "crop_m"});
        if (!t["geotiff"].is_string() || t["geotiff"].get<std::string>().empty())
            fail(W + "/geotiff", "expected the path of a GeoTIFF DEM, found " + type_name(t["geotiff"]));
        spec.kind = "geotiff";
        fs::path p = t["geotiff"].get<std::string>();
        if (p.is_relative()) p = case_dir / p;
        std::error_code ec;
        spec.geotiff_path = fs::weakly_canonical(p, ec).string();
        if (ec || !fs::is_regular_file(spec.geotiff_path)) fail(W + "/geotiff", "the GeoTIFF \"" + p.string() + "\" was not found");
        spec.params["geotiff"] = spec.geotiff_path;
        if (t.contains("crop_m")) {
            const Json& e = t["crop_m"];
            if (!e.is_array() || e.size() != 4) fail(W + "/crop_m", "expected [x0, y0, x1, y1] in metres, found " + e.dump());
            std::array<double, 4> v{};
            for (size_t i = 0; i < 4; ++i) v[i] = number_at(e[i], W + "/crop_m/" + std::to_string(i), "a number (metres)");
            if (!(v[0] < v[2] && v[1] < v[3])) fail(W + "/crop_m", "expected x0 < x1 and y0 < y1, got " + e.dump());
            spec.extent_m = v;
            spec.params["crop_m"] = e;
        }
        return spec;
    }
    if (!t.contains("kind")) fail(W + "/kind", "missing: expected \"kind\": flat, ramp, crater, plains or hills (or \"geotiff\": path)");
    if (!t["kind"].is_string()) fail(W + "/kind", "expected a string, found " + type_name(t["kind"]));
    spec.kind = t["kind"].get<std::string>();
    spec.params["kind"] = spec.kind;
    if (spec.kind == "flat") {
        only_keys(t, W, {"kind", "z_m", "cell_m", "margin_m", "extent_m"});
        const double z0 = num("z_m", 0.0, -1e4, 1e4, "the height (metres)");
        spec.analytic = [z0](double, double) { return z0; };
    } else if (spec.kind == "ramp") {
        only_keys(t, W, {"kind", "slope_deg", "uphill_deg", "cell_m", "margin_m", "extent_m"});
        const double g = std::tan(deg2rad(num("slope_deg", 15.0, 0.0, 35.0, "the ramp slope (degrees)")));
        const double u = deg2rad(num("uphill_deg", 0.0, -360.0, 360.0, "the uphill direction (degrees CCW from east)"));
        spec.analytic = [g, cu = std::cos(u), su = std::sin(u)](double x, double y) { return g * (x * cu + y * su); };
    } else if (spec.kind == "crater") {
        only_keys(t, W, {"kind", "centre", "radius_m", "wall_deg", "wall_width_m", "taper_m", "cell_m", "margin_m", "extent_m"});
        std::array<double, 2> c{0, 0};
        if (t.contains("centre")) c = point_at(t["centre"], W + "/centre");
        spec.params["centre"] = {c[0], c[1]};
        const double radius = num("radius_m", 10.0, 1.0, 1000.0, "the wall's mid radius (metres)");
        const double wall = num("wall_deg", 20.0, 1.0, 35.0, "the wall slope (degrees)");
        const double width = num("wall_width_m", 6.0, 0.0, 1000.0, "the width of the constant-slope band (metres)");
        const double taper = num("taper_m", 2.0, 0.5, 100.0, "the width of each smooth transition (metres)");
        const double a = radius - 0.5 * width - taper;
        if (a < 0) fail(W + "/radius_m", "the crater floor would have a negative radius: radius_m must be at least wall_width_m / 2 + taper_m");
        CraterProfile prof{a, taper, width, std::tan(deg2rad(wall))};
        spec.analytic = [prof, c](double x, double y) { return prof.z_of_r(std::hypot(x - c[0], y - c[1])); };
    } else if (spec.kind == "plains" || spec.kind == "hills") {
        only_keys(t, W, {"kind", "slope_deg", "wavelength_m", "seed", "cell_m", "margin_m", "extent_m"});
        const bool plains = spec.kind == "plains";
        const double slope = num("slope_deg", plains ? 4.0 : 12.0, 0.0, 30.0, "the steepest slope within 50 m of the origin (degrees)");
        std::array<double, 2> wl = plains ? std::array<double, 2>{8.0, 30.0} : std::array<double, 2>{15.0, 50.0};
        if (t.contains("wavelength_m")) {
            wl = point_at(t["wavelength_m"], W + "/wavelength_m");
            if (!(wl[0] >= 3.0 && wl[0] <= wl[1] && wl[1] <= 1e4))
                fail(W + "/wavelength_m", "expected [shortest, longest] with 3 <= shortest <= longest (metres)");
        }
        spec.params["wavelength_m"] = {wl[0], wl[1]};
        const double seed = num("seed", 1.0, 0.0, 1e15, "the terrain seed (an integer)");
        if (seed != std::floor(seed)) fail(W + "/seed", "expected an integer");
        const auto w = waves(plains ? 6 : 5, wl[0], wl[1], slope, uint64_t(seed));
        spec.analytic = [w](double x, double y) {
            double z = 0;
            for (const Wave& v : w) z += v.amp_m * std::sin(v.kx * x + v.ky * y + v.phase);
            return z;
        };
    } else {
        fail(W + "/kind", "unknown terrain kind '" + spec.kind + "' (expected flat, ramp, crater, plains or hills)");
    }
    grid_options();
    return spec;
}

// Reads a north-up GeoTIFF (the window covering crop, or all of it) into a
// grid of cell-centre heights; nodata cells become NaN.
std::unique_ptr<GridSurface> read_geotiff(const std::string& path, const std::optional<std::array<double, 4>>& crop) {
    GDALAllRegister();
    CPLPushErrorHandler(CPLQuietErrorHandler);
    std::unique_ptr<void, void (*)(void*)> ds(GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr),
                                              [](void* h) {
                                                  if (h) GDALClose(h);
                                              });
    CPLPopErrorHandler();
    const std::string W = "/terrain/geotiff";
    if (!ds) fail(W, "cannot open \"" + path + "\" as a GeoTIFF");
    if (GDALGetRasterCount(ds.get()) < 1) fail(W, "the GeoTIFF has no raster band");
    double gt[6];
    if (GDALGetGeoTransform(ds.get(), gt) != CE_None) fail(W, "the GeoTIFF has no geotransform");
    if (gt[2] != 0 || gt[4] != 0 || gt[1] == 0 || gt[5] == 0) fail(W, "the GeoTIFF is not a north-up grid");
    if (OGRSpatialReferenceH srs = GDALGetSpatialRef(ds.get()); srs && OSRIsGeographic(srs))
        fail(W, "the GeoTIFF is in a geographic (latitude/longitude) CRS; Traverse needs projected metres");
    const int cols = GDALGetRasterXSize(ds.get()), rows = GDALGetRasterYSize(ds.get());
    // Cell-centre coordinates of the full raster.
    const double x0 = gt[0] + 0.5 * gt[1], y0 = gt[3] + 0.5 * gt[5];
    int c0 = 0, r0 = 0, c1 = cols - 1, r1 = rows - 1;
    if (crop) {
        auto col_of = [&](double x) { return (x - x0) / gt[1]; };
        auto row_of = [&](double y) { return (y - y0) / gt[5]; };
        const double ca = col_of((*crop)[0]), cb = col_of((*crop)[2]);
        const double ra = row_of((*crop)[1]), rb = row_of((*crop)[3]);
        c0 = std::max(0, int(std::floor(std::min(ca, cb))) - 1);
        c1 = std::min(cols - 1, int(std::ceil(std::max(ca, cb))) + 1);
        r0 = std::max(0, int(std::floor(std::min(ra, rb))) - 1);
        r1 = std::min(rows - 1, int(std::ceil(std::max(ra, rb))) + 1);
        if (c1 - c0 < 1 || r1 - r0 < 1) fail("/terrain/crop_m", "the crop does not overlap the GeoTIFF");
    }
    if (uint64_t(c1 - c0 + 1) * uint64_t(r1 - r0 + 1) > uint64_t(kMaxGridSide) * kMaxGridSide)
        fail(W, "the GeoTIFF is too large to read whole; give \"crop_m\"");
    auto g = std::make_unique<GridSurface>();
    g->cols = c1 - c0 + 1;
    g->rows = r1 - r0 + 1;
    g->dx_m = gt[1];
    g->dy_m = gt[5];
    g->x0_m = x0 + c0 * gt[1];
    g->y0_m = y0 + r0 * gt[5];
    g->z_m.resize(size_t(g->cols) * size_t(g->rows));
    GDALRasterBandH band = GDALGetRasterBand(ds.get(), 1);
    if (GDALRasterIO(band, GF_Read, c0, r0, g->cols, g->rows, g->z_m.data(), g->cols, g->rows, GDT_Float64, 0, 0) != CE_None)
        fail(W, "cannot read band 1 of the GeoTIFF");
    int has_nodata = 0;
    const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
    for (double& z : g->z_m)
        if (!std::isfinite(z) || (has_nodata && z == nodata)) z = std::numeric_limits<double>::quiet_NaN();
    return g;
}

// ------------------------------------------------------------- commands ----

struct Cmd {
    bool arc = true;
    double length_m = 0;                                       // ARC, signed
    double radius_m = std::numeric_limits<double>::infinity(); // ARC, + = left
    bool absolute = false;                                     // TURN heading= (else by=)
    double angle_rad = 0;                                      // TURN
    std::string text;                                          // as written to drive.seq
};

std::string number_text(double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

// One command string: `ARC length=L [radius=R]`, `TURN heading=H | by=A`,
// keywords case-insensitive, `#` comments.
Cmd parse_command(std::string s, const std::string& where) {
    if (const size_t hash = s.find('#'); hash != std::string::npos) s.resize(hash);
    std::istringstream in(s);
    std::vector<std::string> tok;
    for (std::string w; in >> w;) tok.push_back(w);
    auto lower = [](std::string v) {
        for (char& ch : v) ch = char(std::tolower(static_cast<unsigned char>(ch)));
        return v;
    };
    if (tok.empty()) fail(where, "empty command: expected ARC length=... or TURN heading=|by=...");
    const std::string kw = lower(tok[0]);
    if (kw != "arc" && kw != "turn") fail(where, "unknown command '" + tok[0] + "' (expected ARC or TURN)");
    std::map<std::string, double> kv;
    for (size_t i = 1; i < tok.size(); ++i) {
        const size_t eq = tok[i].find('=');
        if (eq == std::string::npos) fail(where, "expected key=value, found '" + tok[i] + "'");
        const std::string key = lower(tok[i].substr(0, eq)), val = tok[i].substr(eq + 1);
        char* end = nullptr;
        const double v = std::strtod(val.c_str(), &end);
        if (val.empty() || *end != '\0' || !std::isfinite(v)) fail(where, "'" + key + "' needs a finite number, found '" + val + "'");
        if (kv.count(key)) fail(where, "'" + key + "' given twice");
        kv[key] = v;
    }
    Cmd c;
    if (kw == "arc") {
        for (const auto& [k, v] : kv)
            if (k != "length" && k != "radius") fail(where, "unknown parameter '" + k + "' for ARC (expected length, radius)");
        if (!kv.count("length")) fail(where, "ARC needs length=");
        c.length_m = kv["length"];
        if (std::abs(c.length_m) > kMaxArcM) fail(where, "ARC length beyond 1000 m");
        if (kv.count("radius")) {
            c.radius_m = kv["radius"];
            if (std::abs(c.radius_m) < 0.05) fail(where, "ARC radius must be at least 0.05 m in size");
        }
        c.text = "ARC length=" + number_text(c.length_m) + (kv.count("radius") ? " radius=" + number_text(c.radius_m) : "");
    } else {
        c.arc = false;
        for (const auto& [k, v] : kv)
            if (k != "heading" && k != "by") fail(where, "unknown parameter '" + k + "' for TURN (expected heading or by)");
        if (kv.count("heading") == kv.count("by")) fail(where, "TURN needs exactly one of heading= or by=");
        c.absolute = kv.count("heading") > 0;
        const double deg = c.absolute ? kv["heading"] : kv["by"];
        if (std::abs(deg) > kMaxTurnDeg) fail(where, "TURN angle beyond 3600 degrees");
        c.angle_rad = deg2rad(deg);
        c.text = std::string("TURN ") + (c.absolute ? "heading=" : "by=") + number_text(deg);
    }
    return c;
}

// -------------------------------------------------------------- effects ----

struct SlipTable {
    std::vector<double> tilt_deg{0, 5, 10, 15, 20, 25, 30};
    std::vector<double> slip{0, 0.03, 0.10, 0.15, 0.20, 0.30, 0.45};

    double at(double deg) const {
        if (deg <= tilt_deg.front()) return slip.front();
        if (deg >= tilt_deg.back()) return slip.back();
        size_t i = 1;
        while (tilt_deg[i] < deg) ++i;
        const double f = (deg - tilt_deg[i - 1]) / (tilt_deg[i] - tilt_deg[i - 1]);
        return slip[i - 1] + f * (slip[i] - slip[i - 1]);
    }
    double signed_at(double deg) const {  // sigma(theta)
        const double s0 = at(0.0);
        return s0 + (deg > 0 ? 1.0 : deg < 0 ? -1.0 : 0.0) * (at(std::abs(deg)) - s0);
    }
};

enum class RateTarget { Along, Lateral, Yaw, Turn };

struct Effect {
    std::string name;  // catalogue name or "rate"
    std::map<std::string, double> params;
    SlipTable table;
    bool has_table = false;
    RateTarget target = RateTarget::Along;  // rate
    std::string variable;                   // rate
    double k = 0;                           // rate
    Json as_json;                           // for truth.json, defaults filled in
};

const char* const kRateVariables[] = {"const", "curvature", "slope_across", "slope_along", "tilt", "downslope_dir",
                                      "slope_across_rad", "slope_along_rad", "tilt_rad", "downslope_dir_rad",
                                      "speed", "direction", "distance", "total_distance"};

SlipTable parse_table(const Json& t, const std::string& where) {
    only_keys(t, where, {"tilt_deg", "slip"});
    SlipTable s;
    if (!t.contains("tilt_deg") || !t.contains("slip")) fail(where, "a table needs \"tilt_deg\" and \"slip\" arrays");
    const Json &a = t["tilt_deg"], &b = t["slip"];
    if (!a.is_array() || !b.is_array() || a.size() != b.size() || a.size() < 2)
        fail(where, "\"tilt_deg\" and \"slip\" must be arrays of the same length, at least 2");
    s.tilt_deg.clear();
    s.slip.clear();
    for (size_t i = 0; i < a.size(); ++i) {
        s.tilt_deg.push_back(number_in(a[i], where + "/tilt_deg/" + std::to_string(i), 0, 90, "a tilt (degrees)"));
        s.slip.push_back(number_in(b[i], where + "/slip/" + std::to_string(i), -1, 1, "a slip fraction"));
        if (i > 0 && !(s.tilt_deg[i] > s.tilt_deg[i - 1])) fail(where + "/tilt_deg", "tilts must increase");
    }
    return s;
}

std::vector<Effect> parse_effects(const Json& list) {
    const std::string W = "/effects";
    if (!list.is_array()) fail(W, "expected an array of effects, found " + type_name(list));
    struct Param {
        const char* name;
        double def, lo, hi;
    };
    const std::map<std::string, std::vector<Param>> catalogue = {
        {"wheel_slip", {{"alpha", 0.29, 0, 1}}},
        {"downslope_slide", {{"beta", 0.71, 0, 1}}},
        {"yaw_drift", {{"k", 0.05, -10, 10}}},
        {"turn_slip", {{"fraction", 0.05, -1, 1}, {"per_deg", 0.0, -0.05, 0.05}}},
        {"odometry_scale", {{"scale", 1.0, 0, 2}}},
        {"material_slip", {}},
    };
    std::vector<Effect> out;
    for (size_t i = 0; i < list.size(); ++i) {
        const std::string w = W + "/" + std::to_string(i);
        const Json& e = list[i];
        if (!e.is_object()) fail(w, "expected an object {\"effect\": ..., \"params\": {...}}, found " + type_name(e));
        if (!e.contains("effect") || !e["effect"].is_string()) fail(w + "/effect", "missing: expected the effect's name");
        Effect fx;
        fx.name = e["effect"].get<std::string>();
        fx.as_json = {{"effect", fx.name}};
        for (const Effect& prev : out)
            if (prev.name == fx.name && fx.name != "rate") fail(w + "/effect", "effect '" + fx.name + "' is listed twice");
        if (fx.name == "rate") {
            only_keys(e, w, {"effect", "target", "variable", "k", "params"});
            const std::string tg = e.contains("target") && e["target"].is_string() ? e["target"].get<std::string>() : "";
            if (tg == "along") fx.target = RateTarget::Along;
            else if (tg == "lateral") fx.target = RateTarget::Lateral;
            else if (tg == "yaw") fx.target = RateTarget::Yaw;
            else if (tg == "turn") fx.target = RateTarget::Turn;
            else fail(w + "/target", "expected \"along\", \"lateral\", \"yaw\" or \"turn\"");
            fx.variable = e.contains("variable") && e["variable"].is_string() ? e["variable"].get<std::string>() : "";
            bool known = false;
            std::string names;
            for (const char* v : kRateVariables) {
                known = known || fx.variable == v;
                names += std::string(names.empty() ? "" : ", ") + v;
            }
            if (!known) fail(w + "/variable", "expected one of: " + names);
            if (e.contains("k") == (e.contains("params") && e["params"].is_object() && e["params"].contains("k")))
                fail(w + "/k", "give the coefficient once, as \"k\" (or \"params\": {\"k\": ...})");
            if (e.contains("params")) only_keys(e["params"], w + "/params", {"k"});
            fx.k = e.contains("k") ? number_at(e["k"], w + "/k", "a number") : number_at(e["params"]["k"], w + "/params/k", "a number");
            fx.as_json.update({{"target", tg}, {"variable", fx.variable}, {"k", fx.k}});
            out.push_back(std::move(fx));
            continue;
        }
        const auto it = catalogue.find(fx.name);
        if (it == catalogue.end())
            fail(w + "/effect", "unknown effect '" + fx.name + "' (expected wheel_slip, downslope_slide, yaw_drift, "
                                "material_slip, turn_slip, odometry_scale or rate)");
        const bool tabled = fx.name == "wheel_slip" || fx.name == "downslope_slide";
        if (tabled) only_keys(e, w, {"effect", "params", "table"});
        else only_keys(e, w, {"effect", "params"});
        const Json params = e.contains("params") ? e["params"] : Json::object();
        if (!params.is_object()) fail(w + "/params", "expected an object of parameters, found " + type_name(params));
        if (fx.name == "material_slip") {
            for (const auto& p : params.items())
                fx.params[p.key()] = number_in(p.value(), w + "/params/" + p.key(), -1, 1, "a progress loss fraction");
            if (fx.params.empty()) fail(w + "/params", "material_slip needs at least one material: {\"sand\": 0.2}");
        } else {
            for (const auto& p : params.items()) {
                bool ok = false;
                for (const Param& q : it->second) ok = ok || p.key() == q.name;
                if (!ok) fail(w + "/params/" + p.key(), "unknown parameter '" + p.key() + "' for " + fx.name);
            }
            for (const Param& q : it->second) {
                fx.params[q.name] = params.contains(q.name)
                                        ? number_in(params[q.name], w + "/params/" + q.name, q.lo, q.hi, q.name)
                                        : q.def;
            }
        }
        if (tabled && e.contains("table")) {
            fx.table = parse_table(e["table"], w + "/table");
            fx.has_table = true;
            fx.as_json["table"] = {{"tilt_deg", fx.table.tilt_deg}, {"slip", fx.table.slip}};
        }
        fx.as_json["params"] = fx.params;
        out.push_back(std::move(fx));
    }
    return out;
}

// ------------------------------------------------------------ materials ----

struct MaterialZone {
    std::string material;
    std::vector<std::array<double, 2>> ring_m;
};

bool inside(const std::vector<std::array<double, 2>>& ring, double x, double y) {
    bool in = false;
    for (size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
        const auto &a = ring[i], &b = ring[j];
        if ((a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])) in = !in;
    }
    return in;
}

// The material at (x, y): the last polygon containing it, else "default".
std::string material_at(const std::vector<MaterialZone>& zones, double x, double y) {
    for (auto it = zones.rbegin(); it != zones.rend(); ++it)
        if (inside(it->ring_m, x, y)) return it->material;
    return "default";
}

// ---------------------------------------------------------------- pose ----

// The rover standing at a horizontal pose: its wheel plane and attitude.
struct Pose {
    double x_m = 0, y_m = 0, yaw_rad = 0;  // yaw unwrapped while driving
    double z_m = 0, roll_rad = 0, pitch_rad = 0;
    double gx = 0, gy = 0;             // gradient of the wheel plane (dz/dx, dz/dy)
    double mean_wheel_radius_m = 0;    // mean horizontal wheel-centre distance from the origin
};

Eigen::Matrix3d R_site_rover(double yaw, double pitch, double roll) {
    return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
        .toRotationMatrix();
}

// Attitude of a chassis whose z axis is the normal of a plane of gradient g, heading yaw.
void attitude_from_gradient(double gx, double gy, double yaw, double* pitch, double* roll) {
    const Eigen::Vector3d n = Eigen::Vector3d(-gx, -gy, 1.0).normalized();
    const double c = std::cos(yaw), s = std::sin(yaw);
    const Eigen::Vector3d xa = Eigen::Vector3d(c, s, gx * c + gy * s).normalized();
    const Eigen::Vector3d ya = n.cross(xa);
    *pitch = std::asin(std::clamp(xa.z(), -1.0, 1.0));
    *roll = std::atan2(ya.z(), n.z());
}

// Fits the wheel plane at (x, y, yaw); `warm` gives the starting attitude.
// Returns nothing when a wheel has no ground under it.
std::optional<Pose> pose_at(const Surface& ground, const RoverGeometry& rover, double x, double y, double yaw,
                            const Pose& warm) {
    Pose p;
    p.x_m = x;
    p.y_m = y;
    p.yaw_rad = yaw;
    double pitch = warm.pitch_rad, roll = warm.roll_rad, gx = warm.gx, gy = warm.gy;
    double a = 0;
    for (int iter = 0; iter < 20; ++iter) {
        const Eigen::Matrix3d R = R_site_rover(yaw, pitch, roll);
        const double k = rover.wheel_radius_m / std::sqrt(1 + gx * gx + gy * gy);
        Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
        Eigen::Vector3d b = Eigen::Vector3d::Zero();
        double radius_sum = 0;
        for (const Eigen::Vector3d& w : rover.wheel_centre_m) {
            const Eigen::Vector3d off = R * w;
            radius_sum += std::hypot(off.x(), off.y());
            // The contact of a sphere of radius r on a plane of normal n is r n below its centre.
            const double cx = x + off.x() + k * gx, cy = y + off.y() + k * gy;
            const std::optional<double> z = ground.height_m(cx, cy);
            if (!z) return std::nullopt;
            const Eigen::Vector3d row(1.0, cx - x, cy - y);
            A += row * row.transpose();
            b += row * *z;
        }
        const Eigen::Vector3d sol = A.ldlt().solve(b);
        a = sol[0];
        const double ngx = sol[1], ngy = sol[2];
        double npitch = 0, nroll = 0;
        attitude_from_gradient(ngx, ngy, yaw, &npitch, &nroll);
        const double change = std::abs(npitch - pitch) + std::abs(nroll - roll) + std::abs(ngx - gx) + std::abs(ngy - gy);
        gx = ngx;
        gy = ngy;
        pitch = npitch;
        roll = nroll;
        p.mean_wheel_radius_m = radius_sum / 6.0;
        if (change < 1e-12) break;
    }
    p.gx = gx;
    p.gy = gy;
    p.pitch_rad = pitch;
    p.roll_rad = roll;
    p.z_m = a + rover.wheel_radius_m * std::sqrt(1 + gx * gx + gy * gy);
    return p;
}

// ---------------------------------------------------------------- drive ----

struct Row {
    double time_s;
    int command;
    double progress;
    Pose pose;
};

struct Drive {
    std::vector<Row> rows;
    std::vector<Pose> command_end;
    double wheel_distance_m = 0;
};

// Local slopes of the wheel plane seen from a heading.
struct Slopes {
    double tilt_deg, along_deg, across_deg, downslope_dir_deg;  // along: uphill along the heading +
    double down_x, down_y;                                      // horizontal unit down-slope (0 when level)
};

Slopes slopes_of(const Pose& p, double heading) {
    const double c = std::cos(heading), s = std::sin(heading);
    const double gnorm = std::hypot(p.gx, p.gy);
    Slopes sl;
    sl.tilt_deg = rad2deg(std::atan(gnorm));
    sl.along_deg = rad2deg(std::atan(p.gx * c + p.gy * s));
    sl.across_deg = rad2deg(std::atan(-p.gx * s + p.gy * c));
    sl.down_x = gnorm > 0 ? -p.gx / gnorm : 0.0;
    sl.down_y = gnorm > 0 ? -p.gy / gnorm : 0.0;
    // Down-slope direction relative to the heading, CCW.
    sl.downslope_dir_deg = gnorm > 0 ? rad2deg(wrap_rad(std::atan2(sl.down_y, sl.down_x) - heading)) : 0.0;
    return sl;
}

// One step asked of the rover.
struct StepIn {
    const Cmd* cmd;
    double wheel_m = 0;      // ARC: commanded wheel distance this step (>= 0)
    double dir = 1;          // ARC: +1 forwards, -1 backwards
    double curvature = 0;    // ARC: 1 / radius
    double turn_rad = 0;     // TURN: commanded heading change this step (signed)
    double command_m = 0;    // wheel distance done in this command before the step
    double total_m = 0;      // in the drive
    // The chassis pitch at a horizontal pose (the wheel plane fitted there).
    std::function<double(double x, double y, double yaw)> pitch_at;
};

// The motion in the site frame.
struct StepOut {
    double dx_m = 0, dy_m = 0, dyaw_rad = 0;
};

class Truth {
public:
    Truth(const RoverGeometry& rover, const std::vector<Effect>& effects, const std::vector<MaterialZone>& materials)
        : rover_(rover), effects_(effects), materials_(materials) {}

    // The motion of a step evaluated at state p (the midpoint rule calls it
    // twice: at the step's start and at its middle); the translation is a
    // chord from a rover heading start_yaw at the step's start.
    StepOut motion(const Pose& p, const StepIn& in, double start_yaw) const {
        const Slopes sl = slopes_of(p, p.yaw_rad);
        StepOut o;
        if (in.cmd->arc) {
            // Nominal: the wheels roll wheel_m along the surface.
            double along = in.dir * in.wheel_m * std::cos(p.pitch_rad), left = 0;
            // The radius is in the rover's own plane: a turn of ds / R about
            // the chassis normal. With Z-Y-X angles (pitch nose up) the body-z
            // turn is cos(roll) cos(pitch) dyaw + sin(roll) dpitch, and dpitch (the
            // wheel plane's pitch at the step's end minus here) depends on
            // dyaw: solved by fixed-point iteration from the plane's answer.
            // Stage 1: scale factors on what the wheels achieve.
            double f = 1.0;
            const double travel_slope_deg = in.dir * sl.along_deg;  // uphill in the direction of travel +
            for (const Effect& e : effects_) {
                if (e.name == "odometry_scale") f *= e.params.at("scale");
                else if (e.name == "wheel_slip")
                    f *= 1.0 - e.params.at("alpha") * e.table.signed_at(travel_slope_deg);
                else if (e.name == "material_slip") {
                    const auto it = e.params.find(material_at(materials_, p.x_m, p.y_m));
                    if (it != e.params.end()) f *= 1.0 - it->second;
                }
            }
            // Stage 2: additive terms per metre of commanded wheel travel.
            double slide_x = 0, slide_y = 0, extra_yaw = 0, extra_along = 0, extra_left = 0;
            for (const Effect& e : effects_) {
                if (e.name == "downslope_slide") {
                    const double h = e.params.at("beta") * e.table.at(sl.tilt_deg) * in.wheel_m * std::cos(deg2rad(sl.tilt_deg));
                    slide_x += h * sl.down_x;
                    slide_y += h * sl.down_y;
                } else if (e.name == "yaw_drift") {
                    const double side_deg = -sl.across_deg;  // + when down-slope is on the left
                    extra_yaw += deg2rad(e.params.at("k") * side_deg * in.wheel_m * in.dir);
                } else if (e.name == "rate" && e.target != RateTarget::Turn) {
                    const double v = e.k * variable(e.variable, p, sl, in) * in.wheel_m;
                    if (e.target == RateTarget::Along) extra_along += in.dir * v;
                    else if (e.target == RateTarget::Lateral) extra_left += v;
                    else extra_yaw += v;
                }
            }
            // The heading change: the commanded turn about the chassis normal,
            // scaled by stage 1, plus stage 2's. The pitch change in the
            // body-z relation is the one the rover really makes -- with the
            // effects' heading change in it (an under-steer turns the rover
            // less, so it pitches less), not the nominal motion's alone.
            double dyaw = f * in.dir * in.wheel_m * in.curvature * std::cos(p.roll_rad) / std::cos(p.pitch_rad) + extra_yaw;
            if (in.curvature != 0.0 && in.pitch_at) {
                for (int it = 0; it < 4; ++it) {
                    const double yaw_end = p.yaw_rad + dyaw, yaw_mid = p.yaw_rad + 0.5 * dyaw;
                    const double reach = f * along;
                    const double dpitch = in.pitch_at(p.x_m + reach * std::cos(yaw_mid), p.y_m + reach * std::sin(yaw_mid),
                                                      yaw_end) - p.pitch_rad;
                    dyaw = f * (in.dir * in.wheel_m * in.curvature - std::sin(p.roll_rad) * dpitch) /
                               (std::cos(p.roll_rad) * std::cos(p.pitch_rad)) +
                           extra_yaw;
                }
            }
            along = f * along + extra_along;
            left += extra_left;
            // A chord of the step's circle, in the mid-step heading.
            const double chord = std::abs(dyaw) > 1e-12 ? std::sin(0.5 * dyaw) / (0.5 * dyaw) : 1.0;
            const double hm = start_yaw + 0.5 * dyaw;
            o.dx_m = chord * (along * std::cos(hm) - left * std::sin(hm)) + slide_x;
            o.dy_m = chord * (along * std::sin(hm) + left * std::cos(hm)) + slide_y;
            o.dyaw_rad = dyaw;
        } else {
            double f = 1.0;
            for (const Effect& e : effects_) {
                if (e.name == "turn_slip") f *= 1.0 - e.params.at("fraction") - e.params.at("per_deg") * sl.tilt_deg;
                else if (e.name == "rate" && e.target == RateTarget::Turn) f *= 1.0 + e.k * variable(e.variable, p, sl, in);
            }
            o.dyaw_rad = in.turn_rad * f;
            const double travel_m = std::abs(in.turn_rad) * p.mean_wheel_radius_m;
            for (const Effect& e : effects_) {
                if (e.name != "downslope_slide") continue;
                const double h = e.params.at("beta") * e.table.at(sl.tilt_deg) * travel_m * std::cos(deg2rad(sl.tilt_deg));
                o.dx_m += h * sl.down_x;
                o.dy_m += h * sl.down_y;
            }
        }
        return o;
    }

private:
    double variable(const std::string& name, const Pose& p, const Slopes& sl, const StepIn& in) const {
        (void)p;
        const bool arc = in.cmd->arc;
        const double along = arc ? in.dir * sl.along_deg : sl.along_deg;
        if (name == "const") return 1.0;
        if (name == "curvature") return in.curvature;
        if (name == "slope_across") return sl.across_deg;
        if (name == "slope_along") return along;
        if (name == "tilt") return sl.tilt_deg;
        if (name == "downslope_dir") return sl.downslope_dir_deg;
        if (name == "slope_across_rad") return deg2rad(sl.across_deg);
        if (name == "slope_along_rad") return deg2rad(along);
        if (name == "tilt_rad") return deg2rad(sl.tilt_deg);
        if (name == "downslope_dir_rad") return deg2rad(sl.downslope_dir_deg);
        if (name == "speed") return rover_.drive_speed_mps;
        if (name == "direction") return arc ? in.dir : 1.0;
        if (name == "distance") return in.command_m;
        if (name == "total_distance") return in.total_m;
        return 0.0;
    }

    const RoverGeometry& rover_;
    const std::vector<Effect>& effects_;
    const std::vector<MaterialZone>& materials_;
};

// Drives the sequence over `ground`. Errors (a wheel off the terrain, a turn
// that cannot finish) are CaseErrors naming the command.
Drive drive(const Surface& ground, const RoverGeometry& rover, const Truth& truth, const std::vector<Cmd>& cmds,
            double x0, double y0, double yaw0, double row_m, double row_rad) {
    Drive out;
    Pose state;
    auto settle_at = [&](double x, double y, double yaw, const Pose& warm, int ci) {
        const std::optional<Pose> p = pose_at(ground, rover, x, y, yaw, warm);
        if (!p) {
            char buf[200];
            std::snprintf(buf, sizeof buf, "a wheel leaves the terrain (or meets missing heights) near (%.3f, %.3f)", x, y);
            fail(ci < 0 ? "/start" : "/sequence/" + std::to_string(ci), buf);
        }
        return *p;
    };
    state = settle_at(x0, y0, yaw0, Pose{}, -1);
    state = settle_at(x0, y0, yaw0, state, -1);
    double time_s = 0;
    out.rows.push_back({0.0, 0, 0.0, state});

    // The midpoint rule: the step's motion from the half-step state.
    auto step = [&](StepIn in, int ci) {
        in.pitch_at = [&, ci](double x, double y, double yaw) { return settle_at(x, y, yaw, state, ci).pitch_rad; };
        const StepOut k1 = truth.motion(state, in, state.yaw_rad);
        const Pose mid = settle_at(state.x_m + 0.5 * k1.dx_m, state.y_m + 0.5 * k1.dy_m, state.yaw_rad + 0.5 * k1.dyaw_rad, state, ci);
        const StepOut k2 = truth.motion(mid, in, state.yaw_rad);
        return k2;
    };
    auto apply = [&](const StepOut& m, int ci) {
        state = settle_at(state.x_m + m.dx_m, state.y_m + m.dy_m, state.yaw_rad + m.dyaw_rad, state, ci);
    };

    for (int ci = 0; ci < int(cmds.size()); ++ci) {
        const Cmd& c = cmds[ci];
        if (c.arc) {
            const double L = std::abs(c.length_m);
            StepIn in;
            in.cmd = &c;
            in.dir = c.length_m < 0 ? -1.0 : 1.0;
            in.curvature = std::isfinite(c.radius_m) ? 1.0 / c.radius_m : 0.0;
            double done = 0;
            while (done < L - 1e-12) {
                // Up to the next telemetry mark, in equal steps of at most kStepM.
                double mark = (std::floor(done / row_m + 1e-9) + 1) * row_m;
                if (mark > L - 1e-9) mark = L;
                const int n = std::max(1, int(std::ceil((mark - done) / kStepM - 1e-9)));
                const double start = done;
                for (int k = 1; k <= n; ++k) {
                    const double next = k == n ? mark : start + (mark - start) * k / n;
                    in.wheel_m = next - done;
                    in.command_m = done;
                    in.total_m = out.wheel_distance_m;
                    apply(step(in, ci), ci);
                    time_s += in.wheel_m / rover.drive_speed_mps;
                    out.wheel_distance_m += in.wheel_m;
                    done = next;
                }
                out.rows.push_back({time_s, ci, L > 0 ? done / L : 1.0, state});
            }
            if (L == 0) out.rows.push_back({time_s, ci, 1.0, state});
        } else if (!c.absolute) {
            const double A = std::abs(c.angle_rad), sgn = c.angle_rad < 0 ? -1.0 : 1.0;
            StepIn in;
            in.cmd = &c;
            double done = 0;
            while (done < A - 1e-12) {
                double mark = (std::floor(done / row_rad + 1e-9) + 1) * row_rad;
                if (mark > A - 1e-9) mark = A;
                const int n = std::max(1, int(std::ceil((mark - done) / kStepRad - 1e-9)));
                const double start = done;
                for (int k = 1; k <= n; ++k) {
                    const double next = k == n ? mark : start + (mark - start) * k / n;
                    in.turn_rad = sgn * (next - done);
                    in.total_m = out.wheel_distance_m;
                    apply(step(in, ci), ci);
                    time_s += std::abs(in.turn_rad) / rover.turn_rate_radps;
                    done = next;
                }
                out.rows.push_back({time_s, ci, done / A, state});
            }
            if (A == 0) out.rows.push_back({time_s, ci, 1.0, state});
        } else {
            // Shortest way to the heading; the rover turns until its measured
            // heading reaches it, so the end is exact whatever the slip.
            const double total = wrap_rad(c.angle_rad - state.yaw_rad);
            const double target = state.yaw_rad + total;
            const double A = std::abs(total), sgn = total < 0 ? -1.0 : 1.0;
            StepIn in;
            in.cmd = &c;
            double done = 0;     // achieved, towards the target
            double ratio = 1.0;  // achieved / commanded in the last step (what the rover learns from its IMU)
            long steps = 0;
            const long max_steps = long(50 * (A / kStepRad + 10));
            while (done < A - 1e-12) {
                double mark = (std::floor(done / row_rad + 1e-9) + 1) * row_rad;
                if (mark > A - 1e-9) mark = A;
                while (done < mark - 1e-12) {
                    if (++steps > max_steps)
                        fail("/sequence/" + std::to_string(ci),
                             "the turn cannot reach its heading: the effects stop or reverse it (turn_slip fraction near 1?)");
                    in.turn_rad = sgn * std::min(kStepRad, (mark - done) / ratio);
                    in.total_m = out.wheel_distance_m;
                    StepOut m = step(in, ci);
                    const double achieved = sgn * m.dyaw_rad;
                    if (!(achieved > 1e-9 * kStepRad))
                        fail("/sequence/" + std::to_string(ci),
                             "the turn cannot reach its heading: the effects stop or reverse it (turn_slip fraction near 1?)");
                    ratio = std::max(achieved / std::abs(in.turn_rad), 1e-3);
                    double used = 1.0;  // fraction of the commanded step actually turned before stopping
                    if (achieved > mark - done) used = (mark - done) / achieved;
                    m.dx_m *= used;
                    m.dy_m *= used;
                    m.dyaw_rad *= used;
                    apply(m, ci);
                    time_s += used * std::abs(in.turn_rad) / rover.turn_rate_radps;
                    done = used < 1.0 ? mark : done + achieved;
                }
                if (mark == A) state = settle_at(state.x_m, state.y_m, target, state, ci);  // no round-off left
                out.rows.push_back({time_s, ci, done / A, state});
            }
            if (A <= 1e-12) out.rows.push_back({time_s, ci, 1.0, state});
        }
        out.command_end.push_back(state);
    }
    return out;
}

// ---------------------------------------------------------------- writing ----

// The grid written as the PNG16 DEM, and what our reader reconstructs from it.
struct WrittenGrid {
    GridSurface surface;  // the quantised heights, as read back
    double z_min_m = 0, z_max_m = 0;
    std::vector<uint16_t> raw;
};

WrittenGrid quantise(const std::function<double(double, double)>& f, double x0, double y0, int cols, int rows, double cell) {
    WrittenGrid g;
    g.surface.cols = cols;
    g.surface.rows = rows;
    g.surface.dx_m = cell;
    g.surface.dy_m = -cell;
    g.surface.x0_m = x0;
    g.surface.y0_m = y0 + (rows - 1) * cell;  // row 0 = north edge
    std::vector<double> z(size_t(cols) * size_t(rows));
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            const double v = f(g.surface.x0_m + c * cell, g.surface.y0_m - r * cell);
            z[size_t(r) * size_t(cols) + size_t(c)] = v;
            lo = std::min(lo, v);
            hi = std::max(hi, v);
        }
    if (hi - lo < 1e-3) {
        lo -= 0.5;
        hi += 0.5;
    }
    g.z_min_m = lo;
    g.z_max_m = hi;
    // As the DEM reader reconstructs heights: z_min + v * (z_max - z_min) / 65535.
    const double scale = (hi - lo) / 65535.0;
    g.raw.resize(z.size());
    g.surface.z_m.resize(z.size());
    for (size_t i = 0; i < z.size(); ++i) {
        const double v = std::clamp(std::round((z[i] - lo) / scale), 0.0, 65535.0);
        g.raw[i] = uint16_t(v);
        g.surface.z_m[i] = lo + double(g.raw[i]) * scale;
    }
    return g;
}

void write_text(const fs::path& p, const std::string& text) {
    std::ofstream out(p, std::ios::binary);
    out << text;
    out.close();
    if (!out) throw std::runtime_error(p.string() + ": cannot write");
}

std::string fmt(const char* f, double v) {
    char buf[48];
    std::snprintf(buf, sizeof buf, f, v);
    return buf;
}

std::string csv_rows(const std::vector<Row>& rows) {
    std::string s = "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg\n";
    for (const Row& r : rows) {
        s += fmt("%.4f", r.time_s) + "," + std::to_string(r.command) + "," + fmt("%.12g", r.progress) + "," +
             fmt("%.6f", r.pose.x_m) + "," + fmt("%.6f", r.pose.y_m) + "," + fmt("%.6f", r.pose.z_m) + "," +
             fmt("%.5f", rad2deg(r.pose.roll_rad)) + "," + fmt("%.5f", rad2deg(r.pose.pitch_rad)) + "," +
             fmt("%.5f", rad2deg(wrap_rad(r.pose.yaw_rad))) + "\n";
    }
    return s;
}

Json pose_json(const Pose& p) {
    return {{"x", p.x_m}, {"y", p.y_m}, {"z", p.z_m}, {"roll_deg", rad2deg(p.roll_rad)},
            {"pitch_deg", rad2deg(p.pitch_rad)}, {"yaw_deg", rad2deg(wrap_rad(p.yaw_rad))}};
}

// Gaussian from the engine by Box-Muller (deterministic for a seed).
double gauss(std::mt19937_64& rng) {
    const double u1 = 1.0 - uniform01(rng), u2 = uniform01(rng);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * kPi * u2);
}

struct Options {
    std::string case_path, out_dir;
    std::optional<uint64_t> seed;
    bool quiet = false;
};

int usage(const char* why) {
    if (why) std::fprintf(stderr, "make_truth: %s\n", why);
    std::fprintf(stderr, "usage: make_truth CASE.json --out DIR [--seed N] [--quiet]\n"
                         "  writes DIR/scenario.json, the terrain, drive.seq, telemetry.csv, truth.csv, truth.json\n"
                         "  (the case schema: docs/truth-generator.md)\n");
    return 2;
}

std::pair<int, int> line_col(const std::string& text, size_t byte) {
    int line = 1, col = 1;
    for (size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
        if (text[i] == '\n') {
            ++line;
            col = 1;
        } else {
            ++col;
        }
    }
    return {line, col};
}

int run(const Options& opt) {
    std::ifstream in(opt.case_path, std::ios::binary);
    if (!in) {
        std::fprintf(stderr, "%s: cannot open the case file\n", opt.case_path.c_str());
        return 2;
    }
    std::stringstream buf;
    buf << in.rdbuf();
    const std::string text = buf.str();
    Json doc;
    try {
        doc = Json::parse(text);
    } catch (const Json::parse_error& e) {
        const auto [l, c] = line_col(text, e.byte);
        std::fprintf(stderr, "%s:%d:%d: malformed JSON: %s\n", opt.case_path.c_str(), l, c, e.what());
        return 2;
    } catch (const Json::exception& e) {
        std::fprintf(stderr, "%s: malformed JSON: %s\n", opt.case_path.c_str(), e.what());
        return 2;
    }
    const fs::path case_dir = fs::absolute(opt.case_path).parent_path();
    const fs::path out_dir = opt.out_dir;

    RoverGeometry rover;
    try {
        rover = load_mer(std::string(TRAVERSE_ASSETS_DIR) + "/rovers/mer.json");
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_truth: %s\n", e.what());
        return 2;
    }

    Json truth_doc;
    std::vector<Row> noisy;
    Drive result;
    TerrainSpec terrain;
    std::optional<WrittenGrid> grid;
    std::vector<Cmd> cmds;
    std::vector<MaterialZone> materials;
    std::vector<Effect> effects;
    double start_x = 0, start_y = 0, start_yaw = 0;
    uint64_t seed = 0;
    try {
        only_keys(doc, "", {"terrain", "start", "sequence", "materials", "effects", "noise", "row_spacing_m",
                            "row_spacing_deg", "outliers", "comment"});
        if (!doc.contains("terrain")) fail("/terrain", "missing: expected the terrain ({\"kind\": ...} or {\"geotiff\": ...})");
        terrain = parse_terrain(doc["terrain"], case_dir);

        if (!doc.contains("start")) fail("/start", "missing: expected {\"x\": ..., \"y\": ..., \"yaw_deg\": ...}");
        only_keys(doc["start"], "/start", {"x", "y", "yaw_deg"});
        for (const char* k : {"x", "y", "yaw_deg"})
            if (!doc["start"].contains(k)) fail(std::string("/start/") + k, "missing: expected a number");
        start_x = number_at(doc["start"]["x"], "/start/x", "a number (metres)");
        start_y = number_at(doc["start"]["y"], "/start/y", "a number (metres)");
        start_yaw = deg2rad(number_in(doc["start"]["yaw_deg"], "/start/yaw_deg", -3600, 3600, "a heading (degrees)"));

        if (!doc.contains("sequence")) fail("/sequence", "missing: expected an array of commands, e.g. [\"ARC length=5\"]");
        const Json& seq = doc["sequence"];
        if (!seq.is_array() || seq.empty()) fail("/sequence", "expected a non-empty array of command strings");
        if (seq.size() > 10000) fail("/sequence", "more than 10,000 commands");
        for (size_t i = 0; i < seq.size(); ++i) {
            const std::string w = "/sequence/" + std::to_string(i);
            if (!seq[i].is_string()) fail(w, "expected a command string, found " + type_name(seq[i]));
            cmds.push_back(parse_command(seq[i].get<std::string>(), w));
        }

        if (doc.contains("materials")) {
            const Json& m = doc["materials"];
            if (!m.is_array()) fail("/materials", "expected an array of {\"material\": name, \"polygon\": [[x, y], ...]}");
            for (size_t i = 0; i < m.size(); ++i) {
                const std::string w = "/materials/" + std::to_string(i);
                only_keys(m[i], w, {"material", "polygon"});
                if (!m[i].contains("material") || !m[i]["material"].is_string() || m[i]["material"].get<std::string>().empty())
                    fail(w + "/material", "expected the material's name, e.g. \"sand\"");
                if (!m[i].contains("polygon") || !m[i]["polygon"].is_array() || m[i]["polygon"].size() < 3)
                    fail(w + "/polygon", "expected at least 3 points [[x, y], ...]");
                MaterialZone z;
                z.material = m[i]["material"].get<std::string>();
                for (size_t k = 0; k < m[i]["polygon"].size(); ++k)
                    z.ring_m.push_back(point_at(m[i]["polygon"][k], w + "/polygon/" + std::to_string(k)));
                if (z.ring_m.front() == z.ring_m.back()) z.ring_m.pop_back();
                if (z.ring_m.size() < 3) fail(w + "/polygon", "expected at least 3 distinct points");
                materials.push_back(std::move(z));
            }
        }
        if (doc.contains("effects")) effects = parse_effects(doc["effects"]);

        const double row_m = doc.contains("row_spacing_m")
                                 ? number_in(doc["row_spacing_m"], "/row_spacing_m", 0.005, 100, "the row spacing (metres)")
                                 : 0.1;
        const double row_deg = doc.contains("row_spacing_deg")
                                   ? number_in(doc["row_spacing_deg"], "/row_spacing_deg", 0.25, 360, "the row spacing (degrees)")
                                   : 2.0;

        double pos_sd = 0, head_sd = 0, att_sd = 0;
        if (doc.contains("noise")) {
            const Json& n = doc["noise"];
            only_keys(n, "/noise", {"position_m", "heading_deg", "attitude_deg", "seed"});
            if (n.contains("position_m")) pos_sd = number_in(n["position_m"], "/noise/position_m", 0, 100, "a standard deviation (metres)");
            if (n.contains("heading_deg")) head_sd = number_in(n["heading_deg"], "/noise/heading_deg", 0, 90, "a standard deviation (degrees)");
            if (n.contains("attitude_deg")) att_sd = number_in(n["attitude_deg"], "/noise/attitude_deg", 0, 90, "a standard deviation (degrees)");
            if (n.contains("seed")) {
                const double s = number_in(n["seed"], "/noise/seed", 0, 9.007199254740992e15, "the noise seed (an integer)");
                if (s != std::floor(s)) fail("/noise/seed", "expected an integer");
                seed = uint64_t(s);
            }
        }
        if (opt.seed) seed = *opt.seed;

        const Truth truth(rover, effects, materials);
        const Surface* ground = nullptr;
        std::unique_ptr<AnalyticSurface> analytic;
        if (terrain.kind == "geotiff") {
            terrain.geotiff = read_geotiff(terrain.geotiff_path, terrain.extent_m);
            ground = terrain.geotiff.get();
        } else {
            analytic = std::make_unique<AnalyticSurface>(terrain.analytic);
            // First on the analytic surface, to find where the drive goes; then
            // on the quantised grid our DEM reader will reconstruct.
            std::array<double, 4> box;
            if (terrain.extent_m) {
                box = *terrain.extent_m;
            } else {
                const Drive pre = drive(*analytic, rover, truth, cmds, start_x, start_y, start_yaw, row_m, deg2rad(row_deg));
                box = {start_x, start_y, start_x, start_y};
                for (const Row& r : pre.rows) {
                    box[0] = std::min(box[0], r.pose.x_m);
                    box[1] = std::min(box[1], r.pose.y_m);
                    box[2] = std::max(box[2], r.pose.x_m);
                    box[3] = std::max(box[3], r.pose.y_m);
                }
                box[0] -= terrain.margin_m;
                box[1] -= terrain.margin_m;
                box[2] += terrain.margin_m;
                box[3] += terrain.margin_m;
            }
            const double cell = terrain.cell_m;
            const double gx0 = std::floor(box[0] / cell) * cell, gy0 = std::floor(box[1] / cell) * cell;
            const int cols = int(std::ceil((box[2] - gx0) / cell)) + 1, rows = int(std::ceil((box[3] - gy0) / cell)) + 1;
            if (cols > kMaxGridSide || rows > kMaxGridSide)
                fail("/terrain/cell_m", "the DEM would be " + std::to_string(cols) + " x " + std::to_string(rows) +
                                            " cells; use a larger cell_m (or a smaller extent_m)");
            grid = quantise(terrain.analytic, gx0, gy0, cols, rows, cell);
            ground = &grid->surface;
            terrain.params["grid"] = {{"cols", cols}, {"rows", rows}, {"origin", {gx0, gy0}}, {"cell_m", cell}};
        }
        if (terrain.kind == "geotiff" && terrain.extent_m) {
            // Keep the drive inside the crop: a surface limited to it.
            struct Cropped : Surface {
                const Surface* s;
                std::array<double, 4> b;
                std::optional<double> height_m(double x, double y) const override {
                    if (x < b[0] || x > b[2] || y < b[1] || y > b[3]) return std::nullopt;
                    return s->height_m(x, y);
                }
            };
            auto c = std::make_unique<Cropped>();
            c->s = ground;
            c->b = *terrain.extent_m;
            result = drive(*c, rover, truth, cmds, start_x, start_y, start_yaw, row_m, deg2rad(row_deg));
        } else {
            result = drive(*ground, rover, truth, cmds, start_x, start_y, start_yaw, row_m, deg2rad(row_deg));
        }

        // Measurements: the truth plus white Gaussian noise per axis (the
        // start row is where visual odometry was initialised: exact), then outliers.
        noisy = result.rows;
        std::mt19937_64 rng(seed);
        for (size_t i = 1; i < noisy.size(); ++i) {
            Pose& p = noisy[i].pose;
            p.x_m += pos_sd * gauss(rng);
            p.y_m += pos_sd * gauss(rng);
            p.z_m += pos_sd * gauss(rng);
            p.yaw_rad += deg2rad(head_sd * gauss(rng));
            p.roll_rad += deg2rad(att_sd * gauss(rng));
            p.pitch_rad += deg2rad(att_sd * gauss(rng));
        }
        Json outliers = Json::array();
        if (doc.contains("outliers")) {
            const Json& o = doc["outliers"];
            if (!o.is_array()) fail("/outliers", "expected an array of {\"row\": n, \"offset_m\": [dx, dy, dz]}");
            for (size_t i = 0; i < o.size(); ++i) {
                const std::string w = "/outliers/" + std::to_string(i);
                only_keys(o[i], w, {"row", "offset_m", "offset_deg"});
                if (!o[i].contains("row")) fail(w + "/row", "missing: expected a telemetry row index (0 = the start row)");
                const double r = number_in(o[i]["row"], w + "/row", 0, double(noisy.size() - 1),
                                           "a telemetry row index (0 = the start row, data rows only)");
                if (r != std::floor(r)) fail(w + "/row", "expected an integer row index");
                Pose& p = noisy[size_t(r)].pose;
                if (o[i].contains("offset_m")) {
                    const Json& d = o[i]["offset_m"];
                    if (!d.is_array() || d.size() != 3) fail(w + "/offset_m", "expected [dx, dy, dz] in metres");
                    p.x_m += number_at(d[0], w + "/offset_m/0", "a number (metres)");
                    p.y_m += number_at(d[1], w + "/offset_m/1", "a number (metres)");
                    p.z_m += number_at(d[2], w + "/offset_m/2", "a number (metres)");
                }
                if (o[i].contains("offset_deg")) p.yaw_rad += deg2rad(number_at(o[i]["offset_deg"], w + "/offset_deg", "a number (degrees)"));
                outliers.push_back(o[i]);
            }
        }

        Json fx = Json::array();
        for (const Effect& e : effects) fx.push_back(e.as_json);
        Json ends = Json::array();
        for (size_t i = 0; i < result.command_end.size(); ++i) {
            Json p = pose_json(result.command_end[i]);
            p["command"] = int(i);
            p["text"] = cmds[i].text;
            ends.push_back(p);
        }
        truth_doc = {
            {"generator", "make_truth"},
            {"case", fs::absolute(opt.case_path).string()},
            {"rover", "mer"},
            {"terrain", terrain.params},
            {"effects", fx},
            {"noise", {{"position_m", pos_sd}, {"heading_deg", head_sd}, {"attitude_deg", att_sd}, {"seed", seed}}},
            {"outliers", outliers},
            {"step", {{"m", kStepM}, {"deg", rad2deg(kStepRad)}}},
            {"row_spacing_m", row_m},
            {"row_spacing_deg", row_deg},
            {"wheel_distance_m", result.wheel_distance_m},
            {"duration_s", result.rows.back().time_s},
            {"rows", result.rows.size()},
            {"start", pose_json(result.rows.front().pose)},
            {"final_pose", pose_json(result.rows.back().pose)},
            {"command_ends", ends},
        };
    } catch (const CaseError& e) {
        std::fprintf(stderr, "%s: %s%s%s\n", opt.case_path.c_str(), e.where.empty() ? "" : "at ", e.where.c_str(),
                     (std::string(e.where.empty() ? "" : ": ") + e.message).c_str());
        return 2;
    }

    // Outputs.
    try {
        std::error_code ec;
        fs::create_directories(out_dir, ec);
        if (ec) throw std::runtime_error(out_dir.string() + ": cannot create the output folder: " + ec.message());
        Json scenario = {{"rover", "mer"},
                         {"start", {{"x", start_x}, {"y", start_y}, {"yaw_deg", rad2deg(start_yaw)}}},
                         {"sequence", "drive.seq"}};
        if (grid) {
            std::string err;
            if (!traverse::write_png16_grey((out_dir / "heights.png").string(), grid->surface.cols, grid->surface.rows, grid->raw, &err))
                throw std::runtime_error(err);
            Json dem = {{"dem", "heights.png"},
                        {"cell_m", grid->surface.dx_m},
                        {"origin", {grid->surface.x0_m, grid->surface.y0_m + (grid->surface.rows - 1) * grid->surface.dy_m}},
                        {"z_range", {grid->z_min_m, grid->z_max_m}}};
            write_text(out_dir / "terrain.dem.json", dem.dump(2) + "\n");
            scenario["terrain"] = "terrain.dem.json";
        } else {
            scenario["terrain"] = terrain.geotiff_path;
        }
        std::string seq = "# written by make_truth from " + fs::path(opt.case_path).filename().string() + "\n";
        for (const Cmd& c : cmds) seq += c.text + "\n";
        write_text(out_dir / "drive.seq", seq);
        if (!materials.empty()) {
            Json features = Json::array();
            for (const MaterialZone& z : materials) {
                Json ring = Json::array();
                for (const auto& p : z.ring_m) ring.push_back({p[0], p[1]});
                ring.push_back({z.ring_m.front()[0], z.ring_m.front()[1]});
                features.push_back({{"type", "Feature"},
                                    {"properties", {{"material", z.material}}},
                                    {"geometry", {{"type", "Polygon"}, {"coordinates", Json::array({ring})}}}});
            }
            write_text(out_dir / "materials.geojson", Json{{"type", "FeatureCollection"}, {"features", features}}.dump(2) + "\n");
            scenario["materials"] = "materials.geojson";
        }
        write_text(out_dir / "scenario.json", scenario.dump(2) + "\n");
        write_text(out_dir / "telemetry.csv", csv_rows(noisy));
        write_text(out_dir / "truth.csv", csv_rows(result.rows));
        write_text(out_dir / "truth.json", truth_doc.dump(2) + "\n");
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_truth: %s\n", e.what());
        return 1;
    }
    if (!opt.quiet) {
        const Pose& end = result.rows.back().pose;
        std::printf("%s: %zu commands, %.2f m of wheel travel, %zu telemetry rows; end (%.3f, %.3f, %.3f) yaw %.2f deg; "
                    "wrote %s\n",
                    opt.case_path.c_str(), cmds.size(), result.wheel_distance_m, result.rows.size(), end.x_m, end.y_m,
                    end.z_m, rad2deg(wrap_rad(end.yaw_rad)), out_dir.string().c_str());
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Options opt;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--help" || a == "-h") {
            usage(nullptr);
            return 0;
        } else if (a == "--out" || a == "--seed") {
            if (i + 1 >= argc) return usage(("missing value after " + a).c_str());
            const std::string v = argv[++i];
            if (a == "--out") {
                opt.out_dir = v;
            } else {
                char* end = nullptr;
                const unsigned long long s = std::strtoull(v.c_str(), &end, 10);
                if (v.empty() || *end != '\0' || v[0] == '-') return usage(("--seed needs a non-negative integer, got " + v).c_str());
                opt.seed = uint64_t(s);
            }
        } else if (a == "--quiet" || a == "-q") {
            opt.quiet = true;
        } else if (!a.empty() && a[0] == '-') {
            return usage(("unknown option " + a).c_str());
        } else if (opt.case_path.empty()) {
            opt.case_path = a;
        } else {
            return usage(("more than one case file: " + a).c_str());
        }
    }
    if (opt.case_path.empty()) return usage("missing CASE.json");
    if (opt.out_dir.empty()) return usage("missing --out DIR");
    try {
        return run(opt);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_truth: %s\n", e.what());
        return 2;
    }
}
