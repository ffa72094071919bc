// A recording's sensor ranges, read from its metadata, and their use by the estimators: the input
// limits (core estimator.hpp InputLimits) and the accelerometer saturation check `acc_sat_mps2`.
//
// The ranges are in the metadata of the imulab firmware's device info (`record`, `serve`), of
// `imulab simulate`'s logs, of files and text streams in raw MPU6050 words (io state_word_ranges):
// `accel_range_g` (g) and `gyro_range_dps` (°/s), the chip's full scale. Other recordings (BROAD,
// CSVs in SI units) say nothing: the core's defaults, which no consumer MEMS IMU can exceed, stay.
//   - The input limits become the full scale × kRangeMargin: no sample of the chip can lie beyond it,
//     even after a calibration (whose scale and bias corrections of a real chip stay within a few % of
//     the full scale, the MPU-6050's tolerances: sensitivity ±3 %, zero-rate output ±20 °/s, zero-g
//     ±150 mg), while a corrupt sample is rejected and counted like a NaN.
//   - acc_sat_mps2 becomes the full scale × kAccSatFraction, in the estimators whose default is 0 (no
//     check) and whose user did not set it: a saturated axis says nothing about gravity's direction
//     (5 s at ±2 g left eskf 7.5° off 10 s later). Below the full scale so that a raw full-scale word
//     (32767/32768 of the range) still counts after a calibration has scaled it down by the chip's
//     ±3 % sensitivity tolerance (0.97 × 32767/32768 > 0.96). The thesis filters keep their own 19.6 m/s².
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "imulab/core/estimators/estimator.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

inline constexpr double kRangeMargin = 1.5;      // 1, input limit / full scale
inline constexpr double kAccSatFraction = 0.96;  // 1, acc_sat_mps2 / full scale

struct SensorRange {
  std::optional<double> acc_full_scale_mps2;   // m/s², from accel_range_g
  std::optional<double> gyr_full_scale_radps;  // rad/s, from gyro_range_dps
  std::string source;  // e.g. "accel ±2 g, gyro ±250 °/s"; why a value was ignored; "" when none
  bool operator==(const SensorRange&) const = default;
};

// The ranges the metadata states; a value that is not a positive finite number is left out (the
// source says so).
SensorRange sensor_range(const Metadata& meta);

// The core's default limits, narrowed to full scale × kRangeMargin for each range known.
est::InputLimits<double> input_limits_for(const SensorRange& range);

// Whether `estimator`'s acc_sat_mps2 follows the recording's accelerometer range: it has the
// parameter, its default is 0 (off), and `params` (what the user gave) does not set it.
bool follows_acc_range(std::string_view estimator, std::span<const ParamValue> params);

// Applies `range` to `estimator` (state kept): its input limits (input_limits_for), and, when
// `follow_acc_sat`, acc_sat_mps2 = full scale × kAccSatFraction (the default when the range is not
// known). Returns a note for stderr, "" when the metadata states no range. `filter` and the live
// pipeline both apply the ranges through this.
std::string apply_sensor_range(AnyEstimator& estimator, const SensorRange& range, bool follow_acc_sat);

}  // namespace imulab::host
