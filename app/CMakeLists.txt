# The command-line program: thin wiring of the modules.
add_library(traverse_app STATIC world.cpp investigate.cpp)
target_include_directories(traverse_app PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_app PUBLIC traverse_assets traverse_sequence traverse_sim traverse_render traverse_plot CLI11::CLI11)

add_executable(traverse main.cpp verb_rehearse.cpp verb_render.cpp verb_compare.cpp verb_diagnose.cpp verb_fit.cpp
  verb_history.cpp)
target_link_libraries(traverse PRIVATE traverse_app traverse_render)
# check / export / merge-dispersion (issue 11); the version a record names, from git at configure time.
target_sources(traverse_app PRIVATE check_run.cpp)
target_sources(traverse PRIVATE verb_check.cpp verb_export.cpp verb_merge_dispersion.cpp)
execute_process(COMMAND git describe --tags --always --dirty WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE TRAVERSE_GIT_DESCRIBE OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_rc)
if(NOT git_rc EQUAL 0 OR TRAVERSE_GIT_DESCRIBE STREQUAL "")
  set(TRAVERSE_GIT_DESCRIBE "unknown")
endif()
set_source_files_properties(check_run.cpp PROPERTIES COMPILE_DEFINITIONS "TRAVERSE_GIT_DESCRIBE=\"${TRAVERSE_GIT_DESCRIBE}\"")

# The editor (issue 12). traverse_editor_core: the session, its actions, the
# rehearsal worker, the script runner and the session's scene -- no ImGui and
# no GL, so the tests drive it directly. traverse-editor: the ImGui panels and
# the two front ends (headless OSMesa, GLFW window) around it.
find_package(Threads REQUIRED)
add_library(traverse_editor_core STATIC editor/session.cpp editor/rehearser.cpp editor/script.cpp editor/script_parse.cpp
  editor/editor_scene.cpp)
target_link_libraries(traverse_editor_core PUBLIC traverse_app Threads::Threads)

pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
pkg_check_modules(GLFW3 REQUIRED IMPORTED_TARGET glfw3)
pkg_check_modules(X11 REQUIRED IMPORTED_TARGET x11)
find_library(MESHOPTIMIZER_LIB meshoptimizer REQUIRED)
add_library(traverse_editor_gui STATIC editor/gui.cpp editor/panel_files.cpp editor/panel_sequence.cpp
  editor/panel_effects.cpp editor/panel_validation.cpp editor/panel_measurement.cpp editor/panel_timeline.cpp
  editor/panel_help.cpp)
target_link_libraries(traverse_editor_gui PUBLIC traverse_editor_core traverse_render PkgConfig::IMGUI ${MESHOPTIMIZER_LIB})
add_executable(traverse-editor editor/main.cpp)
target_link_libraries(traverse-editor PRIVATE traverse_editor_gui PkgConfig::GLFW3 PkgConfig::X11)
set(TRAVERSE_APP_PCH <CLI/CLI.hpp> <nlohmann/json.hpp> <Eigen/Core> <Eigen/Geometry> <filesystem> <functional>
  <optional> <string> <vector>)
traverse_pch(traverse_app ${TRAVERSE_APP_PCH})
traverse_pch(traverse ${TRAVERSE_APP_PCH})
traverse_unity(traverse 0)  # main.cpp and the nine verb files in one
traverse_unity(traverse_app 0)
traverse_unity(traverse_editor_core 0)
traverse_unity(traverse_editor_gui 0)
traverse_pch(traverse_editor_core ${TRAVERSE_APP_PCH})
traverse_pch(traverse_editor_gui ${TRAVERSE_APP_PCH} <imgui.h>)
