# A project of someone else's that builds treekit as a subproject: add_subdirectory, then
# the mesh library alone (tubes and mesh files; no OpenMesh, CGAL or OpenVDB is linked).
cmake_minimum_required(VERSION 3.25)
project(treekit_subdirectory_consumer LANGUAGES CXX)
set(TREEKIT_SOURCE_DIR "" CACHE PATH "treekit's source folder")
set(TREEKIT_BUILD_APPS OFF CACHE BOOL "")
add_subdirectory(${TREEKIT_SOURCE_DIR} treekit)
add_executable(tube_consumer main.cpp)
target_compile_features(tube_consumer PRIVATE cxx_std_20)
target_link_libraries(tube_consumer PRIVATE treekit::mesh)
