# Benchmarks (Google Benchmark) and small generators. Benchmarks never run in CI.
if(TRAVERSE_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(bench_kinematics bench_kinematics.cpp)
  target_link_libraries(bench_kinematics PRIVATE traverse_synthetic traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_render bench_render.cpp)
  target_link_libraries(bench_render PRIVATE traverse_synthetic traverse_assets traverse_render benchmark::benchmark)
  add_executable(bench_effects bench_effects.cpp)
  target_link_libraries(bench_effects PRIVATE traverse_synthetic traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_urdf bench_urdf.cpp)  # issue 6: URDF import, rehearsing with the imported rover
  target_link_libraries(bench_urdf PRIVATE traverse_synthetic traverse_assets traverse_sim benchmark::benchmark)
  target_compile_definitions(bench_urdf PRIVATE TRAVERSE_SHARED_DIR="${TRAVERSE_SHARED_DIR}")
  add_executable(bench_mesh_import bench_mesh_import.cpp)  # issue 10: child-process import, terrain cache
  target_link_libraries(bench_mesh_import PRIVATE traverse_assets benchmark::benchmark)
  target_compile_definitions(bench_mesh_import PRIVATE TRAVERSE_SHARED_DIR="${TRAVERSE_SHARED_DIR}")
  add_executable(bench_fit bench_fit.cpp)  # issue 9: diagnose, fit, a 20-drive campaign on 1 and 2 threads
  target_link_libraries(bench_fit PRIVATE traverse_synthetic traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_check bench_check.cpp)  # issue 11: check, dispersion on 1 and 2 threads
  target_link_libraries(bench_check PRIVATE traverse_synthetic traverse_assets traverse_sequence traverse_sim benchmark::benchmark)
  add_executable(bench_editor bench_editor.cpp)  # issue 12: open to first frame, edit + redraw, orbit frame
  target_link_libraries(bench_editor PRIVATE traverse_editor_gui traverse_dem_write benchmark::benchmark)
  add_executable(bench_dem_scaling bench_dem_scaling.cpp)  # issue 10: DEM open and drive cost against its size
  target_link_libraries(bench_dem_scaling PRIVATE traverse_assets traverse_sim benchmark::benchmark)
  target_compile_definitions(bench_dem_scaling PRIVATE TRAVERSE_MAKE_DEM="$<TARGET_FILE:make_dem>")
  add_dependencies(bench_dem_scaling make_dem)
endif()

add_executable(make_dem make_dem.cpp)
target_link_libraries(make_dem PRIVATE traverse_dem_write)

# Synthetic truth for compare / diagnose / fit: an independent rover model, no sim/ physics.
add_executable(make_truth make_truth.cpp)
target_link_libraries(make_truth PRIVATE traverse_dem_write nlohmann_json::nlohmann_json Eigen3::Eigen GDAL::GDAL)
target_compile_definitions(make_truth PRIVATE TRAVERSE_ASSETS_DIR="${TRAVERSE_ASSETS_DIR}")
if(TARGET traverse_tests)
  add_dependencies(traverse_tests make_truth)  # tests/test_truth_generator.cpp runs it
endif()
