cmake_minimum_required(VERSION 3.25)
project(nudge VERSION 0.1.0 DESCRIPTION "Segmentation, shape completion and reactive grasping of unknown objects by physical interaction" LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(NUDGE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(NUDGE_BUILD_BENCHMARKS "Build the Google Benchmark targets under bench/" ON)
option(NUDGE_USE_CCACHE "Use ccache when it is installed" ON)
set(NUDGE_SANITIZE "" CACHE STRING "Sanitizers to enable, e.g. address;undefined")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(CompilerOptions)
include(Sanitizers)

if(NUDGE_USE_CCACHE)
  find_program(NUDGE_CCACHE ccache)
  if(NUDGE_CCACHE)
    set(CMAKE_CXX_COMPILER_LAUNCHER ${NUDGE_CCACHE})
  endif()
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs features2d video calib3d)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nanoflann REQUIRED)
# Debian's mujocoConfig.cmake names qhull's include folder, which only libqhull-dev provides;
# nudge needs just the MuJoCo header and library, so it makes its own imported target.
find_path(NUDGE_MUJOCO_INCLUDE_DIR mujoco/mujoco.h REQUIRED)
find_library(NUDGE_MUJOCO_LIBRARY mujoco REQUIRED)
add_library(mujoco::mujoco UNKNOWN IMPORTED)
set_target_properties(mujoco::mujoco PROPERTIES IMPORTED_LOCATION ${NUDGE_MUJOCO_LIBRARY}
                      INTERFACE_INCLUDE_DIRECTORIES ${NUDGE_MUJOCO_INCLUDE_DIR})
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(Threads REQUIRED)

add_subdirectory(src)
add_subdirectory(apps)

# libFuzzer targets over the parsers of outside input (fuzz/README.md, scripts/fuzz.sh); clang only.
option(NUDGE_FUZZ "Build the libFuzzer targets under fuzz/ (needs clang)" OFF)
if(NUDGE_FUZZ)
  add_subdirectory(fuzz)
endif()

if(NUDGE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(NUDGE_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS nudge RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT nudgeTargets NAMESPACE nudge:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nudge)
