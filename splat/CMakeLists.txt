# sd::splat: Gaussian scenes, their file formats (PLY, compressed PLY, SPZ, SOG, .splat), SH, cameras, the tile rasterizer,
# deformation (cages, lattices, the one transport loop) and edit files (read, check, apply).
add_library(sd_splat
  src/gaussians.cpp
  src/scene_io.cpp
  src/compressed_ply.cpp
  src/spz.cpp
  src/sog.cpp
  src/camera.cpp
  src/rasterizer.cpp
  src/reference_renderer.cpp
  src/silhouette.cpp
  src/splat_proxy.cpp
  src/transport.cpp
  src/deform.cpp
  src/cage_deformer.cpp
  src/lattice_deform.cpp
  src/splat_cage.cpp
  src/synthetic.cpp
  src/edit/edit_file.cpp
  src/edit/apply.cpp
  src/raster_sse2.cpp
  src/raster_avx2.cpp
  src/raster_avx512.cpp
)
# The tile kernel once per instruction set, chosen at run time (the rest stays baseline x86-64).
set_source_files_properties(src/raster_avx2.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3")
set_source_files_properties(src/raster_avx512.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v4")
add_library(sd::splat ALIAS sd_splat)
sd_json_reader(src/camera.cpp src/sog.cpp src/edit/edit_file.cpp)
target_include_directories(sd_splat PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(sd_splat PROPERTIES EXPORT_NAME splat)
target_link_libraries(sd_splat PUBLIC sd::core TBB::tbb
  PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB PkgConfig::ZSTD PkgConfig::WEBP PkgConfig::LIBZIP)
# 16-lane GCC vectors wider than the target's registers are lowered to several; the ABI note is noise.
target_compile_options(sd_splat PRIVATE -Wno-psabi)
