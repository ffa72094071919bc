# The firmware's headers compile on the host as they are (C++11 subset, no standard library needed).
if(TARGET firmware_tests)
  target_include_directories(firmware_tests PRIVATE ${PROJECT_SOURCE_DIR}/firmware/arduino/imulab/src
                                                    ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# The firmware is an Arduino library (firmware/arduino/imulab: library.properties, src/, examples/):
# its layout against the Arduino library specification, its version the project's, and that the
# check refuses broken copies.
add_test(NAME firmware.arduino_library
  COMMAND ${CMAKE_COMMAND} -DLIBRARY_DIR=${PROJECT_SOURCE_DIR}/firmware/arduino/imulab
    -DEXPECT_VERSION=${PROJECT_VERSION} -P ${CMAKE_CURRENT_SOURCE_DIR}/arduino_library.cmake)
add_test(NAME firmware.arduino_library_check_refuses
  COMMAND ${CMAKE_COMMAND} -DLIBRARY_DIR=${PROJECT_SOURCE_DIR}/firmware/arduino/imulab -DSELF_TEST=ON
    -DOBJDIR=${CMAKE_CURRENT_BINARY_DIR}/arduino-library-check -P ${CMAKE_CURRENT_SOURCE_DIR}/arduino_library.cmake)
set_tests_properties(firmware.arduino_library firmware.arduino_library_check_refuses PROPERTIES LABELS firmware)

# The library's example for an Arduino Uno with Debian's arduino-mk, arduino-core-avr, gcc-avr and
# avr-libc, built from a staged copy of the library (as installed) into the build tree, with its flash
# and RAM checked against the ATmega328P's. See avr_build.cmake.
add_test(NAME firmware.avr_build
  COMMAND ${CMAKE_COMMAND}
    -DLIBRARY_DIR=${PROJECT_SOURCE_DIR}/firmware/arduino/imulab
    -DCORE_INCLUDE_DIR=${PROJECT_SOURCE_DIR}/core/include
    -DOBJDIR=${CMAKE_CURRENT_BINARY_DIR}/avr-uno
    -P ${CMAKE_CURRENT_SOURCE_DIR}/avr_build.cmake)
set_tests_properties(firmware.avr_build PROPERTIES LABELS firmware TIMEOUT 300)
