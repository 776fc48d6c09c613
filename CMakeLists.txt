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
if(TRAVERSE_FUZZ)
  # Coverage for libFuzzer on every library, plus ASan+UBSan (tests/fuzz/).
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TRAVERSE_FUZZ needs clang: configure with CC=clang-14 CXX=clang++-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Precompiled headers: the heavy third-party headers most files include
# (Eigen, nlohmann::json, CLI11, GoogleTest, Dear ImGui) are parsed once per
# target instead of once per file; a parse is 5-7 s of the 10-20 s a file
# costs. -DTRAVERSE_PCH=OFF builds without them.
option(TRAVERSE_PCH "Precompile the heavy third-party headers" ON)
function(traverse_pch target)
  if(TRAVERSE_PCH)
    target_precompile_headers(${target} PRIVATE ${ARGN})
  endif()
endfunction()

# Unity builds where files share the most inline code: the CLI verbs, the
# app and editor libraries and the test suite. Each file compiles CLI11's,
# nlohmann::json's and GoogleTest's inline code again, and code generation,
# not parsing, is 80 % of such a file's build; a batch compiles it once.
# Files are compiled in batches of traverse_unity(); a name one file defines
# at namespace scope must not clash with another's in the same target, and a
# file's using-declarations and overloads are seen by the files after it in
# its batch (a helper local to one file wants a name of its own).
# -DTRAVERSE_UNITY=OFF builds file by file (faster after a one-file edit).
option(TRAVERSE_UNITY "Unity-build the app, the editor and the test suite" ON)
function(traverse_unity target batch)
  if(TRAVERSE_UNITY)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${batch})
    # gcc warns of a class using a type from a file's anonymous namespace
    # (a TEST_F fixture, a pimpl's members) once a batch includes that file;
    # each such class is still in one file only.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -Wno-subobject-linkage)
    endif()
  endif()
endfunction()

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
if(TRAVERSE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
add_subdirectory(tools)
