# The build a packager runs: `cmake -DCMAKE_BUILD_TYPE=Release` with nothing else (cmake -P this file
# with -DSOURCE_DIR=... -DWORK_DIR=...). Warnings are not errors there: -Werror belongs to the presets
# (and so to CI), never to the default of someone else's build, where a compiler's false positive
# stops it: GCC 12 at -O3 reports -Wrestrict inside std::string's assignment and -Wstringop-overflow
# inside std::vector's range insert (false positives of its inliner) in several of the project's
# sources. The objects where a plain Release build first stopped are compiled to show it goes through.
cmake_minimum_required(VERSION 3.25)
file(REMOVE_RECURSE ${WORK_DIR})

execute_process(
  COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR} -G Ninja -DCMAKE_BUILD_TYPE=Release
  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the plain Release configure of ${SOURCE_DIR} failed:\n${err}")
endif()
file(READ ${WORK_DIR}/compile_commands.json commands)
if(commands MATCHES "-Werror")
  message(FATAL_ERROR "the plain Release build compiles with -Werror (IMULAB_WERROR defaults to ON?)")
endif()
set(objects
  host/hdf5/CMakeFiles/imulab_hdf5.dir/src/broad_hdf5.cpp.o
  host/io/CMakeFiles/imulab_io.dir/src/csv_log.cpp.o
  tests/CMakeFiles/firmware_tests.dir/firmware/firmware_test.cpp.o)
execute_process(
  COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR} -- ${objects}
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the plain Release build stopped:\n${out}\n${err}")
endif()
file(REMOVE_RECURSE ${WORK_DIR})
