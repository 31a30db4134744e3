# sd::core, grouped by topic like its headers (include/sd/core/<topic>/): meshes, cages, cage
# coordinates, polygons, images. OpenImageIO is fenced in image/oiio_module.cpp, a module loaded on
# the first image read or write (see image/oiio_module.h); CGAL in cage/verify.cpp,
# cage/sweep.cpp, cage/tighten.cpp, cage/simplify.cpp and polygon/*.
add_library(sd_core
  file.cpp
  memory.cpp
  json.cpp
  checksum.cpp
  ply.cpp
  rng.cpp
  image/io.cpp
  image/metrics.cpp
  mesh/obj.cpp
  mesh/io.cpp
  mesh/check.cpp
  mesh/geometry.cpp
  mesh/implicit.cpp
  mesh/sampling.cpp
  mesh/winding.cpp
  mesh/spatial.cpp
  mesh/distances.cpp
  cage/qp3.cpp
  cage/build.cpp
  cage/simplify.cpp
  cage/verify.cpp
  cage/tighten.cpp
  cage/sweep.cpp
  cage/proxy.cpp
  cage/region.cpp
  cage/region_spec.cpp
  cage/edit.cpp
  coords/check.cpp
  coords/mean_value.cpp
  coords/binding.cpp
  coords/green.cpp
  coords/nested.cpp
  coords/nested_grid.cpp
  coords/grid_binding.cpp
  coords/rotation.cpp
  coords/grid_kernel_sse2.cpp
  coords/grid_kernel_avx2.cpp
  coords/grid_kernel_avx512.cpp
  coords/lattice.cpp
  coords/transfer.cpp
  coords/signal.cpp
  texture/textured_mesh.cpp
  texture/mesh_render.cpp
  texture/ncz_transfer.cpp
  texture/character.cpp
  polygon/polygon.cpp
  polygon/cage2d.cpp
  polygon/cage2d_exact.cpp
)
add_library(sd::core ALIAS sd_core)
# The grid binding's interpolation kernel once per instruction set, chosen at run time (as the
# rasterizer's and the Gaussian transport's); GCC's wide vectors split on narrower targets.
set_source_files_properties(coords/grid_kernel_sse2.cpp PROPERTIES COMPILE_OPTIONS "-Wno-psabi")
set_source_files_properties(coords/grid_kernel_avx2.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3;-Wno-psabi")
set_source_files_properties(coords/grid_kernel_avx512.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v4;-Wno-psabi")
sd_json_reader(json.cpp cage/region_spec.cpp coords/signal.cpp)
target_include_directories(sd_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(sd_core PROPERTIES EXPORT_NAME core)
target_link_libraries(sd_core PUBLIC Eigen3::Eigen TBB::tbb PRIVATE ${CMAKE_DL_LIBS} OpenMeshCore CGAL::CGAL embree nlohmann_json::nlohmann_json ZLIB::ZLIB)
# glibc's vector math library (part of libc6 on x86-64): batched atan2 in the cage coordinates.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  find_library(SD_MVEC_LIBRARY mvec)
  if(SD_MVEC_LIBRARY)
    target_link_libraries(sd_core PRIVATE ${SD_MVEC_LIBRARY})
    set_source_files_properties(coords/mean_value.cpp PROPERTIES COMPILE_DEFINITIONS SD_HAVE_MVEC)
  endif()
endif()

# OpenImageIO pulls in ~260 shared libraries (half a second to load), so it is a module next to the
# executables, opened with dlopen only by a tool that reads or writes an image.
add_library(sd_image_oiio MODULE image/oiio_module.cpp)
target_include_directories(sd_image_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sd_image_oiio PRIVATE PkgConfig::OIIO)
set_target_properties(sd_image_oiio PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
                                               OUTPUT_NAME sd_image_oiio PREFIX lib CXX_VISIBILITY_PRESET hidden)
# The module of this build, then the installed one (`cmake --install`: lib/splatdeform/).
set_source_files_properties(image/io.cpp PROPERTIES COMPILE_DEFINITIONS
                            "SD_IMAGE_MODULE_FALLBACK=\"${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/libsd_image_oiio.so\";SD_IMAGE_MODULE_INSTALLED=\"${CMAKE_INSTALL_PREFIX}/lib/splatdeform/libsd_image_oiio.so\"")
add_dependencies(sd_core sd_image_oiio)
