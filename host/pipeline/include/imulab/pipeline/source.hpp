// Where samples come from: the Source interface and the sources that need no device (the simulated
// board, a recording in memory, a log file streamed in chunks). A live device's source is in
// imulab::live. Paced sources release samples at the wall-clock pace of their time stamps; unpaced
// ones as fast as they are read (the batch verbs).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/io/stream_clock.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::host {

// One sample as a source delivers it: SI units, time_s from the start of the stream, plus the
// reference orientation where the source knows it (simulator, a log with truth; NaN otherwise).
inline constexpr std::size_t kMaxSourceExtra = 24;  // extra columns a sample carries at most
struct SourceSample {
  ImuSampled imu;
  Quatd truth_q_earth_sensor{std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 0.0};
  Vec3<double> truth_pos_m = Vec3<double>::Constant(std::numeric_limits<double>::quiet_NaN());  // m
  bool movement = true;  // in an evaluated movement phase (a benchmark's flag; true when it has none)
  // The source's extra columns (Source::extra_columns()), in order; the first n_extra are set.
  std::array<double, kMaxSourceExtra> extra{};
  std::uint8_t n_extra = 0;
  // The first sample of the stream starting again from the same source (a replay looped or sought):
  // the stages start their clock and sequence afresh (no gap counted) and reset the estimators.
  bool restart = false;
  bool has_truth() const { return !std::isnan(truth_q_earth_sensor.w); }
  bool has_truth_pos() const { return !std::isnan(truth_pos_m.x()); }
};

// Wire-level counters a source keeps (a serial source: bytes, CRC errors, resynchronisations). The
// pipeline adds what it sees itself (sequence gaps, rate) in PipelineStatus.
struct SourceCounters {
  std::uint64_t bytes = 0;          // bytes received
  std::uint64_t frames = 0;         // frames decoded (= samples delivered for a framed source)
  std::uint64_t crc_errors = 0;     // frames dropped for a bad CRC
  std::uint64_t dropped_bytes = 0;  // bytes skipped while resynchronising
  // Samples a paced source dropped, due but more than kMaxBacklogSamples behind: the pipeline could
  // not keep up (they show as sequence gaps too, lost samples).
  std::uint64_t dropped_backlog = 0;
  // The device went away and the source is reopening it (a board unplugged, a Bluetooth link lost).
  bool link_lost = false;
};

// The queue between a paced source and the processing: a paced read() hands over at most this many
// samples, and a paced source is never further behind its clock than this: when the processing falls
// behind (a fast-forwarded board, heavy estimators), the oldest due samples are dropped and counted,
// so that memory stays bounded and what the page shows stays current. A replay drops nothing: it
// waits, re-anchored, and plays on at its speed.
inline constexpr std::size_t kMaxBacklogSamples = 4096;

enum class ReadStatus {
  Ok,   // zero or more samples appended; call again
  End,  // the stream has ended for good (log replayed to its end, port closed)
};

// The controls of a source that plays something back (a recording): pause, speed, where it is. A
// source that has them returns itself from Source::playback(); callers never need its concrete type.
class PlaybackControl {
 public:
  virtual void set_speed(double speed) = 0;  // × real time, > 0 and ≤ 1000; throws std::invalid_argument
  virtual void set_paused(bool paused) = 0;
  // Goes to recorded time `position_s` (s from the first sample; the first sample at or after it),
  // where the stream starts again (SourceSample::restart). Throws std::invalid_argument naming the
  // value when it is not finite or outside [0, duration_s()].
  virtual void set_position_s(double position_s) = 0;
  virtual double speed() const = 0;  // × real time
  virtual bool paused() const = 0;
  virtual double position_s() const = 0;  // s, recorded time of the next sample, relative to the first
  virtual double duration_s() const = 0;  // s, recorded time from the first sample to the last

 protected:
  ~PlaybackControl() = default;
};

// One line of a link's raw console: a line a sketch printed, a binary frame summarised, bytes the
// decoder dropped, or what was sent to the device.
struct ConsoleEntry {
  enum class Kind : std::uint8_t { Line, Skipped, Frame, Damaged, Sent };
  std::uint64_t index = 0;  // running number, from 1, over the source's life
  double time_s = 0.0;      // s, host time since the source was opened
  Kind kind = Kind::Line;
  std::string text;  // printable ASCII; other bytes as \xNN; at most kMaxConsoleText bytes
};
inline constexpr std::size_t kMaxConsoleText = 160;     // bytes of one entry's text
inline constexpr std::size_t kMaxConsoleEntries = 400;  // entries a console keeps

struct ConsoleView {
  std::vector<ConsoleEntry> entries;  // after the index asked for, oldest first
  std::uint64_t next = 0;             // the index to ask after next time
  std::uint64_t missed = 0;  // entries after the one asked for that were overwritten before this look
  std::string mode;          // "binary", "text" or "detecting"
};

// The raw side of a device link, for a console: what its bytes became, and lines sent to it. A source
// that has one returns it from Source::console().
class LinkConsole {
 public:
  // The entries after `after`. Looking keeps the console on for a few seconds: a link nobody watches
  // keeps no entries (no formatting per sample).
  virtual ConsoleView console_after(std::uint64_t after) = 0;
  // Sends one line to the device: in text mode as typed, with a newline; to a binary board as a
  // protocol command (start, stop, info, rate HZ, ranges G DPS, dlpf N). Returns the entry it made;
  // throws std::invalid_argument saying what is accepted when the line is not one.
  virtual ConsoleEntry send_line(std::string_view line) = 0;

 protected:
  ~LinkConsole() = default;
};

// Where samples come from. read() runs on the pipeline thread only; interrupt() and the const
// accessors may be called from any thread.
class Source {
 public:
  virtual ~Source() = default;
  virtual std::string kind() const = 0;      // "sim", "replay", "serial"
  virtual std::string describe() const = 0;  // one line for the page and the log, e.g. the port and baud
  // Run description for a recording's `#` lines (sensor, rate, ranges, source...).
  virtual Metadata metadata() const = 0;
  virtual std::optional<double> nominal_rate_hz() const = 0;
  // Waits at most `timeout` for samples and appends those that have arrived to `out`, at most
  // kMaxBacklogSamples (or a few thousand for an unpaced source). Throws (std::runtime_error with a
  // message) when the source fails; the pipeline reports the message.
  virtual ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) = 0;
  // Makes a blocked read() return soon (the pipeline is stopping or switching sources).
  virtual void interrupt() {}
  virtual SourceCounters counters() const { return {}; }
  // Names (unit included) of the extra values each sample carries; empty for most sources.
  virtual std::vector<std::string> extra_columns() const { return {}; }
  // What the source knows about its samples, for a log written from them.
  virtual bool has_sequence() const { return true; }
  virtual bool has_device_time() const { return true; }
  virtual bool has_temperature() const { return true; }
  // Its samples can carry magnetometer readings (ImuSample::mag_sensor_uT; NaN on samples without one).
  virtual bool has_mag() const { return false; }
  // Its playback controls, nullptr for a live source (a board, the simulator). Valid while the source is.
  virtual PlaybackControl* playback() { return nullptr; }
  // Its raw console, nullptr for a source without a device link. Valid while the source is.
  virtual LinkConsole* console() { return nullptr; }
};

// The simulated MPU6050 in real time: the simulator's samples released at the wall-clock pace of
// their time stamps (so a 1 kHz board gives 1000 samples per second).
class SimulatedSource final : public Source {
 public:
  struct Options {
    std::string scenario = "random-motion";  // a ready scenario (sim::builtin_scenario)
    double duration_s = 24.0 * 3600.0;       // s, how long the board runs (≤ 0: the scenario's own)
    std::string model = "mpu6050";           // sim::named_model
    sim::SimConfig config{};                 // rate, seed, ranges
    double speed = 1.0;  // × real time (a fast-forwarded board: guided calibration demos, tests)
    bool paced = true;   // false: every sample at once (batch: `imulab simulate`)
  };
  explicit SimulatedSource(const Options& options);
  // A scenario and a model of the caller's (a scenario file, a model JSON); options' scenario, duration
  // and model are then only named in describe().
  SimulatedSource(const sim::Scenario& scenario, const sim::SensorModel& model, const Options& options);
  std::string kind() const override { return "sim"; }
  std::string describe() const override;
  Metadata metadata() const override { return meta_; }
  std::optional<double> nominal_rate_hz() const override { return options_.config.rate_hz; }
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  void interrupt() override;
  SourceCounters counters() const override { return {.dropped_backlog = dropped_.load()}; }
  std::vector<std::string> extra_columns() const override;  // the simulator's truth and raw words
  bool has_mag() const override;                            // the model has a magnetometer
  std::size_t ticks_done() const { return sim_->ticks_done(); }
  std::size_t total_ticks() const { return sim_->total_ticks(); }

 private:
  Options options_;
  std::unique_ptr<sim::RedundantSimulator> sim_;
  Metadata meta_;
  std::optional<std::chrono::steady_clock::time_point> t0_;
  std::optional<sim::SimSample> pending_;
  std::atomic<bool> interrupted_{false};
  std::atomic<std::uint64_t> dropped_{0};  // SourceCounters::dropped_backlog
};

// Sample i of a recording as a source delivers it (truth, position, movement, extra columns).
SourceSample source_sample(const Recording& rec, std::size_t i);

// A recording in memory, unpaced: its samples in chunks as fast as they are read. Shares the
// recording (read-only), so that several runs (an evaluation's parameter grid) use one copy.
class RecordingSource final : public Source {
 public:
  explicit RecordingSource(std::shared_ptr<const Recording> recording);
  explicit RecordingSource(Recording recording)
      : RecordingSource(std::make_shared<const Recording>(std::move(recording))) {}
  std::string kind() const override { return "file"; }
  std::string describe() const override { return rec_->source; }
  Metadata metadata() const override { return rec_->meta; }
  std::optional<double> nominal_rate_hz() const override { return rate_; }
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  std::vector<std::string> extra_columns() const override;
  bool has_sequence() const override { return rec_->has_sequence; }
  bool has_device_time() const override { return rec_->has_device_time; }
  bool has_temperature() const override { return rec_->has_temperature; }
  bool has_mag() const override { return rec_->has_mag; }
  const Recording& recording() const { return *rec_; }

 private:
  std::shared_ptr<const Recording> rec_;
  std::optional<double> rate_;
  std::size_t next_ = 0;
};

class LogChunkReader;  // imulab/hdf5/log_io.hpp

// A log file read as a stream (LogChunkReader): a CSV in chunks of rows (memory flat in the file's
// size; the one CSV parser on each chunk), an HDF5 dataset whole. Unpaced.
class LogFileSource final : public Source {
 public:
  LogFileSource(const std::string& path, const CsvReadOptions& csv_options = {});
  ~LogFileSource() override;
  std::string kind() const override { return "file"; }
  std::string describe() const override { return path_; }
  Metadata metadata() const override { return meta_; }
  std::optional<double> nominal_rate_hz() const override { return rate_; }
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  std::vector<std::string> extra_columns() const override { return extra_names_; }
  bool has_sequence() const override { return has_sequence_; }
  bool has_device_time() const override { return has_device_time_; }
  bool has_temperature() const override { return has_temperature_; }
  bool has_mag() const override { return has_mag_; }
  bool has_truth() const { return has_truth_; }
  bool has_truth_pos() const { return has_truth_pos_; }

 private:
  bool next_chunk();
  std::string path_;
  Metadata meta_;
  std::optional<double> rate_;
  std::vector<std::string> extra_names_;
  bool has_sequence_ = false, has_device_time_ = false, has_temperature_ = false, has_mag_ = false,
       has_truth_ = false, has_truth_pos_ = false;
  std::unique_ptr<LogChunkReader> reader_;
  Recording chunk_;
  std::size_t next_ = 0;
  std::optional<double> prev_time_s_;
};

// A recording played back at `speed` times real time (pause, resume, speed changes while playing,
// seek, loop at the end if asked). Samples keep their recorded time stamps: after a loop or a seek
// time goes back (or jumps) and the stream starts again (SourceSample::restart), never a gap. When the
// processing falls more than kMaxBacklogSamples behind, the replay plays on from where it is (every sample is
// kept; it runs slower than asked).
class ReplaySource final : public Source, public PlaybackControl {
 public:
  ReplaySource(Recording recording, double speed = 1.0, bool loop = false);
  static std::unique_ptr<ReplaySource> open(const std::string& path, double speed = 1.0, bool loop = false);
  std::string kind() const override { return "replay"; }
  std::string describe() const override;
  Metadata metadata() const override;
  std::optional<double> nominal_rate_hz() const override;
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  void interrupt() override;
  PlaybackControl* playback() override { return this; }

  void set_speed(double speed) override;
  void set_paused(bool paused) override;
  void set_position_s(double position_s) override;
  double speed() const override;
  bool paused() const override;
  double position_s() const override;
  double duration_s() const override;

 private:
  Recording rec_;
  std::optional<double> rate_;
  bool loop_;
  mutable std::mutex mutex_;
  double speed_;
  bool paused_ = false;
  std::size_t next_ = 0;
  bool restart_ = false;  // the next sample handed over starts the stream again (a loop, a seek)
  // Wall time at which recorded time `anchor_rec_t_` is due (re-anchored on pause and speed changes).
  std::optional<std::chrono::steady_clock::time_point> anchor_wall_;
  double anchor_rec_t_ = 0.0;
  std::atomic<bool> interrupted_{false};
};

}  // namespace imulab::host
