# -DNUDGE_SANITIZE="address;undefined" instruments every target of the build.
if(NUDGE_SANITIZE)
  string(REPLACE ";" "," _nudge_sanitizers "${NUDGE_SANITIZE}")
  add_compile_options(-fsanitize=${_nudge_sanitizers} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${_nudge_sanitizers})
  message(STATUS "nudge: sanitizers ${_nudge_sanitizers}")
endif()
