# The build a packager runs: `cmake -DCMAKE_BUILD_TYPE=Release` with nothing else (cmake -P this file
# with -DSOURCE_DIR=... -DWORK_DIR=...).
#  1. Warnings are not errors there: -Werror belongs to the presets (and so to CI), never to the
#     default of someone else's build, where a newer compiler's new warning would stop it.
#  2. The sources GCC 12 at -O3 has reported false positives in (-Wrestrict inside std::string's
#     assignment, -Wstringop-overflow inside std::vector's range insert) compile at -O3 with warnings
#     as errors, so the presets' -Werror does not hide them at -O2 only.
cmake_minimum_required(VERSION 3.25)
file(REMOVE_RECURSE ${WORK_DIR})

execute_process(
  COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR}/plain -G Ninja -DCMAKE_BUILD_TYPE=Release
  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the plain Release configure of ${SOURCE_DIR} failed:\n${err}")
endif()
file(READ ${WORK_DIR}/plain/compile_commands.json commands)
if(commands MATCHES "-Werror")
  message(FATAL_ERROR "the plain Release build compiles with -Werror (IMULAB_WERROR defaults to ON?)")
endif()

execute_process(
  COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR}/werror -G Ninja -DCMAKE_BUILD_TYPE=Release
          -DIMULAB_WERROR=ON -DIMULAB_BUILD_BENCH=OFF
  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the Release configure with IMULAB_WERROR=ON failed:\n${err}")
endif()
set(objects
  host/hdf5/CMakeFiles/imulab_hdf5.dir/src/broad_hdf5.cpp.o
  tests/CMakeFiles/firmware_tests.dir/firmware/firmware_test.cpp.o)
execute_process(
  COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR}/werror -- ${objects}
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "compiling at -O3 with warnings as errors failed:\n${out}\n${err}")
endif()
file(REMOVE_RECURSE ${WORK_DIR})
