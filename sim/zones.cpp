#include "sim/zones.hpp"

namespace traverse {
namespace {

// Even-odd crossing test.
bool ring_contains(const Ring& ring, Vec2 p) {
    bool inside = false;
    const size_t n = ring.size();
    for (size_t i = 0, j = n - 1; i < n; j = i++) {
        const Vec2& a = ring[i];
        const Vec2& b = ring[j];
        if ((a.y() > p.y()) != (b.y() > p.y())) {
            const double x_cross = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
            if (p.x() < x_cross) inside = !inside;
        }
    }
    return inside;
}

}  // namespace

bool segments_cross(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    auto side = [](Vec2 o, Vec2 u, Vec2 v) {
        return (u.x() - o.x()) * (v.y() - o.y()) - (u.y() - o.y()) * (v.x() - o.x());
    };
    const double o1 = side(a, b, c), o2 = side(a, b, d), o3 = side(c, d, a), o4 = side(c, d, b);
    return ((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0));
}

void update_bounds(Zone& zone) {
    Vec2 lo(1e300, 1e300), hi(-1e300, -1e300);
    for (const PolygonPart& part : zone.parts)
        for (const Vec2& v : part.outer) {
            lo = lo.cwiseMin(v);
            hi = hi.cwiseMax(v);
        }
    zone.min_m = lo;
    zone.max_m = hi;
}

bool contains(const Zone& zone, Vec2 p) {
    if (p.x() < zone.min_m.x() || p.y() < zone.min_m.y() || p.x() > zone.max_m.x() ||
        p.y() > zone.max_m.y())
        return false;
    for (const PolygonPart& part : zone.parts) {
        if (!ring_contains(part.outer, p)) continue;
        bool in_hole = false;
        for (const Ring& hole : part.holes) in_hole = in_hole || ring_contains(hole, p);
        if (!in_hole) return true;
    }
    return false;
}

int MaterialMap::material_at(Vec2 p) const {
    for (int i = static_cast<int>(zones.size()) - 1; i >= 0; --i)
        if (contains(zones[i], p)) return i;
    return -1;
}

const std::string& MaterialMap::name_at(Vec2 p) const {
    static const std::string kDefault = "default";
    const int i = material_at(p);
    return i < 0 ? kDefault : zones[i].name;
}

}  // namespace traverse
