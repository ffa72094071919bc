# The installed project as another project sees it (cmake -P this file with -DBINARY_DIR=<the build
# tree> -DSOURCE_DIR=<the clone> -DWORK_DIR=<scratch>):
#  1. `cmake --install` of the build tree into a scratch prefix: the command, the page (when web/dist is
#     built), core's and the host libraries' headers, the CMake package.
#  2. examples/downstream configured against that prefix only (find_package(imulab), imulab::core),
#     built and run: its filter turns a level board 60° about up, q = [cos 30°, 0, 0, sin 30°].
cmake_minimum_required(VERSION 3.25)
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)

execute_process(COMMAND ${CMAKE_COMMAND} --install ${BINARY_DIR} --prefix ${prefix}
  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install ${BINARY_DIR} failed:\n${err}")
endif()
include(GNUInstallDirs)
set(expected
  bin/imulab
  include/imulab/core/quaternion.hpp
  include/imulab/core/estimators/mahony.hpp
  include/imulab/io/csv_log.hpp
  include/imulab/pipeline/stages.hpp
  include/imulab/version.hpp)
if(EXISTS ${SOURCE_DIR}/web/dist/index.html)
  list(APPEND expected share/imulab/web/index.html)
endif()
foreach(f ${expected})
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "cmake --install did not install ${f}")
  endif()
endforeach()
file(GLOB_RECURSE config ${prefix}/*/imulabConfig.cmake)
if(NOT config)
  message(FATAL_ERROR "no imulabConfig.cmake under ${prefix}")
endif()
execute_process(COMMAND ${prefix}/bin/imulab --version RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the installed imulab --version failed:\n${out}${err}")
endif()

# Only the scratch prefix (and the system's packages) to find imulab in.
execute_process(
  COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/downstream -B ${WORK_DIR}/downstream -G Ninja
          -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring examples/downstream against ${prefix} failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR}/downstream
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building examples/downstream failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${WORK_DIR}/downstream/yaw_spin RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT out MATCHES "q_earth_sensor ([-0-9.]+) ([-0-9.]+) ([-0-9.]+) ([-0-9.]+)")
  message(FATAL_ERROR "examples/downstream's yaw_spin: exit ${rc}:\n${out}${err}")
endif()
# [cos 30°, 0, 0, sin 30°] = [0.866025, 0, 0, 0.5] within 1e-3 (Mahony's Euler step of 0.6° is exact to
# ~1e-5 rad; if() compares numbers as doubles).
set(bounds "0.865025 0.867025" "-0.001 0.001" "-0.001 0.001" "0.499 0.501")
foreach(i RANGE 3)
  math(EXPR group "${i} + 1")
  list(GET bounds ${i} range)
  separate_arguments(range)
  list(GET range 0 lo)
  list(GET range 1 hi)
  set(got ${CMAKE_MATCH_${group}})
  if(NOT (got GREATER lo AND got LESS hi))
    message(FATAL_ERROR "yaw_spin's quaternion component ${i} is ${got}, expected in (${lo}, ${hi}): ${out}")
  endif()
endforeach()
message(STATUS "downstream: ${out}")
file(REMOVE_RECURSE ${WORK_DIR})
