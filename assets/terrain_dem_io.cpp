// The PNG16 DEM descriptor (*.dem.json: a 16-bit greyscale PNG, its cell
// size, origin and height range, ../shared/spec/formats.md), read with
// nlohmann::json and stb_image, into a HeightGrid; and the check both raster
// formats (this one and GeoTIFF) share.
#include "assets/json_util.hpp"
#include "assets/terrain_detail.hpp"

#include <stb_image.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <new>
#include <optional>
#include <sstream>

namespace traverse::terrain_detail {

namespace fs = std::filesystem;

std::string check_grid_size(uint64_t cols, uint64_t rows) {
    if (cols > uint64_t(kMaxDemSide) || rows > uint64_t(kMaxDemSide))
        return "raster is " + std::to_string(cols) + " x " + std::to_string(rows) +
               " cells; at most " + std::to_string(kMaxDemSide) + " x " + std::to_string(kMaxDemSide) +
               " is accepted (resample or crop the DEM)";
    if (cols < 2 || rows < 2)
        return "raster is " + std::to_string(cols) + " x " + std::to_string(rows) +
               " cells; at least 2 x 2 are needed to make a surface";
    const uint64_t tris = 2 * (cols - 1) * (rows - 1);
    if (tris > kMaxDemTriangles)
        return "raster would make " + with_commas(tris) + " triangles; at most " +
               with_commas(kMaxDemTriangles) + " are accepted (resample or crop the DEM)";
    return {};
}

std::string check_grid_has_triangles(const HeightGrid& g) {
    // A triangle needs three valid corners of one 2 x 2 block.
    for (int r = 0; r + 1 < g.rows; ++r)
        for (int c = 0; c + 1 < g.cols; ++c) {
            const size_t i = size_t(r) * size_t(g.cols) + size_t(c);
            if (g.valid[i] + g.valid[i + 1] + g.valid[i + size_t(g.cols)] + g.valid[i + size_t(g.cols) + 1] >= 3)
                return {};
        }
    return "no triangles: no 2 x 2 block of neighbouring cells has heights";
}

Loaded<HeightGrid> load_dem_descriptor(const std::string& path, const TerrainLimits& limits) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return failure<HeightGrid>(path, "cannot open the file");
    std::ostringstream buffer;
    buffer << in.rdbuf();
    const std::string text = buffer.str();

    Loaded<Json> parsed = parse_json_text(text, path);
    if (!parsed.ok()) {
        Loaded<HeightGrid> out;
        out.errors = std::move(parsed.errors);
        return out;
    }
    const Json& doc = *parsed.value;

    Loaded<HeightGrid> out;
    auto error_at = [&](const std::string& where, std::string message) {
        Diagnostic d = diag(path, std::move(message));
        d.where = where;
        out.errors.push_back(std::move(d));
    };
    if (!doc.is_object()) {
        error_at("/", "expected a JSON object {\"dem\": ..., \"cell_m\": ..., \"origin\": ..., \"z_range\": ...}");
        return out;
    }
    static const char* const kKnown[] = {"dem", "cell_m", "origin", "z_range", "nodata"};
    for (const auto& item : doc.items()) {
        if (std::find(std::begin(kKnown), std::end(kKnown), item.key()) == std::end(kKnown)) {
            Diagnostic d = diag(path, "unknown key ignored");
            d.where = "/" + item.key();
            out.warnings.push_back(std::move(d));
        }
    }
    auto finite_number = [](const nlohmann::json& j) {
        return j.is_number() && std::isfinite(j.get<double>());
    };

    std::string dem_name;
    if (!doc.contains("dem")) error_at("/dem", "missing: expected the name of the 16-bit PNG, e.g. \"dem\": \"heights.png\"");
    else if (!doc["dem"].is_string() || doc["dem"].get<std::string>().empty())
        error_at("/dem", "expected a non-empty string naming the 16-bit PNG");
    else dem_name = doc["dem"].get<std::string>();

    double cell_m = 0.0;
    if (!doc.contains("cell_m")) error_at("/cell_m", "missing: expected the cell size in metres (a positive number)");
    else if (!finite_number(doc["cell_m"]) || doc["cell_m"].get<double>() <= 0.0)
        error_at("/cell_m", "expected a positive number (cell size in metres), got " + doc["cell_m"].dump());
    else cell_m = doc["cell_m"].get<double>();

    auto pair_of_numbers = [&](const char* key, const char* what, std::array<double, 2>* v) {
        const std::string where = std::string("/") + key;
        if (!doc.contains(key)) {
            error_at(where, std::string("missing: expected ") + what);
            return false;
        }
        const nlohmann::json& j = doc[key];
        if (!j.is_array() || j.size() != 2) {
            error_at(where, std::string("expected a 2-element array ") + what + ", got " + j.dump());
            return false;
        }
        bool ok = true;
        for (int i = 0; i < 2; ++i) {
            if (!finite_number(j[size_t(i)])) {
                error_at(where + "/" + std::to_string(i), "expected a finite number, got " + j[size_t(i)].dump());
                ok = false;
            } else {
                (*v)[size_t(i)] = j[size_t(i)].get<double>();
            }
        }
        return ok;
    };
    std::array<double, 2> origin{0, 0}, z_range{0, 0};
    pair_of_numbers("origin", "[x, y] of the south-west cell centre in metres", &origin);
    // z_min = z_max is a flat DEM (every value maps to that height).
    if (pair_of_numbers("z_range", "[z_min, z_max] in metres", &z_range) && !(z_range[0] <= z_range[1]))
        error_at("/z_range", "expected z_min <= z_max, got " + doc["z_range"].dump());

    std::optional<uint16_t> nodata;
    if (doc.contains("nodata")) {
        const nlohmann::json& j = doc["nodata"];
        if (!j.is_number_integer() && !(j.is_number() && finite_number(j) && std::floor(j.get<double>()) == j.get<double>()))
            error_at("/nodata", "expected an integer raw PNG value 0..65535, got " + j.dump());
        else if (j.get<double>() < 0 || j.get<double>() > 65535)
            error_at("/nodata", "expected a raw PNG value 0..65535, got " + j.dump());
        else nodata = uint16_t(j.get<double>());
    }
    if (!out.errors.empty()) return out;

    const fs::path png_path = fs::path(path).parent_path() / fs::path(dem_name);
    const std::string png = png_path.string();
    auto png_error = [&](std::string message) {
        error_at("/dem", std::move(message));
        return out;
    };
    std::error_code ec;
    if (!fs::exists(png_path, ec)) return png_error("the DEM image \"" + png + "\" was not found");
    if (const std::string problem = check_input_file(png); !problem.empty())
        return png_error("the DEM image \"" + png + "\" " + problem);

    // The size from the PNG header first: stb refuses images over 2^30
    // pixels with no reason a user can act on.
    {
        std::ifstream header(png, std::ios::binary);
        unsigned char b[24] = {};
        header.read(reinterpret_cast<char*>(b), sizeof b);
        // Only a PNG: stb reads other formats too (a 16-bit PGM with its
        // bytes swapped, silently wrong heights).
        if (header.gcount() < 8 || std::memcmp(b, "\x89PNG\r\n\x1a\n", 8) != 0)
            return png_error("the DEM image \"" + png +
                             "\" is not a PNG file: a DEM descriptor names a 16-bit greyscale PNG (convert the "
                             "image, e.g. gdal_translate -of PNG -ot UInt16, or give a GeoTIFF DEM as the terrain "
                             "itself)");
        if (header.gcount() == 24 && std::memcmp(b + 12, "IHDR", 4) == 0) {
            auto be32 = [](const unsigned char* p) {
                return uint64_t(p[0]) << 24 | uint64_t(p[1]) << 16 | uint64_t(p[2]) << 8 | uint64_t(p[3]);
            };
            const uint64_t pw = be32(b + 16), ph = be32(b + 20);
            if (const std::string problem = check_grid_size(pw, ph); !problem.empty())
                return png_error("the DEM image \"" + png + "\": " + problem);
            if (const std::string problem = check_memory(estimate_dem_bytes(pw, ph), limits,
                                                         "a " + std::to_string(pw) + " x " + std::to_string(ph) + " DEM");
                !problem.empty())
                return png_error("the DEM image \"" + png + "\": " + problem);
        }
    }
    int w = 0, h = 0, channels = 0;
    if (!stbi_info(png.c_str(), &w, &h, &channels))
        return png_error("cannot read the DEM image \"" + png + "\": " +
                         std::string(stbi_failure_reason() ? stbi_failure_reason() : "unknown format"));
    if (!stbi_is_16_bit(png.c_str()))
        return png_error("the DEM image \"" + png + "\" is 8-bit; heights need a 16-bit greyscale PNG "
                         "(re-export it with 16 bits per channel, or write it with tools/make_dem)");
    if (channels != 1)
        return png_error("the DEM image \"" + png + "\" has " + std::to_string(channels) +
                         " channels; heights need a single grey channel (16-bit greyscale PNG, no alpha)");
    if (const std::string problem = check_grid_size(uint64_t(w), uint64_t(h)); !problem.empty())
        return png_error("the DEM image \"" + png + "\": " + problem);
    if (const std::string problem = check_memory(estimate_dem_bytes(uint64_t(w), uint64_t(h)), limits,
                                                 "a " + std::to_string(w) + " x " + std::to_string(h) + " DEM");
        !problem.empty())
        return png_error("the DEM image \"" + png + "\": " + problem);

    int rw = 0, rh = 0, rc = 0;
    std::unique_ptr<stbi_us, void (*)(void*)> pixels(stbi_load_16(png.c_str(), &rw, &rh, &rc, 1), stbi_image_free);
    if (!pixels || rw != w || rh != h)
        return png_error("cannot decode the DEM image \"" + png + "\": " +
                         std::string(stbi_failure_reason() ? stbi_failure_reason() : "unknown error"));

    HeightGrid g;
    g.cols = w;
    g.rows = h;
    g.dx_m = cell_m;
    g.dy_m = -cell_m;
    g.x0_m = origin[0];
    g.y0_m = origin[1] + double(h - 1) * cell_m;  // row 0 is the north edge
    const size_t n = size_t(w) * size_t(h);
    try {
        g.z_m.resize(n);
        g.valid.resize(n);
    } catch (const std::bad_alloc&) {
        return png_error("out of memory for a " + std::to_string(w) + " x " + std::to_string(h) + " DEM");
    }
    const double scale = (z_range[1] - z_range[0]) / 65535.0;
    size_t valid = 0;
    for (size_t i = 0; i < n; ++i) {
        const uint16_t v = pixels.get()[i];
        g.valid[i] = !(nodata && v == *nodata);
        g.z_m[i] = z_range[0] + double(v) * scale;
        valid += g.valid[i];
    }
    pixels.reset();
    if (valid == 0) return png_error("every cell of the DEM image is nodata");
    if (const std::string problem = check_grid_has_triangles(g); !problem.empty())
        return png_error(problem + " (too many nodata cells)");
    out.value = std::move(g);
    return out;
}

}  // namespace traverse::terrain_detail
