include(GNUInstallDirs)
set(TREEKIT_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/treekit)

# One library per folder: target treekit_<name>, alias and export name treekit::<name>,
# public headers in <folder>/include/treekit/<name>/, installed with an export set of its own
# (treekit_<name>Targets) so that a consumer finds only the dependencies of the components it
# asks for. GLM's configuration macros stay private: a consumer's GLM is its own.
function(treekit_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  set(target treekit_${name})
  add_library(${target} ${ARG_SOURCES})
  add_library(treekit::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name} POSITION_INDEPENDENT_CODE ON)
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  treekit_use_glm(${target})
  treekit_set_warnings(${target})
  install(TARGETS ${target} EXPORT treekit_${name}Targets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT treekit_${name}Targets NAMESPACE treekit:: DESTINATION ${TREEKIT_INSTALL_CMAKEDIR})
endfunction()

# The GLM configuration treekit's own sources are compiled with.
function(treekit_use_glm target)
  target_compile_definitions(${target} PRIVATE GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL)
endfunction()
