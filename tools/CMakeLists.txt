# Benchmarks (Google Benchmark) and small generators. Benchmarks never run in CI.
if(TRAVERSE_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(bench_kinematics bench_kinematics.cpp)
  target_link_libraries(bench_kinematics PRIVATE traverse_assets traverse_sim benchmark::benchmark)
  add_executable(bench_effects bench_effects.cpp)
  target_link_libraries(bench_effects PRIVATE traverse_assets traverse_sim benchmark::benchmark)
endif()
