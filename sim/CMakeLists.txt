# Physics: terrain queries, settling, effects, rehearsal. No files, no GL.
pkg_check_modules(MUPARSER REQUIRED IMPORTED_TARGET muparser)
add_library(traverse_sim STATIC
  terrain.cpp settle.cpp rehearsal.cpp rover_model.cpp zones.cpp effects.cpp
  compare.cpp fit.cpp diagnose.cpp clearance.cpp)
target_include_directories(traverse_sim PUBLIC ${CMAKE_SOURCE_DIR})
# Model-vs-measurement fitting: Ceres Solver (least squares, robust losses, bounds).
find_package(Ceres REQUIRED)
find_package(Threads REQUIRED)
target_link_libraries(traverse_sim PUBLIC Eigen3::Eigen Threads::Threads PRIVATE PkgConfig::MUPARSER Ceres::ceres)
# Flight-rule checks and the Monte Carlo dispersion (issue 11).
target_sources(traverse_sim PRIVATE check.cpp dispersion.cpp)
traverse_pch(traverse_sim <Eigen/Core> <Eigen/Geometry> <Eigen/Dense> <functional> <optional> <string> <vector>)
# Synthetic terrains from height functions, for the tests and benchmarks only
# (no program links it).
add_library(traverse_synthetic STATIC synthetic_terrain.cpp)
target_link_libraries(traverse_synthetic PUBLIC traverse_sim)
