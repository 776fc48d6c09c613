#include "assets/dem_write.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>

namespace traverse {

namespace {

struct FileCloser {
    void operator()(std::FILE* f) const {
        if (f) std::fclose(f);
    }
};

}  // namespace

bool write_png16_grey(const std::string& path, int width, int height,
                      const std::vector<uint16_t>& values, std::string* error) {
    auto fail = [&](std::string msg) {
        if (error) *error = path + ": " + std::move(msg);
        return false;
    };
    if (width <= 0 || height <= 0 || values.size() != size_t(width) * size_t(height))
        return fail("image size does not match the number of values");
    std::unique_ptr<std::FILE, FileCloser> file(std::fopen(path.c_str(), "wb"));
    if (!file) return fail("cannot open for writing");

    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    if (!png) return fail("libpng: out of memory");
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, nullptr);
        return fail("libpng: out of memory");
    }
    // libpng reports errors by longjmp; only trivially destructible locals live
    // between here and the end of the writing.
    std::vector<png_byte> row(size_t(width) * 2);
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return fail("libpng failed while writing");
    }
    png_init_io(png, file.get());
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 16, PNG_COLOR_TYPE_GRAY,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, 9);
    png_write_info(png, info);
    for (int r = 0; r < height; ++r) {
        for (int c = 0; c < width; ++c) {
            const uint16_t v = values[size_t(r) * size_t(width) + size_t(c)];
            row[size_t(c) * 2] = png_byte(v >> 8);  // PNG is big-endian
            row[size_t(c) * 2 + 1] = png_byte(v & 0xff);
        }
        png_write_row(png, row.data());
    }
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    if (std::fflush(file.get()) != 0) return fail("write error");
    return true;
}

bool write_dem(const std::string& prefix, const DemGrid& grid, std::string* error) {
    const size_t n = size_t(std::max(grid.width, 0)) * size_t(std::max(grid.height, 0));
    if (n == 0 || grid.heights_m.size() != n) {
        if (error) *error = prefix + ": grid size does not match the number of heights";
        return false;
    }
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    bool any_missing = false;
    for (double z : grid.heights_m) {
        if (std::isnan(z)) {
            any_missing = true;
            continue;
        }
        lo = std::min(lo, z);
        hi = std::max(hi, z);
    }
    if (!std::isfinite(lo) || !std::isfinite(hi)) {
        if (error) *error = prefix + ": no finite height to write";
        return false;
    }
    if (hi - lo < 1e-6) {
        lo -= 0.5;
        hi += 0.5;
    }
    // With holes, raw 0 is reserved for "missing" and heights use 1..65535;
    // z_range still maps 0 -> min and 65535 -> max, so min is one step lower.
    const uint32_t first = any_missing ? 1 : 0;
    const double span_steps = 65535.0 - first;
    const double step = (hi - lo) / span_steps;
    const double zmin = lo - first * step;
    std::vector<uint16_t> raw(n);
    for (size_t i = 0; i < n; ++i) {
        const double z = grid.heights_m[i];
        if (std::isnan(z)) {
            raw[i] = 0;
            continue;
        }
        const double v = std::round((z - zmin) / step);
        raw[i] = uint16_t(std::clamp(v, double(first), 65535.0));
    }
    const std::string png_path = prefix + ".png";
    if (!write_png16_grey(png_path, grid.width, grid.height, raw, error)) return false;

    std::ostringstream json;
    json.precision(15);
    json << "{\n  \"dem\": \"" << std::filesystem::path(png_path).filename().string() << "\",\n"
         << "  \"cell_m\": " << grid.cell_m << ",\n"
         << "  \"origin\": [" << grid.origin_m[0] << ", " << grid.origin_m[1] << "],\n"
         << "  \"z_range\": [" << zmin << ", " << hi << "]";
    if (any_missing) json << ",\n  \"nodata\": 0";
    json << "\n}\n";
    std::ofstream out(prefix + ".dem.json", std::ios::binary);
    out << json.str();
    out.close();
    if (!out) {
        if (error) *error = prefix + ".dem.json: write error";
        return false;
    }
    return true;
}

}  // namespace traverse
