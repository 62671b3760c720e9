add_executable(treekit
  main.cpp
)
target_link_libraries(treekit PRIVATE treekit::tree treekit::meshing CLI11::CLI11)
treekit_set_warnings(treekit)
