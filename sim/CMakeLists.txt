# Physics: terrain queries, settling, effects, rehearsal. No files, no GL.
add_library(traverse_sim STATIC
  terrain.cpp settle.cpp rehearsal.cpp rover_model.cpp zones.cpp synthetic_terrain.cpp)
target_include_directories(traverse_sim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_sim PUBLIC Eigen3::Eigen)
