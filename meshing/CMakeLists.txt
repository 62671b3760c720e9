add_library(treekit_meshing
  src/mesh.cpp
)
add_library(treekit::meshing ALIAS treekit_meshing)
target_include_directories(treekit_meshing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_meshing
  PUBLIC treekit::tree
  PRIVATE CGAL::CGAL OpenMeshCore OpenMeshTools TBB::tbb)
treekit_set_warnings(treekit_meshing)
