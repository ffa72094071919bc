#include "imulab/analysis/log_stats.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "imulab/core/mpu6050.hpp"

namespace imulab::host {

void LogStatsAccumulator::Running::add(double x) {
  ++n;
  const double d = x - mean;
  mean += d / double(n);
  m2 += d * (x - mean);
  lo = n == 1 ? x : std::min(lo, x);
  hi = n == 1 ? x : std::max(hi, x);
}

AxisStats LogStatsAccumulator::Running::result() const {
  if (n == 0) return {};
  return {lo, mean, hi, std::sqrt(m2 / double(n))};
}

LogStatsAccumulator::LogStatsAccumulator(const Recording& first)
    : has_sequence_(first.has_sequence), has_temperature_(first.has_temperature) {
  st_.nominal_rate_hz = first.nominal_rate_hz();
  if (const auto rate = recorded_rate_hz(first.meta, first.samples)) nominal_dt_s_ = 1.0 / *rate;
  st_.has_truth = first.has_truth();
  st_.has_movement = !first.movement.empty();
  // A value at full scale is at least the SI value of the largest positive word (32767 LSB) less
  // half an LSB; the negative end (−32768) lies beyond it.
  if (const auto range = first.meta.get_number("accel_range_g")) {
    const double lsb_per_g = 32768.0 / *range;
    acc_limit_mps2_ = (32767.0 - 0.5) / lsb_per_g * earth::kStandardGravity_mps2;
    st_.acc_saturated = std::array<std::size_t, 3>{};
  }
  if (const auto range = first.meta.get_number("gyro_range_dps")) {
    // The datasheet sensitivity (131, 65.5, 32.8, 16.4 LSB/(°/s)) sets the SI value of a word.
    double lsb_per_dps = 32768.0 / *range;
    for (auto r : mpu6050::kGyroRanges) {
      if (mpu6050::full_scale_dps(r) == *range) lsb_per_dps = mpu6050::gyro_sensitivity_lsb_per_dps(r);
    }
    gyr_limit_radps_ = (32767.0 - 0.5) / lsb_per_dps * (std::numbers::pi / 180.0);
    st_.gyr_saturated = std::array<std::size_t, 3>{};
  }
}

void LogStatsAccumulator::step(double prev_time_s, const ImuSampled& s, std::size_t index) {
  const double dt = s.time_s - prev_time_s;
  dt_.add(dt);
  if (dt < 0.0) ++st_.time_backwards;
  if (dt == 0.0) ++st_.time_repeated;
  Gap g{index, s.time_s, dt, 0, false};
  bool by_time = !has_sequence_;
  if (has_sequence_) {
    const auto lost = sequence_.lost();
    const auto restarts = sequence_.restarts();
    sequence_.add(s.sequence);
    g.missing = std::size_t(sequence_.lost() - lost);
    g.from_sequence = g.missing > 0;
    // Across a restart of the device's counter only the time can tell what was lost.
    by_time = sequence_.restarts() != restarts;
    st_.sequence_restarts += by_time ? 1U : 0U;
  }
  if (by_time && nominal_dt_s_ && dt > 1.5 * *nominal_dt_s_) {
    g.missing = std::size_t(std::llround(dt / *nominal_dt_s_)) - 1U;
  }
  if (g.missing > 0) {
    ++st_.gap_count;
    st_.missing_samples += g.missing;
    if (st_.gaps.size() < kListedGaps) st_.gaps.push_back(g);
  }
}

void LogStatsAccumulator::add(const Recording& chunk) {
  for (std::size_t i = 0; i < chunk.samples.size(); ++i) {
    const ImuSampled& x = chunk.samples[i];
    const std::size_t index = st_.samples++;
    if (last_time_s_) {
      step(*last_time_s_, x, index);
    } else {
      first_time_s_ = x.time_s;
      if (has_sequence_) sequence_.add(x.sequence);
    }
    last_time_s_ = x.time_s;
    for (std::size_t k = 0; k < 3; ++k) {
      acc_[k].add(x.acc_sensor_mps2[int(k)]);
      gyr_[k].add(x.gyr_sensor_radps[int(k)]);
      if (acc_limit_mps2_ && std::abs(x.acc_sensor_mps2[int(k)]) >= *acc_limit_mps2_)
        ++(*st_.acc_saturated)[k];
      if (gyr_limit_radps_ && std::abs(x.gyr_sensor_radps[int(k)]) >= *gyr_limit_radps_)
        ++(*st_.gyr_saturated)[k];
    }
    if (has_temperature_ && std::isfinite(x.temperature_c)) temperature_.add(x.temperature_c);
    if (chunk.has_mag) {
      const auto& m = x.mag_sensor_uT;
      has_mag_ = true;
      for (std::size_t k = 0; k < 3; ++k) {
        if (std::isfinite(m[int(k)])) mag_[k].add(m[int(k)]);
      }
    }
    if (i < chunk.truth_q_earth_sensor.size()) {
      const auto& q = chunk.truth_q_earth_sensor[i];
      if (std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z))
        ++st_.truth_valid;
    }
    if (i < chunk.movement.size() && chunk.movement[i] != 0) ++st_.movement_samples;
  }
}

LogStats LogStatsAccumulator::result() const {
  LogStats st = st_;
  if (st.samples == 0) return st;
  st.duration_s = *last_time_s_ - *first_time_s_;
  st.rate_hz = st.duration_s > 0.0 ? double(st.samples - 1) / st.duration_s : 0.0;
  if (dt_.n > 0) {
    const auto r = dt_.result();
    st.dt_mean_s = r.mean;
    st.dt_std_s = r.std;
    st.dt_min_s = r.min;
    st.dt_max_s = r.max;
  }
  for (std::size_t k = 0; k < 3; ++k) {
    st.acc_mps2[k] = acc_[k].result();
    st.gyr_radps[k] = gyr_[k].result();
  }
  if (has_temperature_) st.temperature_c = temperature_.result();
  if (has_mag_) st.mag_uT = std::array<AxisStats, 3>{mag_[0].result(), mag_[1].result(), mag_[2].result()};
  return st;
}

LogStats compute_stats(const Recording& rec) {
  LogStatsAccumulator acc(rec);
  acc.add(rec);
  return acc.result();
}

}  // namespace imulab::host
