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

# The pytest suites (one file per bound library), traced like the other suites: nothing
# they read or write lies outside the source, build, system and temporary folders. -B and
# no cache provider: pytest writes nothing into the source tree.
if(TREEKIT_BUILD_TESTS AND TREEKIT_BUILD_APPS)
  add_test(NAME python.pytest
    COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/reads_inside.sh" --untraced-ok
            --allow "${PROJECT_SOURCE_DIR}" --allow "${PROJECT_BINARY_DIR}" --
            "${Python3_EXECUTABLE}" -B -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/tests")
  set_tests_properties(python.pytest PROPERTIES
    TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:treekit_python>;PYTHONDONTWRITEBYTECODE=1;PYTHONNOUSERSITE=1;TREEKIT_CLI=$<TARGET_FILE:treekit>;TREEKIT_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
endif()
