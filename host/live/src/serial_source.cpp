// The serial port as a pipeline Source (serial_source.hpp).
#include "imulab/live/serial_source.hpp"

#include <algorithm>

#include <fmt/format.h>

namespace imulab::host {

SerialSource::SerialSource(LiveOptions options) : options_(options), live_(std::move(options)) {
  live_.open();
}

SerialSource::~SerialSource() {
  const std::lock_guard lock(mutex_);
  live_.close();
}

std::string SerialSource::describe() const {
  const std::lock_guard lock(mutex_);
  const auto& i = live_.device_info();
  return fmt::format("{} at {} baud, {}{}", options_.port, options_.baud,
                     live_.mode() == LinkMode::Text     ? "text"
                     : live_.mode() == LinkMode::Binary ? "binary"
                                                        : "detecting",
                     i ? fmt::format(", {} firmware {}.{}.{}", std::string(i->board.data(), i->board_len),
                                     i->firmware[0], i->firmware[1], i->firmware[2])
                       : "");
}

Metadata SerialSource::metadata() const {
  const std::lock_guard lock(mutex_);
  return live_.metadata();
}

std::optional<double> SerialSource::nominal_rate_hz() const {
  const std::lock_guard lock(mutex_);
  const auto& i = live_.device_info();
  if (!i || i->rate_mhz == 0) return std::nullopt;
  return double(i->rate_mhz) * 1e-3;
}

bool SerialSource::has_mag() const {
  const std::lock_guard lock(mutex_);
  const auto& i = live_.device_info();
  return i && i->magnetometer != wire::kMagNone;
}

ReadStatus SerialSource::read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) {
  // Short slices, so that interrupt() takes effect within one of them.
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  interrupted_.store(false);
  while (true) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    const auto slice = std::clamp(left, std::chrono::milliseconds(0), std::chrono::milliseconds(20));
    {
      const std::lock_guard lock(mutex_);
      batch_.clear();
      live_.poll(slice, batch_);
    }
    for (const ImuSampled& s : batch_) out.emplace_back().imu = s;
    if (!batch_.empty() || interrupted_.load() || left.count() <= 0) break;
  }
  return ReadStatus::Ok;  // a device that went away is waited for: the pipeline sees a gap, not an end
}

SourceCounters SerialSource::counters() const {
  const std::lock_guard lock(mutex_);
  const auto& d = live_.stats().decoder;
  SourceCounters c{d.bytes, d.frames, d.crc_errors, d.bytes_dropped};
  c.link_lost = live_.link_lost();
  return c;
}

// Without mutex_: read() holds it while it waits for bytes, and the console must not wait behind it.
ConsoleView SerialSource::console_after(std::uint64_t after) { return live_.console_after(after); }

ConsoleEntry SerialSource::send_line(std::string_view line) { return live_.send_line(line); }

std::vector<std::pair<std::string, std::string>> SerialSource::counter_entries() const {
  const std::lock_guard lock(mutex_);
  return live_.counter_entries();
}

LiveStats SerialSource::stats() const {
  const std::lock_guard lock(mutex_);
  return live_.stats();
}

LinkMode SerialSource::mode() const {
  const std::lock_guard lock(mutex_);
  return live_.mode();
}

bool SerialSource::connected() const {
  const std::lock_guard lock(mutex_);
  return live_.connected();
}

void SerialSource::close() {
  const std::lock_guard lock(mutex_);
  live_.close();
}

}  // namespace imulab::host
