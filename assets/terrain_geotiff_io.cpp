// GeoTIFF DEMs through the GDAL C API: north-up, projected CRS in metres
// (a geographic CRS is refused, no CRS is a warning), band 1 as heights,
// nodata and non-finite cells as holes; kept as a height grid as the PNG16 DEM is.
#include "assets/terrain_detail.hpp"

#include <cpl_error.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <memory>
#include <mutex>
#include <new>

namespace traverse::terrain_detail {

namespace {

struct GdalErrors {
    std::string last;
};

void CPL_STDCALL capture_gdal_error(CPLErr level, CPLErrorNum, const char* message) {
    if (level < CE_Failure) return;  // warnings and debug stay quiet
    auto* errors = static_cast<GdalErrors*>(CPLGetErrorHandlerUserData());
    if (errors && message) errors->last = message;
}

// Installs the quiet, capturing handler for the lifetime of the object
// (GDAL's handler stack is per thread, so this does not disturb other users).
class ScopedGdalErrors {
public:
    ScopedGdalErrors() { CPLPushErrorHandlerEx(capture_gdal_error, &errors_); }
    ~ScopedGdalErrors() { CPLPopErrorHandler(); }
    ScopedGdalErrors(const ScopedGdalErrors&) = delete;
    ScopedGdalErrors& operator=(const ScopedGdalErrors&) = delete;
    std::string last() const { return errors_.last.empty() ? std::string("unknown GDAL error") : errors_.last; }

private:
    GdalErrors errors_;
};

}  // namespace

Loaded<HeightGrid> load_geotiff(const std::string& path, const TerrainLimits& limits) {
    static std::once_flag registered;
    std::call_once(registered, [] { GDALAllRegister(); });
    ScopedGdalErrors errors;

    const char* const drivers[] = {"GTiff", nullptr};
    std::unique_ptr<void, void (*)(void*)> ds(
        GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, drivers, nullptr, nullptr),
        [](void* h) {
            if (h) GDALClose(h);
        });
    if (!ds) {
        // GDAL's reason is often "unknown": say what the bytes are.
        std::ifstream f(path, std::ios::binary);
        std::string head(8, '\0');
        f.read(head.data(), 8);
        head.resize(size_t(std::max<std::streamsize>(f.gcount(), 0)));
        const bool tiff = head.size() >= 4 && (head.compare(0, 4, std::string("II*\0", 4)) == 0 ||
                                               head.compare(0, 4, std::string("MM\0*", 4)) == 0 ||
                                               head.compare(0, 4, std::string("II+\0", 4)) == 0 ||
                                               head.compare(0, 4, std::string("MM\0+", 4)) == 0);
        std::string what;
        if (head.empty()) what = "the file is empty";
        else if (head.rfind("\x89PNG", 0) == 0) what = "the file is a PNG image, not a TIFF (a PNG height image needs a *.dem.json descriptor)";
        else if (head.rfind("\xff\xd8", 0) == 0) what = "the file is a JPEG image, not a TIFF";
        else if (!tiff) what = "the file does not start as a TIFF does (II* or MM*): it is not a GeoTIFF";
        else what = "the TIFF is truncated or corrupt";
        const std::string gdal = errors.last();
        return failure<HeightGrid>(path, "cannot open as a GeoTIFF: " + what +
                                             (gdal.empty() || gdal.find("unknown") != std::string::npos ? "" : " (" + gdal + ")"));
    }
    if (GDALGetRasterCount(ds.get()) < 1) return failure<HeightGrid>(path, "the GeoTIFF has no raster band");

    double gt[6] = {0, 1, 0, 0, 0, 1};
    if (GDALGetGeoTransform(ds.get(), gt) != CE_None)
        return failure<HeightGrid>(path, "the GeoTIFF has no geotransform, so its cell size and position are unknown");
    if (gt[2] != 0.0 || gt[4] != 0.0)
        return failure<HeightGrid>(path, "the GeoTIFF's geotransform is rotated or sheared; warp it to a north-up "
                                          "grid first (e.g. gdalwarp)");
    if (!std::isfinite(gt[1]) || !std::isfinite(gt[5]) || gt[1] == 0.0 || gt[5] == 0.0)
        return failure<HeightGrid>(path, "the GeoTIFF's geotransform has a zero or non-finite cell size");

    Loaded<HeightGrid> out;
    if (OGRSpatialReferenceH srs = GDALGetSpatialRef(ds.get())) {
        if (OSRIsGeographic(srs))
            return failure<HeightGrid>(path, "the GeoTIFF is in a geographic (latitude/longitude) CRS; a projected "
                                              "CRS in metres is needed (reproject it, e.g. gdalwarp -t_srs to UTM)");
        if (OSRIsProjected(srs)) {
            char* unit_name = nullptr;
            const double to_metres = OSRGetLinearUnits(srs, &unit_name);
            if (std::abs(to_metres - 1.0) > 1e-9)
                return failure<HeightGrid>(path, std::string("the GeoTIFF's projected CRS is in ") +
                                                      (unit_name ? unit_name : "unknown units") +
                                                      "; a projected CRS in metres is needed");
        }
    } else {
        out.warnings.push_back(diag(path, "the GeoTIFF has no CRS; its coordinates are taken as site-frame metres"));
    }

    const int cols = GDALGetRasterXSize(ds.get());
    const int rows = GDALGetRasterYSize(ds.get());
    if (const std::string problem = check_grid_size(uint64_t(std::max(cols, 0)), uint64_t(std::max(rows, 0)));
        !problem.empty())
        return failure<HeightGrid>(path, problem);
    if (const std::string problem = check_memory(estimate_dem_bytes(uint64_t(cols), uint64_t(rows)), limits,
                                                 "a " + std::to_string(cols) + " x " + std::to_string(rows) + " DEM");
        !problem.empty())
        return failure<HeightGrid>(path, problem);

    GDALRasterBandH band = GDALGetRasterBand(ds.get(), 1);
    HeightGrid g;
    g.cols = cols;
    g.rows = rows;
    g.dx_m = gt[1];
    g.dy_m = gt[5];
    g.x0_m = gt[0] + 0.5 * gt[1];  // cell centres
    g.y0_m = gt[3] + 0.5 * gt[5];
    const size_t n = size_t(cols) * size_t(rows);
    try {
        g.z_m.resize(n);
        g.valid.resize(n);
    } catch (const std::bad_alloc&) {
        return failure<HeightGrid>(path, "out of memory for a " + std::to_string(cols) + " x " +
                                              std::to_string(rows) + " DEM");
    }
    if (GDALRasterIO(band, GF_Read, 0, 0, cols, rows, g.z_m.data(), cols, rows, GDT_Float64, 0, 0) != CE_None)
        return failure<HeightGrid>(path, "cannot read band 1: the file is truncated or corrupt (GDAL: " + errors.last() +
                                             "); export the DEM again");
    int has_nodata = 0;
    const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
    size_t valid = 0;
    for (size_t i = 0; i < n; ++i) {
        const double z = g.z_m[i];
        const bool missing = !std::isfinite(z) || (has_nodata && (z == nodata || (std::isnan(nodata) && std::isnan(z))));
        g.valid[i] = !missing;
        valid += g.valid[i];
    }
    if (valid == 0) return failure<HeightGrid>(path, "every cell of the GeoTIFF is nodata");
    // Heights as the band declares them: value * scale + offset (an Int16
    // DEM in centimetres has scale 0.01), in the band's unit.
    int has_scale = 0, has_offset = 0;
    const double scale = GDALGetRasterScale(band, &has_scale), offset = GDALGetRasterOffset(band, &has_offset);
    std::string unit = GDALGetRasterUnitType(band) ? GDALGetRasterUnitType(band) : "";
    std::transform(unit.begin(), unit.end(), unit.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
    double to_m = 1.0;
    auto has = [&](const char* w) { return unit.find(w) != std::string::npos; };
    if (unit.empty() || unit == "m")
        to_m = 1.0;
    else if (has("us survey") || unit == "us-ft" || unit == "ftus" || unit == "us ft" || has("us_survey"))
        to_m = 1200.0 / 3937.0;
    else if (unit == "ft" || has("feet") || has("foot"))
        to_m = 0.3048;
    else if (unit == "cm" || has("centimet"))
        to_m = 0.01;
    else if (unit == "mm" || has("millimet"))
        to_m = 0.001;
    else if (unit == "km" || has("kilomet"))
        to_m = 1000.0;
    else if (has("metre") || has("meter") || unit.rfind("m ", 0) == 0)
        to_m = 1.0;  // "metre (m)", "meters above sea level"
    else
        out.warnings.push_back(diag(path, "band 1's unit '" + unit + "' is not one this reader knows; its heights are read "
                                          "as metres (convert them with gdal_calc.py if they are not)"));
    const double a = (has_scale && std::isfinite(scale) ? scale : 1.0) * to_m;
    const double b = (has_offset && std::isfinite(offset) ? offset : 0.0) * to_m;
    if (a == 0.0) return failure<HeightGrid>(path, "band 1's scale is 0: every height would be the same");
    if (a != 1.0 || b != 0.0) {
        for (size_t i = 0; i < n; ++i)
            if (g.valid[i]) g.z_m[i] = g.z_m[i] * a + b;
        char msg[240];
        std::snprintf(msg, sizeof msg, "band 1's values are read as heights in metres = value x %.9g + %.9g (its %s%s%s)",
                      a, b, has_scale || has_offset ? "scale and offset" : "",
                      (has_scale || has_offset) && to_m != 1.0 ? ", and " : "", to_m != 1.0 ? ("unit " + unit).c_str() : "");
        out.warnings.push_back(diag(path, msg));
    }
    if (const std::string problem = check_grid_has_triangles(g); !problem.empty())
        return failure<HeightGrid>(path, problem);
    out.value = std::move(g);
    return out;
}

}  // namespace traverse::terrain_detail
