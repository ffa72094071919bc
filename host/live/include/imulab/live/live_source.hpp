// A live device on a serial port (or a pseudo-terminal): opens it, tells a binary board to stream,
// decodes frames (or text lines, detected from the bytes), turns raw words into SI samples with the
// device's sequence and clock unwrapped, and reconnects when the device goes away, recording the gap.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "imulab/core/protocol.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/io/text_stream.hpp"
#include "imulab/live/link_console.hpp"
#include "imulab/live/serial.hpp"

namespace imulab::host {

enum class LinkMode { Auto, Binary, Text };

struct LiveOptions {
  std::string port;  // path: /dev/ttyACM0, /dev/rfcomm0, a pty
  unsigned baud = 115200;
  LinkMode mode = LinkMode::Auto;
  std::vector<TextFormat> text = auto_text_formats();  // text mode: the line dialects to take
  std::chrono::milliseconds reconnect_interval{100};   // between attempts to reopen a lost device
  bool command_board = true;  // binary: ask for device info and send start on every (re)connect
};

// A stretch the device was away (pty closed, unplugged, Bluetooth out of range).
struct LinkGap {
  double at_time_s = 0.0;          // s, stream time of the first sample after it
  double duration_s = 0.0;         // s, host wall time from losing the link to the first sample after it
  std::uint64_t samples_lost = 0;  // by the sequence (and the device clock)
};

struct LiveStats {
  protocol::DecoderCounters decoder;  // summed over every connection
  std::uint64_t samples = 0;          // delivered
  std::uint64_t samples_lost = 0;     // missing by the unwrapped sequence, gaps from reconnects included
  std::uint64_t sample_gaps = 0;
  std::uint64_t samples_before_info = 0;  // raw samples held until device info told the ranges
  std::uint64_t device_restarts = 0;      // the sequence went backwards: the board restarted
  std::uint64_t reconnects = 0;
  std::uint64_t text_lines = 0;
  std::uint64_t text_lines_skipped = 0;
  std::uint64_t mag_samples = 0;    // samples delivered with a magnetometer reading
  std::uint64_t mag_unmatched = 0;  // magnetometer readings whose raw sample never came (lost on the link)
  std::vector<LinkGap> gaps;
  std::optional<protocol::Status> device_status;  // the board's last status frame
};

class LiveSource {
 public:
  explicit LiveSource(LiveOptions options);
  // Opens the port; throws std::runtime_error when it cannot be opened.
  void open();
  // Reads for up to `timeout`, appends the samples that arrived to `out` and returns how many. A lost
  // device does not throw: the source retries every reconnect_interval and records the gap.
  std::size_t poll(std::chrono::milliseconds timeout, std::vector<ImuSampled>& out);
  // Sends a command to a binary board (ignored in text mode and while disconnected).
  void send(const protocol::Command& command);
  // Tells the board to stop streaming (best effort) and closes the port.
  void close();

  bool connected() const { return port_.is_open(); }
  LinkMode mode() const { return mode_; }
  const std::optional<protocol::DeviceInfo>& device_info() const { return info_; }
  const LiveStats& stats() const { return stats_; }
  bool link_lost() const { return lost_; }  // the device went away; poll() is reopening it
  // The link and the device as metadata for a raw log: source, link_port, link_baud, link_mode,
  // device_* and the sensor settings.
  Metadata metadata() const;
  // The counters as `link_*` / `device_*` metadata entries (for a log's live metadata).
  std::vector<std::pair<std::string, std::string>> counter_entries() const;
  // The raw console (LinkConsole's contract): entries after `after`; a look keeps it on for a while.
  // Safe from any thread while another polls: it never waits for the port.
  ConsoleView console_after(std::uint64_t after);
  // Takes a console line (LinkConsole's contract) for the polling thread to write within its next
  // read slice; safe from any thread. Throws std::invalid_argument for a line that is not one,
  // std::runtime_error while the device is away, the link's mode is still being detected, or
  // kMaxOutbox lines wait.
  ConsoleEntry send_line(std::string_view line);

 private:
  void connect_commands();
  void on_bytes(std::span<const std::uint8_t> bytes, std::vector<ImuSampled>& out);
  void on_message(const protocol::Message& m, std::vector<ImuSampled>& out);
  // A raw sample with the magnetometer reading that came with it (NaN: none).
  void emit_raw(const protocol::Header& h, const mpu6050::RawWords& w, const Vec3d& mag_uT,
                std::vector<ImuSampled>& out);
  Vec3d take_mag(std::uint16_t sample_sequence);  // the pending reading when it belongs to that sample
  void on_text_line(std::string_view line, std::vector<ImuSampled>& out);
  void lose_link();
  double host_time_s() const;
  void note(ConsoleEntry::Kind kind, std::string_view text);  // a console entry, now
  void flush_outbox();                                        // on the polling thread
  bool write_command(const protocol::Command& command);       // false: text mode or no port

  struct Outgoing {
    std::optional<protocol::Command> command;  // to a binary board
    std::string text;                          // else: a text line, its newline included
  };
  static constexpr std::size_t kMaxOutbox = 16;  // console lines waiting to be written

  LiveOptions opt_;
  SerialPort port_;
  std::atomic<LinkMode> mode_;  // read by the console from other threads
  protocol::Decoder decoder_;
  protocol::DecoderCounters decoder_before_{};  // sums of earlier connections
  std::optional<TextLineParser> text_;
  std::string text_line_;
  std::string detect_buffer_;
  std::optional<protocol::DeviceInfo> info_;
  std::uint8_t info_version_ = 0;  // protocol version of the device-info frame
  struct PendingRaw {
    protocol::Header header;
    mpu6050::RawWords words;
    Vec3d mag_uT;
  };
  std::vector<PendingRaw> pending_;            // raw samples before device info
  std::optional<protocol::Magnetometer> mag_;  // the last magnetometer reading, until its sample
  LiveStats stats_;
  std::uint16_t command_seq_ = 0;
  std::mutex console_mutex_;  // console_ and outbox_: the console's calls come from other threads
  ConsoleRing console_;
  std::deque<Outgoing> outbox_;
  bool tapping_ = false;  // the console is on for this poll
  std::atomic<bool> link_up_{false};
  // Unwrapping.
  bool have_last_ = false;
  std::uint16_t last_seq16_ = 0;
  std::uint32_t last_time32_ = 0;
  std::uint64_t seq_ = 0, time_us_ = 0, first_time_us_ = 0;
  // Reconnect state.
  bool lost_ = false;
  bool gap_open_ = false;
  std::chrono::steady_clock::time_point lost_at_, next_attempt_, start_, next_info_request_;
};

}  // namespace imulab::host
