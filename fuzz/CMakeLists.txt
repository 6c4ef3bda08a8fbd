# libFuzzer targets over every parser of outside input (issue 9, item 5; fuzz/README.md).
# Configure in a build folder of its own, with clang:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DNUDGE_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
# scripts/fuzz.sh does that, builds the targets and runs each for a bounded time.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "NUDGE_FUZZ needs clang (libFuzzer); configure with CC=clang CXX=clang++")
endif()

# The parsers are compiled here a second time, instrumented for coverage and sanitizers, instead
# of linking the layer libraries: those would need every source of their layer built (perception
# includes PCL, sim MuJoCo) with instrumentation, minutes of compile time for code no target
# calls. These are the sources the loaders below need, and nothing else; when a loader starts to
# use another source file, the link of the fuzz targets names the missing symbol.
set(_nudge_fuzz_parser_sources
  core/camera_model.cpp core/files.cpp core/frame_io.cpp core/image_io.cpp core/json_io.cpp
  core/pose.cpp core/rgbd_frame.cpp core/triangle_mesh.cpp
  geometry/point_cloud.cpp geometry/point_cloud_io.cpp
  recognition/object_model.cpp
  robot/episode_io.cpp robot/push_executor.cpp robot/push_planner.cpp
  sim/object_set.cpp sim/procedural_objects.cpp sim/textures.cpp)
list(TRANSFORM _nudge_fuzz_parser_sources PREPEND ${PROJECT_SOURCE_DIR}/src/nudge/)

# -O1 and line tables only: fast to build, enough for symbolized reports. UB aborts
# (-fno-sanitize-recover) so that libFuzzer records the input.
set(_nudge_fuzz_flags -O1 -gline-tables-only -fno-omit-frame-pointer
    -fsanitize=address,undefined -fno-sanitize-recover=all)

add_library(nudge_fuzz_parsers STATIC ${_nudge_fuzz_parser_sources} fuzz_support.cpp)
target_include_directories(nudge_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR}/src
                                                      ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(nudge_fuzz_parsers PRIVATE ${_nudge_fuzz_flags} -fsanitize=fuzzer-no-link)
target_link_libraries(nudge_fuzz_parsers PUBLIC Eigen3::Eigen opencv_core opencv_imgproc
                      opencv_imgcodecs nlohmann_json::nlohmann_json Threads::Threads)

set(NUDGE_FUZZ_TARGETS frame png point_cloud_ply mesh object_asset object_model push_json)
foreach(name ${NUDGE_FUZZ_TARGETS})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_compile_options(fuzz_${name} PRIVATE ${_nudge_fuzz_flags} -fsanitize=fuzzer
                         -Wall -Wextra -Wshadow)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${name} PRIVATE nudge_fuzz_parsers)
endforeach()
list(TRANSFORM NUDGE_FUZZ_TARGETS PREPEND fuzz_ OUTPUT_VARIABLE _nudge_fuzz_exes)
add_custom_target(nudge_fuzzers DEPENDS ${_nudge_fuzz_exes})
