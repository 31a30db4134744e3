sd_json_reader(makescene.cpp nerfdata.cpp)
# GCC sees the replaced operator delete free what the replaced operator new malloc'd: as meant.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_property(SOURCE support/failed_allocation.cpp APPEND PROPERTY COMPILE_OPTIONS -Wno-mismatched-new-delete)
endif()
add_library(sd_toolsupport STATIC support/progress.cpp support/cli.cpp support/report.cpp support/view.cpp support/paths.cpp support/failed_allocation.cpp support/html_report.cpp)
# Support headers are included by their path: "support/cli.h" (no folder on the path whose headers
# could shadow the system's).
target_include_directories(sd_toolsupport PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The --html page's viewer bundle, built by scripts/install-deps.sh --with-node-tools (not committed).
set_source_files_properties(support/html_report.cpp PROPERTIES COMPILE_DEFINITIONS
                            SD_VIEWER_BUNDLE_BUILD="${CMAKE_SOURCE_DIR}/.node-tools/viewer.bundle.js")
target_link_libraries(sd_toolsupport PUBLIC sd::splat nlohmann_json::nlohmann_json CLI11::CLI11)

foreach(tool splatrender makescene splatbench splatsheet cagebuild meshdist cagebench splatdeform cageedit deformbench nerfeval cagetransfer texturetransfer transferbench)
  add_executable(${tool} ${tool}.cpp)
  target_link_libraries(${tool} PRIVATE sd_toolsupport)
endforeach()

# Radiance-field tools.
foreach(tool nerfdata nerftrain nerfrender nerfbench nerfedit editbench)
  add_executable(${tool} ${tool}.cpp)
  target_link_libraries(${tool} PRIVATE sd_toolsupport sd::radiance)
endforeach()

# Cage fitting (Ceres, through sd::optim).
foreach(tool cagefit fitbench)
  add_executable(${tool} ${tool}.cpp)
  target_link_libraries(${tool} PRIVATE sd_toolsupport sd::optim sd::radiance)
endforeach()
