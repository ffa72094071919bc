# cmake -P script: the imulab Arduino library as it is installed — the library folder
# (firmware/arduino/imulab) with core's headers copied into its src/imulab/core, so that the Arduino
# IDE or CLI, which put only a library's src/ on the include path, find wire_codec.hpp — into
# OUT_DIR/imulab, and with ZIP set also a zip of that folder (`arduino-cli lib install --zip-path`).
# Inputs: LIBRARY_DIR, CORE_INCLUDE_DIR, OUT_DIR, optional ZIP (the zip's path).
cmake_minimum_required(VERSION 3.25)
set(staged "${OUT_DIR}/imulab")
file(REMOVE_RECURSE "${staged}")
file(COPY "${LIBRARY_DIR}/" DESTINATION "${staged}" PATTERN "build-*" EXCLUDE)
file(COPY "${CORE_INCLUDE_DIR}/imulab/core" DESTINATION "${staged}/src/imulab")
if(ZIP)
  file(REMOVE "${ZIP}")
  execute_process(COMMAND ${CMAKE_COMMAND} -E tar cf "${ZIP}" --format=zip imulab
    WORKING_DIRECTORY "${OUT_DIR}" RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "could not write ${ZIP}")
  endif()
endif()
