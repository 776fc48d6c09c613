# The command language: parsing .seq text, validation and export records.
add_library(traverse_sequence STATIC parser.cpp)
target_include_directories(traverse_sequence PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_sequence PUBLIC traverse_sim traverse_diagnostics)
# Command limits and the validated sequence record (issue 11).
target_sources(traverse_sequence PRIVATE command_rules.cpp record.cpp)
target_link_libraries(traverse_sequence PUBLIC traverse_assets)  # record.cpp: JSON with located errors (json_util)
