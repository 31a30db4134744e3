# sd::core: errors, atomic files, images (OpenImageIO fenced in image_io.cpp), meshes.
add_library(sd_core
  src/atomic_file.cpp
  src/image_io.cpp
  src/image_metrics.cpp
  src/mesh_obj.cpp
  src/implicit.cpp
  src/qp3.cpp
  src/mesh_io.cpp
  src/mesh_check.cpp
  src/winding.cpp
  src/geometry.cpp
  src/cage_simplify.cpp
  src/cage_verify.cpp
  src/cage_tighten.cpp
  src/cage_coords.cpp
  src/cage_binding.cpp
  src/cage_edit.cpp
  src/green_coords.cpp
  src/spatial.cpp
  src/metrics.cpp
  src/proxy.cpp
  src/region.cpp
  src/polygon.cpp
  src/cage2d.cpp
  src/cage2d_exact.cpp
)
add_library(sd::core ALIAS sd_core)
target_include_directories(sd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sd_core PUBLIC Eigen3::Eigen TBB::tbb PRIVATE PkgConfig::OIIO OpenMeshCore CGAL::CGAL embree nlohmann_json::nlohmann_json)
# glibc's vector math library (part of libc6 on x86-64): batched atan2 in the cage coordinates.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  find_library(SD_MVEC_LIBRARY mvec)
  if(SD_MVEC_LIBRARY)
    target_link_libraries(sd_core PRIVATE ${SD_MVEC_LIBRARY})
    set_source_files_properties(src/cage_coords.cpp PROPERTIES COMPILE_DEFINITIONS SD_HAVE_MVEC)
  endif()
endif()
