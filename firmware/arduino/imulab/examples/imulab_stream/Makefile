# Builds the library's imulab_stream example for an Arduino Uno with Debian's arduino-mk,
# arduino-core-avr, gcc-avr and avr-libc (docs/firmware.md):
#   make                      # → build-uno/imulab_stream.hex
#   make upload               # flashes /dev/ttyACM0 (MONITOR_PORT=/dev/ttyUSB0 for another port)
#   make OBJDIR=/tmp/fw       # builds elsewhere (the ctest `firmware.avr_build` builds into build/)
# BOARD_TAG=nano (and BOARD_SUB=atmega328 for the new bootloader) builds for a Nano.
BOARD_TAG ?= uno
# The library is found the way the Arduino IDE finds it: a folder `imulab` with library.properties
# and src/ under USER_LIB_PATH (here the repository's firmware/arduino/, two folders up).
IMULAB_EXAMPLE_DIR := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
USER_LIB_PATH ?= $(abspath $(IMULAB_EXAMPLE_DIR)/../../..)
ARDUINO_LIBS = Wire imulab
# core's headers (wire_codec.hpp): from the checkout, unless this is a staged copy of the library
# whose src/ carries them (tests/firmware/stage_library.cmake), as the IDE would compile it.
IMULAB_CORE_INCLUDE ?= $(abspath $(USER_LIB_PATH)/../../core/include)
# Debian's core 1.8.7 uses DECIMAL_DIG in WString.cpp without declaring it (toolchain-notes.md).
CPPFLAGS += -DDECIMAL_DIG=17 $(if $(IMULAB_CORE_INCLUDE),-I$(IMULAB_CORE_INCLUDE))
include /usr/share/arduino/Arduino.mk
