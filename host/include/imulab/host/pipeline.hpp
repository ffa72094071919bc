// The live pipeline (design.md): source → calibrate → estimate → sinks, on one thread of its own.
// A Source delivers samples in SI units (simulated board, log replay, serial port); the pipeline
// applies the calibration, runs one or several estimators from the registry (parameters changed while
// it runs, through their setters, so nothing restarts or jumps), and hands every processed sample to
// the sinks: the CSV recorder, the stream to dashboard clients (StreamHub: bounded per-client queues,
// so a slow or stalled client loses frames and never blocks the pipeline), calibration captures.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"
#include "imulab/host/csv_log.hpp"
#include "imulab/host/estimator_registry.hpp"
#include "imulab/host/recording.hpp"
#include "imulab/host/sim/simulator.hpp"

namespace imulab::host {

// One sample as a source delivers it: SI units, time_s from the start of the stream, plus the
// reference orientation where the source knows it (simulator, a log with truth; NaN otherwise).
struct SourceSample {
  ImuSampled imu;
  Quatd truth_q_earth_sensor{std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 0.0};
  bool has_truth() const { return !std::isnan(truth_q_earth_sensor.w); }
};

// Wire-level counters a source keeps (a serial source: bytes, CRC errors, resynchronisations). The
// pipeline adds what it sees itself (sequence gaps, rate) in PipelineStatus.
struct SourceCounters {
  std::uint64_t bytes = 0;          // bytes received
  std::uint64_t frames = 0;         // frames decoded (= samples delivered for a framed source)
  std::uint64_t crc_errors = 0;     // frames dropped for a bad CRC
  std::uint64_t dropped_bytes = 0;  // bytes skipped while resynchronising
};

enum class ReadStatus {
  Ok,   // zero or more samples appended; call again
  End,  // the stream has ended for good (log replayed to its end, port closed)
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
  // Waits at most `timeout` for samples and appends those that have arrived to `out`. Throws
  // (std::runtime_error with a message) when the source fails; the pipeline reports the message.
  virtual ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) = 0;
  // Makes a blocked read() return soon (the pipeline is stopping or switching sources).
  virtual void interrupt() {}
  virtual SourceCounters counters() const { return {}; }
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
  };
  explicit SimulatedSource(const Options& options);
  std::string kind() const override { return "sim"; }
  std::string describe() const override;
  Metadata metadata() const override { return meta_; }
  std::optional<double> nominal_rate_hz() const override { return options_.config.rate_hz; }
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  void interrupt() override;

 private:
  Options options_;
  std::unique_ptr<sim::Simulator> sim_;
  Metadata meta_;
  std::optional<std::chrono::steady_clock::time_point> t0_;
  std::optional<sim::SimSample> pending_;
  std::atomic<bool> interrupted_{false};
};

// A recording played back at `speed` times real time (pause, resume, speed changes while playing,
// loop at the end if asked). Samples keep their recorded time stamps.
class ReplaySource final : public Source {
 public:
  ReplaySource(Recording recording, double speed = 1.0, bool loop = false);
  static std::unique_ptr<ReplaySource> open(const std::string& path, double speed = 1.0, bool loop = false);
  std::string kind() const override { return "replay"; }
  std::string describe() const override;
  Metadata metadata() const override;
  std::optional<double> nominal_rate_hz() const override;
  ReadStatus read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) override;
  void interrupt() override;

  void set_speed(double speed);  // > 0 and ≤ 1000; throws std::invalid_argument otherwise
  void set_paused(bool paused);
  double speed() const;
  bool paused() const;
  double position_s() const;  // recorded time of the next sample, relative to the first
  double duration_s() const;

 private:
  Recording rec_;
  bool loop_;
  mutable std::mutex mutex_;
  double speed_;
  bool paused_ = false;
  std::size_t next_ = 0;
  double time_offset_ = 0.0;  // added to time_s after each loop, so time keeps increasing
  // Wall time at which recorded time `anchor_rec_t_` is due (re-anchored on pause and speed changes).
  std::optional<std::chrono::steady_clock::time_point> anchor_wall_;
  double anchor_rec_t_ = 0.0;
  std::atomic<bool> interrupted_{false};
};

// Applied to every sample between source and estimators (issue 5 provides the fitted models; this is
// the seam). apply() runs on the pipeline thread; implementations must be immutable once shared.
class SampleCorrection {
 public:
  virtual ~SampleCorrection() = default;
  virtual void apply(ImuSampled& sample) const = 0;
  virtual std::string describe() const = 0;
};

// A processed sample: raw from the source, corrected, and one orientation per running estimator.
inline constexpr std::size_t kMaxEstimators = 8;  // running at once
struct ProcessedSample {
  SourceSample raw;
  ImuSampled corrected;
  std::array<Quatd, kMaxEstimators> q_earth_sensor{};  // after this sample, in the order of estimators()
  std::size_t estimators = 0;
};

// Receives processed samples on the pipeline thread, in order. Must return quickly.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  virtual void on_samples(std::span<const ProcessedSample> samples) = 0;
};

// One stream client's queue of ready messages (serialised once for all clients). Bounded: when full
// the oldest message is dropped and counted, so a stalled client costs the pipeline nothing.
class StreamClient {
 public:
  StreamClient(std::size_t capacity, double max_rate_hz) : capacity_(capacity), max_rate_hz_(max_rate_hz) {}
  // Waits at most `timeout` for the next message; nullptr on timeout or once closed.
  std::shared_ptr<const std::string> pop(std::chrono::milliseconds timeout);
  void close();
  bool closed() const;
  std::uint64_t dropped() const { return dropped_.load(); }
  std::uint64_t delivered() const { return delivered_.load(); }

 private:
  friend class StreamHub;
  void push(const std::shared_ptr<const std::string>& message, std::chrono::steady_clock::time_point now);
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<const std::string>> queue_;
  std::size_t capacity_;
  double max_rate_hz_;  // decimation: at most this many messages per second to this client
  std::optional<std::chrono::steady_clock::time_point> last_push_;
  bool closed_ = false;
  std::atomic<std::uint64_t> dropped_{0}, delivered_{0};
};

class StreamHub {
 public:
  static constexpr std::size_t kMaxClients = 256;
  // Throws std::runtime_error when kMaxClients are connected.
  std::shared_ptr<StreamClient> subscribe(std::size_t capacity = 120, double max_rate_hz = 60.0);
  void unsubscribe(const std::shared_ptr<StreamClient>& client);
  void publish(const std::shared_ptr<const std::string>& message);  // never blocks on a client
  std::size_t clients() const;
  std::uint64_t dropped_total() const;  // messages dropped over all clients, past ones included
  void close_all();

 private:
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<StreamClient>> clients_;
  std::uint64_t dropped_gone_ = 0;  // dropped by clients that have left
};

struct EstimatorSpec {
  std::string name;
  std::vector<ParamValue> params;
};

struct EstimatorSlot {
  int id = 0;  // stable while the slot lives; the API addresses estimators by it
  std::string name;
  std::vector<ParamValue> params;
};

struct PipelineStatus {
  std::string source_kind;  // "" when disconnected
  std::string source_description;
  bool running = false;    // a source is attached and delivering
  std::string last_error;  // why the last source stopped, if it failed
  std::uint64_t samples = 0;
  double rate_hz = 0.0;  // measured over the last second
  std::uint64_t sequence_gaps = 0;
  std::uint64_t lost_samples = 0;  // by sequence numbers
  std::uint64_t time_gaps = 0;     // dt above 3× the nominal step, or backwards
  SourceCounters wire;
  bool recording = false;
  std::string recording_path;
  std::uint64_t recorded_rows = 0;
  std::size_t stream_clients = 0;
  std::uint64_t stream_dropped = 0;
  std::uint64_t frames_published = 0;
  std::string calibration;       // describe() of the applied correction, "" for none
  double processing_load = 0.0;  // fraction of wall time the pipeline thread spent working
  // The source's own sensor delay (sensor_delay.hpp), made the `latency` of every estimator that has
  // one and was not given it: e.g. "4.8 ms, DLPF_CFG 3 (gyro 42 Hz, 4.8 ms)"; "" when none is known.
  std::string sensor_delay;
};

struct PipelineOptions {
  double stream_rate_hz = 30.0;           // stream frames per second (≤ 60)
  std::vector<EstimatorSpec> estimators;  // empty: the registry's default estimator
};

class Pipeline {
 public:
  explicit Pipeline(PipelineOptions options = {});
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  void start();  // starts the pipeline thread
  void stop();   // stops it (closes a recording, detaches the source)

  // Source switching (any thread). The new source starts with fresh estimator states.
  void set_source(std::unique_ptr<Source> source);
  void disconnect();
  // Runs `fn` on the attached source under the source lock (e.g. replay play/pause/speed); returns
  // false when no source is attached.
  bool with_source(const std::function<void(Source&)>& fn);

  // Estimators (any thread; applied between two samples).
  std::vector<EstimatorSlot> estimators() const;
  int add_estimator(const EstimatorSpec& spec);  // throws std::invalid_argument from the registry
  void remove_estimator(int id);                 // throws std::invalid_argument for an unknown id
  void replace_estimators(const std::vector<EstimatorSpec>& specs);
  void set_estimator_param(int id, std::string_view key, double value);  // through the setter: no jump

  void set_correction(std::shared_ptr<const SampleCorrection> correction);  // nullptr: none

  // Recording to an imulab raw log (CsvLogWriter: flushed every 100 ms, so a crash loses at most that).
  void start_recording(const std::string& path);  // throws if one is running or the file cannot be made
  std::string stop_recording();                   // returns the path, "" if none was running

  void add_sink(std::shared_ptr<SampleSink> sink);
  void remove_sink(const std::shared_ptr<SampleSink>& sink);

  StreamHub& hub() { return hub_; }
  PipelineStatus status() const;

 private:
  struct Slot {
    int id;
    std::unique_ptr<AnyEstimator> est;
    bool auto_latency = false;  // has `latency`, not set by the user: it follows the sensor's delay
  };
  static Slot make_slot(const EstimatorSpec& spec);
  void apply_sensor_delay_locked(Slot& slot) const;
  void check_sensor_delay(const Source* src);  // pipeline thread, under source_mutex_
  void loop();
  void process(std::vector<SourceSample>& batch);
  void publish_frame();
  void reset_counters_locked();

  PipelineOptions options_;
  StreamHub hub_;
  std::thread thread_;
  std::atomic<bool> stop_{false};

  mutable std::mutex source_mutex_;  // guards source_ (swap) and source status
  std::unique_ptr<Source> source_;
  std::unique_ptr<Source> pending_source_;
  bool source_changed_ = false;
  std::string last_error_;

  mutable std::mutex est_mutex_;  // guards slots_, correction_, sinks_, recorder_
  std::vector<Slot> slots_;
  int next_id_ = 1;
  std::shared_ptr<const SampleCorrection> correction_;
  std::vector<std::shared_ptr<SampleSink>> sinks_;
  std::unique_ptr<CsvLogWriter> recorder_;
  std::string recording_path_;
  bool recorder_truth_ = false;
  std::optional<double> sensor_delay_s_;  // the attached source's, applied to auto_latency slots
  std::string sensor_delay_text_;
  std::chrono::steady_clock::time_point delay_checked_;  // pipeline thread: last look at the metadata

  // Pipeline-thread state, read by status() under stats_mutex_.
  mutable std::mutex stats_mutex_;
  PipelineStatus stats_;
  std::optional<double> prev_time_s_;
  std::optional<std::uint32_t> prev_seq_;
  std::deque<std::pair<std::chrono::steady_clock::time_point, std::uint64_t>> rate_window_;
  double nominal_dt_ = 0.0;

  // The frame being assembled for the stream (pipeline thread only).
  std::vector<ProcessedSample> frame_samples_;
  std::vector<std::pair<int, std::string>> frame_slots_;
  std::chrono::steady_clock::time_point last_frame_;
  std::chrono::steady_clock::time_point frame_first_arrival_;
  std::uint64_t frame_no_ = 0;
  double busy_s_ = 0.0;
  std::chrono::steady_clock::time_point load_t0_;
};

// The dt the estimators get for sample i: the step from the previous sample; for the first,
// 1 / nominal rate (as sample_steps() does for a whole recording, so live and batch agree).
double step_dt(const std::optional<double>& prev_time_s, double time_s,
               std::optional<double> nominal_rate_hz);

}  // namespace imulab::host
