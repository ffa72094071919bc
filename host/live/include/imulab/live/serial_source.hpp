// A live device on a serial port as a pipeline Source (imulab/pipeline/source.hpp): LiveSource (binary frames
// or a sketch's text lines, reconnecting when the device goes away) behind the pipeline's interface, so the
// dashboard and the recorder take a real board or the simulated board's pty the same way.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "imulab/live/live_source.hpp"
#include "imulab/pipeline/source.hpp"

namespace imulab::host {

class SerialSource final : public Source, public LinkConsole {
 public:
  // Opens the port now; throws std::runtime_error naming it when it cannot.
  explicit SerialSource(LiveOptions options);
  ~SerialSource() override;
  std::string kind() const override { return "serial"; }
  std::string describe() const override;
  Metadata metadata() const override;
  std::optional<double> nominal_rate_hz() const override;
  bool has_mag() const override;  // the board's device info names a magnetometer
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  void interrupt() override { interrupted_.store(true); }
  SourceCounters counters() const override;
  LinkConsole* console() override { return this; }
  ConsoleView console_after(std::uint64_t after) override;
  ConsoleEntry send_line(std::string_view line) override;
  // The link's full counters (gaps, reconnects, losses), as `link_*` metadata entries.
  std::vector<std::pair<std::string, std::string>> counter_entries() const;
  LiveStats stats() const;
  LinkMode mode() const;
  bool connected() const;
  // Tells the board to stop streaming (best effort) and closes the port.
  void close();

 private:
  LiveOptions options_;
  mutable std::mutex mutex_;  // the const accessors may run on other threads than read()
  LiveSource live_;
  std::vector<ImuSampled> batch_;
  std::atomic<bool> interrupted_{false};
};

}  // namespace imulab::host
