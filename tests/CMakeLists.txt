# Catch2 v2 suites, one executable per module. ctest runs each twice: the default tests, and the
# ones tagged [slow] under the label "slow" (excluded by `make test`, run by `make test-all`).
include(Catch)

set(SD_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data")

add_library(sd_test_support STATIC support/test_main.cpp support/fixtures.cpp support/independent_render.cpp)
target_include_directories(sd_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(sd_test_support PUBLIC sd::splat Catch2::Catch2)
target_compile_definitions(sd_test_support PUBLIC
  SD_SHARED_DATA="${SD_SHARED_DATA}"
  SD_TOOLS_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  SD_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

function(sd_test_suite name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE sd_test_support)
  target_compile_options(${name} PRIVATE -Wno-psabi)
  add_test(NAME ${name} COMMAND ${name} "~[slow]~[peer]")
  add_test(NAME ${name}_slow COMMAND ${name} "[slow]~[peer]")
  set_tests_properties(${name}_slow PROPERTIES LABELS slow)
endfunction()

# A test of a suite that runs a real peer tool (tagged [peer] and [<tool>]) is a ctest entry of its
# own, reported *skipped* when the tool is absent (the test prints "SKIPPED: why", test::skip).
function(sd_peer_test name suite tool)
  add_test(NAME ${name} COMMAND ${suite} "[peer][${tool}]")
  set_tests_properties(${name} PROPERTIES LABELS "peer;${tool}" SKIP_REGULAR_EXPRESSION "SKIPPED: ")
endfunction()

sd_test_suite(test_core
  core/test_image.cpp
  core/test_atomic_file.cpp
  core/test_implicit.cpp
  core/test_mesh_obj.cpp
  core/test_qp3.cpp
  core/test_mesh_io.cpp
  core/test_cage.cpp
  core/test_spatial.cpp
  core/test_cage2d.cpp
  core/test_cage_coords.cpp
  core/test_cage_binding.cpp
  core/test_grid_binding.cpp
  core/test_green_coords.cpp
  core/test_nested.cpp
  core/test_lattice.cpp
  core/test_transfer.cpp
  core/test_ncz_transfer.cpp
  core/test_image_metrics.cpp)
# CGAL (exact QP solver, exact predicates) only in the test translation units that check against it.
target_link_libraries(test_core PRIVATE CGAL::CGAL)

sd_test_suite(test_splat
  splat/test_sh.cpp
  splat/test_ply.cpp
  splat/test_ply_malformed.cpp
  splat/test_splat_format.cpp
  splat/test_formats.cpp
  splat/test_splat_proxy.cpp
  splat/test_transport.cpp
  splat/test_deform.cpp
  splat/test_lattice_deform.cpp
  splat/test_camera.cpp
  splat/test_silhouette.cpp
  splat/test_rasterizer.cpp
  splat/test_closed_form.cpp
  splat/test_real_data.cpp)
sd_peer_test(test_splat_node test_splat node)

sd_test_suite(test_radiance
  radiance/test_hash_grid.cpp
  radiance/test_mlp.cpp
  radiance/test_volume.cpp
  radiance/test_field.cpp
  radiance/test_nerf.cpp
  radiance/test_bounds.cpp
  radiance/test_warp.cpp)
target_link_libraries(test_radiance PRIVATE sd::radiance)

sd_test_suite(test_optim optim/test_arap.cpp optim/test_boundary.cpp optim/test_silhouette_fit.cpp)
target_link_libraries(test_optim PRIVATE sd::optim)
target_include_directories(test_optim PRIVATE ${CMAKE_SOURCE_DIR}/optim/src)  # the Ceres costs (private to optim)

# One file per tool (tools/tool_test.h: what they share).
sd_test_suite(test_tools tools/test_splatrender.cpp tools/test_splatdeform.cpp tools/test_splatdeform_edit.cpp tools/test_cageedit.cpp
  tools/test_cagebuild.cpp tools/test_makescene.cpp tools/test_nerf_tools.cpp tools/test_nerfedit.cpp tools/test_cagefit.cpp
  tools/test_errors.cpp tools/test_support.cpp tools/test_html.cpp tools/test_cagetransfer.cpp tools/test_texturetransfer.cpp)
target_link_libraries(test_tools PRIVATE sd_toolsupport sd::radiance)
sd_peer_test(test_tools_node test_tools node)
sd_peer_test(test_tools_chromium test_tools chromium)
get_property(SD_TOOLS GLOBAL PROPERTY SD_TOOLS)  # every tool (tools/CMakeLists.txt)
add_dependencies(test_tools ${SD_TOOLS} editbench)  # (and one benchmark, run by a test)

# The README's Blender round trip with the real Blender (skipped when it is absent).
add_executable(test_blender tools/test_blender.cpp)
target_link_libraries(test_blender PRIVATE sd_test_support)
add_dependencies(test_blender splatdeform)
sd_peer_test(test_blender test_blender blender)

# The fuzz targets (tests/fuzz) replayed on their seeds, past crashes and fixed mutations.
sd_test_suite(test_fuzz fuzz/test_replay.cpp fuzz/target.cpp fuzz/seeds.cpp fuzz/fuzz_scene.cpp fuzz/fuzz_mesh.cpp
  fuzz/fuzz_polygon.cpp fuzz/fuzz_cameras.cpp fuzz/fuzz_region.cpp fuzz/fuzz_checkpoint.cpp fuzz/fuzz_binding.cpp fuzz/fuzz_texture.cpp)
target_include_directories(test_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/fuzz)
target_link_libraries(test_fuzz PRIVATE sd::radiance)

# The robustness campaign against the real tools (tests/robustness).
sd_test_suite(test_robustness robustness/test_robustness.cpp robustness/test_hostile_inputs.cpp)
target_link_libraries(test_robustness PRIVATE sd::radiance)
add_dependencies(test_robustness ${SD_TOOLS})

# Library use: install this build and link it from a separate project with find_package.
add_test(NAME install_find_package
         COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DSOURCE=${CMAKE_SOURCE_DIR}
                 -DWORK=${CMAKE_BINARY_DIR}/install-check -P ${CMAKE_SOURCE_DIR}/tests/install/check.cmake)
set_tests_properties(install_find_package PROPERTIES LABELS install)

# The manuals (docs/tools/) name every flag each tool's --help names.
list(JOIN SD_TOOLS "," sd_tool_names)
add_test(NAME docs_manuals COMMAND ${CMAKE_COMMAND} -DBIN=${CMAKE_RUNTIME_OUTPUT_DIRECTORY} -DSOURCE=${CMAKE_SOURCE_DIR}
                 -DTOOLS=${sd_tool_names} -P ${CMAKE_SOURCE_DIR}/tests/docs/check_manuals.cmake)
set_tests_properties(docs_manuals PROPERTIES LABELS docs)
