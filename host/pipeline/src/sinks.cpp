#include "imulab/pipeline/sinks.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <iterator>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "imulab/core/rotation.hpp"
#include "imulab/io/float_decimal.hpp"
#include "imulab/rosbag/ros_bag.hpp"

namespace imulab::host {

// ---------------------------------------------------------------------------------------------
// RecorderSink

RecorderSink::Options RecorderSink::options_for(const Source& source, bool truth_q, bool truth_pos) {
  Options o;
  CsvRowColumns& c = o.layout.columns;
  c.sequence = source.has_sequence();
  c.device_time = source.has_device_time();
  c.temperature = source.has_temperature();
  c.mag = source.has_mag();
  c.truth_q = truth_q;
  c.truth_pos = truth_pos;
  c.extra = source.extra_columns();
  return o;
}

std::vector<std::string> RecorderSink::estimator_columns(int id, const std::string& name) {
  const std::string p = fmt::format("est{}_{}_", id, name);
  return {p + "qw",
          p + "qx",
          p + "qy",
          p + "qz",
          p + "gyr_bias_x_radps",
          p + "gyr_bias_y_radps",
          p + "gyr_bias_z_radps",
          p + "rest",
          p + "acc_rejected",
          p + "acc_norm_rel_error"};
}

namespace {
CsvLogWriter::Layout with_estimator_columns(CsvLogWriter::Layout layout,
                                            const std::vector<std::pair<int, std::string>>& estimators) {
  if (estimators.size() > kMaxEstimators)
    throw std::invalid_argument(
        fmt::format("recorder: at most {} estimators, not {}", kMaxEstimators, estimators.size()));
  for (const auto& [id, name] : estimators)
    for (auto& c : RecorderSink::estimator_columns(id, name)) layout.columns.extra.push_back(std::move(c));
  return layout;
}

}  // namespace

RecorderSink::RecorderSink(const std::string& path, const Metadata& meta, Options options)
    : options_(std::move(options)),
      writer_(path, meta, with_estimator_columns(options_.layout, options_.estimators),
              options_.flush_interval) {
  for (std::size_t k = 0; k < kMaxEstimators; ++k)
    where_[k] = k < options_.estimators.size() ? k : kNotRunning;
  row_.resize(options_.layout.columns.extra.size() + kColumnsPerEstimator * options_.estimators.size());
}

void RecorderSink::follow_estimators(std::span<const int> running_ids) {
  for (std::size_t k = 0; k < options_.estimators.size(); ++k) {
    where_[k] = kNotRunning;
    for (std::size_t j = 0; j < running_ids.size() && j < kMaxEstimators; ++j)
      if (running_ids[j] == options_.estimators[k].first) where_[k] = j;
  }
}

void RecorderSink::on_samples(std::span<const ProcessedSample> samples) {
  const CsvRowColumns& c = options_.layout.columns;
  const std::size_t n_extra = c.extra.size();
  const bool truth = c.truth_q || c.truth_pos;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (const ProcessedSample& p : samples) {
    const ImuSampled& s = options_.corrected ? p.corrected : p.raw.imu;
    if (std::min<std::size_t>(n_extra, p.raw.n_extra) != n_extra)
      throw std::invalid_argument(
          fmt::format("recorder: a sample carries {} of the {} extra columns", p.raw.n_extra, n_extra));
    std::copy_n(p.raw.extra.begin(), n_extra, row_.begin());
    double* e = row_.data() + n_extra;
    for (std::size_t k = 0; k < options_.estimators.size(); ++k, e += kColumnsPerEstimator) {
      const std::size_t j = where_[k];
      if (j >= p.estimators) {  // no longer running: empty fields
        std::fill_n(e, kColumnsPerEstimator, kNaN);
        continue;
      }
      const Quatd& q = p.q_earth_sensor[j];
      const SampleDiagnostics& d = p.diag[j];
      e[0] = q.w, e[1] = q.x, e[2] = q.y, e[3] = q.z;
      for (std::size_t a = 0; a < 3; ++a) e[4 + a] = float_as_decimal(d.gyr_bias_radps[a]);
      e[7] = d.rest ? 1.0 : 0.0;
      e[8] = d.acc_rejected() ? 1.0 : 0.0;
      e[9] = float_as_decimal(d.acc_norm_rel_error);
    }
    const std::span<const double> extra(row_);
    if (truth) {
      writer_.append_with_truth(s, {p.raw.truth_q_earth_sensor, p.raw.truth_pos_m}, extra);
    } else {
      writer_.append(s, extra);
    }
  }
  writer_.flush_if_due();
}

// ---------------------------------------------------------------------------------------------
// OrientationCsvSink

OrientationCsvSink::OrientationCsvSink(const std::string& path, std::size_t estimator,
                                       TrajectoryFormat format)
    : estimator_(estimator), format_(format), file_(std::make_unique<OutputFile>(path)) {
  buffer_ = format == TrajectoryFormat::Csv ? "time_s,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg\n"
                                            : std::string(trajectory_header(format));
}

OrientationCsvSink::~OrientationCsvSink() = default;

void OrientationCsvSink::on_samples(std::span<const ProcessedSample> samples) {
  for (const ProcessedSample& p : samples) {
    const Quatd& q = p.q_earth_sensor[estimator_];
    if (format_ != TrajectoryFormat::Csv) {
      const auto& b = p.diag[estimator_].gyr_bias_radps;
      TrajectoryRow row;
      row.time_s = p.raw.imu.time_s;
      row.q_earth_sensor = q;
      row.gyr_bias_radps = Vec3d(b[0], b[1], b[2]);
      append_trajectory_row(buffer_, format_, row);
      continue;
    }
    const auto e = to_deg(to_euler_zyx(q));
    // {} is the shortest representation that reads back to the same double.
    fmt::format_to(std::back_inserter(buffer_), "{},{},{},{},{},{},{},{}\n", p.raw.imu.time_s, q.w, q.x, q.y,
                   q.z, e.roll_deg, e.pitch_deg, e.yaw_deg);
  }
  if (buffer_.size() > (1U << 20U)) {
    file_->write(buffer_);
    buffer_.clear();
  }
}

void OrientationCsvSink::finish() {
  if (!file_) return;
  file_->write(buffer_);
  buffer_.clear();
  file_->commit();
  file_.reset();
}

// ---------------------------------------------------------------------------------------------
// OrientationMcapSink

OrientationMcapSink::OrientationMcapSink(const std::string& path, std::size_t estimator,
                                         std::int64_t time_origin_ns, std::string_view compression)
    : estimator_(estimator),
      writer_(std::make_unique<McapOrientationWriter>(path, time_origin_ns, "/imulab/orientation",
                                                      mcap::parse_compression(compression))) {}

OrientationMcapSink::~OrientationMcapSink() = default;

void OrientationMcapSink::on_samples(std::span<const ProcessedSample> samples) {
  for (const ProcessedSample& p : samples) writer_->add(p.raw.imu.time_s, p.q_earth_sensor[estimator_]);
}

void OrientationMcapSink::finish() {
  if (!writer_) return;
  writer_->commit();
  writer_.reset();
}

// ---------------------------------------------------------------------------------------------
// RecordingSink

RecordingSink::RecordingSink(const Source& source, std::string name, bool truth_q, bool truth_pos)
    : truth_q_(truth_q), truth_pos_(truth_pos) {
  rec_.source = std::move(name);
  rec_.meta = source.metadata();
  rec_.has_sequence = source.has_sequence();
  rec_.has_device_time = source.has_device_time();
  rec_.has_temperature = source.has_temperature();
  rec_.has_mag = source.has_mag();
  for (auto& n : source.extra_columns()) rec_.extra.push_back({std::move(n), {}});
}

void RecordingSink::on_samples(std::span<const ProcessedSample> samples) {
  for (const ProcessedSample& p : samples) {
    rec_.samples.push_back(p.raw.imu);
    if (truth_q_) rec_.truth_q_earth_sensor.push_back(p.raw.truth_q_earth_sensor);
    if (truth_pos_) rec_.truth_pos_m.push_back(p.raw.truth_pos_m);
    for (std::size_t c = 0; c < rec_.extra.size(); ++c)
      rec_.extra[c].values.push_back(c < p.raw.n_extra ? p.raw.extra[c]
                                                       : std::numeric_limits<double>::quiet_NaN());
  }
}

// ---------------------------------------------------------------------------------------------
// OrientationCollector, BroadErrorSink

void OrientationCollector::on_samples(std::span<const ProcessedSample> samples) {
  for (const ProcessedSample& p : samples) q_.push_back(p.q_earth_sensor[estimator_]);
}

void BroadErrorSink::on_samples(std::span<const ProcessedSample> samples) {
  for (const ProcessedSample& p : samples)
    if (p.raw.movement) rms_.add(p.q_earth_sensor[estimator_], p.raw.truth_q_earth_sensor);
}

namespace {
constexpr double kDeg = 180.0 / std::numbers::pi;
}
double BroadErrorSink::inclination_deg() const { return kDeg * rms_.inclination_rad(); }
double BroadErrorSink::heading_deg() const { return kDeg * rms_.heading_rad(); }
double BroadErrorSink::total_deg() const { return kDeg * rms_.total_rad(); }

}  // namespace imulab::host
