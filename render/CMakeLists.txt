add_library(treekit_render
  src/camera.cpp
  src/image.cpp
  src/ray_scene.cpp
  src/render.cpp
  src/render_input.cpp
  src/render_scene.cpp
  src/tree_scene.cpp
)
add_library(treekit::render ALIAS treekit_render)
target_include_directories(treekit_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_render
  PUBLIC treekit::tree treekit::meshing
  PRIVATE embree TBB::tbb treekit_stb)
treekit_set_warnings(treekit_render)
