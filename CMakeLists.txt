cmake_minimum_required(VERSION 3.25)
project(splatdeform VERSION 0.1.0 LANGUAGES CXX)

# Release unless asked otherwise: the toolkit is useless slow.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SD_NATIVE "Compile with -march=native (benchmarking on this machine only)" OFF)
option(SD_BUILD_TESTS "Build the Catch2 test suite" ON)
option(SD_FUZZ "Build the libFuzzer harnesses (clang; tests/fuzz, `make fuzz`)" OFF)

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

# Fuzzing: every library with coverage instrumentation, AddressSanitizer and UBSan; the harnesses
# link libFuzzer's main. FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION (the macro libFuzzer projects
# share) lets the parsers skip checksum comparisons so mutations reach the code behind them.
if(SD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SD_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  set(SD_BUILD_TESTS OFF CACHE BOOL "" FORCE)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -gline-tables-only)
  add_compile_definitions(FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(SdDependencies)

add_subdirectory(src)
add_subdirectory(splat)
add_subdirectory(radiance)
add_subdirectory(optim)
add_subdirectory(tools)
if(SD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(SD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# `cmake --install`: the libraries (sd::core, sd::splat, sd::radiance, sd::optim), their headers,
# the tools, the image module, and an exported splatdeformConfig.cmake for find_package.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS sd_core sd_splat sd_radiance sd_optim EXPORT splatdeformTargets
        ARCHIVE DESTINATION lib LIBRARY DESTINATION lib INCLUDES DESTINATION include)
install(DIRECTORY src/include/sd splat/include/sd radiance/include/sd optim/include/sd DESTINATION include)
install(TARGETS sd_image_oiio LIBRARY DESTINATION lib/splatdeform)
get_property(SD_TOOLS GLOBAL PROPERTY SD_TOOLS)  # tools/CMakeLists.txt names them
install(TARGETS ${SD_TOOLS} RUNTIME DESTINATION bin)
install(EXPORT splatdeformTargets NAMESPACE sd:: DESTINATION lib/cmake/splatdeform)
configure_package_config_file(cmake/splatdeformConfig.cmake.in ${CMAKE_BINARY_DIR}/splatdeformConfig.cmake
                              INSTALL_DESTINATION lib/cmake/splatdeform)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/splatdeformConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/splatdeformConfig.cmake ${CMAKE_BINARY_DIR}/splatdeformConfigVersion.cmake
        DESTINATION lib/cmake/splatdeform)
# The --html page's viewer bundle, when scripts/install-deps.sh --with-node-tools has built it.
install(FILES ${CMAKE_SOURCE_DIR}/.node-tools/viewer.bundle.js DESTINATION share/splatdeform OPTIONAL)
