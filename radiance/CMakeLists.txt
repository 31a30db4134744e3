# sd::radiance: hash-grid radiance field (encoding, MLPs, occupancy, volume rendering, training).
add_library(sd_radiance
  src/hash_grid.cpp
  src/mlp.cpp
  src/mlp_kernels_generic.cpp
  src/mlp_kernels_avx2.cpp
  src/mlp_kernels_avx512.cpp
  src/volume.cpp
  src/field.cpp
  src/occupancy.cpp
  src/nerf.cpp
  src/nerf_dataset.cpp
  src/nerf_checkpoint.cpp
  src/nerf_train.cpp
  src/bounds.cpp
  src/warp.cpp
  src/edit.cpp
)
add_library(sd::radiance ALIAS sd_radiance)
# The MLP kernels once more for AVX2 + FMA and for AVX-512, chosen at run time (as the
# rasterizer's). Fused multiply-adds there (the project builds with -ffp-contract=off for the
# rasterizer reference); both give the same sums, so the same results to the bit.
set_source_files_properties(src/mlp_kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3;-ffp-contract=fast")
set_source_files_properties(src/mlp_kernels_avx512.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v4;-ffp-contract=fast")
set_source_files_properties(src/mlp_kernels_generic.cpp PROPERTIES COMPILE_OPTIONS "-Wno-psabi")  # 8-wide vectors split in two
target_include_directories(sd_radiance PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(sd_radiance PROPERTIES EXPORT_NAME radiance)
target_link_libraries(sd_radiance PUBLIC sd::splat Threads::Threads PRIVATE nlohmann_json::nlohmann_json)
