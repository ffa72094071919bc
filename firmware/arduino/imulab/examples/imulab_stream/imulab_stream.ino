// imulab_stream: streams an MPU6050 or an ICM-20948 over the serial link in the imulab wire protocol
// (docs/protocol.md, docs/firmware.md). This example is only the board glue — Wire for I²C, Serial, micros(); everything
// else is in the library's src/ (imulab_firmware.h and the drivers), which the host tests compile
// and run against register-level fakes of the chips. Build and flash with the Makefile beside it
// (arduino-mk), or open it from the installed library in the Arduino IDE.
#include <Arduino.h>
#include <Wire.h>

#include <imulab_firmware.h>

#ifndef IMULAB_BAUD
#define IMULAB_BAUD 115200  // 8N1: 460 raw samples/s (docs/protocol.md, Throughput)
#endif
#ifndef IMULAB_BOARD_NAME
#define IMULAB_BOARD_NAME "arduino-uno"
#endif

namespace {

// The I²C bus the driver wants, on the Wire library.
struct WireBus {
  bool write_reg(uint8_t address, uint8_t reg, uint8_t value) {
    Wire.beginTransmission(address);
    Wire.write(reg);
    Wire.write(value);
    return Wire.endTransmission() == 0;  // 0: ACKed; 2/3: NACK on address/data; 4: other error
  }
  // Register pointer write, repeated start, n-byte read; the chip auto-increments the pointer.
  bool read_regs(uint8_t address, uint8_t first, uint8_t* out, uint8_t n) {
    Wire.beginTransmission(address);
    Wire.write(first);
    if (Wire.endTransmission(false) != 0) return false;
    if (Wire.requestFrom(address, n) != n) return false;
    for (uint8_t i = 0; i < n; ++i) out[i] = static_cast<uint8_t>(Wire.read());
    return true;
  }
};

// The serial link: a frame is written only when the transmit buffer has room for all of it.
struct SerialPort {
  size_t room() { return static_cast<size_t>(Serial.availableForWrite()); }
  void write(const uint8_t* bytes, size_t n) { Serial.write(bytes, n); }
};

WireBus bus;
SerialPort port;
imulab::fw::NoEstimator estimator;  // the Uno has no room for one; see docs/firmware.md
imulab::fw::Firmware<WireBus, SerialPort> firmware(bus, port, estimator, IMULAB_BOARD_NAME);

}  // namespace

void setup() {
  Serial.begin(IMULAB_BAUD);
  Wire.begin();
  Wire.setClock(400000UL);  // fast mode; a 14-byte burst then takes ~0.4 ms
  firmware.begin(imulab::fw::default_config(), micros());
}

void loop() {
  while (Serial.available() > 0) firmware.on_byte(static_cast<uint8_t>(Serial.read()), micros());
  firmware.poll(micros());
}
