cmake_minimum_required(VERSION 3.22)
project(traverse VERSION 0.1 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(TRAVERSE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(TRAVERSE_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(TRAVERSE_BENCH "Build Google Benchmark targets" ON)

add_compile_options(-Wall -Wextra -Wpedantic)
if(TRAVERSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(assimp REQUIRED)
find_package(GDAL REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)

# Where the bundled assets live, and the third-party data beside the repo.
set(TRAVERSE_ASSETS_DIR "${CMAKE_SOURCE_DIR}/assets/data")
set(TRAVERSE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared")

add_subdirectory(sim)
add_subdirectory(sequence)
add_subdirectory(assets)
add_subdirectory(render)
add_subdirectory(app)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
add_subdirectory(tools)
