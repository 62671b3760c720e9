# The hero mesh: branch-union signed distance, junction fillets, OpenVDB extraction.
# OpenVDB stays private: only src/level_set_vdb.cpp includes its headers.
add_library(treekit_fillet
  src/branch_sdf.cpp
  src/fillet.cpp
  src/hero_mesh.cpp
  src/level_set_vdb.cpp
  src/surface_refine.cpp
)
add_library(treekit::fillet ALIAS treekit_fillet)
target_include_directories(treekit_fillet PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_fillet
  PUBLIC treekit::tree treekit::meshing OpenMeshCore
  PRIVATE OpenVDB::openvdb OpenMeshTools TBB::tbb)
treekit_set_warnings(treekit_fillet)
