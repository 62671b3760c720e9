include(GoogleTest)

# One test executable per library; every test case is visible to CTest. SERIAL is a gtest
# filter of cases that CTest runs alone (RUN_SERIAL): ones whose time bounds other tests
# running beside them would distort.
function(treekit_add_test_suite name)
  cmake_parse_arguments(ARG "" "SERIAL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main GTest::gmock)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  target_compile_definitions(${name} PRIVATE
    TREEKIT_REFERENCE_DIR="${TREEKIT_REFERENCE_DIR}"
    TREEKIT_CLI="$<TARGET_FILE:treekit>")
  treekit_set_warnings(${name})
  if(ARG_SERIAL)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${ARG_SERIAL}" PROPERTIES TIMEOUT 600)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${ARG_SERIAL}" TEST_LIST ${name}_SERIAL_TESTS
                         PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endfunction()

treekit_add_test_suite(tree_tests
  SOURCES
    tree/animation_test.cpp
    tree/bend_test.cpp
    tree/curve_test.cpp
    tree/forces_test.cpp
    tree/file_util_test.cpp
    tree/forest_test.cpp
    tree/pose_test.cpp
    tree/species_params_test.cpp
    tree/tree_io_test.cpp
    tree/validate_test.cpp
    tree/weber_penn_test.cpp
  LIBS treekit::tree TBB::tbb)

treekit_add_test_suite(fillet_tests
  SOURCES
    fillet/branch_sdf_test.cpp
    fillet/decimate_test.cpp
    fillet/fillet_test.cpp
    fillet/hero_mesh_test.cpp
    fillet/mesh_repair_test.cpp
    fillet/surface_refine_test.cpp
  LIBS treekit::fillet treekit::meshing OpenMeshCore TBB::tbb)

# The command line end to end: needs the treekit executable built first.
treekit_add_test_suite(cli_tests
  SOURCES cli/cli_test.cpp cli/hardening_test.cpp cli/interrupt_test.cpp cli/safe_output_test.cpp
  LIBS
  SERIAL "Interrupt.*:SafeOutput.TheWatchdogEndsAStageThatDoesNotStop")
add_dependencies(cli_tests treekit)

# Tubes, leaves, mesh files and checks; the glTF validator runs when node is present.
treekit_add_test_suite(meshing_tests
  SOURCES
    meshing/gltf_validator_test.cpp
    meshing/leaves_test.cpp
    meshing/mesh_check_test.cpp
    meshing/mesh_cli_test.cpp
    meshing/mesh_io_test.cpp
    meshing/species_tubes_test.cpp
    meshing/tubes_test.cpp
    meshing/skin_bind_test.cpp
    meshing/skin_deform_test.cpp
    meshing/skin_gltf_test.cpp
    meshing/skin_hero_test.cpp
    meshing/skin_io_test.cpp
  LIBS treekit::meshing TinyGLTF::TinyGLTF TBB::tbb nlohmann_json::nlohmann_json)
find_program(TREEKIT_NODE_EXECUTABLE node)
find_program(TREEKIT_NPM_EXECUTABLE npm)
target_compile_definitions(meshing_tests PRIVATE
  TREEKIT_GLTF_VALIDATOR_DIR="${CMAKE_CURRENT_SOURCE_DIR}/gltf_validator"
  TREEKIT_NODE="${TREEKIT_NODE_EXECUTABLE}"
  TREEKIT_NPM="${TREEKIT_NPM_EXECUTABLE}")
# The skinning tests pose hero meshes, which the fillet library makes.
target_link_libraries(meshing_tests PRIVATE treekit::fillet)
add_dependencies(meshing_tests treekit)

# The renderer: determinism, silhouettes against analytic areas, posed against rest, and
# the render command end to end.
treekit_add_test_suite(render_tests
  SOURCES
    render/camera_test.cpp
    render/image_test.cpp
    render/render_cli_test.cpp
    render/render_input_test.cpp
    render/render_test.cpp
    render/tree_scene_test.cpp
  LIBS treekit::render treekit::meshing treekit_stb TBB::tbb)
add_dependencies(render_tests treekit)

# Nothing a test reads or writes lies outside the source, build, system and temporary
# folders: every path system call of these suites, traced by strace. meshing_tests is left
# out: without scripts/bootstrap.sh its glTF validator test runs npm install, which reads the
# npm cache in the home folder.
foreach(suite IN ITEMS tree_tests cli_tests render_tests fillet_tests)
  add_test(NAME reads_inside.${suite}
    COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/reads_inside.sh"
            --allow "${PROJECT_SOURCE_DIR}" --allow "${PROJECT_BINARY_DIR}" -- "$<TARGET_FILE:${suite}>")
  set_tests_properties(reads_inside.${suite} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()

# Every sh block of README.md, in order and as written, in a fresh folder with a copy of
# data/ and treekit on PATH; traced like the suites above when strace can trace.
add_test(NAME readme
  COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/reads_inside.sh" --untraced-ok
          --allow "${PROJECT_SOURCE_DIR}" --allow "${PROJECT_BINARY_DIR}" --
          bash "${PROJECT_SOURCE_DIR}/tests/readme/run_readme.sh"
          "${PROJECT_SOURCE_DIR}/README.md" "$<TARGET_FILE:treekit>" "${PROJECT_SOURCE_DIR}/data")
set_tests_properties(readme PROPERTIES TIMEOUT 600)

# The commands that need only the tree library start without loading the heavy ones
# (apps/app.h): start-up is paid per library.
add_test(NAME light_commands_load_no_heavy_library
  COMMAND sh -c "out=$(LD_DEBUG=files \"$1\" species 2>&1 >/dev/null) || exit 1; if printf '%s' \"$out\" | grep -E 'libopenvdb|libembree|libgmp|libOpenMesh|libtinygltf'; then exit 1; fi; printf '%s' \"$out\" | grep -q 'libtbb'"
          sh "$<TARGET_FILE:treekit>")
