# One place that finds every third-party dependency. Package names for Debian 12 are listed in
# scripts/install-deps.sh; each Debian 12 packaging trap handled here is explained where it is
# handled (OpenImageIO's broken CMake config, Catch2 being v2, CGAL's compile cost).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
# sd_json_reader(file...): translation units that read users' JSON files get nlohmann's
# diagnostics, so type errors name the JSON path of the value ("(/parts/body/radius) type must be
# number") and messages say where in the file the problem is (3.11 keeps the two ABIs apart, so
# other units need not follow). GCC 12 at -O2 warns falsely about std::map bounds in that mode.
function(sd_json_reader)
  set_property(SOURCE ${ARGN} APPEND PROPERTY COMPILE_DEFINITIONS JSON_DIAGNOSTICS=1)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    set_property(SOURCE ${ARGN} APPEND PROPERTY COMPILE_OPTIONS -Wno-array-bounds)
  endif()
endfunction()
find_package(CLI11 REQUIRED)
find_package(OpenMesh REQUIRED)  # imported target OpenMeshCore
find_package(embree 3 REQUIRED)  # imported target embree
find_package(ZLIB REQUIRED)      # crc32 of checkpoint blocks (imported target ZLIB::ZLIB)
find_package(Ceres 2.1 REQUIRED) # the cage fit (optim/ only; imported target Ceres::ceres)

# OpenImageIO's CMake config on Debian 12 references files that do not exist; pkg-config works.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
# The splat interchange formats: SPZ v4's zstd streams, SOG's WebP images and zip bundle
# (Debian 12: libzstd-dev, libwebp-dev, libzip-dev; pkg-config files, no CMake configs for all).
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET libwebp)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

# CGAL 5.5 is header-only; GMP/MPFR come with it. Used by a few translation units only.
find_package(CGAL 5.5 REQUIRED)

if(SD_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED)  # Debian 12 ships Catch2 v2: <catch2/catch.hpp>, Catch2::Catch2, Catch.cmake
endif()
