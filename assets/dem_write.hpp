// Writer for the PNG16 DEM descriptor format (see formats.md, "DEM
// descriptor"): a 16-bit grey PNG plus its *.dem.json. Used by tools/make_dem
// and by tests that need a DEM on disk; the reader is in terrain_io.cpp.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace traverse {

// A 16-bit grey PNG, row-major, row 0 first (for a DEM: the north edge).
// values.size() must be width * height. Returns false and fills error on failure.
bool write_png16_grey(const std::string& path, int width, int height,
                      const std::vector<uint16_t>& values, std::string* error);

// A height grid to store as a DEM. heights_m is row-major, row 0 = north edge,
// column 0 = west edge; NaN marks a missing cell (written as raw value 0 with
// "nodata": 0, the heights then use 1..65535).
struct DemGrid {
    int width = 0;                          // columns
    int height = 0;                         // rows
    double cell_m = 1.0;                    // cell size, both directions
    std::array<double, 2> origin_m{0, 0};   // south-west cell centre, site frame
    std::vector<double> heights_m;          // width * height
};

// Writes prefix + ".png" and prefix + ".dem.json" (the descriptor names the PNG
// by its file name, so both stay side by side). z_range is the grid's min/max
// (padded when flat). Returns false and fills error on failure.
bool write_dem(const std::string& prefix, const DemGrid& grid, std::string* error);

}  // namespace traverse
