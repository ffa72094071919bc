#include "imulab/pipeline/pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <stdexcept>
#include <system_error>
#include <utility>

#include <fmt/format.h>

#include "imulab/core/rotation.hpp"
#include "imulab/estimators/sensor_delay.hpp"
#include "imulab/estimators/sensor_range.hpp"
#include "imulab/pipeline/stream_contract.hpp"

namespace imulab::host {

using Clock = std::chrono::steady_clock;

namespace {
constexpr std::size_t kProcessSlice = 512;  // samples processed under one hold of the estimators' lock

// The status of a source that has not started: the server's own figures kept, the source's zero.
PipelineStatus without_counts(const PipelineStatus& s) {
  PipelineStatus fresh;
  fresh.processing_load = s.processing_load;
  fresh.frames_published = s.frames_published;
  return fresh;
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// StreamClient / StreamHub

void StreamClient::push(const std::shared_ptr<const std::string>& message, Clock::time_point now) {
  {
    std::lock_guard lock(mutex_);
    if (closed_) return;
    if (max_rate_hz_ > 0.0 && last_push_ &&
        now - *last_push_ < std::chrono::duration<double>(0.9 / max_rate_hz_)) {
      ++dropped_;  // decimated
      return;
    }
    last_push_ = now;
    while (!queue_.empty() &&
           (queue_.size() >= capacity_ || queued_bytes_ + message->size() > kMaxQueuedBytes)) {
      queued_bytes_ -= queue_.front()->size();
      queue_.pop_front();
      ++dropped_;
    }
    queue_.push_back(message);
    queued_bytes_ += message->size();
  }
  cv_.notify_one();
}

std::shared_ptr<const std::string> StreamClient::pop(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  cv_.wait_for(lock, timeout, [&] { return closed_ || !queue_.empty(); });
  if (closed_ || queue_.empty()) return nullptr;
  auto m = std::move(queue_.front());
  queue_.pop_front();
  queued_bytes_ -= m->size();
  ++delivered_;
  return m;
}

void StreamClient::close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
    queue_.clear();
    queued_bytes_ = 0;
  }
  cv_.notify_all();
}

bool StreamClient::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
}

std::shared_ptr<StreamClient> StreamHub::subscribe(std::size_t capacity, double max_rate_hz) {
  std::lock_guard lock(mutex_);
  if (clients_.size() >= kMaxClients)
    throw std::runtime_error(fmt::format("too many stream clients (at most {})", kMaxClients));
  auto c = std::make_shared<StreamClient>(std::max<std::size_t>(capacity, 1), max_rate_hz);
  clients_.push_back(c);
  return c;
}

void StreamHub::unsubscribe(const std::shared_ptr<StreamClient>& client) {
  std::lock_guard lock(mutex_);
  const auto it = std::find(clients_.begin(), clients_.end(), client);
  if (it == clients_.end()) return;
  dropped_gone_ += (*it)->dropped();
  (*it)->close();
  clients_.erase(it);
}

void StreamHub::publish(const std::shared_ptr<const std::string>& message) {
  const auto now = Clock::now();
  std::lock_guard lock(mutex_);
  for (const auto& c : clients_) c->push(message, now);
}

std::size_t StreamHub::clients() const {
  std::lock_guard lock(mutex_);
  return clients_.size();
}

std::uint64_t StreamHub::dropped_total() const {
  std::lock_guard lock(mutex_);
  std::uint64_t n = dropped_gone_;
  for (const auto& c : clients_) n += c->dropped();
  return n;
}

void StreamHub::close_all() {
  std::lock_guard lock(mutex_);
  for (const auto& c : clients_) c->close();
}

// ---------------------------------------------------------------------------------------------
// Pipeline

Pipeline::Pipeline(PipelineOptions options) : options_(std::move(options)) {
  if (!(options_.stream_rate_hz > 0.0) || options_.stream_rate_hz > 60.0)
    throw std::invalid_argument(fmt::format("stream rate {} /s is outside (0, 60]", options_.stream_rate_hz));
  if (options_.estimators.empty()) options_.estimators.push_back({std::string(kDefaultEstimator), {}});
  replace_estimators(options_.estimators);
}

Pipeline::~Pipeline() { stop(); }

void Pipeline::start() {
  if (thread_.joinable()) return;
  stop_ = false;
  last_frame_ = Clock::now();
  load_t0_ = last_frame_;
  thread_ = std::thread([this] { loop(); });
}

void Pipeline::stop() {
  stop_ = true;
  {
    std::lock_guard lock(source_mutex_);
    if (source_) source_->interrupt();
  }
  if (thread_.joinable()) thread_.join();
  hub_.close_all();
  try {
    stop_recording();
  } catch (const std::exception&) {  // NOLINT(bugprone-empty-catch): nothing to report to at shutdown
  }
}

void Pipeline::set_source(std::unique_ptr<Source> source) {
  std::lock_guard lock(source_mutex_);
  if (source_) source_->interrupt();
  pending_source_ = std::move(source);
  source_changed_ = true;  // the pipeline thread attaches it between two reads
}

void Pipeline::disconnect() { set_source(nullptr); }

bool Pipeline::with_source(const std::function<void(Source&)>& fn) {
  std::lock_guard lock(source_mutex_);
  Source* s = source_changed_ ? pending_source_.get() : source_.get();
  if (!s) return false;
  fn(*s);
  return true;
}

std::vector<EstimatorSlot> Pipeline::estimators() const {
  std::lock_guard lock(est_mutex_);
  std::vector<EstimatorSlot> out;
  out.reserve(slots_.size());
  for (const auto& s : slots_) out.push_back({s.id, std::string(s.est->name()), s.est->params()});
  return out;
}

Pipeline::Slot Pipeline::make_slot(const EstimatorSpec& spec) {
  Slot s{0, make_estimator(spec.name, spec.params)};  // may throw
  s.auto_latency = follows_sensor_delay(spec.name, spec.params);
  s.auto_acc_sat = follows_acc_range(spec.name, spec.params);
  s.auto_declination = follows_declination(spec.name, spec.params);
  return s;
}

// Every slot takes the source's input limits; an auto_acc_sat slot also its accelerometer full scale.
void Pipeline::apply_sensor_range_locked(Slot& slot) const {
  (void)apply_sensor_range(*slot.est, sensor_range_, slot.auto_acc_sat);
}

// An auto_latency slot gets the source's delay, or its estimator's default when none is known; an
// auto_declination slot the declination of the field the source states (a simulated board's), or 0.
void Pipeline::apply_sensor_delay_locked(Slot& slot) const {
  if (slot.auto_declination) {
    const double d = declination_rad_.value_or(0.0);
    for (const auto& p : slot.est->params())
      if (p.name == "mag_declination" && p.value != d) slot.est->set_param("mag_declination", d);
  }
  if (!slot.auto_latency) return;
  double value = 0.0;
  if (sensor_delay_s_) {
    value = *sensor_delay_s_;
  } else {
    for (const auto& d : estimator_info(slot.est->name()).params)
      if (d.name == "latency") value = d.default_value;
  }
  for (const auto& p : slot.est->params())
    if (p.name == "latency" && p.value != value) slot.est->set_param("latency", value);
}

// A live board's device info (with its DLPF setting and ranges) arrives after the connection, so the
// metadata is looked at again twice a second; the estimators change only when the delay or the
// ranges do.
void Pipeline::check_sensor_delay(const Source* src) {
  const auto now = Clock::now();
  if (now - delay_checked_ < std::chrono::milliseconds(500)) return;
  delay_checked_ = now;
  const Metadata meta = src ? src->metadata() : Metadata{};  // built once: a simulator's holds its model
  const auto d = src ? sensor_delay(meta) : std::nullopt;
  const std::optional<double> s = d ? std::optional(d->seconds) : std::nullopt;
  SensorRange range = src ? sensor_range(meta) : SensorRange{};
  std::lock_guard lock(est_mutex_);
  sensor_delay_text_ = d ? fmt::format("{:g} ms, {}", d->seconds * 1e3, d->source) : "";
  if (range != sensor_range_) {
    sensor_range_ = std::move(range);
    for (auto& slot : slots_) apply_sensor_range_locked(slot);
  }
  const std::optional<double> declination = src ? stated_declination(meta) : std::nullopt;
  if (s == sensor_delay_s_ && declination == declination_rad_) return;
  sensor_delay_s_ = s;
  declination_rad_ = declination;
  for (auto& slot : slots_) apply_sensor_delay_locked(slot);
}

int Pipeline::add_estimator(const EstimatorSpec& spec) {
  Slot slot = make_slot(spec);
  std::lock_guard lock(est_mutex_);
  if (slots_.size() >= kMaxEstimators)
    throw std::invalid_argument(fmt::format("at most {} estimators run at once", kMaxEstimators));
  const int id = slot.id = next_id_++;
  apply_sensor_delay_locked(slot);
  apply_sensor_range_locked(slot);
  slots_.push_back(std::move(slot));
  return id;
}

void Pipeline::remove_estimator(int id) {
  std::lock_guard lock(est_mutex_);
  const auto it = std::find_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.id == id; });
  if (it == slots_.end()) throw std::invalid_argument(fmt::format("no running estimator has id {}", id));
  if (slots_.size() == 1) throw std::invalid_argument("at least one estimator must run");
  slots_.erase(it);
}

int Pipeline::replace_estimator(int id, const EstimatorSpec& spec) {
  Slot slot = make_slot(spec);  // may throw
  std::lock_guard lock(est_mutex_);
  const auto it = std::find_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.id == id; });
  if (it == slots_.end()) throw std::invalid_argument(fmt::format("no running estimator has id {}", id));
  slot.id = next_id_++;
  apply_sensor_delay_locked(slot);
  apply_sensor_range_locked(slot);
  *it = std::move(slot);
  return it->id;
}

void Pipeline::replace_estimators(const std::vector<EstimatorSpec>& specs) {
  if (specs.empty()) throw std::invalid_argument("at least one estimator must run");
  if (specs.size() > kMaxEstimators)
    throw std::invalid_argument(fmt::format("at most {} estimators run at once", kMaxEstimators));
  std::vector<Slot> fresh;
  fresh.reserve(specs.size());
  for (const auto& spec : specs) fresh.push_back(make_slot(spec));  // may throw
  std::lock_guard lock(est_mutex_);
  for (auto& s : fresh) {
    s.id = next_id_++;
    apply_sensor_delay_locked(s);
    apply_sensor_range_locked(s);
  }
  slots_ = std::move(fresh);
}

void Pipeline::set_estimator_param(int id, std::string_view key, double value) {
  std::lock_guard lock(est_mutex_);
  const auto it = std::find_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.id == id; });
  if (it == slots_.end()) throw std::invalid_argument(fmt::format("no running estimator has id {}", id));
  it->est->set_param(key, value);
  if (key == "latency") it->auto_latency = false;  // the user's value stays, whatever the source
  if (key == "acc_sat_mps2") it->auto_acc_sat = false;
  if (key == "mag_declination") it->auto_declination = false;
}

void Pipeline::set_correction(std::shared_ptr<const SampleCorrection> correction) {
  std::lock_guard lock(est_mutex_);
  correction_ = std::move(correction);
}

void Pipeline::start_recording(const std::string& path) {
  Metadata meta;
  std::optional<double> rate;
  {
    std::lock_guard lock(source_mutex_);
    const Source* src = source_changed_ ? pending_source_.get() : source_.get();
    if (!src) throw std::invalid_argument("no source is connected: nothing to record");
    meta = src->metadata();
    rate = src->nominal_rate_hz();
  }
  std::lock_guard lock(est_mutex_);
  if (recorder_) throw std::invalid_argument("a recording is already running: " + recording_path_);
  recording_stopped_.clear();
  stopped_rows_ = 0;
  // The recorder keeps the raw samples (a calibration can be applied to them later); the metadata
  // names the correction the dashboard showed them with.
  meta.set("calibration_applied", correction_ ? correction_->describe() : "none");
  if (rate) meta.set("sample_rate_hz", fmt::format("{}", *rate));
  RecorderSink::Options o;
  o.layout.columns.truth_q = true;
  // The estimators' columns are those running now, for the whole file (a file's columns cannot
  // change): one removed or switched later leaves its columns empty, one added later is not written.
  for (const auto& s : slots_) {
    o.estimators.emplace_back(s.id, std::string(s.est->name()));
    std::string params;
    for (const auto& p : s.est->params())
      params += fmt::format("{}{}={}", params.empty() ? "" : " ", p.name, p.value);
    meta.set(fmt::format("est{}_{}_params_at_start", s.id, s.est->name()), params);
  }
  recorder_ = std::make_shared<RecorderSink>(path, meta, o);
  sinks_.push_back(recorder_);
  recording_path_ = path;
}

std::string Pipeline::stop_recording() {
  std::shared_ptr<RecorderSink> rec;
  std::string path;
  {
    std::lock_guard lock(est_mutex_);
    rec = std::move(recorder_);
    std::erase(sinks_, std::static_pointer_cast<SampleSink>(rec));
    path = std::exchange(recording_path_, {});
    recording_stopped_.clear();
    stopped_rows_ = 0;
  }
  if (rec) rec->finish();
  return rec ? path : std::string();
}

void Pipeline::add_sink(std::shared_ptr<SampleSink> sink) {
  std::lock_guard lock(est_mutex_);
  sinks_.push_back(std::move(sink));
}

void Pipeline::remove_sink(const std::shared_ptr<SampleSink>& sink) {
  std::lock_guard lock(est_mutex_);
  std::erase(sinks_, sink);
}

PipelineStatus Pipeline::status() const {
  PipelineStatus s;
  {
    std::lock_guard lock(stats_mutex_);
    s = stats_;
    s.idle_s = std::chrono::duration<double>(Clock::now() - last_arrival_).count();
  }
  {
    std::lock_guard lock(source_mutex_);
    // A source set but not yet taken over by the loop is shown with nothing counted: the counters
    // still hold the old source's samples until the loop resets them.
    if (source_changed_) s = without_counts(s);
    const Source* src = source_changed_ ? pending_source_.get() : source_.get();
    s.source_kind = src ? src->kind() : "";
    s.source_description = src ? src->describe() : "";
    s.running = src != nullptr;
    if (src) s.wire = src->counters();
    if (src) s.nominal_rate_hz = src->nominal_rate_hz();
    s.magnetometer_available = src != nullptr && src->has_mag();
    if (!src || source_changed_) s.idle_s = 0.0;
    s.last_error = last_error_;
  }
  {
    std::lock_guard lock(est_mutex_);
    s.recording = recorder_ != nullptr;
    s.recording_path = recording_path_;
    s.recorded_rows = recorder_ ? recorder_->rows() : stopped_rows_;
    s.recording_status = recorder_ ? "recording" : recording_stopped_;
    s.calibration = correction_ ? correction_->describe() : "";
    s.sensor_delay = sensor_delay_text_;
  }
  s.magnetometer_used = magnetometer_.load();
  s.stream_clients = hub_.clients();
  s.stream_dropped = hub_.dropped_total();
  return s;
}

void Pipeline::reset_counters_locked() {
  stats_ = without_counts(stats_);
  rate_window_.clear();
  last_arrival_ = Clock::now();
}

// The rate over the last second, also while nothing arrives: a board that stops reads 0 Hz within a
// second, not its last rate.
void Pipeline::update_rate_locked(Clock::time_point now) {
  rate_window_.emplace_back(now, stats_.samples);
  while (rate_window_.size() > 2 && now - rate_window_.front().first > std::chrono::seconds(1))
    rate_window_.pop_front();
  if (rate_window_.size() >= 2) {
    const double span =
        std::chrono::duration<double>(rate_window_.back().first - rate_window_.front().first).count();
    if (span > 0.2)
      stats_.rate_hz = static_cast<double>(rate_window_.back().second - rate_window_.front().second) / span;
  }
}

void Pipeline::loop() {
  std::vector<SourceSample> batch;
  batch.reserve(4096);
  while (!stop_) {
    Source* src = nullptr;
    {
      std::lock_guard lock(source_mutex_);
      if (source_changed_) {
        source_ = std::move(pending_source_);
        source_changed_ = false;
        last_error_.clear();
        {
          std::lock_guard sl(stats_mutex_);
          reset_counters_locked();
        }
        std::lock_guard el(est_mutex_);
        for (auto& s : slots_) s.est->reset();
        restart_stages_ = true;  // at the first samples: a board tells its rate only after connecting
        delay_checked_ = {};     // look at the new source's metadata now
      }
      src = source_.get();
      check_sensor_delay(src);
    }
    batch.clear();
    if (!src) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    } else {
      ReadStatus st = ReadStatus::Ok;
      try {
        // The source pointer stays valid: only this thread replaces source_.
        st = src->read(batch, std::chrono::milliseconds(10));
        source_dropped_ = src->counters().dropped_backlog;  // with the batch: counted with its samples
      } catch (const std::exception& e) {
        std::lock_guard lock(source_mutex_);
        last_error_ = e.what();
        if (!source_changed_) source_.reset();
        st = ReadStatus::End;
      }
      const auto t0 = Clock::now();
      if (!batch.empty() && restart_stages_) {
        stages_.restart(src->nominal_rate_hz(), src->has_sequence());
        restart_stages_ = false;
      }
      // In slices, so that the API (status, parameter changes) waits for one slice, not a whole read.
      for (std::size_t i = 0; i < batch.size(); i += kProcessSlice)
        process(std::span<const SourceSample>(batch).subspan(i, std::min(kProcessSlice, batch.size() - i)));
      busy_s_ += std::chrono::duration<double>(Clock::now() - t0).count();
      if (batch.empty()) {
        std::lock_guard lock(stats_mutex_);
        update_rate_locked(Clock::now());
      }
      if (st == ReadStatus::End) {
        std::lock_guard lock(source_mutex_);
        if (!source_changed_ && source_.get() == src) {
          if (last_error_.empty()) last_error_ = "the source has ended";
          source_.reset();
        }
      }
    }
    const auto now = Clock::now();
    if (now - last_frame_ >= std::chrono::duration<double>(1.0 / options_.stream_rate_hz)) {
      const auto t0 = Clock::now();
      publish_frame();
      last_frame_ = now;
      busy_s_ += std::chrono::duration<double>(Clock::now() - t0).count();
    }
    if (now - load_t0_ >= std::chrono::seconds(1)) {
      std::lock_guard lock(stats_mutex_);
      stats_.processing_load = busy_s_ / std::chrono::duration<double>(now - load_t0_).count();
      busy_s_ = 0.0;
      load_t0_ = now;
    }
  }
}

void Pipeline::process(std::span<const SourceSample> batch) {
  const auto now = Clock::now();
  std::lock_guard lock(est_mutex_);
  // Keep the stream frame's per-estimator columns in step with the running set.
  if (frame_slots_.size() != slots_.size() ||
      !std::equal(frame_slots_.begin(), frame_slots_.end(), slots_.begin(),
                  [](const auto& a, const Slot& b) { return a.first == b.id; })) {
    frame_samples_.clear();
    frame_slots_.clear();
    for (const auto& s : slots_) frame_slots_.emplace_back(s.id, std::string(s.est->name()));
  }
  std::array<AnyEstimator*, kMaxEstimators> estimators{};
  for (std::size_t k = 0; k < slots_.size(); ++k) estimators[k] = slots_[k].est.get();
  if (recorder_) {
    std::array<int, kMaxEstimators> ids{};
    for (std::size_t k = 0; k < slots_.size(); ++k) ids[k] = slots_[k].id;
    recorder_->follow_estimators(std::span(ids.data(), slots_.size()));
  }
  stages_.set_correction(correction_);
  stages_.set_magnetometer(magnetometer_.load());
  processed_.clear();
  stages_.process(batch, std::span(estimators.data(), slots_.size()), processed_);
  update_stats(now);  // before the sinks: a sink that has seen a sample finds it in the status too
  for (auto it = sinks_.begin(); it != sinks_.end();) {
    try {
      (*it)->on_samples(processed_);
      ++it;
    } catch (const std::exception& e) {  // the sink's edge: it goes, the pipeline runs on
      if (*it == recorder_) recording_failed_locked(e);
      it = sinks_.erase(it);
    }
  }
  frame_counters_.resize(slots_.size());
  for (std::size_t k = 0; k < slots_.size(); ++k) frame_counters_[k] = counters_of(*slots_[k].est);
  if (frame_samples_.empty() && !processed_.empty()) frame_first_arrival_ = now;
  frame_samples_.insert(frame_samples_.end(), processed_.begin(), processed_.end());
  if (frame_samples_.size() > kMaxFrameSamples)
    frame_samples_.erase(frame_samples_.begin(),
                         frame_samples_.end() - static_cast<std::ptrdiff_t>(kMaxFrameSamples));
}

void Pipeline::recording_failed_locked(const std::exception& e) {
  const auto* sys = dynamic_cast<const std::system_error*>(&e);
  recording_stopped_ = sys && sys->code() == std::errc::no_space_on_device
                           ? "stopped: disk full"
                           : fmt::format("stopped: {}", e.what());
  stopped_rows_ = recorder_->rows();  // the writer has cut the file back to these
  recorder_.reset();
}

void Pipeline::update_stats(Clock::time_point now) {
  std::lock_guard sl(stats_mutex_);
  const StreamCounters& c = stages_.counters();
  stats_.samples = c.samples;
  stats_.sequence_gaps = c.sequence_gaps;
  stats_.lost_samples = c.lost_samples;
  stats_.time_gaps = c.time_gaps;
  stats_.sequence_restarts = c.sequence_restarts;
  stats_.dropped_backlog = source_dropped_;
  last_arrival_ = now;
  update_rate_locked(now);
}

void Pipeline::publish_frame() {
  ++frame_no_;
  {
    std::lock_guard lock(stats_mutex_);
    stats_.frames_published = frame_no_;
  }
  if (hub_.clients() == 0) {
    std::lock_guard lock(est_mutex_);
    frame_samples_.clear();
    return;
  }
  std::vector<ProcessedSample> samples;
  std::vector<std::pair<int, std::string>> slots;
  std::vector<EstimatorCounters> counters;
  Clock::time_point first_arrival;
  {
    std::lock_guard lock(est_mutex_);
    first_arrival = frame_first_arrival_;
    samples.swap(frame_samples_);
    slots = frame_slots_;
    counters = frame_counters_;
  }
  // For latency measurements: wall clock at sending (ms since the epoch) and how long the frame's
  // oldest sample waited in the pipeline.
  FrameContent frame{frame_no_, samples, slots, 0.0, 0.0, counters};
  frame.sent_ms =
      std::chrono::duration<double, std::milli>(std::chrono::system_clock::now().time_since_epoch()).count();
  frame.oldest_age_ms =
      samples.empty() ? 0.0 : std::chrono::duration<double, std::milli>(Clock::now() - first_arrival).count();
  hub_.publish(std::make_shared<const std::string>(frame_json(frame, dashboard_status(*this))));
}

}  // namespace imulab::host
