// Labels under the legend (or another fixed overlay) move just past it.
#include "render/label_layout.hpp"

#include <gtest/gtest.h>

namespace traverse {
namespace {

const PixelRect kLegend{14, 14, 314, 214};  // top left, 300 x 200
const PixelRect kScaleBar{16, 1000, 216, 1066};

TEST(LabelLayout, ALabelClearOfTheOverlaysStaysWhereItIs) {
    const PixelRect r{800, 500, 860, 520};
    const auto p = clear_of_boxes(r, {kLegend, kScaleBar}, 1920, 1080, 3);
    ASSERT_TRUE(p);
    EXPECT_EQ(p->x0, r.x0);
    EXPECT_EQ(p->y0, r.y0);
    // Near the image edge but under nothing: in place too (not pulled across the image).
    const PixelRect edge{1900, 500, 1960, 520};
    EXPECT_EQ(clear_of_boxes(edge, {kLegend}, 1920, 1080, 3)->x0, edge.x0);
}

TEST(LabelLayout, ALabelUnderTheLegendMovesTheShortestWayPastIt) {
    // Near the legend's right edge: moved right, just past it (3 px), its size kept.
    const PixelRect r{290, 100, 350, 120};
    const auto p = clear_of_boxes(r, {kLegend, kScaleBar}, 1920, 1080, 3);
    ASSERT_TRUE(p);
    EXPECT_FLOAT_EQ(p->x0, kLegend.x1 + 3.5f);
    EXPECT_FLOAT_EQ(p->y0, r.y0);
    EXPECT_FLOAT_EQ(p->x1 - p->x0, 60);
    // Near its bottom edge: moved down.
    const PixelRect q{100, 200, 160, 220};
    const auto d = clear_of_boxes(q, {kLegend}, 1920, 1080, 3);
    ASSERT_TRUE(d);
    EXPECT_FLOAT_EQ(d->x0, q.x0);
    EXPECT_FLOAT_EQ(d->y0, kLegend.y1 + 3.5f);
    // Left and up would leave the image: not chosen even when shorter.
    const PixelRect c{16, 16, 40, 30};
    const auto e = clear_of_boxes(c, {kLegend}, 1920, 1080, 3);
    ASSERT_TRUE(e);
    EXPECT_FLOAT_EQ(e->x0, c.x0) << "down (201.5 px), not right (301.5)";
    EXPECT_FLOAT_EQ(e->y0, kLegend.y1 + 3.5f);
}

TEST(LabelLayout, AMoveThatLandsOnAnotherOverlayIsNotTaken) {
    // Below the legend is another box: the label goes right instead.
    const PixelRect under{14, 217, 314, 400};
    const PixelRect r{150, 195, 210, 212};  // moving down (22 px) would land on `under`
    const auto p = clear_of_boxes(r, {kLegend, under}, 1920, 1080, 3);
    ASSERT_TRUE(p);
    EXPECT_FALSE(p->overlaps(kLegend, 3));
    EXPECT_FALSE(p->overlaps(under, 3));
    EXPECT_FLOAT_EQ(p->x0, kLegend.x1 + 3.5f) << "right: the shortest move that clears both";
    // Boxes at fractional pixels (an image of another height than 1080
    // lines): the moved label still clears them.
    const float k = 2.0f / 3.0f;
    const PixelRect small{14 * k, 14 * k, 314 * k, 214 * k};
    for (float x = 100 * k; x < 314 * k; x += 7.3f * k) {
        const auto m = clear_of_boxes({x, 30 * k, x + 41 * k, 47 * k}, {small}, 1280, 720, 3 * k);
        ASSERT_TRUE(m) << x;
        EXPECT_FALSE(m->overlaps(small, 3 * k)) << x;
    }
    // Boxed in on every side within a small image: no place.
    EXPECT_FALSE(clear_of_boxes({20, 20, 60, 40}, {{0, 0, 100, 100}}, 100, 100, 3));
}

}  // namespace
}  // namespace traverse
