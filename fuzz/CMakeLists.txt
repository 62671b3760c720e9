# libFuzzer targets for every reader, built with clang and AddressSanitizer as a project of
# their own (the main build uses the system compiler). The top-level CMakeLists adds this as
# an external project and registers a short smoke run of each target with CTest.
cmake_minimum_required(VERSION 3.25)
project(treekit_fuzz LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(TREEKIT_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(TREEKIT_BUILD_TESTS OFF)
set(TREEKIT_BUILD_BENCH OFF)

# Instrument everything linked into the fuzzers, not only their entry points. Undefined
# behaviour stops the run like any other finding (UBSan would otherwise print and go on, and
# libFuzzer would keep no input).
add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                    -fno-omit-frame-pointer)
add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined)

include(${TREEKIT_ROOT}/cmake/Dependencies.cmake)
include(${TREEKIT_ROOT}/cmake/Warnings.cmake)
add_subdirectory(${TREEKIT_ROOT}/libtree libtree)

# The meshing sources the mesh and skin readers need, and no more: CGAL and OpenMesh stay
# out (they serve the checks and decimation, not the readers). mesh_io.cpp's writers pull in
# the GLB writer (tinygltf) and leaves.cpp (instance expansion).
set(_meshing ${TREEKIT_ROOT}/meshing)
add_library(treekit_fuzz_meshing STATIC
  ${_meshing}/src/mesh.cpp
  ${_meshing}/src/leaves.cpp
  ${_meshing}/src/mesh_io.cpp
  ${_meshing}/src/gltf_builder.cpp
  ${_meshing}/src/gltf_writer.cpp
  ${_meshing}/src/skin_io.cpp
)
target_include_directories(treekit_fuzz_meshing PUBLIC ${_meshing}/include)
target_link_libraries(treekit_fuzz_meshing PUBLIC treekit::tree
  PRIVATE nlohmann_json::nlohmann_json TinyGLTF::TinyGLTF)

function(treekit_add_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE treekit::tree ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

foreach(reader IN ITEMS tree_binary tree_json species_json species_xml forces_json treeanim forest_json)
  treekit_add_fuzzer(fuzz_${reader} ${reader}_fuzz.cpp)
endforeach()
# The mesh and skin readers; GLB has no reader (treekit only writes it), so no fuzzer.
foreach(reader IN ITEMS obj ply skin)
  treekit_add_fuzzer(fuzz_${reader} ${reader}_fuzz.cpp treekit_fuzz_meshing)
endforeach()
