# Builds imulab_stream for an Arduino Uno with Debian's arduino-mk, arduino-core-avr, gcc-avr and
# avr-libc (docs/firmware.md):
#   make                      # → build-uno/imulab_stream.hex
#   make upload               # flashes /dev/ttyACM0 (MONITOR_PORT=/dev/ttyUSB0 for another port)
#   make OBJDIR=/tmp/fw       # builds elsewhere (the ctest `firmware.avr_build` builds into build/)
# BOARD_TAG=nano (and BOARD_SUB=atmega328 for the new bootloader) builds for a Nano.
BOARD_TAG ?= uno
ARDUINO_LIBS = Wire
IMULAB_ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../../..)
# Debian's core 1.8.7 uses DECIMAL_DIG in WString.cpp without declaring it (toolchain-notes.md).
CPPFLAGS += -DDECIMAL_DIG=17 -I$(IMULAB_ROOT)/core/include
include /usr/share/arduino/Arduino.mk
