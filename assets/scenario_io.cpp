#include "assets/scenario_io.hpp"

#include "assets/json_util.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace traverse {

Vec3 to_convention(const Vec3& p, FrameConvention f) {
    return f == FrameConvention::Mer ? Vec3(p.y(), p.x(), -p.z()) : p;
}
Vec3 from_convention(const Vec3& p, FrameConvention f) {
    return f == FrameConvention::Mer ? Vec3(p.y(), p.x(), -p.z()) : p;
}
double yaw_to_convention_deg(double yaw_rad, FrameConvention f) {
    const double deg = rad_to_deg(yaw_rad);
    if (f != FrameConvention::Mer) return deg;
    double h = std::fmod(90.0 - deg, 360.0);
    return h < 0 ? h + 360.0 : h;
}
double yaw_from_convention_rad(double yaw_deg, FrameConvention f) {
    return wrap_angle_rad(deg_to_rad(f == FrameConvention::Mer ? 90.0 - yaw_deg : yaw_deg));
}

Loaded<std::string> read_text_file(const std::string& path, size_t max_bytes) {
    Loaded<std::string> out;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        out.errors.push_back({path, 0, 0, "", "file not found (or not a regular file)"});
        return out;
    }
    const auto size = std::filesystem::file_size(path, ec);
    if (ec) {
        out.errors.push_back({path, 0, 0, "", "cannot read the file's size: " + ec.message()});
        return out;
    }
    if (size > max_bytes) {
        out.errors.push_back({path, 0, 0, "", "file is too large (" + std::to_string(size) + " bytes, limit " +
                                                  std::to_string(max_bytes) + ")"});
        return out;
    }
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    if (size > 0) ss << in.rdbuf();
    if (!in) {
        out.errors.push_back({path, 0, 0, "", "cannot be read (check its permissions)"});
        return out;
    }
    out.value = ss.str();
    return out;
}

Loaded<Scenario> load_scenario(const std::string& path, FrameConvention frame) {
    Loaded<Scenario> out;
    Loaded<Json> j = read_json_file(path);
    if (!j.ok()) {
        out.errors = j.errors;
        return out;
    }
    JsonReader r(path, out.errors);
    const Json& root = *j.value;
    if (!root.is_object()) {
        r.error("", "a scenario must be a JSON object with terrain, rover, start and sequence");
        return out;
    }
    const std::string dir = directory_of(path);
    Scenario s;
    s.file = path;
    auto file_field = [&](const char* key, bool required, std::string& dst) {
        // An optional file given as null (other tools write None so) is absent.
        if (!required && root.is_object() && root.contains(key) && root[key].is_null()) return;
        if (auto v = r.string(root, "", key, required)) {
            if (v->empty()) {
                r.error(std::string("/") + key, "must not be empty");
                return;
            }
            dst = resolve_path(dir, *v);
            std::error_code ec;
            if (!std::filesystem::exists(dst, ec))
                r.error(std::string("/") + key,
                        "file not found: " + dst +
                            (v->find('\\') != std::string::npos
                                 ? " (the path has '\\', a Windows separator: write folders with '/', e.g. sub/drive.seq)"
                                 : ""));
        }
    };
    file_field("terrain", true, s.terrain_path);
    file_field("sequence", true, s.sequence_path);
    file_field("keepout", false, s.keepout_path);
    file_field("materials", false, s.materials_path);
    file_field("model", false, s.model_path);
    file_field("keepin", false, s.keepin_path);
    if (auto v = r.string(root, "", "rover", true)) {
        if (v->find('/') == std::string::npos && v->find('.') == std::string::npos) s.rover = *v;
        else s.rover = resolve_path(dir, *v);
    }
    if (const Json* st = r.member(root, "", "start", true)) {
        if (!st->is_object()) {
            r.error("/start", "expected {\"x\": ..., \"y\": ..., \"yaw_deg\": ...}");
        } else {
            auto x = r.number(*st, "/start", "x", true);
            auto y = r.number(*st, "/start", "y", true);
            auto yaw = r.number(*st, "/start", "yaw_deg", true);
            // A heading is an angle: past 100 turns a double cannot even hold
            // its remainder (1e17 deg is off by half a degree), so say so.
            if (yaw && std::abs(*yaw) > 36000.0) {
                r.error("/start/yaw_deg", "a heading of " + Json(*yaw).dump() +
                                              " degrees is beyond 100 turns: give it within -360..360");
                yaw.reset();
            }
            if (x && y && yaw) {
                const Vec3 p = from_convention(Vec3(*x, *y, 0.0), frame);
                s.start.x_m = p.x();
                s.start.y_m = p.y();
                s.start.yaw_rad = yaw_from_convention_rad(*yaw, frame);
            }
            warn_unknown_keys(*st, "/start", {"x", "y", "yaw_deg", "z"}, path, out.warnings);
            // Other tools write the start's height; here it comes from the terrain.
            if (st->contains("z"))
                out.warnings.push_back({path, 0, 0, "/start/z",
                                        "start.z is not used: the rover's height (and attitude) come from settling it "
                                        "on the terrain at x, y"});
        }
    }
    if (const Json* g = r.member(root, "", "goal", false)) {  // optional (traverse check)
        if (!g->is_object()) {
            r.error("/goal", "expected {\"x\": ..., \"y\": ..., \"tolerance_m\": ...}");
        } else {
            auto x = r.number(*g, "/goal", "x", true);
            auto y = r.number(*g, "/goal", "y", true);
            auto tol = r.number(*g, "/goal", "tolerance_m", false);
            auto yaw = r.number(*g, "/goal", "yaw_deg", false);
            auto yaw_tol = r.number(*g, "/goal", "yaw_tolerance_deg", false);
            if (tol && !(*tol > 0)) r.error("/goal/tolerance_m", "must be above zero");
            if (yaw_tol && *yaw_tol < 0) r.error("/goal/yaw_tolerance_deg", "must not be negative");
            if (yaw_tol && !yaw) r.error("/goal/yaw_tolerance_deg", "needs yaw_deg, the goal heading");
            if (yaw && std::abs(*yaw) > 36000.0)
                r.error("/goal/yaw_deg", "a heading of " + Json(*yaw).dump() +
                                             " degrees is beyond 100 turns: give it within -360..360");
            if (x && y) {
                Goal goal;
                const Vec3 p = from_convention(Vec3(*x, *y, 0.0), frame);
                goal.p_m = Vec2(p.x(), p.y());
                if (tol) goal.tolerance_m = *tol;
                if (yaw) goal.yaw_rad = yaw_from_convention_rad(*yaw, frame);
                goal.yaw_tolerance_rad = deg_to_rad(yaw_tol ? *yaw_tol : 10.0);
                s.goal = goal;
            }
            warn_unknown_keys(*g, "/goal", {"x", "y", "tolerance_m", "yaw_deg", "yaw_tolerance_deg"}, path,
                              out.warnings);
        }
    }
    warn_unknown_keys(root, "", {"terrain", "rover", "start", "sequence", "keepout", "materials", "model", "name",
                                 "description", "keepin", "goal"},
                      path, out.warnings);
    if (out.errors.empty()) out.value = s;
    return out;
}

// Edges bucketed on a grid of about one cell per edge, so a ring of a
// million positions is checked in about linear time. A ring whose edges pile
// up in a few cells (positions repeated over and over) is checked for at most
// 20 million edge pairs, then let through unchecked.
std::optional<std::pair<size_t, size_t>> ring_self_crossing(const Ring& ring) {
    const size_t n = ring.size();
    if (n < 4) return std::nullopt;
    Vec2 lo = ring[0], hi = ring[0];
    for (const Vec2& p : ring) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    const double ext = std::max((hi - lo).maxCoeff(), 1e-9);
    const int g = std::clamp(int(std::sqrt(double(n))), 1, 2048);
    const double cell = ext / g * (1.0 + 1e-9);
    std::vector<std::vector<uint32_t>> buckets(size_t(g) * size_t(g));
    auto cell_of = [&](double v, double o) { return std::clamp(int((v - o) / cell), 0, g - 1); };
    for (size_t i = 0; i < n; ++i) {
        const Vec2 &a = ring[i], &b = ring[(i + 1) % n];
        const int x0 = cell_of(std::min(a.x(), b.x()), lo.x()), x1 = cell_of(std::max(a.x(), b.x()), lo.x());
        const int y0 = cell_of(std::min(a.y(), b.y()), lo.y()), y1 = cell_of(std::max(a.y(), b.y()), lo.y());
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) buckets[size_t(y) * size_t(g) + size_t(x)].push_back(uint32_t(i));
    }
    size_t budget = 20'000'000;
    for (const std::vector<uint32_t>& b : buckets)
        for (size_t u = 0; u < b.size(); ++u)
            for (size_t v = u + 1; v < b.size(); ++v) {
                if (budget-- == 0) return std::nullopt;
                const size_t i = b[u], j = b[v];
                if (j == i + 1 || i == j + 1 || (i == 0 && j == n - 1) || (j == 0 && i == n - 1)) continue;
                if (segments_cross(ring[i], ring[(i + 1) % n], ring[j], ring[(j + 1) % n]))
                    return std::make_pair(std::min(i, j), std::max(i, j));
            }
    return std::nullopt;
}

namespace {

bool read_ring(JsonReader& r, const Json& j, const std::string& path, Ring& ring, std::vector<Diagnostic>& warnings) {
    if (!j.is_array()) {
        r.error(path, "expected a ring: an array of [x, y] positions");
        return false;
    }
    if (j.size() > 5'000'000) {
        r.error(path, "ring has more than 5,000,000 positions");
        return false;
    }
    for (size_t i = 0; i < j.size(); ++i) {
        const Json& p = j[i];
        if (!p.is_array() || p.size() < 2 || !p[0].is_number() || !p[1].is_number()) {
            r.error(path + "/" + std::to_string(i), "expected a position [x, y] of numbers (site-frame metres)");
            return false;
        }
        Vec2 v(p[0].get<double>(), p[1].get<double>());
        if (!v.allFinite()) {
            r.error(path + "/" + std::to_string(i), "position must be finite");
            return false;
        }
        ring.push_back(v);
    }
    if (ring.size() >= 2 && ring.front() == ring.back())
        ring.pop_back();
    else if (ring.size() >= 3)
        warnings.push_back({r.file(), 0, 0, path,
                            "the ring is not closed (a GeoJSON ring repeats its first position at the end); read "
                            "as closed by an edge from its last position back to its first -- check that no "
                            "position is missing"});
    if (ring.size() < 3) {
        r.error(path, "a ring needs at least three distinct positions");
        return false;
    }
    if (const auto x = ring_self_crossing(ring)) {
        const auto [i, k] = *x;
        char buf[320];
        std::snprintf(buf, sizeof buf,
                      "the ring crosses itself: its edge from position %zu (%.3f, %.3f) crosses the edge from "
                      "position %zu (%.3f, %.3f); a self-crossing outline has no clear inside -- redraw it so that "
                      "no two edges cross",
                      i, ring[i].x(), ring[i].y(), k, ring[k].x(), ring[k].y());
        r.error(path, buf);
        return false;
    }
    return true;
}

bool read_polygon(JsonReader& r, const Json& j, const std::string& path, PolygonPart& part,
                  std::vector<Diagnostic>& warnings) {
    if (!j.is_array() || j.empty()) {
        r.error(path, "expected a Polygon's coordinates: an array of rings (outer first)");
        return false;
    }
    if (!read_ring(r, j[0], path + "/0", part.outer, warnings)) return false;
    for (size_t i = 1; i < j.size(); ++i) {
        Ring hole;
        if (!read_ring(r, j[i], path + "/" + std::to_string(i), hole, warnings)) return false;
        part.holes.push_back(std::move(hole));
    }
    return true;
}

}  // namespace

std::string zones_geojson_text(const std::vector<Zone>& zones, const char* name_property) {
    Json features = Json::array();
    for (const Zone& z : zones) {
        Json polys = Json::array();
        for (const PolygonPart& p : z.parts) {
            Json rings = Json::array();
            auto ring_json = [](const Ring& r) {
                Json a = Json::array();
                for (const Vec2& q : r) a.push_back({q.x(), q.y()});
                if (!r.empty()) a.push_back({r.front().x(), r.front().y()});  // GeoJSON rings are closed
                return a;
            };
            rings.push_back(ring_json(p.outer));
            for (const Ring& h : p.holes) rings.push_back(ring_json(h));
            polys.push_back(rings);
        }
        features.push_back({{"type", "Feature"},
                            {"properties", {{name_property, z.name}}},
                            {"geometry", {{"type", "MultiPolygon"}, {"coordinates", polys}}}});
    }
    const Json doc = {{"type", "FeatureCollection"}, {"features", features}};
    return doc.dump(2) + "\n";
}

Loaded<std::vector<Zone>> load_zones(const std::string& path, const char* name_property) {
    Loaded<std::vector<Zone>> out;
    Loaded<Json> j = read_json_file(path, 256u << 20);
    if (!j.ok()) {
        out.errors = j.errors;
        return out;
    }
    JsonReader r(path, out.errors);
    const Json& root = *j.value;
    auto type = r.string(root, "", "type", true);
    if (!type) return out;
    if (*type != "FeatureCollection") {
        r.error("/type", "expected \"FeatureCollection\", found \"" + *type + "\"");
        return out;
    }
    const Json* features = r.member(root, "", "features", true);
    if (!features) return out;
    if (!features->is_array()) {
        r.error("/features", "expected an array of features");
        return out;
    }
    std::vector<Zone> zones;
    for (size_t i = 0; i < features->size(); ++i) {
        const Json& f = (*features)[i];
        const std::string fp = "/features/" + std::to_string(i);
        const Json* geom = r.member(f, fp, "geometry", true);
        if (!geom) continue;
        Zone z;
        const bool materials = std::strcmp(name_property, "material") == 0;
        const Json* props = f.is_object() && f.contains("properties") && f["properties"].is_object() ? &f["properties"] : nullptr;
        // The other kind's property: a keep-out file given as the materials
        // map, or the other way round.
        const char* other = materials ? "name" : "material";
        const bool has_other = props && props->contains(other) && (*props)[other].is_string();
        if (props && props->contains(name_property) && (*props)[name_property].is_string())
            z.name = (*props)[name_property].get<std::string>();
        else if (!materials)
            z.name = "zone " + std::to_string(i);
        if (materials && z.name.empty()) {
            r.error(fp + "/properties/material",
                    std::string("a materials feature needs properties.material (e.g. \"sand\")") +
                        (has_other ? "; this one has properties.name, as a keep-out zone does: is this the keep-out "
                                     "file given as \"materials\"?"
                                   : ""));
            continue;
        }
        if (!materials && has_other && !(props->contains("name") && (*props)["name"].is_string()))
            out.warnings.push_back({path, 0, 0, fp + "/properties",
                                    "a keep-out feature with properties.material but no properties.name, as a "
                                    "materials patch has: is this the materials file given as \"keepout\"? Taken as "
                                    "keep-out zone '" + z.name + "'"});
        auto gtype = r.string(*geom, fp + "/geometry", "type", true);
        const Json* coords = r.member(*geom, fp + "/geometry", "coordinates", true);
        if (!gtype || !coords) continue;
        const std::string cp = fp + "/geometry/coordinates";
        if (*gtype == "Polygon") {
            PolygonPart part;
            if (read_polygon(r, *coords, cp, part, out.warnings)) z.parts.push_back(std::move(part));
        } else if (*gtype == "MultiPolygon") {
            if (!coords->is_array()) {
                r.error(cp, "expected an array of polygons");
                continue;
            }
            for (size_t k = 0; k < coords->size(); ++k) {
                PolygonPart part;
                if (read_polygon(r, (*coords)[k], cp + "/" + std::to_string(k), part, out.warnings))
                    z.parts.push_back(std::move(part));
            }
        } else {
            r.error(fp + "/geometry/type", "expected Polygon or MultiPolygon, found \"" + *gtype + "\"");
            continue;
        }
        if (!z.parts.empty()) {
            update_bounds(z);
            zones.push_back(std::move(z));
        }
    }
    if (out.errors.empty()) out.value = std::move(zones);
    return out;
}

}  // namespace traverse
