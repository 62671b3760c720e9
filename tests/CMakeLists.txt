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
  # GCC 12 at -O3 reports null dereferences inside libstdc++ (streambuf, strings, vectors)
  # inlined into test bodies, and in gtest's matchers: false positives the libraries keep.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${name} PRIVATE -Wno-null-dereference)
  endif()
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
    tree/animation_quantize_test.cpp
    tree/animation_test.cpp
    tree/bend_test.cpp
    tree/budget_test.cpp
    tree/curve_test.cpp
    tree/forces_test.cpp
    tree/farm_shot_test.cpp
    tree/file_util_test.cpp
    tree/forest_scatter_test.cpp
    tree/forest_test.cpp
    tree/frame_pattern_test.cpp
    tree/pose_test.cpp
    tree/species_params_test.cpp
    tree/stems_test.cpp
    tree/tree_io_test.cpp
    tree/validate_test.cpp
    tree/weber_penn_test.cpp
  LIBS treekit::tree TBB::tbb)

# The mesh type, tubes, leaves and mesh files; the glTF validator runs when node is present.
# The checks of meshops prove what the tubes make.
treekit_add_test_suite(mesh_tests
  SOURCES
    mesh/clump_tubes_test.cpp
    mesh/glb_leaves_test.cpp
    mesh/gltf_meshopt_test.cpp
    mesh/gltf_validator_test.cpp
    mesh/leaves_test.cpp
    mesh/mesh_io_test.cpp
    mesh/mesh_test.cpp
    mesh/obj_compact_test.cpp
    mesh/species_tubes_test.cpp
    mesh/tube_structure_test.cpp
    mesh/tubes_test.cpp
    mesh/wind_data_test.cpp
  LIBS treekit::mesh treekit::meshops TBB::tbb tinyobjloader::tinyobjloader OpenEXR::OpenEXR
       nlohmann_json::nlohmann_json)
find_program(TREEKIT_NODE_EXECUTABLE node)
find_program(TREEKIT_NPM_EXECUTABLE npm)
set(_gltf_validator_definitions
  TREEKIT_GLTF_VALIDATOR_DIR="${CMAKE_CURRENT_SOURCE_DIR}/gltf_validator"
  TREEKIT_NODE="${TREEKIT_NODE_EXECUTABLE}"
  TREEKIT_NPM="${TREEKIT_NPM_EXECUTABLE}")
target_compile_definitions(mesh_tests PRIVATE ${_gltf_validator_definitions})

# Repair, decimation and the closed-manifold-intersection-free checks.
treekit_add_test_suite(meshops_tests
  SOURCES
    meshops/decimate_test.cpp
    meshops/mesh_check_test.cpp
    meshops/mesh_repair_test.cpp
    meshops/tube_check_test.cpp
  LIBS treekit::meshops)

# Bind, deform, the .skin file and the skinned glTF (checked by the validator too). The
# skinning tests pose hero meshes, which the fillet library makes.
treekit_add_test_suite(skin_tests
  SOURCES
    skin/bark_uvs_test.cpp
    skin/clump_skin_test.cpp
    skin/skin_bind_test.cpp
    skin/skin_deform_test.cpp
    skin/skin_gltf_test.cpp
    skin/skin_hero_test.cpp
    skin/skin_io_test.cpp
    skin/wind_pose_test.cpp
  LIBS treekit::skin treekit::meshops treekit::fillet TinyGLTF::TinyGLTF TBB::tbb nlohmann_json::nlohmann_json)
target_compile_definitions(skin_tests PRIVATE ${_gltf_validator_definitions})

treekit_add_test_suite(fillet_tests
  SOURCES
    fillet/branch_sdf_test.cpp
    fillet/clump_hero_test.cpp
    fillet/fillet_test.cpp
    fillet/hero_mesh_test.cpp
    fillet/surface_refine_test.cpp
    fillet/whole_tree_hero_test.cpp
  LIBS treekit::fillet TBB::tbb)

# The command line end to end: needs the treekit executable built first. The libraries
# are linked only to read back and prove what the commands write.
treekit_add_test_suite(cli_tests
  SOURCES cli/cli_test.cpp cli/farm_cli_test.cpp cli/forest_cli_test.cpp cli/hardening_test.cpp cli/interrupt_test.cpp cli/mesh_cli_test.cpp
          cli/safe_output_test.cpp cli/stems_cli_test.cpp cli/view_cli_test.cpp
  LIBS treekit::fillet treekit::meshops treekit::skin nlohmann_json::nlohmann_json
  SERIAL "Interrupt.*:SafeOutput.TheWatchdogEndsAStageThatDoesNotStop")
add_dependencies(cli_tests treekit)
if(TREEKIT_VIEWER_BUNDLED)
  set(_viewer_bundled 1)
else()
  set(_viewer_bundled 0)
endif()
target_compile_definitions(cli_tests PRIVATE TREEKIT_VIEWER_BUNDLED=${_viewer_bundled})

# The pages of `treekit view` in headless Chromium (viewer/test/browser_test.mjs, puppeteer-core
# from viewer/node_modules); skipped, saying why, without Chromium, node or the viewer's
# script. Not traced by reads_inside: the browser reads its own files in the home folder.
treekit_add_test_suite(viewer_tests
  SOURCES viewer/view_browser_test.cpp)
target_compile_definitions(viewer_tests PRIVATE
  TREEKIT_VIEWER_DIR="${PROJECT_SOURCE_DIR}/viewer"
  TREEKIT_VIEWER_BUNDLED=${_viewer_bundled}
  TREEKIT_VIEW_SCREENSHOTS="${CMAKE_CURRENT_BINARY_DIR}/view_screenshots"
  TREEKIT_NODE="${TREEKIT_NODE_EXECUTABLE}")
add_dependencies(viewer_tests treekit)

# The renderer: determinism, silhouettes against analytic areas, posed against rest, and
# the render command end to end; levels of detail and their impostor (the GLBs checked by
# the validator too).
treekit_add_test_suite(render_tests
  SOURCES
    render/camera_test.cpp
    render/clump_framing_test.cpp
    render/image_test.cpp
    render/lod_cli_test.cpp
    render/lod_test.cpp
    render/render_cli_test.cpp
    render/render_input_test.cpp
    render/screen_detail_test.cpp
    render/render_test.cpp
    render/tree_scene_test.cpp
  LIBS treekit::render treekit_stb TBB::tbb TinyGLTF::TinyGLTF)
target_compile_definitions(render_tests PRIVATE ${_gltf_validator_definitions})
add_dependencies(render_tests treekit)

# Nothing a test reads or writes lies outside the source, build, system and temporary
# folders: every path system call of these suites, traced by strace. mesh_tests and
# skin_tests are left out: without scripts/bootstrap.sh their glTF validator tests run npm
# install, which reads the npm cache in the home folder.
foreach(suite IN ITEMS tree_tests meshops_tests cli_tests render_tests fillet_tests)
  add_test(NAME reads_inside.${suite}
    COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/reads_inside.sh"
            --allow "${PROJECT_SOURCE_DIR}" --allow "${PROJECT_BINARY_DIR}" -- "$<TARGET_FILE:${suite}>")
  set_tests_properties(reads_inside.${suite} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()

# Every sh block of README.md, in order and as written, in a fresh folder with a copy of
# data/ and treekit on PATH; traced like the suites above when strace can trace.
# A Slurm cluster of one on loopback runs a shot through `treekit farm` (skipped, exit 77,
# when Slurm or munge is not installed). Serial: it cancels a task midway by timing.
add_test(NAME farm.slurm_one_node COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/farm/slurm_one_node.sh"
                                          "$<TARGET_FILE:treekit>")
set_tests_properties(farm.slurm_one_node PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)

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
# Meshing a grown tree stays in `treekit`: its tubes are proven without CGAL (none of the
# aspen's pieces may touch itself), and the GLB is written without tinygltf.
add_test(NAME light_commands_load_no_heavy_library.mesh
  COMMAND sh -c "d=$(mktemp -d) || exit 1; \"$1\" grow --species quaking_aspen --seed 3 -o \"$d/t.tree\" >/dev/null && out=$(LD_DEBUG=files \"$1\" mesh \"$d/t.tree\" -o \"$d/t.glb\" 2>&1 >/dev/null); rc=$?; rm -rf \"$d\"; [ $rc -eq 0 ] || exit 1; if printf '%s' \"$out\" | grep -E 'treekit-full|libopenvdb|libembree|libgmp|libOpenMesh|libtinygltf'; then exit 1; fi; printf '%s' \"$out\" | grep -q 'libtbb'"
          sh "$<TARGET_FILE:treekit>")

# `treekit view` reads a GLB and writes a page: it stays in `treekit` too.
if(TREEKIT_VIEWER_BUNDLED)
  add_test(NAME light_commands_load_no_heavy_library.view
    COMMAND sh -c "d=$(mktemp -d) || exit 1; \"$1\" grow --species quaking_aspen --seed 3 --levels 2 -o \"$d/t.tree\" >/dev/null && \"$1\" mesh \"$d/t.tree\" -o \"$d/t.glb\" >/dev/null && out=$(LD_DEBUG=files \"$1\" view \"$d/t.glb\" -o \"$d/t.html\" 2>&1 >/dev/null); rc=$?; rm -rf \"$d\"; [ $rc -eq 0 ] || exit 1; if printf '%s' \"$out\" | grep -E 'treekit-full|libopenvdb|libembree|libgmp|libOpenMesh|libtinygltf'; then exit 1; fi; printf '%s' \"$out\" | grep -q 'libtbb'"
            sh "$<TARGET_FILE:treekit>")
endif()

# treekit restarts the commands that build large arrays once, with malloc in huge pages
# (apps/main.cpp): grow starts twice (libc initialised twice), info and a GLIBC_TUNABLES of the
# user's own once, and the restart changes no byte of the output.
add_test(NAME restart_with_huge_pages
  COMMAND sh -c "d=$(mktemp -d) || exit 1; trap 'rm -rf \"$d\"' EXIT; inits() { grep -c 'calling init: .*libc\\.so'; }; \
    a=$(env -u GLIBC_TUNABLES LD_DEBUG=libs \"$1\" grow --species quaking_aspen --seed 2 -o \"$d/a.tree\" 2>&1 >/dev/null | inits); \
    b=$(GLIBC_TUNABLES=glibc.malloc.check=0 LD_DEBUG=libs \"$1\" grow --species quaking_aspen --seed 2 -o \"$d/b.tree\" 2>&1 >/dev/null | inits); \
    i=$(env -u GLIBC_TUNABLES LD_DEBUG=libs \"$1\" info \"$d/a.tree\" 2>&1 >/dev/null | inits); \
    echo \"grow $a, grow with the user's tunables $b, info $i\"; [ \"$a\" = 2 ] && [ \"$b\" = 1 ] && [ \"$i\" = 1 ] && cmp \"$d/a.tree\" \"$d/b.tree\""
  sh "$<TARGET_FILE:treekit>")

# Layers: no library includes a header of a library above it or of a third-party library
# it does not link, and render and skin need neither OpenMesh nor CGAL's number types (the
# probes link one library each, with every library of its link interface kept as needed).
add_test(NAME layers.includes
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/layers/check_includes.sh" "${PROJECT_SOURCE_DIR}")
foreach(library IN ITEMS render skin)
  add_executable(layers_${library}_probe layers/${library}_probe.cpp)
  target_link_libraries(layers_${library}_probe PRIVATE treekit::${library})
  target_link_options(layers_${library}_probe PRIVATE -Wl,--no-as-needed)
  add_test(NAME layers.${library}_links_no_openmesh_or_cgal
    COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/layers/check_needed.sh" "$<TARGET_FILE:layers_${library}_probe>"
            "OpenMesh|libgmp|libmpfr|libCGAL")
endforeach()

# The CMake package, as a consumer project sees it: installed (find_package(treekit
# COMPONENTS fillet)) and as a subproject (add_subdirectory, treekit::mesh).
foreach(mode IN ITEMS installed subdirectory)
  add_test(NAME package.${mode}_consumer_builds_and_runs
    COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh" ${mode} "${PROJECT_BINARY_DIR}" "${PROJECT_SOURCE_DIR}"
            "${PROJECT_BINARY_DIR}/consumer_${mode}" "${CMAKE_CXX_COMPILER_LAUNCHER}")
  set_tests_properties(package.${mode}_consumer_builds_and_runs PROPERTIES TIMEOUT 1200)
endforeach()
add_test(NAME layers.readme_table_matches_the_folders
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/layers/check_readme_layout.sh" "${PROJECT_SOURCE_DIR}")
set_tests_properties(layers.readme_table_matches_the_folders PROPERTIES SKIP_RETURN_CODE 77)

# Every C++ file is laid out by .clang-format (scripts/format.sh formats them).
find_program(TREEKIT_CLANG_FORMAT clang-format)
if(TREEKIT_CLANG_FORMAT)
  add_test(NAME style.clang_format COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/format.sh" --check)
endif()
