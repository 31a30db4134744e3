# sd::core, grouped by topic like its headers (include/sd/core/<topic>/): meshes, cages, cage
# coordinates, polygons, images. OpenImageIO is fenced in image/io.cpp; CGAL in cage/verify.cpp,
# cage/sweep.cpp, cage/tighten.cpp, cage/simplify.cpp and polygon/*.
add_library(sd_core
  file.cpp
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
  cage/edit.cpp
  coords/check.cpp
  coords/mean_value.cpp
  coords/binding.cpp
  coords/green.cpp
  polygon/polygon.cpp
  polygon/cage.cpp
  polygon/cage_exact.cpp
)
add_library(sd::core ALIAS sd_core)
target_include_directories(sd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sd_core PUBLIC Eigen3::Eigen TBB::tbb PRIVATE PkgConfig::OIIO OpenMeshCore CGAL::CGAL embree nlohmann_json::nlohmann_json)
# glibc's vector math library (part of libc6 on x86-64): batched atan2 in the cage coordinates.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  find_library(SD_MVEC_LIBRARY mvec)
  if(SD_MVEC_LIBRARY)
    target_link_libraries(sd_core PRIVATE ${SD_MVEC_LIBRARY})
    set_source_files_properties(coords/mean_value.cpp PROPERTIES COMPILE_DEFINITIONS SD_HAVE_MVEC)
  endif()
endif()
