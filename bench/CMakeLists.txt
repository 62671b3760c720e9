# Google Benchmark programs; each prints JSON with --benchmark_format=json.

add_executable(grow_bench grow_bench.cpp)
target_link_libraries(grow_bench PRIVATE treekit::tree benchmark::benchmark)
treekit_set_warnings(grow_bench)

add_executable(tree_io_bench tree_io_bench.cpp)
target_link_libraries(tree_io_bench PRIVATE treekit::tree benchmark::benchmark)
treekit_set_warnings(tree_io_bench)

add_executable(fillet_bench fillet_bench.cpp)
target_link_libraries(fillet_bench PRIVATE treekit::fillet treekit::meshops OpenMeshCore OpenVDB::openvdb benchmark::benchmark)
target_include_directories(fillet_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)  # the code-made test trees
target_compile_definitions(fillet_bench PRIVATE TREEKIT_DATA="${PROJECT_SOURCE_DIR}/data")  # the example clump
treekit_set_warnings(fillet_bench)

add_executable(pose_bench pose_bench.cpp)
target_link_libraries(pose_bench PRIVATE treekit::tree benchmark::benchmark TBB::tbb)
treekit_use_glm(pose_bench)
treekit_set_warnings(pose_bench)

add_executable(tubes_bench tubes_bench.cpp)
target_link_libraries(tubes_bench PRIVATE treekit::mesh treekit::meshops treekit::tree benchmark::benchmark)
treekit_set_warnings(tubes_bench)

add_executable(skin_bench skin_bench.cpp)
target_link_libraries(skin_bench PRIVATE treekit::skin treekit::tree benchmark::benchmark TBB::tbb)
treekit_set_warnings(skin_bench)

add_executable(render_bench render_bench.cpp)
target_link_libraries(render_bench PRIVATE treekit::render treekit::tree benchmark::benchmark)
treekit_set_warnings(render_bench)

# Whole-process times of the command line (start-up included), spawning the built treekit.
add_executable(cli_bench cli_bench.cpp)
target_link_libraries(cli_bench PRIVATE benchmark::benchmark)
target_compile_definitions(cli_bench PRIVATE TREEKIT_CLI="$<TARGET_FILE:treekit>" TREEKIT_CLI_FULL="$<TARGET_FILE:treekit-full>"
                                             TREEKIT_DATA="${PROJECT_SOURCE_DIR}/data")
add_dependencies(cli_bench treekit)
treekit_set_warnings(cli_bench)
