find_package(GTest REQUIRED)
find_package(PNG REQUIRED)  # PNG::PNG is directory-scoped: assets/ finds it for itself
include(GoogleTest)

file(GLOB TRAVERSE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
# The test files compile as an object library, so that (with Ninja) they
# build alongside the libraries and programs; only the test binary's link
# waits for the programs the CLI tests run (traverse, traverse-editor;
# tools/: make_truth).
set(TRAVERSE_TEST_LIBS traverse_synthetic traverse_app traverse_editor_gui traverse_render traverse_plot GDAL::GDAL PNG::PNG
  GTest::gtest_main)
add_library(traverse_test_objects OBJECT ${TRAVERSE_TEST_SOURCES})
target_link_libraries(traverse_test_objects PRIVATE ${TRAVERSE_TEST_LIBS})
target_compile_definitions(traverse_test_objects PRIVATE
  TRAVERSE_SHARED_DIR="${TRAVERSE_SHARED_DIR}"
  TRAVERSE_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  TRAVERSE_BINARY="$<TARGET_FILE:traverse>"
  TRAVERSE_EDITOR_BINARY="$<TARGET_FILE:traverse-editor>")
# tests/sanitizer_build.hpp: a few exhaustive tests check fewer cases under the sanitizers.
# (Compiling the tests' own code at -O0 there was tried: 40 % less build time
# for the tests, but library-heavy tests slowed down too -- the libraries'
# calls to inline Eigen and std code can bind to the tests' -O0 copies -- and
# the suite's test times grew by 11 minutes in total, more than was saved.)
if(TRAVERSE_SANITIZE)
  target_compile_definitions(traverse_test_objects PRIVATE TRAVERSE_SANITIZED=1)
endif()
traverse_pch(traverse_test_objects <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Core> <Eigen/Geometry> <filesystem>
  <fstream> <functional> <optional> <string> <vector>)
traverse_unity(traverse_test_objects 8)
add_executable(traverse_tests $<TARGET_OBJECTS:traverse_test_objects>)
target_link_libraries(traverse_tests PRIVATE ${TRAVERSE_TEST_LIBS})
add_dependencies(traverse_tests traverse traverse-editor)
# The mesh-terrain cache (assets/terrain_cache.hpp) of the tests and the CLI
# runs they start lives in the build tree, not the user's ~/.cache.
gtest_discover_tests(traverse_tests DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600
  ENVIRONMENT "XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/test-cache")
