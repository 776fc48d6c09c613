// scenario.json (../shared/spec/formats.md): which terrain, rover, start
// pose, sequence and optional zones/model make up one drive. Paths are
// resolved relative to the scenario file.
#pragma once

#include "assets/diagnostics.hpp"
#include "sim/check.hpp"  // Goal
#include "sim/types.hpp"
#include "sim/zones.hpp"

#include <optional>

#include <string>
#include <utility>
#include <vector>

namespace traverse {

// Pose conventions on the way in and out (--frame).
enum class FrameConvention {
    Site,  // x east, y north, z up, yaw CCW from east
    Mer,   // MER site frame: x north, y east, z down, heading clockwise from north
};

struct Scenario {
    std::string file;          // the scenario file itself
    std::string terrain_path;  // resolved
    std::string rover;         // built-in name or resolved path
    std::string sequence_path;
    std::string keepout_path;    // "" when absent
    std::string materials_path;  // "" when absent
    std::string model_path;      // "" when absent
    std::string keepin_path;     // "" when absent: keep-in corridors (GeoJSON, like keepout)
    Pose2 start;                 // our site frame
    std::optional<Goal> goal;    // optional end-pose goal ("goal": {"x", "y", "tolerance_m", ...}), site frame
};

Loaded<Scenario> load_scenario(const std::string& path, FrameConvention frame = FrameConvention::Site);

// Reads a whole text file (at most max_bytes), or an error.
Loaded<std::string> read_text_file(const std::string& path, size_t max_bytes = 64u << 20);

// GeoJSON FeatureCollection of Polygon/MultiPolygon in site-frame metres.
// `name_property` is "name" for keep-out zones, "material" for materials.
Loaded<std::vector<Zone>> load_zones(const std::string& path, const char* name_property);
// The zones as the GeoJSON text load_zones reads back (MultiPolygons, rings
// closed, each zone's name under `name_property`).
std::string zones_geojson_text(const std::vector<Zone>& zones, const char* name_property);

// The first pair of non-adjacent edges (i, i+1) and (j, j+1) of a closed
// ring that cross, if any (the zone reader refuses such a ring: a
// self-crossing outline has no clear inside).
std::optional<std::pair<size_t, size_t>> ring_self_crossing(const Ring& ring);

// Frame conversion of a site position/heading between conventions.
Vec3 to_convention(const Vec3& p_site, FrameConvention f);
double yaw_to_convention_deg(double yaw_rad, FrameConvention f);
Vec3 from_convention(const Vec3& p, FrameConvention f);
double yaw_from_convention_rad(double yaw_deg, FrameConvention f);

}  // namespace traverse
