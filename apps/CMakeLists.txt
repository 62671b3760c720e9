add_executable(treekit
  cmd_animate.cpp
  cmd_bind.cpp
  cmd_deform.cpp
  cmd_check.cpp
  cmd_convert.cpp
  cmd_fillet.cpp
  cmd_grow.cpp
  cmd_info.cpp
  cmd_species.cpp
  cmd_mesh.cpp
  cmd_pose.cpp
  cmd_render.cpp
  frame_range.cpp
  output_guard.cpp
  main.cpp
  terminal.cpp
)
target_link_libraries(treekit PRIVATE treekit::tree treekit::meshing CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(treekit PRIVATE treekit::fillet)
target_link_libraries(treekit PRIVATE treekit::render)
treekit_set_warnings(treekit)
