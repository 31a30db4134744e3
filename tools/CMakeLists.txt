sd_json_reader(makescene.cpp nerfdata.cpp cagefit.cpp)
# GCC sees the replaced operator delete free what the replaced operator new malloc'd: as meant.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_property(SOURCE support/failed_allocation.cpp APPEND PROPERTY COMPILE_OPTIONS -Wno-mismatched-new-delete)
endif()
add_library(sd_toolsupport STATIC support/progress.cpp support/cli.cpp support/report.cpp support/view.cpp support/antialias.cpp support/memory_check.cpp support/render.cpp support/paths.cpp support/failed_allocation.cpp support/html_report.cpp)
# Support headers are included by their path: "support/cli.h" (no folder on the path whose headers
# could shadow the system's).
target_include_directories(sd_toolsupport PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The --html page's viewer bundle, built by scripts/install-deps.sh --with-node-tools (not committed).
set_source_files_properties(support/html_report.cpp PROPERTIES COMPILE_DEFINITIONS
                            SD_VIEWER_BUNDLE_BUILD="${CMAKE_SOURCE_DIR}/.node-tools/viewer.bundle.js")
target_link_libraries(sd_toolsupport PUBLIC sd::splat nlohmann_json::nlohmann_json CLI11::CLI11)

# Every executable, named once: sd_tool(NAME SOURCE [LIBS...]) for the user's tools (installed,
# built before the tool tests; the list in the global property SD_TOOLS), sd_bench for the
# benchmarks in bench/ (the `benchmarks` target, `make bench`).
function(sd_tool name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE sd_toolsupport ${ARGN})
  set_property(GLOBAL APPEND PROPERTY SD_TOOLS ${name})
endfunction()
function(sd_bench name)
  add_executable(${name} bench/${name}.cpp)
  target_link_libraries(${name} PRIVATE sd_toolsupport ${ARGN})
  set_property(GLOBAL APPEND PROPERTY SD_BENCHES ${name})
endfunction()

foreach(tool splatrender makescene splatsheet cagebuild meshdist splatdeform cageedit nerfeval cagetransfer texturetransfer)
  sd_tool(${tool} ${tool}.cpp)
endforeach()
# Radiance-field tools.
foreach(tool nerfdata nerftrain nerfrender nerfedit)
  sd_tool(${tool} ${tool}.cpp sd::radiance)
endforeach()
# Cage fitting (Ceres, through sd::optim).
sd_tool(cagefit cagefit.cpp sd::optim sd::radiance)

foreach(bench splatbench cagebench deformbench transferbench gridbench)
  sd_bench(${bench})
endforeach()
sd_bench(nerfbench sd::radiance)
sd_bench(editbench sd::radiance)
sd_bench(fitbench sd::optim sd::radiance)
# What `make bench` builds: the benchmarks and the tools that make their inputs.
get_property(benches GLOBAL PROPERTY SD_BENCHES)
add_custom_target(benchmarks DEPENDS ${benches} makescene nerfdata nerftrain splatdeform cageedit)
