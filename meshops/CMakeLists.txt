# Operations on meshes: OpenMesh repair and decimation, and the checks that prove a surface
# closed, manifold and free of self-intersections with CGAL's exact predicates.

# CGAL only where it is used (exact predicates for the checks, distances for decimation
# error): its compile flags, -frounding-math among them, stay off the rest of the library.
add_library(treekit_meshops_cgal OBJECT
  src/decimate.cpp
  src/triangle_predicates.cpp
)
target_include_directories(treekit_meshops_cgal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_meshops_cgal PRIVATE treekit::mesh CGAL::CGAL OpenMeshCore OpenMeshTools TBB::tbb)
set_target_properties(treekit_meshops_cgal PROPERTIES POSITION_INDEPENDENT_CODE ON)
treekit_use_glm(treekit_meshops_cgal)
treekit_set_warnings(treekit_meshops_cgal)

treekit_add_library(meshops
  SOURCES
    src/mesh_check.cpp
    src/mesh_repair.cpp
    src/tube_check.cpp
    $<TARGET_OBJECTS:treekit_meshops_cgal>
  PUBLIC treekit::mesh OpenMeshCore
  PRIVATE $<LINK_ONLY:CGAL::CGAL> OpenMeshTools TBB::tbb nlohmann_json::nlohmann_json)
