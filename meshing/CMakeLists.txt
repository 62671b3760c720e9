add_library(treekit_meshing
  src/mesh.cpp
  src/tubes.cpp
  src/leaves.cpp
  src/mesh_io.cpp
  src/gltf_writer.cpp
  src/mesh_check.cpp
  src/triangle_predicates.cpp
  src/mesh_repair.cpp
  src/decimate.cpp
  src/curve_frames.cpp
  src/skin_bind.cpp
  src/skin_deform.cpp
  src/skin_io.cpp
  src/skin_gltf.cpp
)
add_library(treekit::meshing ALIAS treekit_meshing)
target_include_directories(treekit_meshing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_meshing
  PUBLIC treekit::tree
  PRIVATE CGAL::CGAL OpenMeshCore OpenMeshTools TBB::tbb)
target_link_libraries(treekit_meshing PRIVATE nlohmann_json::nlohmann_json TinyGLTF::TinyGLTF)
treekit_set_warnings(treekit_meshing)
# The skinning loop takes square roots of sums of squares (never negative) and uses no CGAL:
# without errno bookkeeping and CGAL's -frounding-math the compiler can pack it; results are
# unchanged (the default rounding mode is never changed there).
set_source_files_properties(src/skin_deform.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-rounding-math")
