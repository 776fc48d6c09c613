# libFuzzer targets, one per input reader (README.md here). Configured only
# with -DTRAVERSE_FUZZ=ON and clang; the whole build is then instrumented for
# coverage and ASan+UBSan (top-level CMakeLists.txt). `fuzz_all` builds them.
set(TRAVERSE_FUZZ_TARGETS sequence scenario rover model telemetry geojson dem_descriptor dem_png mesh campaign history
  rules record urdf geotiff rover_file)
add_custom_target(fuzz_all)
foreach(t IN LISTS TRAVERSE_FUZZ_TARGETS)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE traverse_assets traverse_sequence traverse_dem_write)
  target_include_directories(fuzz_${t} PRIVATE ${CMAKE_SOURCE_DIR})
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzz_all fuzz_${t})
endforeach()

# The editor's script reader: its parser alone (the runner needs GL and the session).
add_executable(fuzz_editor_script fuzz_editor_script.cpp ${CMAKE_SOURCE_DIR}/app/editor/script_parse.cpp)
target_link_libraries(fuzz_editor_script PRIVATE traverse_assets traverse_sequence traverse_dem_write)
target_include_directories(fuzz_editor_script PRIVATE ${CMAKE_SOURCE_DIR})
target_link_options(fuzz_editor_script PRIVATE -fsanitize=fuzzer)
add_dependencies(fuzz_all fuzz_editor_script)
