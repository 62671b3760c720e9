# `treekit` runs the commands that need only the tree and mesh libraries and hands the others
# to `treekit-full` (apps/app.h), so light commands do not load OpenVDB, Embree or CGAL.
# The page of `treekit view` carries a script bundled from viewer/ at build time.
include(${PROJECT_SOURCE_DIR}/viewer/bundle.cmake)
treekit_viewer_bundle(TREEKIT_VIEWER_BUNDLE_SOURCE)
add_library(treekit_cli_light OBJECT
  app.cpp
  cmd_animate.cpp
  cmd_convert.cpp
  cmd_farm.cpp
  cmd_forest.cpp
  cmd_grow.cpp
  cmd_info.cpp
  cmd_mesh.cpp
  cmd_pose.cpp
  cmd_species.cpp
  cmd_view.cpp
  frame_range.cpp
  output_guard.cpp
  terminal.cpp
  ${TREEKIT_VIEWER_BUNDLE_SOURCE}
)
target_link_libraries(treekit_cli_light PUBLIC treekit::tree treekit::mesh CLI11::CLI11 nlohmann_json::nlohmann_json)
treekit_set_warnings(treekit_cli_light)

add_library(treekit_cli_heavy OBJECT
  cmd_bind.cpp
  cmd_check.cpp
  cmd_deform.cpp
  cmd_fillet.cpp
  cmd_lod.cpp
  cmd_render.cpp
  tube_search.cpp
)
target_link_libraries(treekit_cli_heavy PUBLIC treekit_cli_light treekit::mesh treekit::meshops treekit::skin
                                               treekit::fillet treekit::render)
treekit_set_warnings(treekit_cli_heavy)

add_executable(treekit-full main_full.cpp)
target_link_libraries(treekit-full PRIVATE treekit_cli_heavy treekit_cli_light)
treekit_set_warnings(treekit-full)

add_executable(treekit main.cpp)
target_link_libraries(treekit PRIVATE treekit_cli_light)
# tinygltf is linked for the skinned GLB, which `treekit` never writes: not loaded.
target_link_options(treekit PRIVATE LINKER:--as-needed)
treekit_set_warnings(treekit)
# Whoever builds or runs treekit gets the commands it hands on.
add_dependencies(treekit treekit-full)

install(TARGETS treekit treekit-full RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
