# Benchmarks (Google Benchmark) and small generators. Benchmarks never run in CI.
if(TRAVERSE_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(bench_kinematics bench_kinematics.cpp)
  target_link_libraries(bench_kinematics PRIVATE traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_render bench_render.cpp)
  target_link_libraries(bench_render PRIVATE traverse_assets traverse_render benchmark::benchmark)
  add_executable(bench_effects bench_effects.cpp)
  target_link_libraries(bench_effects PRIVATE traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_urdf bench_urdf.cpp)  # issue 6: URDF import, rehearsing with the imported rover
  target_link_libraries(bench_urdf PRIVATE traverse_assets traverse_sim benchmark::benchmark)
  target_compile_definitions(bench_urdf PRIVATE TRAVERSE_SHARED_DIR="${TRAVERSE_SHARED_DIR}")
endif()

add_executable(make_dem make_dem.cpp)
target_link_libraries(make_dem PRIVATE traverse_dem_write)
