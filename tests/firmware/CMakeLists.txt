# The firmware's headers compile on the host as they are (C++11 subset, no standard library needed).
if(TARGET firmware_tests)
  target_include_directories(firmware_tests PRIVATE ${PROJECT_SOURCE_DIR}/firmware/arduino/imulab_stream
                                                    ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# The sketch for an Arduino Uno with Debian's arduino-mk, arduino-core-avr, gcc-avr and avr-libc, built
# into the build tree, with its flash and RAM checked against the ATmega328P's. See avr_build.cmake.
add_test(NAME firmware.avr_build
  COMMAND ${CMAKE_COMMAND}
    -DSKETCH_DIR=${PROJECT_SOURCE_DIR}/firmware/arduino/imulab_stream
    -DOBJDIR=${CMAKE_CURRENT_BINARY_DIR}/avr-uno
    -P ${CMAKE_CURRENT_SOURCE_DIR}/avr_build.cmake)
set_tests_properties(firmware.avr_build PROPERTIES LABELS firmware TIMEOUT 300)
