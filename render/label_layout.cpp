#include "render/label_layout.hpp"

#include <cmath>

namespace traverse {

std::optional<PixelRect> clear_of_boxes(const PixelRect& r, const std::vector<PixelRect>& boxes, float w, float h,
                                        float margin) {
    auto off_boxes = [&](const PixelRect& c) {
        for (const PixelRect& b : boxes)
            if (c.overlaps(b, margin)) return false;
        return true;
    };
    if (off_boxes(r)) return r;  // in place (even if partly outside the image, as any label near its edge)
    auto clear = [&](const PixelRect& c) { return c.x0 >= 0 && c.y0 >= 0 && c.x1 <= w && c.y1 <= h && off_boxes(c); };
    std::optional<PixelRect> best;
    float best_d = 0;
    auto consider = [&](float dx, float dy) {
        const PixelRect c{r.x0 + dx, r.y0 + dy, r.x1 + dx, r.y1 + dy};
        const float d = std::hypot(dx, dy);
        if ((!best || d < best_d) && clear(c)) {
            best = c;
            best_d = d;
        }
    };
    // Half a pixel beyond the margin, so that rounding cannot leave the moved
    // rectangle a hair inside it.
    const float past = margin + 0.5f;
    for (const PixelRect& b : boxes) {
        if (!r.overlaps(b, margin)) continue;  // moves past the boxes it is under, not across the image
        consider(b.x1 + past - r.x0, 0);  // right of it
        consider(b.x0 - past - r.x1, 0);  // left of it
        consider(0, b.y1 + past - r.y0);  // below it
        consider(0, b.y0 - past - r.y1);  // above it
    }
    return best;
}

}  // namespace traverse
