cmake_minimum_required(VERSION 3.25)
project(splatdeform VERSION 0.1.0 LANGUAGES CXX)

# Release unless asked otherwise: the toolkit is useless slow.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SD_NATIVE "Compile with -march=native (benchmarking on this machine only)" OFF)
option(SD_BUILD_TESTS "Build the Catch2 test suite" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_program(SD_CCACHE ccache)
if(SD_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${SD_CCACHE})
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# The fast rasterizer is compared against a scalar reference: keep a*b+c un-fused in both so
# the two paths round identically (GCC fuses by default with -march that has FMA).
add_compile_options(-ffp-contract=off)
if(SD_NATIVE)
  add_compile_options(-march=native)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(SdDependencies)

add_subdirectory(src)
add_subdirectory(splat)
add_subdirectory(radiance)
add_subdirectory(tools)
if(SD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
