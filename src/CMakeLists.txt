# One static library per layer (docs/architecture.md). A layer's sources are the .cpp files in
# its folder(s); a lower layer never includes a higher one.

function(nudge_layer name)
  cmake_parse_arguments(ARG "" "" "DIRS;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(sources)
  foreach(dir ${ARG_DIRS})
    file(GLOB dir_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nudge/${dir}/*.cpp)
    list(APPEND sources ${dir_sources})
  endforeach()
  nudge_library(NAME ${name} SOURCES ${sources}
    PUBLIC_DEPS ${ARG_PUBLIC_DEPS} PRIVATE_DEPS ${ARG_PRIVATE_DEPS})
endfunction()

nudge_layer(core DIRS core
  PUBLIC_DEPS Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)

nudge_layer(geometry DIRS geometry
  PUBLIC_DEPS nudge::core
  PRIVATE_DEPS nanoflann::nanoflann opencv_imgproc Threads::Threads)

nudge_layer(perception DIRS hypotheses segmentation recognition shape grasp collision
  PUBLIC_DEPS nudge::geometry
  PRIVATE_DEPS opencv_imgproc opencv_features2d opencv_video nanoflann::nanoflann
               nlohmann_json::nlohmann_json Threads::Threads)

nudge_layer(robot DIRS robot
  PUBLIC_DEPS nudge::perception)

nudge_layer(sim DIRS sim
  PUBLIC_DEPS nudge::robot
  PRIVATE_DEPS mujoco::mujoco PkgConfig::OSMESA opencv_imgproc opencv_imgcodecs opencv_calib3d
               nlohmann_json::nlohmann_json Threads::Threads)

nudge_layer(eval DIRS eval
  PUBLIC_DEPS nudge::sim
  PRIVATE_DEPS opencv_imgproc nlohmann_json::nlohmann_json Threads::Threads)
