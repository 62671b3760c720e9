# Preview pictures: Embree ray tracing of tubes, leaves and meshes; needs only tree and mesh.
treekit_add_library(render
  SOURCES
    src/camera.cpp
    src/image.cpp
    src/lod.cpp
    src/ray_scene.cpp
    src/render.cpp
    src/render_input.cpp
    src/render_scene.cpp
    src/screen_detail.cpp
    src/tree_scene.cpp
  PUBLIC treekit::tree treekit::mesh
  PRIVATE embree TBB::tbb $<BUILD_INTERFACE:treekit_stb>)
