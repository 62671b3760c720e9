# The script of `treekit view`'s page (apps/cmd_view.cpp): viewer/build.mjs bundles
# viewer/src/viewer.js with three.js (esbuild, from viewer/node_modules, which
# scripts/bootstrap.sh installs with npm ci) and writes it as a C++ source. Without node or
# viewer/node_modules the source says why instead, and `treekit view` refuses to run.
#
# treekit_viewer_bundle(<var>) sets <var> to the generated source and TREEKIT_VIEWER_BUNDLED
# (ON or OFF, for the tests) in the cache.

set(TREEKIT_VIEWER_DIR ${CMAKE_CURRENT_LIST_DIR})
option(TREEKIT_BUILD_VIEWER "Bundle the page of treekit view (needs node and viewer/node_modules)" ON)

function(treekit_viewer_bundle out_var)
  find_program(TREEKIT_NODE_EXECUTABLE node)
  set(_dir ${TREEKIT_VIEWER_DIR})
  set(_cpp ${CMAKE_CURRENT_BINARY_DIR}/viewer_bundle.cpp)
  set(_reason "")
  if(NOT TREEKIT_BUILD_VIEWER)
    set(_reason "treekit was configured with TREEKIT_BUILD_VIEWER off")
  elseif(NOT TREEKIT_NODE_EXECUTABLE)
    set(_reason "node was not found when treekit was configured")
  elseif(NOT EXISTS ${_dir}/node_modules/three/package.json OR NOT EXISTS ${_dir}/node_modules/esbuild/package.json)
    set(_reason "viewer/node_modules was missing when treekit was configured: run scripts/bootstrap.sh or npm ci in viewer/")
  endif()

  if(_reason STREQUAL "")
    message(STATUS "treekit view: bundling three.js from viewer/node_modules with ${TREEKIT_NODE_EXECUTABLE}")
    # A new install (npm ci writes node_modules/.package-lock.json) configures again.
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_dir}/node_modules/.package-lock.json)
    add_custom_command(
      OUTPUT ${_cpp} ${CMAKE_CURRENT_BINARY_DIR}/viewer_bundle.js
      COMMAND ${TREEKIT_NODE_EXECUTABLE} ${_dir}/build.mjs ${_cpp} ${CMAKE_CURRENT_BINARY_DIR}/viewer_bundle.js
      DEPENDS ${_dir}/build.mjs ${_dir}/src/viewer.js ${_dir}/package-lock.json ${_dir}/node_modules/.package-lock.json
      COMMENT "Bundling the viewer page's script (three.js, esbuild)"
      VERBATIM)
    set(TREEKIT_VIEWER_BUNDLED ON CACHE INTERNAL "Whether treekit view has its page's script")
  else()
    message(STATUS "treekit view: the page's script is not built (${_reason})")
    # The folder changes when node_modules appears in it: configure again then.
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_dir})
    set(_cpp ${CMAKE_CURRENT_BINARY_DIR}/viewer_bundle_missing.cpp)
    file(CONFIGURE OUTPUT ${_cpp} CONTENT [=[
// Written by viewer/bundle.cmake: the viewer page's script was not built.
#include <string_view>

namespace treekit::cli {

std::string_view viewer_bundle() { return {}; }
std::string_view viewer_bundle_missing() { return "@_reason@"; }

}  // namespace treekit::cli
]=] @ONLY)
    set(TREEKIT_VIEWER_BUNDLED OFF CACHE INTERNAL "Whether treekit view has its page's script")
  endif()
  set(${out_var} ${_cpp} PARENT_SCOPE)
endfunction()
