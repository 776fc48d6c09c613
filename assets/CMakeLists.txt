# Everything about files: readers and writers of every format, bundled assets.
add_library(traverse_diagnostics STATIC diagnostics.cpp)
target_include_directories(traverse_diagnostics PUBLIC ${CMAKE_SOURCE_DIR})

find_package(PNG REQUIRED)
add_library(traverse_dem_write STATIC dem_write.cpp)
target_include_directories(traverse_dem_write PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_dem_write PUBLIC PNG::PNG)

add_library(traverse_assets STATIC
  json_util.cpp rover_io.cpp scenario_io.cpp trajectory_io.cpp
  terrain_io.cpp terrain_mesh_io.cpp terrain_dem_io.cpp terrain_geotiff_io.cpp terrain_cache.cpp
  mesh_import.cpp mesh_precheck.cpp mesh_io.cpp telemetry_io.cpp campaign_io.cpp history_io.cpp)
target_include_directories(traverse_assets PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_assets PUBLIC traverse_sim traverse_diagnostics nlohmann_json::nlohmann_json
  traverse_dem_write
  PRIVATE assimp::assimp GDAL::GDAL PkgConfig::STB)
target_compile_definitions(traverse_assets PUBLIC TRAVERSE_ASSETS_DIR="${TRAVERSE_ASSETS_DIR}")
target_sources(traverse_assets PRIVATE model_io.cpp)  # effects model files (issue 3)
# URDF rover models (issue 6), read with urdfdom.
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
target_sources(traverse_assets PRIVATE urdf_io.cpp)
target_link_libraries(traverse_assets PRIVATE PkgConfig::URDFDOM)
# traverse check / export (issue 11): rules files, check reports, input fingerprints (SHA-256 by libcrypto).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_sources(traverse_assets PRIVATE rules_io.cpp check_io.cpp sha256.cpp)
target_link_libraries(traverse_assets PRIVATE OpenSSL::Crypto)
traverse_pch(traverse_assets <nlohmann/json.hpp> <Eigen/Core> <Eigen/Geometry> <filesystem> <functional> <optional>
  <string> <vector>)
