# CGAL only where it is used (exact predicates for the checks, distances for decimation
# error): its compile flags, -frounding-math among them, stay off the rest of the library.
add_library(treekit_meshing_cgal OBJECT
  src/triangle_predicates.cpp
  src/decimate.cpp
)
target_include_directories(treekit_meshing_cgal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_meshing_cgal PRIVATE treekit::tree CGAL::CGAL OpenMeshCore OpenMeshTools TBB::tbb)
treekit_set_warnings(treekit_meshing_cgal)

add_library(treekit_meshing
  src/mesh.cpp
  src/tubes.cpp
  src/leaves.cpp
  src/mesh_io.cpp
  src/gltf_builder.cpp
  src/gltf_writer.cpp
  src/mesh_check.cpp
  src/mesh_repair.cpp
  src/curve_frames.cpp
  src/skin_bind.cpp
  src/skin_deform.cpp
  src/skin_io.cpp
  src/skin_gltf.cpp
  $<TARGET_OBJECTS:treekit_meshing_cgal>
)
add_library(treekit::meshing ALIAS treekit_meshing)
target_include_directories(treekit_meshing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_meshing
  PUBLIC treekit::tree
  PRIVATE $<LINK_ONLY:CGAL::CGAL> OpenMeshCore OpenMeshTools TBB::tbb nlohmann_json::nlohmann_json
          TinyGLTF::TinyGLTF)
treekit_set_warnings(treekit_meshing)
# The skinning loop takes square roots of sums of squares (never negative): without errno
# bookkeeping the compiler can pack it; results are unchanged.
set_source_files_properties(src/skin_deform.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
