// libFuzzer target for the wire decoder (scripts/fuzz decoder builds and runs it under ASan + UBSan).
// Besides not crashing, it checks what the decoder promises: every byte is accounted for, the drop
// counters add up to the resyncs, and every frame it delivers encodes back to a frame it decodes to
// the same header.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "imulab/core/protocol.hpp"

namespace {
void check(bool ok) {
  if (!ok) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace imulab::protocol;
  if (size == 0) return 0;
  Decoder d;
  if ((data[0] & 1U) != 0) d.assume_synced();
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);
  // Feed in chunks whose sizes the input picks, as a serial port hands them over.
  std::size_t pos = 0, chunk = 1U + (data[0] >> 1U);
  std::uint64_t delivered_bytes = 0;
  while (pos < bytes.size()) {
    const std::size_t n = std::min(chunk, bytes.size() - pos);
    d.feed(bytes.subspan(pos, n), [&](const Message& m) {
      FrameBuffer f{};
      const std::size_t len = encode(m, f);
      check(len > 0 && len <= f.size());
      delivered_bytes += len;
      Decoder again;
      again.assume_synced();
      std::size_t count = 0;
      again.feed(std::span<const std::uint8_t>(f.data(), len), [&](const Message& r) {
        check(r.header.type == m.header.type && r.header.sequence == m.header.sequence &&
              r.header.device_time_us == m.header.device_time_us);
        ++count;
      });
      check(count == 1);
    });
    pos += n;
    chunk = chunk * 3 % 61 + 1;
  }
  const DecoderCounters& c = d.counters();
  check(c.bytes == bytes.size());
  check(c.resyncs == c.cobs_errors + c.too_short + c.crc_errors + c.version_errors + c.unknown_types +
                         c.length_errors + c.oversize);
  check(c.bytes_skipped_at_start + c.bytes_dropped <= c.bytes);
  check(c.samples <= c.frames);
  return 0;
}
