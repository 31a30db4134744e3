# sd::splat: Gaussian scenes, their file formats (PLY, compressed PLY, SPZ, SOG, .splat), SH, cameras, the tile rasterizer,
# deformation (cages, lattices, the one transport loop) and edit files (read, check, apply).
# Sources by topic: scene/ (Gaussians, cameras, synthetic scenes), io/ (the scene formats), raster/
# (the tile rasterizer, its kernels, the reference and the silhouette), deform/ (transport, cages,
# lattices), cage/ (the splat proxy and scene cages), edit/ (edit files).
add_library(sd_splat
  src/scene/gaussians.cpp
  src/io/scene_io.cpp
  src/io/compressed_ply.cpp
  src/io/spz.cpp
  src/io/sog.cpp
  src/scene/camera.cpp
  src/raster/rasterizer.cpp
  src/raster/reference_renderer.cpp
  src/raster/silhouette.cpp
  src/cage/splat_proxy.cpp
  src/deform/transport.cpp
  src/deform/transport_sse2.cpp
  src/deform/transport_avx2.cpp
  src/deform/transport_avx512.cpp
  src/deform/deform.cpp
  src/deform/cage_deformer.cpp
  src/deform/lattice_deform.cpp
  src/cage/splat_cage.cpp
  src/scene/synthetic.cpp
  src/edit/edit_file.cpp
  src/edit/apply.cpp
  src/raster/raster_sse2.cpp
  src/raster/raster_avx2.cpp
  src/raster/raster_avx512.cpp
)
# The tile kernel once per instruction set, chosen at run time (the rest stays baseline x86-64).
set_source_files_properties(src/raster/raster_avx2.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3")
set_source_files_properties(src/raster/raster_avx512.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v4")
# The batched Gaussian transport the same way; -fno-math-errno lets its square roots stay in
# vector registers (they never see a negative argument).
set_source_files_properties(src/deform/transport_sse2.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
set_source_files_properties(src/deform/transport_avx2.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3;-fno-math-errno")
set_source_files_properties(src/deform/transport_avx512.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v4;-fno-math-errno")
add_library(sd::splat ALIAS sd_splat)
sd_json_reader(src/scene/camera.cpp src/io/sog.cpp src/edit/edit_file.cpp)
target_include_directories(sd_splat PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(sd_splat PROPERTIES EXPORT_NAME splat)
target_link_libraries(sd_splat PUBLIC sd::core TBB::tbb
  PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB PkgConfig::ZSTD PkgConfig::WEBP PkgConfig::LIBZIP)
# 16-lane GCC vectors wider than the target's registers are lowered to several; the ABI note is noise.
target_compile_options(sd_splat PRIVATE -Wno-psabi)
