// Named polygons on the site's horizontal plane: keep-out zones and surface
// materials. A zone is a multipolygon (outer rings with holes).
#pragma once

#include "sim/types.hpp"

#include <string>
#include <vector>

namespace traverse {

using Ring = std::vector<Vec2>;  // closed implicitly, site-frame metres

struct PolygonPart {
    Ring outer;
    std::vector<Ring> holes;
};

struct Zone {
    std::string name;  // keep-out: the zone name; materials: the material name
    std::vector<PolygonPart> parts;
    // Bounding box for a cheap reject.
    Vec2 min_m{0, 0}, max_m{0, 0};
};

// Fills the zone's bounding box from its rings.
void update_bounds(Zone& zone);
bool contains(const Zone& zone, Vec2 p_m);

// Do segments ab and cd cross at a point strictly inside both? Touching (an
// end on the other segment) and collinear overlaps are not crossings.
bool segments_cross(Vec2 a, Vec2 b, Vec2 c, Vec2 d);

// The later zone wins where zones overlap; outside all zones: "default".
struct MaterialMap {
    std::vector<Zone> zones;
    // Index into zones of the material at p, or -1 for the default material.
    int material_at(Vec2 p_m) const;
    const std::string& name_at(Vec2 p_m) const;
};

}  // namespace traverse
