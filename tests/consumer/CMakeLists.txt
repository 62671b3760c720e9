# A project of someone else's that uses an installed treekit: find_package, then the
# fillet component (which brings meshops, mesh and tree).
cmake_minimum_required(VERSION 3.25)
project(treekit_consumer LANGUAGES CXX)
find_package(treekit 0.1 REQUIRED COMPONENTS fillet)
add_executable(hero_consumer main.cpp)
target_compile_features(hero_consumer PRIVATE cxx_std_20)
target_link_libraries(hero_consumer PRIVATE treekit::fillet)
