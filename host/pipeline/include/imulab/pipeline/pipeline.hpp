// The live pipeline: the stages (stages.hpp: source → correction → estimators → sinks) on a thread
// of their own, paced by the source. A Source delivers samples in SI units (simulated board, log
// replay, serial port); the pipeline runs one or several estimators from the registry (parameters
// changed while it runs, through their setters, so nothing restarts or jumps) and hands every
// processed sample to the sinks: the recorder, calibration captures, and the stream to dashboard
// clients (StreamHub: bounded per-client queues, so a slow or stalled client loses frames and never
// blocks the pipeline). Sources and sinks can be switched while it runs.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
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
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/estimators/sensor_range.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/pipeline/sinks.hpp"
#include "imulab/pipeline/source.hpp"
#include "imulab/pipeline/stages.hpp"

namespace imulab::host {

// One stream client's queue of ready messages (serialised once for all clients). Bounded, in
// messages (its capacity) and in bytes: when full the oldest message is dropped and counted, so a
// stalled client costs the pipeline nothing.
class StreamClient {
 public:
  static constexpr std::size_t kMaxQueuedBytes = std::size_t{8} << 20U;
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
  std::size_t queued_bytes_ = 0;  // bytes, of the messages in queue_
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

// A stream frame carries at most this many samples, the newest (fewer than a frame's share of a
// 4 kHz board at 1 frame/s: it bites only on a fast-forwarded board).
inline constexpr std::size_t kMaxFrameSamples = 8192;

// The most memory the pipeline's samples take, bytes: a read's batch (kMaxBacklogSamples) and its
// processed samples, and the samples of the stream frame being assembled (twice: a vector's growth).
// The stream's queues are apart: a client holds at most its capacity of frames (StreamHub::subscribe).
inline constexpr std::size_t kMaxPipelineSampleBytes =
    kMaxBacklogSamples * (sizeof(SourceSample) + sizeof(ProcessedSample)) +
    2 * (kMaxFrameSamples + kMaxBacklogSamples) * sizeof(ProcessedSample);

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
  // s since the last sample arrived, or since the source was attached when none has: a silent port,
  // a board that stopped, a paused replay.
  double idle_s = 0.0;
  std::optional<double> nominal_rate_hz;  // Hz, the rate the source states (its setting, a log's)
  std::uint64_t samples = 0;
  double rate_hz = 0.0;  // measured over the last second
  std::uint64_t sequence_gaps = 0;
  std::uint64_t lost_samples = 0;       // by sequence numbers
  std::uint64_t time_gaps = 0;          // dt above 3× the nominal step, or backwards
  std::uint64_t sequence_restarts = 0;  // the device's counter started again
  SourceCounters wire;
  std::uint64_t dropped_backlog = 0;  // SourceCounters::dropped_backlog, counted with `samples`
  bool recording = false;
  std::string recording_path;  // also that of a recording that stopped on its own
  std::uint64_t recorded_rows = 0;
  // "recording" while one runs; why the last one stopped on its own ("stopped: disk full", "stopped:
  // " and the error), until the next start or stop; "" otherwise.
  std::string recording_status;
  std::size_t stream_clients = 0;
  std::uint64_t stream_dropped = 0;
  std::uint64_t frames_published = 0;
  std::string calibration;       // describe() of the applied correction, "" for none
  double processing_load = 0.0;  // fraction of wall time the pipeline thread spent working
  // The source's own sensor delay (sensor_delay.hpp), made the `latency` of every estimator that has
  // one and was not given it: e.g. "4.8 ms, DLPF_CFG 3 (gyro 42 Hz, 4.8 ms)"; "" when none is known.
  std::string sensor_delay;
  bool magnetometer_available = false;  // the source's samples can carry magnetometer readings
  bool magnetometer_used = false;       // 9-D: the estimators get them (Pipeline::set_magnetometer)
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
  // Another estimator in the place of `id` (a new id, a fresh state); the others run on untouched.
  int replace_estimator(int id, const EstimatorSpec& spec);
  void replace_estimators(const std::vector<EstimatorSpec>& specs);
  void set_estimator_param(int id, std::string_view key, double value);  // through the setter: no jump

  void set_correction(std::shared_ptr<const SampleCorrection> correction);  // nullptr: none
  // 9-D (on) or 6-D (off, the default): whether the estimators get the samples' magnetometer readings
  // (Stages::set_magnetometer), from the next sample on; no estimator restarts.
  void set_magnetometer(bool on) { magnetometer_.store(on); }
  bool magnetometer() const { return magnetometer_.load(); }

  // Recording to an imulab raw log (a RecorderSink of the raw samples with the reference: flushed every
  // 100 ms, so a crash loses at most that). A write that fails (a full disk) stops it: the file keeps
  // its whole rows and the status says why (PipelineStatus::recording_status); the rest runs on.
  void start_recording(const std::string& path);  // throws if one is running or the file cannot be made
  std::string stop_recording();                   // returns the path, "" if none was running

  // A sink that throws is removed (the recorder: the recording stops, as above).
  void add_sink(std::shared_ptr<SampleSink> sink);
  void remove_sink(const std::shared_ptr<SampleSink>& sink);

  StreamHub& hub() { return hub_; }
  PipelineStatus status() const;

 private:
  struct Slot {
    int id;
    std::unique_ptr<AnyEstimator> est;
    bool auto_latency = false;      // has `latency`, not set by the user: it follows the sensor's delay
    bool auto_acc_sat = false;      // acc_sat_mps2 off by default, not set by the user: the accel's range
    bool auto_declination = false;  // has `mag_declination`, not set by the user: the source's field's
  };
  static Slot make_slot(const EstimatorSpec& spec);
  void apply_sensor_delay_locked(Slot& slot) const;
  void apply_sensor_range_locked(Slot& slot) const;
  void check_sensor_delay(const Source* src);  // pipeline thread, under source_mutex_
  void loop();
  void process(std::span<const SourceSample> batch);
  // The status counters and the rate from the stages, under stats_mutex_.
  void update_stats(std::chrono::steady_clock::time_point now);
  void update_rate_locked(std::chrono::steady_clock::time_point now);  // under stats_mutex_
  void recording_failed_locked(const std::exception& e);               // under est_mutex_: the recorder threw
  void publish_frame();
  void reset_counters_locked();

  PipelineOptions options_;
  StreamHub hub_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> magnetometer_{false};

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
  std::shared_ptr<RecorderSink> recorder_;  // also in sinks_ while it records
  std::string recording_path_;
  std::string recording_stopped_;          // why the last recording stopped on its own
  std::uint64_t stopped_rows_ = 0;         // the rows it kept
  std::optional<double> sensor_delay_s_;   // the attached source's, applied to auto_latency slots
  std::optional<double> declination_rad_;  // of the field the source states, to auto_declination slots
  std::string sensor_delay_text_;
  SensorRange sensor_range_;  // the attached source's ranges (sensor_range.hpp), applied to every slot
  std::chrono::steady_clock::time_point delay_checked_;  // pipeline thread: last look at the metadata

  // Pipeline-thread state, read by status() under stats_mutex_.
  mutable std::mutex stats_mutex_;
  PipelineStatus stats_;
  Stages stages_;                     // pipeline thread only
  std::uint64_t source_dropped_ = 0;  // the source's dropped_backlog after the batch being processed
  bool restart_stages_ = true;
  std::vector<ProcessedSample> processed_;
  std::deque<std::pair<std::chrono::steady_clock::time_point, std::uint64_t>> rate_window_;
  std::chrono::steady_clock::time_point last_arrival_;  // of the last sample, or the source's attachment

  // The frame being assembled for the stream (pipeline thread only): at most kMaxFrameSamples.
  std::vector<ProcessedSample> frame_samples_;
  std::vector<std::pair<int, std::string>> frame_slots_;
  std::vector<EstimatorCounters> frame_counters_;  // of frame_slots_, after the last sample processed
  std::chrono::steady_clock::time_point last_frame_;
  std::chrono::steady_clock::time_point frame_first_arrival_;
  std::uint64_t frame_no_ = 0;
  double busy_s_ = 0.0;
  std::chrono::steady_clock::time_point load_t0_;
};

}  // namespace imulab::host
