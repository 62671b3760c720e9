add_library(treekit_tree
  src/animation.cpp
  src/bend.cpp
  src/collider.cpp
  src/curve.cpp
  src/file_util.cpp
  src/forces.cpp
  src/forces_json.cpp
  src/forest.cpp
  src/pose.cpp
  src/pose_rig.cpp
  src/tree.cpp
  src/tree_io.cpp
  src/tree_stats.cpp
  src/validate.cpp
  src/value_noise.cpp
)
add_library(treekit::tree ALIAS treekit_tree)
target_include_directories(treekit_tree PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(treekit_tree
  PUBLIC glm::glm
  PRIVATE nlohmann_json::nlohmann_json pugixml::pugixml TBB::tbb)
target_compile_definitions(treekit_tree PUBLIC GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL)
treekit_set_warnings(treekit_tree)
