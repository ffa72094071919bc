# cmake -P script: stages the imulab Arduino library as it is installed (firmware/arduino/
# stage_library.cmake: core's headers copied into its src/, so nothing outside it is needed), checks
# that copy against the library specification (arduino_library.cmake), builds its imulab_stream example
# for an Arduino Uno (ATmega328P) with arduino-mk into OBJDIR, checks that the .hex exists and that
# flash and static RAM fit the board, and prints the sizes.
# Inputs: LIBRARY_DIR (firmware/arduino/imulab), CORE_INCLUDE_DIR (core/include), OBJDIR.
set(arduino_mk /usr/share/arduino/Arduino.mk)
find_program(MAKE_EXE make)
find_program(AVR_GCC avr-gcc PATHS /usr/share/arduino/hardware/tools/avr/bin)
find_program(AVR_SIZE avr-size PATHS /usr/share/arduino/hardware/tools/avr/bin)
set(missing "")
if(NOT EXISTS "${arduino_mk}")
  list(APPEND missing "arduino-mk (${arduino_mk})")
endif()
if(NOT EXISTS /usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h)
  list(APPEND missing "arduino-core-avr (the Arduino AVR core)")
endif()
if(NOT AVR_GCC OR NOT AVR_SIZE)
  list(APPEND missing "gcc-avr / binutils-avr (avr-gcc, avr-size)")
endif()
if(NOT EXISTS /usr/lib/avr/include/avr/io.h)
  list(APPEND missing "avr-libc")
endif()
if(NOT MAKE_EXE)
  list(APPEND missing "make")
endif()
if(missing)
  list(JOIN missing ", " m)
  message(FATAL_ERROR "The AVR firmware build needs: ${m}. scripts/setup.sh installs them "
    "(PACKAGES: arduino-mk arduino-core-avr gcc-avr avr-libc).")
endif()

set(OUT_DIR "${OBJDIR}/libraries")
set(ZIP "")
include(${LIBRARY_DIR}/../stage_library.cmake)
include(${CMAKE_CURRENT_LIST_DIR}/arduino_library.cmake)
arduino_library_problems("${staged}" problems)
if(problems)
  list(JOIN problems "\n  " p)
  message(FATAL_ERROR "the staged library ${staged} breaks the Arduino library specification:\n  ${p}")
endif()

# IMULAB_CORE_INCLUDE empty: core's headers come from the staged src/ only, as in the IDE.
set(sketch_dir "${staged}/examples/imulab_stream")
execute_process(COMMAND "${MAKE_EXE}" -C "${sketch_dir}" "OBJDIR=${OBJDIR}/build-uno"
  "USER_LIB_PATH=${OBJDIR}/libraries" "IMULAB_CORE_INCLUDE="
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "make (arduino-mk) in ${sketch_dir} failed (${rc}):\n${out}\n${err}")
endif()
# Warnings from the project's own files (the Arduino core's own are not ours to fix).
string(REGEX MATCHALL "[^\n]*libraries/imulab/[^\n]*warning:[^\n]*" own_warnings "${err}")
if(own_warnings)
  message(FATAL_ERROR "warnings in the firmware's own files:\n${own_warnings}")
endif()

file(GLOB hex "${OBJDIR}/build-uno/*.hex")
file(GLOB elf "${OBJDIR}/build-uno/*.elf")
if(NOT hex OR NOT elf)
  message(FATAL_ERROR "no .hex/.elf in ${OBJDIR}/build-uno after the build:\n${out}")
endif()
list(GET elf 0 elf)
list(GET hex 0 hex)
file(SIZE "${hex}" hex_bytes)

execute_process(COMMAND "${AVR_SIZE}" "${elf}" RESULT_VARIABLE rc OUTPUT_VARIABLE size_out)
# Berkeley format: text data bss dec hex filename
string(REGEX MATCH "\n[ \t]*([0-9]+)[ \t]+([0-9]+)[ \t]+([0-9]+)" _ "${size_out}")
if(NOT rc EQUAL 0 OR NOT CMAKE_MATCH_1)
  message(FATAL_ERROR "avr-size failed on ${elf}:\n${size_out}")
endif()
math(EXPR flash "${CMAKE_MATCH_1} + ${CMAKE_MATCH_2}")
math(EXPR ram "${CMAKE_MATCH_2} + ${CMAKE_MATCH_3}")
# ATmega328P: 32768 bytes of flash of which Optiboot keeps 512, 2048 bytes of SRAM. Static RAM must
# leave 512 bytes of stack (the deepest path, a command frame decoded and answered, uses ~250 bytes).
set(flash_max 32256)
set(ram_max 1536)
message(STATUS "AVR (Uno, ATmega328P): ${hex} (${hex_bytes} bytes of Intel hex)")
message(STATUS "flash ${flash} of ${flash_max} bytes, static RAM ${ram} of 2048 bytes (limit ${ram_max}, "
  "512 left for the stack)")
if(flash GREATER flash_max OR ram GREATER ram_max)
  message(FATAL_ERROR "the sketch does not fit an Uno: flash ${flash}/${flash_max}, RAM ${ram}/${ram_max}")
endif()
