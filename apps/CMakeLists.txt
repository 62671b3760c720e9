add_executable(treekit
  cmd_convert.cpp
  cmd_info.cpp
  main.cpp
  terminal.cpp
)
target_link_libraries(treekit PRIVATE treekit::tree treekit::meshing CLI11::CLI11 nlohmann_json::nlohmann_json)
treekit_set_warnings(treekit)
