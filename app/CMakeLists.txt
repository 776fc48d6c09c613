# The command-line program: thin wiring of the modules.
add_library(traverse_app STATIC world.cpp investigate.cpp)
target_include_directories(traverse_app PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_app PUBLIC traverse_assets traverse_sequence traverse_sim traverse_render traverse_plot CLI11::CLI11)

add_executable(traverse main.cpp verb_rehearse.cpp verb_render.cpp verb_compare.cpp verb_diagnose.cpp verb_fit.cpp
  verb_history.cpp)
target_link_libraries(traverse PRIVATE traverse_app traverse_render)
