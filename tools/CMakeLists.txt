# Benchmarks (Google Benchmark) and small generators. Benchmarks never run in CI.
if(TRAVERSE_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(bench_kinematics bench_kinematics.cpp)
  target_link_libraries(bench_kinematics PRIVATE traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_render bench_render.cpp)
  target_link_libraries(bench_render PRIVATE traverse_assets traverse_render benchmark::benchmark)
  add_executable(bench_effects bench_effects.cpp)
  target_link_libraries(bench_effects PRIVATE traverse_assets traverse_sim benchmark::benchmark)
endif()

add_executable(make_dem make_dem.cpp)
target_link_libraries(make_dem PRIVATE traverse_dem_write)
