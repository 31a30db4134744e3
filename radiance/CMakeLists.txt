# sd::radiance: hash-grid radiance field (encoding, MLPs, occupancy, volume rendering, training).
add_library(sd_radiance
  src/hash_grid.cpp
  src/mlp.cpp
  src/volume.cpp
  src/field.cpp
  src/occupancy.cpp
  src/nerf.cpp
  src/bounds.cpp
)
add_library(sd::radiance ALIAS sd_radiance)
target_include_directories(sd_radiance PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sd_radiance PUBLIC sd::splat Threads::Threads PRIVATE nlohmann_json::nlohmann_json)
