cmake_minimum_required(VERSION 3.25)
project(LaserSnap VERSION 0.1.0 LANGUAGES CXX C)

# Layers, bottom up (docs/architecture.md): core -> calib -> io -> sim -> turntable -> hw -> cli/gui.
# A lower layer never links or includes a higher one; only gui links Qt widgets and VTK.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(LASERSNAP_WERROR "Treat warnings as errors" ON)
option(LASERSNAP_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(LASERSNAP_BUILD_GUI "Build the Qt/VTK desktop application" ON)
option(LASERSNAP_BUILD_TESTS "Build tests" ON)
option(LASERSNAP_BUILD_BENCHMARKS "Build Google Benchmark targets" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

set(LASERSNAP_WARNINGS -Wall -Wextra -Wpedantic -Wno-deprecated-enum-enum-conversion
    -Wno-deprecated-anon-enum-enum-conversion)
if(LASERSNAP_WERROR)
  list(APPEND LASERSNAP_WARNINGS -Werror)
endif()
if(LASERSNAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

include(cmake/LaserSnapHelpers.cmake)

if(LASERSNAP_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

add_subdirectory(src)
if(LASERSNAP_BUILD_TESTS)
  add_subdirectory(tests)
endif()
