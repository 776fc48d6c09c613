# GL-free scene and the GL renderer (see issue 4).
# traverse_scene: the pure scene description (tests inspect it without GL).
add_library(traverse_scene STATIC scene.cpp dispersion_layer.cpp label_layout.cpp)
target_include_directories(traverse_scene PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_scene PUBLIC traverse_sim)

# traverse_render: draws scenes with OpenGL 3.3+; OSMesa off-screen context and PNG output.
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
add_library(traverse_render STATIC gl_renderer.cpp offscreen.cpp)
target_include_directories(traverse_render PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_render PUBLIC traverse_scene PkgConfig::OSMESA PkgConfig::STB)

# traverse_plot: line, point and bar plots as PNG through PLplot's pngcairo
# device (render/plot.hpp). Separate so programs that do not plot need no PLplot.
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
add_library(traverse_plot STATIC plot.cpp)
target_include_directories(traverse_plot PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(traverse_plot PRIVATE PkgConfig::PLPLOT)
