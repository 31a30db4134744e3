# libFuzzer harnesses (configured with SD_FUZZ=ON and clang; `make fuzz`). Every target is linked
# into every fuzzer; each executable runs the one named at compile time. The default test suite
# replays the same targets on the seeds and on tests/fuzz/regressions/ (tests/CMakeLists.txt).
set(SD_FUZZ_TARGETS scene_ply scene_splat scene_spz scene_sog mesh_obj mesh_off mesh_ply mesh_stl polygon_obj polygon_txt
    cameras_json transforms_json region_json region_txt checkpoint binding_cache grid_binding_cache mesh_textured_obj signal_csv signal_json)

add_library(sd_fuzz_targets OBJECT target.cpp fuzz_scene.cpp fuzz_mesh.cpp fuzz_polygon.cpp fuzz_cameras.cpp
            fuzz_region.cpp fuzz_checkpoint.cpp fuzz_binding.cpp fuzz_texture.cpp)
target_link_libraries(sd_fuzz_targets PUBLIC sd::radiance)

add_custom_target(fuzzers)
foreach(t ${SD_FUZZ_TARGETS})
  add_executable(fuzz_${t} EXCLUDE_FROM_ALL fuzz_entry.cpp $<TARGET_OBJECTS:sd_fuzz_targets>)
  target_compile_definitions(fuzz_${t} PRIVATE SD_FUZZ_TARGET_NAME="${t}")
  target_link_libraries(fuzz_${t} PRIVATE sd::radiance)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers fuzz_${t})
endforeach()

add_executable(fuzz_seeds EXCLUDE_FROM_ALL write_seeds.cpp seeds.cpp ${CMAKE_SOURCE_DIR}/tests/support/fixtures.cpp)
target_include_directories(fuzz_seeds PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
target_compile_definitions(fuzz_seeds PRIVATE SD_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data" SD_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                              SD_TOOLS_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
target_link_libraries(fuzz_seeds PRIVATE sd::radiance)
add_dependencies(fuzzers fuzz_seeds)
