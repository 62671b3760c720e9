cmake_minimum_required(VERSION 3.25)
project(treekit VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(TREEKIT_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TREEKIT_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(TREEKIT_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Golden inputs shared by tests and benchmarks (the species of Weber & Penn).
set(TREEKIT_REFERENCE_DIR "${CMAKE_SOURCE_DIR}/../shared/reference" CACHE PATH "Reference data folder")

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)

add_subdirectory(libtree)
add_subdirectory(meshing)
add_subdirectory(fillet)
add_subdirectory(apps)

if(TREEKIT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TREEKIT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
