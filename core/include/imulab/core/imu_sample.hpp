// One inertial measurement in SI units, as every source (device, simulator, log, dataset) delivers it.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "imulab/core/types.hpp"

namespace imulab {

template <typename Scalar>
struct ImuSample {
  double time_s{0.0};                                   // s, host time from the start of the stream
  Vec3<Scalar> acc_sensor_mps2{Vec3<Scalar>::Zero()};   // m/s², specific force, sensor frame
  Vec3<Scalar> gyr_sensor_radps{Vec3<Scalar>::Zero()};  // rad/s, angular rate, sensor frame
  Scalar temperature_c{std::numeric_limits<Scalar>::quiet_NaN()};  // °C, die temperature; NaN = unknown
  std::uint32_t sequence{0};        // device sequence number (wraps); gaps show lost samples
  std::uint64_t device_time_us{0};  // µs, device clock at the sample
  // µT, magnetic flux density, sensor frame (the accelerometer's axes). A magnetometer runs slower
  // than the IMU and many boards have none: NaN in every component means no new magnetometer
  // reading came with this sample, and estimators then run on gyro and accelerometer alone.
  Vec3<Scalar> mag_sensor_uT{Vec3<Scalar>::Constant(std::numeric_limits<Scalar>::quiet_NaN())};
  bool has_mag() const { return !std::isnan(mag_sensor_uT.x()); }
};

using ImuSampled = ImuSample<double>;
using ImuSamplef = ImuSample<float>;

}  // namespace imulab
