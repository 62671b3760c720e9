# The hero mesh: branch-union signed distance, junction fillets, OpenVDB extraction.
# OpenVDB stays private: only src/level_set_vdb.cpp includes its headers.
treekit_add_library(fillet
  SOURCES
    src/branch_sdf.cpp
    src/clump_hero.cpp
    src/fillet.cpp
    src/hero_mesh.cpp
    src/whole_tree_hero.cpp
    src/level_set_vdb.cpp
    src/surface_refine.cpp
  PUBLIC treekit::tree treekit::mesh treekit::meshops
  PRIVATE OpenVDB::openvdb OpenMeshTools TBB::tbb)
