// Where a world-anchored label goes when its place is under a fixed overlay
// (the legend, the scale bar, the north arrow, a colour bar): moved just past
// an overlay it is under, the shortest such move that clears them all and
// stays in the image. Pure geometry in image pixels (x right, y down), so it
// is tested without a GL context.
#pragma once

#include <optional>
#include <vector>

namespace traverse {

struct PixelRect {
    float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    bool overlaps(const PixelRect& o, float margin) const {
        return !(x1 + margin <= o.x0 || x0 - margin >= o.x1 || y1 + margin <= o.y0 || y0 - margin >= o.y1);
    }
};

// `r` unchanged when it keeps `margin` clear of every box (inside the image
// or not); else `r` moved right, left, down or up to just past a box it
// overlaps (to `margin` + 0.5 px from it), the shortest such move that
// clears every box and stays within the w x h image; nullopt when none does.
std::optional<PixelRect> clear_of_boxes(const PixelRect& r, const std::vector<PixelRect>& boxes, float w, float h,
                                        float margin);

}  // namespace traverse
