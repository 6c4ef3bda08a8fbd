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

# PCL 1.13 only where it is the reference (docs/architecture.md): the LCCP baseline
# (eval/lccp_baseline.cpp, thesis §6.1.2) and the surface meshing of completed objects
# (shape/surface_mesh.cpp, thesis §4.3: greedy projection triangulation, Marton et al. 2009, and
# Poisson reconstruction to compare). Each is linked privately to its layer, so that PCL's include
# directories reach no other target. COMPONENTS segmentation and surface pull in PCL's own
# dependencies (common, octree, search, kdtree, features, ...) by themselves. The features
# component depends on the header-only 2d component, and surface has its VTK-based smoothing
# classes; the optional VTK dependency would make PCLConfig search all of VTK 9, Qt and X11 (60
# lines of output, ~4 s of configure time) for nothing that LCCP, greedy projection or Poisson
# uses. VTK is therefore not searched here, and PCL's chatter (status lines and its
# "** WARNING ** ... related to vtk will be disabled" notices) is kept below the WARNING level;
# real warnings and errors still show. PCL then adds -DDISABLE_VTK, which no PCL 1.13 header reads.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK ON)
set(_nudge_log_level "${CMAKE_MESSAGE_LOG_LEVEL}")
set(CMAKE_MESSAGE_LOG_LEVEL WARNING)
find_package(PCL 1.13 REQUIRED COMPONENTS common segmentation surface)
set(CMAKE_MESSAGE_LOG_LEVEL "${_nudge_log_level}")
unset(CMAKE_DISABLE_FIND_PACKAGE_VTK)
message(STATUS "nudge: PCL ${PCL_VERSION} (segmentation, surface) for the LCCP baseline and "
               "surface meshing")

nudge_layer(perception DIRS hypotheses segmentation recognition shape grasp collision
  PUBLIC_DEPS nudge::geometry
  PRIVATE_DEPS opencv_imgproc opencv_features2d opencv_video nanoflann::nanoflann
               nlohmann_json::nlohmann_json Threads::Threads pcl_surface)

nudge_layer(robot DIRS robot
  PUBLIC_DEPS nudge::perception
  PRIVATE_DEPS opencv_imgproc nlohmann_json::nlohmann_json)

nudge_layer(sim DIRS sim
  PUBLIC_DEPS nudge::robot
  PRIVATE_DEPS mujoco::mujoco PkgConfig::OSMESA opencv_imgproc opencv_imgcodecs opencv_calib3d
               nlohmann_json::nlohmann_json Threads::Threads)

nudge_layer(eval DIRS eval
  PUBLIC_DEPS nudge::sim
  PRIVATE_DEPS opencv_imgproc nlohmann_json::nlohmann_json Threads::Threads pcl_segmentation)
