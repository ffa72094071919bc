// The firmware's serial port in the host tests: what the firmware sent, with a transmit buffer of
// `capacity` bytes that the test drains (as the UART would) by setting `pending` back.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace imulab::fw::test {

struct BufferPort {
  std::size_t room() const { return capacity - pending; }
  void write(const std::uint8_t* b, std::size_t n) {
    bytes.insert(bytes.end(), b, b + n);
    pending += n;
  }
  std::size_t capacity = 1U << 20U;
  std::size_t pending = 0;
  std::vector<std::uint8_t> bytes;
};

}  // namespace imulab::fw::test
