// The firmware's serial port in the host tests: what the firmware sent, with a transmit buffer of
// `capacity` bytes that the test drains (as the UART would) by setting `pending` back; and the host's
// side of a board under test (HostLink): that port's bytes decoded by core's protocol::Decoder, and
// commands framed by core's encoder.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "imulab/core/protocol.hpp"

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

// A board under test derives from it, so that its port exists before its firmware takes it.
struct HostLink {
  // What the firmware sent since the last drain, decoded.
  void drain() {
    decoder.feed(std::span<const std::uint8_t>(port.bytes.data() + fed, port.bytes.size() - fed),
                 [&](const protocol::Message& m) { got.push_back(m); });
    fed = port.bytes.size();
  }
  std::vector<protocol::Message> of(protocol::MsgType t) const {
    std::vector<protocol::Message> r;
    for (const auto& m : got)
      if (m.header.type == t) r.push_back(m);
    return r;
  }
  // A command frame into the firmware as the host sends it, then what came back.
  template <typename Firmware>
  void send(Firmware& fw, const protocol::Command& c) {
    protocol::Message m;
    m.header.type = protocol::MsgType::Command;
    m.header.sequence = command_seq++;
    m.command = c;
    protocol::FrameBuffer f{};
    const std::size_t n = protocol::encode(m, f);
    for (std::size_t i = 0; i < n; ++i) fw.on_byte(f[i], now_us);
    drain();
  }

  // Runs the firmware's loop for `us` µs, polling every `step_us` with the UART drained as it goes;
  // `at(now_us)` first brings the board's fakes (a bus's clock) to that time.
  template <typename Firmware, typename At>
  void run_loop(Firmware& fw, std::uint32_t us, std::uint32_t step_us, At at) {
    for (std::uint32_t t = 0; t < us; t += step_us) {
      now_us += step_us;
      port.pending = 0;
      at(now_us);
      fw.poll(now_us);
    }
    drain();
  }

  BufferPort port;
  std::uint32_t now_us = 1000;  // µs, the board's clock
  protocol::Decoder decoder;
  std::vector<protocol::Message> got;
  std::size_t fed = 0;
  std::uint16_t command_seq = 0;
};

}  // namespace imulab::fw::test
