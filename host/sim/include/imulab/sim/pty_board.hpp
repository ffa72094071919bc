// The simulated board on a pseudo-terminal: behaves like the imulab firmware (speaks the wire
// protocol, obeys its commands, streams in real time) with samples from the MPU6050 simulator, and
// a magnetometer frame before every sample that carries a finite mag_sensor_uT. It can
// emulate a UART's byte rate, corrupt a fraction of the bytes it sends, and disappear for a while
// (the pty closed, then a new one behind the same link path), so every failure of a real link can be
// produced on demand.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "imulab/sim/simulator.hpp"

namespace imulab::host::sim {

struct PtyBoardOptions {
  Scenario scenario;
  SensorModel model;
  SimConfig config;
  std::string link;      // if set, a symlink kept pointing at the current pty (stable across drops)
  double baud = 0.0;     // emulated UART rate (8N1), 0: unlimited like USB CDC
  double corrupt = 0.0;  // fraction of the bytes sent that are damaged (replaced by another byte)
  std::uint64_t corrupt_seed = 1;
  std::vector<std::pair<double, double>> drops;  // (at s of streaming, for s): the pty goes away
  bool autostart = false;                        // stream without waiting for a start command
  bool loop = false;                             // start the scenario over when it ends, instead of stopping
  std::uint8_t who_am_i = 0x68;                  // what its device info says the chip answered (MPU6050)
  // Instead of the simulator: this log played back (a log the live path recorded), frame by frame with
  // its own sequence numbers, device times and raw words (its SI values at config's ranges), paced at
  // config.rate_hz. Samples missing from it stay missing: the receiver sees the same gaps.
  std::shared_ptr<const Recording> replay;
};

// What the board did; counts of damage follow the decoder's rule that a frame is lost when any of its
// bytes or the delimiter before it was damaged.
struct PtyBoardStats {
  std::uint64_t samples_taken = 0;    // sample periods while streaming (the sequence advanced)
  std::uint64_t samples_sent = 0;     // handed to the link
  std::uint64_t tx_dropped = 0;       // not sent: the emulated UART buffer was full
  std::uint64_t lost_while_away = 0;  // taken while the pty was gone
  std::uint64_t bytes_sent = 0;
  std::uint64_t bytes_corrupted = 0;
  std::uint64_t frames_damaged = 0;
  std::vector<std::uint32_t>
      samples_destroyed;  // sequence numbers (unwrapped) of sample frames the damage cost
  std::uint64_t commands = 0;
  std::uint64_t drops_done = 0;
  std::int64_t first_stream_start_ns = 0;  // steady_clock (CLOCK_MONOTONIC) when streaming first began
  std::string json() const;                // one line
};

class PtyBoard {
 public:
  explicit PtyBoard(PtyBoardOptions options);
  ~PtyBoard();
  PtyBoard(const PtyBoard&) = delete;
  PtyBoard& operator=(const PtyBoard&) = delete;

  const std::string& path() const { return path_; }  // the pty's slave device, /dev/pts/N
  // Runs until `stop` becomes true or the scenario ends (not with loop). `on_reopen(path)` after each drop.
  void run(const std::atomic<bool>& stop, const std::function<void(const std::string&)>& on_reopen = {});
  const PtyBoardStats& stats() const { return stats_; }

 private:
  void open_pty();
  void close_pty();
  // Puts a frame into the (emulated) UART buffer at time t_ns, or drops it when the buffer is full.
  void queue_frame(const std::uint8_t* bytes, std::size_t n, bool is_sample, std::uint32_t seq,
                   std::int64_t t_ns);
  // Shifts out of the emulated UART what it sends by t_ns (all of it without UART emulation).
  void uart_advance(std::int64_t t_ns);
  void send_info();
  void send_status();
  void send_ack(std::uint16_t seq, std::uint8_t opcode, std::uint8_t result);
  void restart_simulator();
  std::optional<SimSample> replay_sample();  // the next sample of opt_.replay, nullopt at its end
  std::uint32_t now_us() const;

  PtyBoardOptions opt_;
  std::optional<Simulator> sim_;
  int master_ = -1, slave_ = -1;
  std::string path_;
  PtyBoardStats stats_;
  std::vector<std::uint8_t> tx_;    // bytes waiting in the UART buffer
  std::vector<std::uint8_t> wire_;  // bytes the UART has sent, for the pty
  std::int64_t line_ns_ = 0;        // when the UART finishes the bytes it has sent
  std::vector<std::uint8_t> rx_;
  std::uint64_t rng_ = 0;
  bool prev_delimiter_damaged_ = false;
  bool streaming_ = false;
  std::uint16_t info_seq_ = 0, status_seq_ = 0, ack_seq_ = 0, mag_seq_ = 0;
  bool mag_seen_ = false;  // a sample carried a magnetometer reading: device info names one
  std::uint64_t sample_seq_ = 0;
  std::size_t replay_next_ = 0;  // next sample of opt_.replay
  struct Clock;
  std::int64_t boot_ns_ = 0;
};

}  // namespace imulab::host::sim
