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
