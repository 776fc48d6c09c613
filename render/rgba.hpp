// A colour with straight alpha, shared by the map scene and the plots (kept
// in its own header so render/plot.hpp does not pull in the scene or Eigen).
#pragma once

namespace traverse {

struct Rgba {
    float r = 1, g = 1, b = 1, a = 1;  // 0..1, straight (not premultiplied) alpha
};

}  // namespace traverse
