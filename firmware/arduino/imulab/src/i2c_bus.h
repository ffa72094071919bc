// The abstract I²C bus the firmware's chip drivers are written against, so that the same lines run on
// the Arduino's Wire library and, in the host tests, against register-level fakes of the chips
// (tests/firmware/). C++11 without the standard library (avr-gcc 5.4, avr-libc).
//
// The Bus is any type with
//   bool write_reg(uint8_t address, uint8_t reg, uint8_t value);             // true when ACKed
//   bool read_regs(uint8_t address, uint8_t first, uint8_t* out, uint8_t n);  // auto-increment burst
#pragma once

#include <stdint.h>

namespace imulab {
namespace fw {

// A register transfer whose failure counts in `errors` (a driver's i2c_errors()).
template <typename Bus>
bool counted_write(Bus& bus, uint8_t address, uint8_t reg, uint8_t value, uint32_t& errors) {
  if (bus.write_reg(address, reg, value)) return true;
  ++errors;
  return false;
}

template <typename Bus>
bool counted_read(Bus& bus, uint8_t address, uint8_t first, uint8_t* out, uint8_t n, uint32_t& errors) {
  if (bus.read_regs(address, first, out, n)) return true;
  ++errors;
  return false;
}

}  // namespace fw
}  // namespace imulab
