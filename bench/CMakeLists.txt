# Google Benchmark programs; each prints JSON with --benchmark_format=json.

add_executable(grow_bench grow_bench.cpp)
target_link_libraries(grow_bench PRIVATE treekit::tree benchmark::benchmark)
treekit_set_warnings(grow_bench)
