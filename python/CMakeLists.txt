# The Python module: `import treekit` binds the tree, mesh, meshops, fillet and skin
# libraries (one source per library). Built into build/python/, so that
# PYTHONPATH=build/python python3 -c "import treekit" works from the checkout.

# NO_EXTRAS: no link-time optimisation or stripping, so ccache serves rebuilds.
pybind11_add_module(treekit_python MODULE NO_EXTRAS
  src/common.cpp
  src/module.cpp
  src/tree_bindings.cpp
  src/mesh_bindings.cpp
  src/meshops_bindings.cpp
  src/fillet_bindings.cpp
  src/skin_bindings.cpp
)
set_target_properties(treekit_python PROPERTIES
  OUTPUT_NAME treekit
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(treekit_python PRIVATE
  treekit::tree treekit::mesh treekit::meshops treekit::fillet treekit::skin)
treekit_use_glm(treekit_python)
treekit_set_warnings(treekit_python)
