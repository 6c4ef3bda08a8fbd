# One test executable per tests/<layer>/<name>_test.cpp, discovered by ctest.
include(GoogleTest)

# Tests and evaluations may read the shared assets and real frames (../shared next to the repo).
get_filename_component(NUDGE_SHARED_DIR ${PROJECT_SOURCE_DIR}/../shared ABSOLUTE)
set(NUDGE_SHARED_DIR ${NUDGE_SHARED_DIR} CACHE PATH "Folder holding assets/ycb and real/")

add_library(nudge_test_support INTERFACE)
target_compile_definitions(nudge_test_support INTERFACE
  NUDGE_SHARED_DIR="${NUDGE_SHARED_DIR}"
  NUDGE_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  NUDGE_CLI="$<TARGET_FILE:nudge>")
target_include_directories(nudge_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(nudge_test_support INTERFACE nudge::eval GTest::gtest GTest::gtest_main
                                                   nlohmann_json::nlohmann_json)

file(GLOB_RECURSE nudge_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(source ${nudge_test_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE nudge_test_support)
  nudge_set_warnings(${name})
  add_dependencies(${name} nudge)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

# The report page of `nudge demo` lives in the CLI (apps/nudge/html_report.*): its test compiles it.
target_sources(html_report_test PRIVATE ${PROJECT_SOURCE_DIR}/apps/nudge/html_report.cpp)
target_include_directories(html_report_test PRIVATE ${PROJECT_SOURCE_DIR}/apps/nudge)
target_link_libraries(html_report_test PRIVATE opencv_imgcodecs)

add_test(NAME firewall COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR}/src
                               -P ${CMAKE_CURRENT_SOURCE_DIR}/firewall.cmake)
add_subdirectory(report)
