# ctest install_find_package: `cmake --install` this build into a scratch prefix, configure and
# build tests/install/app against it with find_package(splatdeform), run the app on a fixture.
#   cmake -DBUILD=<build dir> -DSOURCE=<source dir> -DWORK=<scratch dir> -P check.cmake
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}")
function(step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(step_out "${out}" PARENT_SCOPE)
endfunction()
step("cmake --install" ${CMAKE_COMMAND} --install "${BUILD}" --prefix "${WORK}/prefix")
foreach(f lib/cmake/splatdeform/splatdeformConfig.cmake lib/libsd_splat.a include/sd/splat/scene_io.h
          lib/splatdeform/libsd_image_oiio.so bin/splatdeform)
  if(NOT EXISTS "${WORK}/prefix/${f}")
    message(FATAL_ERROR "not installed: ${f}")
  endif()
endforeach()
step("configuring the consumer" ${CMAKE_COMMAND} -S "${SOURCE}/tests/install/app" -B "${WORK}/app"
     -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${WORK}/prefix")
step("building the consumer" ${CMAKE_COMMAND} --build "${WORK}/app" -j2)
step("running the consumer" "${WORK}/app/app" "${SOURCE}/tests/data/formats/source.v3.spz" "${WORK}/out.spz" "${WORK}/edit.json")
string(STRIP "${step_out}" got)
# Every Gaussian lies inside the edit's box: all 520 move, by the translation (to float rounding).
string(REGEX MATCH "^520 3 520 ([0-9]+) 520 ([0-9.e+-]+)$" ok "${got}")
if(NOT ok OR CMAKE_MATCH_1 LESS 50 OR CMAKE_MATCH_2 GREATER 1e-4)
  message(FATAL_ERROR "the consumer printed '${got}', expected '520 3 520 N 520 E' with N >= 50 covered pixels and E < 1e-4")
endif()
message(STATUS "consumer: ${got}")
file(REMOVE_RECURSE "${WORK}")
