#include "imulab/host/pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "imulab/core/rotation.hpp"
#include "imulab/host/log_io.hpp"
#include "imulab/host/sensor_delay.hpp"
#include "imulab/host/sim/scenario.hpp"
#include "imulab/host/sim/sensor_model.hpp"

namespace imulab::host {

using Clock = std::chrono::steady_clock;

double step_dt(const std::optional<double>& prev_time_s, double time_s,
               std::optional<double> nominal_rate_hz) {
  if (prev_time_s) return time_s - *prev_time_s;
  if (nominal_rate_hz && *nominal_rate_hz > 0.0) return 1.0 / *nominal_rate_hz;
  return 0.0;  // the estimator skips it (bad dt) and initialises on the next sample
}

// ---------------------------------------------------------------------------------------------
// SimulatedSource

SimulatedSource::SimulatedSource(const Options& options) : options_(options) {
  if (!(options.speed > 0.0 && options.speed <= 1000.0))
    throw std::invalid_argument(fmt::format("simulated board: speed {} outside (0, 1000]", options.speed));
  sim::ScenarioOptions so;
  if (options.duration_s > 0.0) so.duration_s = options.duration_s;
  const sim::Scenario scenario = sim::builtin_scenario(options.scenario, so);
  sim_ = std::make_unique<sim::Simulator>(scenario, sim::named_model(options.model), options.config);
  meta_ = sim_->metadata();
  meta_.set("source", "imulab serve: simulated MPU6050 in real time");
}

std::string SimulatedSource::describe() const {
  return fmt::format("simulated MPU6050 ({}, model {}, seed {}, {} Hz{})", options_.scenario, options_.model,
                     options_.config.seed, options_.config.rate_hz,
                     options_.speed == 1.0 ? "" : fmt::format(", {}× real time", options_.speed));
}

void SimulatedSource::interrupt() { interrupted_ = true; }

ReadStatus SimulatedSource::read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) {
  const auto now = Clock::now();
  if (!t0_) t0_ = now;
  // Release what is due now; if nothing is, sleep until the next sample (at most `timeout`).
  const auto due_at = [&](double t_s) {
    return *t0_ +
           std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t_s / options_.speed));
  };
  interrupted_ = false;
  const std::size_t before = out.size();
  for (;;) {
    if (!pending_) {
      pending_ = sim_->next();
      if (!pending_) return out.size() == before ? ReadStatus::End : ReadStatus::Ok;
    }
    const auto due = due_at(pending_->measured.time_s);
    const auto t = Clock::now();
    if (due <= t) {
      SourceSample s;
      s.imu = pending_->measured;
      s.truth_q_earth_sensor = pending_->true_q_earth_sensor;
      out.push_back(s);
      pending_.reset();
      continue;
    }
    if (out.size() != before || interrupted_) return ReadStatus::Ok;
    if (t - now >= timeout) return ReadStatus::Ok;
    std::this_thread::sleep_until(std::min(due, now + timeout));
  }
}

// ---------------------------------------------------------------------------------------------
// ReplaySource

ReplaySource::ReplaySource(Recording recording, double speed, bool loop)
    : rec_(std::move(recording)), loop_(loop), speed_(1.0) {
  if (rec_.samples.empty()) throw std::invalid_argument(rec_.source + ": the recording holds no samples");
  set_speed(speed);
}

std::unique_ptr<ReplaySource> ReplaySource::open(const std::string& path, double speed, bool loop) {
  return std::make_unique<ReplaySource>(load_recording(path), speed, loop);
}

std::string ReplaySource::describe() const {
  return fmt::format("replay of {} ({} samples, {:.1f} s)", rec_.source, rec_.samples.size(), duration_s());
}

Metadata ReplaySource::metadata() const {
  Metadata m = rec_.meta;
  m.set("source", "imulab serve: replay of " + rec_.source);
  return m;
}

std::optional<double> ReplaySource::nominal_rate_hz() const {
  if (auto r = rec_.nominal_rate_hz()) return r;
  if (rec_.samples.size() > 1)
    return static_cast<double>(rec_.samples.size() - 1) /
           (rec_.samples.back().time_s - rec_.samples.front().time_s);
  return std::nullopt;
}

void ReplaySource::set_speed(double speed) {
  if (!(speed > 0.0) || !(speed <= 1000.0))
    throw std::invalid_argument(fmt::format("replay speed {} is outside (0, 1000]", speed));
  std::lock_guard lock(mutex_);
  speed_ = speed;
  anchor_wall_.reset();  // re-anchor at the next read, so the position does not jump
}

void ReplaySource::set_paused(bool paused) {
  std::lock_guard lock(mutex_);
  paused_ = paused;
  anchor_wall_.reset();
}

double ReplaySource::speed() const {
  std::lock_guard lock(mutex_);
  return speed_;
}
bool ReplaySource::paused() const {
  std::lock_guard lock(mutex_);
  return paused_;
}
double ReplaySource::position_s() const {
  std::lock_guard lock(mutex_);
  const std::size_t i = std::min(next_, rec_.samples.size() - 1);
  return rec_.samples[i].time_s - rec_.samples.front().time_s;
}
double ReplaySource::duration_s() const { return rec_.samples.back().time_s - rec_.samples.front().time_s; }

void ReplaySource::interrupt() { interrupted_ = true; }

ReadStatus ReplaySource::read(std::vector<SourceSample>& out, std::chrono::milliseconds timeout) {
  const auto start = Clock::now();
  interrupted_ = false;
  const std::size_t before = out.size();
  std::unique_lock lock(mutex_);
  for (;;) {
    if (next_ >= rec_.samples.size()) {
      if (!loop_) return out.size() == before ? ReadStatus::End : ReadStatus::Ok;
      time_offset_ += duration_s() + (nominal_rate_hz() ? 1.0 / *nominal_rate_hz() : 0.0);
      next_ = 0;
      anchor_wall_.reset();
    }
    const auto now = Clock::now();
    if (paused_) {
      lock.unlock();
      if (now - start < timeout && !interrupted_)
        std::this_thread::sleep_for(
            std::min<Clock::duration>(timeout - (now - start), std::chrono::milliseconds(20)));
      return ReadStatus::Ok;
    }
    const ImuSampled& s = rec_.samples[next_];
    if (!anchor_wall_) {
      anchor_wall_ = now;
      anchor_rec_t_ = s.time_s;
    }
    const auto due = *anchor_wall_ + std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>((s.time_s - anchor_rec_t_) / speed_));
    if (due <= now) {
      SourceSample o;
      o.imu = s;
      o.imu.time_s += time_offset_;
      if (rec_.has_truth()) o.truth_q_earth_sensor = rec_.truth_q_earth_sensor[next_];
      out.push_back(o);
      ++next_;
      continue;
    }
    if (out.size() != before || interrupted_ || now - start >= timeout) return ReadStatus::Ok;
    lock.unlock();
    std::this_thread::sleep_until(std::min(due, start + timeout));
    lock.lock();
  }
}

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
    if (queue_.size() >= capacity_) {
      queue_.pop_front();
      ++dropped_;
    }
    queue_.push_back(message);
  }
  cv_.notify_one();
}

std::shared_ptr<const std::string> StreamClient::pop(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  cv_.wait_for(lock, timeout, [&] { return closed_ || !queue_.empty(); });
  if (closed_ || queue_.empty()) return nullptr;
  auto m = std::move(queue_.front());
  queue_.pop_front();
  ++delivered_;
  return m;
}

void StreamClient::close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
    queue_.clear();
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
  return s;
}

// An auto_latency slot gets the source's delay, or its estimator's default when none is known.
void Pipeline::apply_sensor_delay_locked(Slot& slot) const {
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

// A live board's device info (with its DLPF setting) arrives after the connection, so the metadata
// is looked at again twice a second; the estimators change only when the delay does.
void Pipeline::check_sensor_delay(const Source* src) {
  const auto now = Clock::now();
  if (now - delay_checked_ < std::chrono::milliseconds(500)) return;
  delay_checked_ = now;
  const auto d = src ? sensor_delay(src->metadata()) : std::nullopt;
  const std::optional<double> s = d ? std::optional(d->seconds) : std::nullopt;
  std::lock_guard lock(est_mutex_);
  sensor_delay_text_ = d ? fmt::format("{:g} ms, {}", d->seconds * 1e3, d->source) : "";
  if (s == sensor_delay_s_) return;
  sensor_delay_s_ = s;
  for (auto& slot : slots_) apply_sensor_delay_locked(slot);
}

int Pipeline::add_estimator(const EstimatorSpec& spec) {
  Slot slot = make_slot(spec);
  std::lock_guard lock(est_mutex_);
  if (slots_.size() >= kMaxEstimators)
    throw std::invalid_argument(fmt::format("at most {} estimators run at once", kMaxEstimators));
  const int id = slot.id = next_id_++;
  apply_sensor_delay_locked(slot);
  slots_.push_back(std::move(slot));
  return id;
}

void Pipeline::remove_estimator(int id) {
  std::lock_guard lock(est_mutex_);
  const auto it = std::find_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.id == id; });
  if (it == slots_.end()) throw std::invalid_argument(fmt::format("no running estimator has id {}", id));
  slots_.erase(it);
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
  }
  slots_ = std::move(fresh);
}

void Pipeline::set_estimator_param(int id, std::string_view key, double value) {
  std::lock_guard lock(est_mutex_);
  const auto it = std::find_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.id == id; });
  if (it == slots_.end()) throw std::invalid_argument(fmt::format("no running estimator has id {}", id));
  it->est->set_param(key, value);
  if (key == "latency") it->auto_latency = false;  // the user's value stays, whatever the source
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
  meta.set("calibration_applied", correction_ ? correction_->describe() : "none");
  if (rate) meta.set("sample_rate_hz", fmt::format("{}", *rate));
  CsvLogWriter::Layout layout;
  layout.truth_q = true;
  recorder_ = std::make_unique<CsvLogWriter>(path, meta, layout);
  recording_path_ = path;
  recorder_truth_ = true;
}

std::string Pipeline::stop_recording() {
  std::unique_ptr<CsvLogWriter> rec;
  std::string path;
  {
    std::lock_guard lock(est_mutex_);
    rec = std::move(recorder_);
    path = std::exchange(recording_path_, {});
  }
  if (rec) rec->close();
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
  }
  {
    std::lock_guard lock(source_mutex_);
    const Source* src = source_changed_ ? pending_source_.get() : source_.get();
    s.source_kind = src ? src->kind() : "";
    s.source_description = src ? src->describe() : "";
    s.running = src != nullptr;
    if (src) s.wire = src->counters();
    s.last_error = last_error_;
  }
  {
    std::lock_guard lock(est_mutex_);
    s.recording = recorder_ != nullptr;
    s.recording_path = recording_path_;
    s.recorded_rows = recorder_ ? recorder_->rows() : 0;
    s.calibration = correction_ ? correction_->describe() : "";
    s.sensor_delay = sensor_delay_text_;
  }
  s.stream_clients = hub_.clients();
  s.stream_dropped = hub_.dropped_total();
  return s;
}

void Pipeline::reset_counters_locked() {
  const double load = stats_.processing_load;
  const std::uint64_t frames = stats_.frames_published;
  stats_ = PipelineStatus{};
  stats_.processing_load = load;
  stats_.frames_published = frames;
  prev_time_s_.reset();
  prev_seq_.reset();
  rate_window_.clear();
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
        nominal_dt_ = source_ && source_->nominal_rate_hz() ? 1.0 / *source_->nominal_rate_hz() : 0.0;
        delay_checked_ = {};  // look at the new source's metadata now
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
      } catch (const std::exception& e) {
        std::lock_guard lock(source_mutex_);
        last_error_ = e.what();
        if (!source_changed_) source_.reset();
        st = ReadStatus::End;
      }
      const auto t0 = Clock::now();
      if (!batch.empty()) process(batch);
      busy_s_ += std::chrono::duration<double>(Clock::now() - t0).count();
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

void Pipeline::process(std::vector<SourceSample>& batch) {
  const auto now = Clock::now();
  std::vector<ProcessedSample> done;
  done.reserve(batch.size());
  std::uint64_t seq_gaps = 0, lost = 0, time_gaps = 0;
  std::lock_guard lock(est_mutex_);
  // Keep the stream frame's per-estimator columns in step with the running set.
  if (frame_slots_.size() != slots_.size() ||
      !std::equal(frame_slots_.begin(), frame_slots_.end(), slots_.begin(),
                  [](const auto& a, const Slot& b) { return a.first == b.id; })) {
    frame_samples_.clear();
    frame_slots_.clear();
    for (const auto& s : slots_) frame_slots_.emplace_back(s.id, std::string(s.est->name()));
  }
  for (auto& in : batch) {
    ProcessedSample p{in, in.imu};
    if (correction_) correction_->apply(p.corrected);
    const double dt = step_dt(prev_time_s_, in.imu.time_s,
                              nominal_dt_ > 0.0 ? std::optional(1.0 / nominal_dt_) : std::nullopt);
    if (prev_time_s_ && nominal_dt_ > 0.0 && (dt > 3.0 * nominal_dt_ || dt <= 0.0)) ++time_gaps;
    if (prev_seq_) {
      const std::uint32_t step = in.imu.sequence - *prev_seq_;  // wraps
      if (step != 1 && in.imu.sequence != 0) {
        ++seq_gaps;
        if (step > 1 && step < (1U << 31)) lost += step - 1;
      }
    }
    prev_time_s_ = in.imu.time_s;
    prev_seq_ = in.imu.sequence;
    p.estimators = slots_.size();
    for (std::size_t k = 0; k < slots_.size(); ++k) {
      slots_[k].est->update(p.corrected, dt);
      p.q_earth_sensor[k] = slots_[k].est->orientation();
    }
    if (recorder_) {
      if (recorder_truth_) {
        CsvLogWriter::Truth t;
        t.q_earth_sensor = in.truth_q_earth_sensor;
        t.pos_m = Vec3d::Constant(std::numeric_limits<double>::quiet_NaN());
        recorder_->append_with_truth(p.raw.imu, t);
      } else {
        recorder_->append(p.raw.imu);
      }
    }
    if (frame_samples_.empty()) frame_first_arrival_ = now;
    frame_samples_.push_back(p);
    done.push_back(p);
  }
  for (const auto& sink : sinks_) sink->on_samples(done);

  std::lock_guard sl(stats_mutex_);
  stats_.samples += batch.size();
  stats_.sequence_gaps += seq_gaps;
  stats_.lost_samples += lost;
  stats_.time_gaps += time_gaps;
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

namespace {

void append_array(std::string& out, std::size_t n, const std::function<double(std::size_t)>& value) {
  out.push_back('[');
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out.push_back(',');
    const double v = value(i);
    if (std::isfinite(v)) {
      fmt::format_to(std::back_inserter(out), "{:.6g}", v);
    } else {
      out += "null";
    }
  }
  out.push_back(']');
}

std::string json_string(std::string_view s) {
  std::string o = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      o.push_back('\\');
      o.push_back(c);
    } else if (static_cast<unsigned char>(c) < 0x20) {
      fmt::format_to(std::back_inserter(o), "\\u{:04x}", static_cast<unsigned>(c));
    } else {
      o.push_back(c);
    }
  }
  o.push_back('"');
  return o;
}

}  // namespace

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
  const PipelineStatus st = status();
  std::vector<ProcessedSample> samples;
  std::vector<std::pair<int, std::string>> slots;
  Clock::time_point first_arrival;
  {
    std::lock_guard lock(est_mutex_);
    first_arrival = frame_first_arrival_;
    samples.swap(frame_samples_);
    slots = frame_slots_;
  }
  const std::size_t n = samples.size();
  std::string m;
  m.reserve(256 + n * 200);
  // For latency measurements: wall clock at sending (ms since the epoch) and how long the frame's
  // oldest sample waited in the pipeline.
  const double sent_ms =
      std::chrono::duration<double, std::milli>(std::chrono::system_clock::now().time_since_epoch()).count();
  const double age_ms =
      n ? std::chrono::duration<double, std::milli>(Clock::now() - first_arrival).count() : 0.0;
  fmt::format_to(std::back_inserter(m),
                 "{{\"frame\":{},\"n\":{},\"sent_ms\":{:.3f},\"oldest_age_ms\":{:.3f},\"t\":", frame_no_, n,
                 sent_ms, age_ms);
  append_array(m, n, [&](std::size_t i) { return samples[i].raw.imu.time_s; });
  m += ",\"seq\":";
  append_array(m, n, [&](std::size_t i) { return static_cast<double>(samples[i].raw.imu.sequence); });
  m += ",\"acc\":[";
  for (int a = 0; a < 3; ++a) {
    if (a) m.push_back(',');
    append_array(m, n, [&](std::size_t i) { return samples[i].corrected.acc_sensor_mps2[a]; });
  }
  m += "],\"gyr\":[";
  for (int a = 0; a < 3; ++a) {
    if (a) m.push_back(',');
    append_array(m, n, [&](std::size_t i) { return samples[i].corrected.gyr_sensor_radps[a]; });
  }
  m += "],\"temp\":";
  append_array(m, n, [&](std::size_t i) { return samples[i].corrected.temperature_c; });
  m += ",\"est\":[";
  for (std::size_t k = 0; k < slots.size(); ++k) {
    if (k) m.push_back(',');
    std::vector<Quatd> q;
    q.reserve(n);
    for (const auto& s : samples)
      if (k < s.estimators) q.push_back(s.q_earth_sensor[k]);
    std::vector<EulerZyxDeg<double>> e(q.size());
    for (std::size_t i = 0; i < q.size(); ++i) e[i] = to_deg(to_euler_zyx(q[i]));
    fmt::format_to(std::back_inserter(m), "{{\"id\":{},\"name\":{},\"roll\":", slots[k].first,
                   json_string(slots[k].second));
    append_array(m, e.size(), [&](std::size_t i) { return e[i].roll_deg; });
    m += ",\"pitch\":";
    append_array(m, e.size(), [&](std::size_t i) { return e[i].pitch_deg; });
    m += ",\"yaw\":";
    append_array(m, e.size(), [&](std::size_t i) { return e[i].yaw_deg; });
    if (!q.empty()) {
      fmt::format_to(std::back_inserter(m), ",\"q\":[{:.6g},{:.6g},{:.6g},{:.6g}]", q.back().w, q.back().x,
                     q.back().y, q.back().z);
    }
    m.push_back('}');
  }
  m += "]";
  const bool truth = n > 0 && samples.back().raw.has_truth();
  if (truth) {
    std::vector<EulerZyxDeg<double>> e(n);
    for (std::size_t i = 0; i < n; ++i)
      e[i] = samples[i].raw.has_truth() ? to_deg(to_euler_zyx(samples[i].raw.truth_q_earth_sensor))
                                        : EulerZyxDeg<double>{NAN, NAN, NAN};
    m += ",\"truth\":{\"roll\":";
    append_array(m, n, [&](std::size_t i) { return e[i].roll_deg; });
    m += ",\"pitch\":";
    append_array(m, n, [&](std::size_t i) { return e[i].pitch_deg; });
    m += ",\"yaw\":";
    append_array(m, n, [&](std::size_t i) { return e[i].yaw_deg; });
    const Quatd& q = samples.back().raw.truth_q_earth_sensor;
    fmt::format_to(std::back_inserter(m), ",\"q\":[{:.6g},{:.6g},{:.6g},{:.6g}]}}", q.w, q.x, q.y, q.z);
  }
  fmt::format_to(std::back_inserter(m),
                 ",\"status\":{{\"source\":{},\"source_kind\":{},\"running\":{},\"error\":{},\"samples\":{},"
                 "\"rate_hz\":{:.1f},\"sequence_gaps\":{},\"lost_samples\":{},\"time_gaps\":{},"
                 "\"crc_errors\":{},\"dropped_bytes\":{},\"recording\":{},\"recorded_rows\":{},"
                 "\"stream_clients\":{},\"stream_dropped\":{},\"load\":{:.4f},\"calibration\":{}}}}}",
                 json_string(st.source_description), json_string(st.source_kind), st.running,
                 json_string(st.last_error), st.samples, st.rate_hz, st.sequence_gaps, st.lost_samples,
                 st.time_gaps, st.wire.crc_errors, st.wire.dropped_bytes, st.recording, st.recorded_rows,
                 st.stream_clients, st.stream_dropped, st.processing_load, json_string(st.calibration));
  hub_.publish(std::make_shared<const std::string>(std::move(m)));
}

}  // namespace imulab::host
