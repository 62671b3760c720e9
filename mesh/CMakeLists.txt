# Meshes and their files: the mesh type, tubes along the curves, instanced leaves, frames
# along curves, and OBJ/PLY/GLB files (GLB through tinygltf). No OpenMesh, no CGAL.
treekit_add_library(mesh
  SOURCES
    src/curve_frames.cpp
    src/gltf_builder.cpp
    src/gltf_writer.cpp
    src/leaves.cpp
    src/mesh.cpp
    src/mesh_io.cpp
    src/tubes.cpp
  PUBLIC treekit::tree
  PRIVATE TBB::tbb TinyGLTF::TinyGLTF)
