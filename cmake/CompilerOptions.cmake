# Strict warnings on nudge's own targets only (third-party headers are SYSTEM includes).
function(nudge_set_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
    -Woverloaded-virtual -Wnull-dereference -Wimplicit-fallthrough -Wno-unused-parameter
    # GCC 12 reports std::string internals as -Wrestrict false positives (GCC bug 105329).
    -Wno-restrict)
endfunction()

# A nudge library target of one layer: nudge_library(NAME core SOURCES ... DEPS ...).
function(nudge_library)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    # A layer without sources yet (headers only): an interface target with the same name.
    add_library(nudge_${ARG_NAME} INTERFACE)
    add_library(nudge::${ARG_NAME} ALIAS nudge_${ARG_NAME})
    target_include_directories(nudge_${ARG_NAME} INTERFACE
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> $<INSTALL_INTERFACE:include>)
    target_link_libraries(nudge_${ARG_NAME} INTERFACE ${ARG_PUBLIC_DEPS})
    install(TARGETS nudge_${ARG_NAME} EXPORT nudgeTargets)
    return()
  endif()
  add_library(nudge_${ARG_NAME} STATIC ${ARG_SOURCES})
  add_library(nudge::${ARG_NAME} ALIAS nudge_${ARG_NAME})
  target_include_directories(nudge_${ARG_NAME} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> $<INSTALL_INTERFACE:include>)
  target_link_libraries(nudge_${ARG_NAME} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  nudge_set_warnings(nudge_${ARG_NAME})
  install(TARGETS nudge_${ARG_NAME} EXPORT nudgeTargets ARCHIVE DESTINATION lib)
endfunction()
