#include "imulab/pipeline/source.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>
#include <utility>

#include <fmt/format.h>

#include "imulab/hdf5/log_io.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"

namespace imulab::host {

using Clock = std::chrono::steady_clock;

namespace {
constexpr std::size_t kUnpacedBatch = 4096;  // samples an unpaced source hands over per read()
}  // namespace

SourceSample source_sample(const Recording& rec, std::size_t i) {
  SourceSample o;
  o.imu = rec.samples[i];
  if (rec.has_truth()) o.truth_q_earth_sensor = rec.truth_q_earth_sensor[i];
  if (!rec.truth_pos_m.empty()) o.truth_pos_m = rec.truth_pos_m[i];
  if (!rec.movement.empty()) o.movement = rec.movement[i] != 0;
  const std::size_t n = std::min(rec.extra.size(), kMaxSourceExtra);
  for (std::size_t c = 0; c < n; ++c) o.extra[c] = rec.extra[c].values[i];
  o.n_extra = static_cast<std::uint8_t>(n);
  return o;
}

namespace {
std::vector<std::string> extra_names(const Recording& rec) {
  std::vector<std::string> names;
  for (std::size_t c = 0; c < std::min(rec.extra.size(), kMaxSourceExtra); ++c)
    names.push_back(rec.extra[c].name);
  return names;
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// RecordingSource

RecordingSource::RecordingSource(std::shared_ptr<const Recording> recording)
    : rec_(std::move(recording)), rate_(recorded_rate_hz(rec_->meta, rec_->samples)) {}

std::vector<std::string> RecordingSource::extra_columns() const { return extra_names(*rec_); }

ReadStatus RecordingSource::read(std::vector<SourceSample>& out, std::chrono::milliseconds /*timeout*/) {
  const std::size_t end = std::min(rec_->samples.size(), next_ + kUnpacedBatch);
  for (; next_ < end; ++next_) out.push_back(source_sample(*rec_, next_));
  return next_ >= rec_->samples.size() ? ReadStatus::End : ReadStatus::Ok;
}

// ---------------------------------------------------------------------------------------------
// LogFileSource

LogFileSource::LogFileSource(const std::string& path, const CsvReadOptions& csv_options)
    : path_(path), reader_(std::make_unique<LogChunkReader>(path, csv_options)) {
  if (!reader_->next(chunk_)) chunk_ = Recording{};
  meta_ = chunk_.meta;
  rate_ = recorded_rate_hz(meta_, chunk_.samples);
  extra_names_ = extra_names(chunk_);
  has_sequence_ = chunk_.has_sequence;
  has_device_time_ = chunk_.has_device_time;
  has_temperature_ = chunk_.has_temperature;
  has_mag_ = chunk_.has_mag;
  has_truth_ = chunk_.has_truth();
  has_truth_pos_ = !chunk_.truth_pos_m.empty();
}

LogFileSource::~LogFileSource() = default;

bool LogFileSource::next_chunk() {
  if (!reader_->next(chunk_)) return false;
  meta_ = reader_->metadata();
  next_ = 0;
  return true;
}

ReadStatus LogFileSource::read(std::vector<SourceSample>& out, std::chrono::milliseconds /*timeout*/) {
  if (next_ >= chunk_.samples.size() && !next_chunk()) return ReadStatus::End;
  const std::size_t end = std::min(chunk_.samples.size(), next_ + kUnpacedBatch);
  for (; next_ < end; ++next_) out.push_back(source_sample(chunk_, next_));
  return next_ >= chunk_.samples.size() && reader_->format() != LogFormat::Csv ? ReadStatus::End
                                                                               : ReadStatus::Ok;
}

// ---------------------------------------------------------------------------------------------
// SimulatedSource

namespace {
void check_speed(double speed) {
  if (!(speed > 0.0 && speed <= 1000.0))
    throw std::invalid_argument(fmt::format("simulated board: speed {} outside (0, 1000]", speed));
}
sim::Scenario options_scenario(const SimulatedSource::Options& options) {
  sim::ScenarioOptions so;
  if (options.duration_s > 0.0) so.duration_s = options.duration_s;
  return sim::builtin_scenario(options.scenario, so);
}
// The options with the ranges the named scenario's motion needs (foot-walk: ±16 g, ±2000 °/s), as
// `imulab simulate` takes them: without, a foot's heel strikes clip at the default ±2 g.
SimulatedSource::Options with_scenario_ranges(SimulatedSource::Options options) {
  sim::apply_ranges(options_scenario(options), options.config);
  return options;
}
}  // namespace

SimulatedSource::SimulatedSource(const Options& options)
    : SimulatedSource(options_scenario(options), sim::named_model(options.model),
                      with_scenario_ranges(options)) {}

SimulatedSource::SimulatedSource(const sim::Scenario& scenario, const sim::SensorModel& model,
                                 const Options& options)
    : options_(options) {
  check_speed(options.speed);
  sim_ = std::make_unique<sim::RedundantSimulator>(scenario, model, options.config);
  meta_ = sim_->metadata();
  if (options.paced) meta_.set("source", "imulab serve: simulated MPU6050 in real time");
}

std::vector<std::string> SimulatedSource::extra_columns() const {
  const auto& names = sim::sim_extra_column_names();
  std::vector<std::string> all(names.begin(), names.end());
  if (has_mag()) {
    const auto& mag = sim::sim_mag_extra_column_names();
    all.insert(all.end(), mag.begin(), mag.end());
  }
  return all;
}

bool SimulatedSource::has_mag() const { return sim_->chip_simulator(0).model().mag.present; }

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
  // Samples due at `t` and not yet handed over, from the pending one on.
  const auto behind = [&](Clock::time_point t) {
    const double stream_s = std::chrono::duration<double>(t - *t0_).count() * options_.speed;
    return (stream_s - pending_->measured.time_s) * options_.config.rate_hz;
  };
  interrupted_ = false;
  const std::size_t before = out.size();
  for (;;) {
    if (!pending_) {
      pending_ = sim_->next();
      if (!pending_) return out.size() == before ? ReadStatus::End : ReadStatus::Ok;
    }
    const auto t = options_.paced ? Clock::now() : Clock::time_point{};
    if (!options_.paced || due_at(pending_->measured.time_s) <= t) {
      // Too far behind: dropped (the simulator still makes every sample, so the sequence shows the
      // gap), for at most `timeout`. A simulator that cannot make samples as fast as its clock asks
      // is not caught up by then: the clock slips back to the backlog's bound (those samples are never
      // made: the board is slower, nothing is lost). A read so ends on a sample after its drops.
      if (options_.paced && behind(t) > double(kMaxBacklogSamples)) {
        if (t - now < timeout) {
          pending_.reset();
          ++dropped_;
          continue;
        }
        const double slip_s =
            (behind(t) - double(kMaxBacklogSamples)) / options_.config.rate_hz / options_.speed;
        *t0_ += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(slip_s));
      }
      SourceSample& s = out.emplace_back();
      s.imu = pending_->measured;
      s.truth_q_earth_sensor = pending_->true_q_earth_sensor;
      s.truth_pos_m = pending_->true_pos_earth_m;
      sim::sim_extra_values(*pending_,
                            std::span<double, sim::kSimExtraColumns>(s.extra.data(), sim::kSimExtraColumns));
      s.n_extra = static_cast<std::uint8_t>(sim::kSimExtraColumns);
      if (has_mag()) {
        static_assert(sim::kSimExtraColumns + sim::kSimMagExtraColumns <= kMaxSourceExtra);
        sim::sim_mag_extra_values(
            *pending_, std::span<double, sim::kSimMagExtraColumns>(s.extra.data() + sim::kSimExtraColumns,
                                                                   sim::kSimMagExtraColumns));
        s.n_extra = static_cast<std::uint8_t>(sim::kSimExtraColumns + sim::kSimMagExtraColumns);
      }
      pending_.reset();
      if (out.size() - before >= (options_.paced ? kMaxBacklogSamples : kUnpacedBatch)) return ReadStatus::Ok;
      continue;
    }
    const auto due = due_at(pending_->measured.time_s);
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
  rate_ = recorded_rate_hz(rec_.meta, rec_.samples);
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

std::optional<double> ReplaySource::nominal_rate_hz() const { return rate_; }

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

void ReplaySource::set_position_s(double position_s) {
  const double duration = duration_s();
  if (!(position_s >= 0.0 && position_s <= duration))
    throw std::invalid_argument(fmt::format(
        "replay position {} s is outside [0, {}] s, the recording's duration", position_s, duration));
  std::lock_guard lock(mutex_);
  const double t0 = rec_.samples.front().time_s;
  const auto at = std::partition_point(rec_.samples.begin(), rec_.samples.end(),
                                       [&](const ImuSampled& s) { return s.time_s - t0 < position_s; });
  next_ = std::min(static_cast<std::size_t>(at - rec_.samples.begin()), rec_.samples.size() - 1);
  restart_ = true;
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
      next_ = 0;
      restart_ = true;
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
      // Too far behind (by the nominal rate): a recording loses nothing by waiting, so the replay
      // is re-anchored kMaxBacklogSamples behind from this sample and runs on at its speed (a live
      // board drops instead). The reads stay full: the processing takes what it can.
      const double behind_s = std::chrono::duration<double>(now - due).count() * speed_;
      if (rate_ && behind_s * *rate_ > double(kMaxBacklogSamples)) {
        anchor_rec_t_ = s.time_s;
        anchor_wall_ = now - std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(double(kMaxBacklogSamples) / *rate_ / speed_));
      }
      SourceSample& o = out.emplace_back(source_sample(rec_, next_));
      o.restart = std::exchange(restart_, false);
      ++next_;
      if (out.size() - before >= kMaxBacklogSamples) return ReadStatus::Ok;
      continue;
    }
    if (out.size() != before || interrupted_ || now - start >= timeout) return ReadStatus::Ok;
    lock.unlock();
    std::this_thread::sleep_until(std::min(due, start + timeout));
    lock.lock();
  }
}

}  // namespace imulab::host
