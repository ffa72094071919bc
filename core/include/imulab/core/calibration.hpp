// Applying a sensor calibration: bias, scale, misalignment, nonlinearity and a temperature model per
// sensor triad. The same code runs on the host (every command given --calibration) and on the firmware,
// so: header only, Scalar = float or double, no heap, no exceptions, no I/O.
//
// Model of one triad (unit = m/s² for the accelerometer, rad/s for the gyroscope), raw reading y at the
// die temperature T, ΔT = T − reference_c:
//     b(T) = bias + bias_tc·ΔT + bias_tc_above_knee ∘ max(0, T − knee_c)          (per axis)
//     u    = correction · (y − b(T))            correction = T·K of imu_tk (misalignment · scale)
//     u_i ← u_i · negative_scale_i   if u_i < 0 (the thesis' piecewise three-point correction; 1 = off)
//     x_i solves x + cubic_i·x³ = u_i              (the chip's y = x + k·x³; two Newton steps; 0 = off)
// The magnetometer (µT, in the accelerometer's axes) has its own, simpler model: hard iron h (an offset
// the board's magnetised parts add, µT) and soft iron (the field its ferrous parts bend: a symmetric
// matrix near identity), corrected as
//     m = soft_iron · (y − hard_iron)               (Fusion's S·(u − h); MATLAB magcal's (y − b)·A)
// on samples that carry a reading (ImuSample::has_mag()).
// And then, for every sensor, the chip's mounting on its board:
//     x_board = board_from_sensor · x                (a rotation; identity and skipped unless measured)
// The triad model fixes the sensor's own frame (imu_tk's: the accelerometer's x axis, its xy plane), not
// the board's: a chip soldered 1° off, or an accelerometer whose axes lean against the package, reads
// its tilt against the board as a tilt of the board. Both sensors of one die share the mounting, so
// the one rotation (measured with the accelerometer, host: calibrate mounting) turns them both.
// The host fits it (imulab::host::calibration); this header only evaluates it.
#pragma once

#include <cmath>
#include <cstdint>

#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"

namespace imulab {

template <typename Scalar>
struct TriadCalibration {
  Vec3<Scalar> bias = Vec3<Scalar>::Zero();            // unit, raw reading at rest at reference_c
  Mat3<Scalar> correction = Mat3<Scalar>::Identity();  // 1, maps bias-free raw to true (T·K)
  Vec3<Scalar> negative_scale = Vec3<Scalar>::Ones();  // 1, extra factor for the negative half (three-point)
  Vec3<Scalar> cubic = Vec3<Scalar>::Zero();           // 1/unit², k of the nonlinearity y = x + k·x³
  Vec3<Scalar> bias_tc = Vec3<Scalar>::Zero();         // unit/K, bias slope about reference_c
  Vec3<Scalar> bias_tc_above_knee = Vec3<Scalar>::Zero();      // unit/K, extra slope above knee_c
  Vec3<Scalar> knee_c = Vec3<Scalar>::Constant(Scalar(1000));  // °C, per axis; far away = no knee
  Scalar reference_c = Scalar(25);                             // °C, temperature the bias refers to
};

// The magnetometer's hard and soft iron (µT). soft_iron is symmetric positive definite (the ellipsoid
// fit's; a file is validated on load).
template <typename Scalar>
struct MagCalibration {
  Vec3<Scalar> hard_iron_uT = Vec3<Scalar>::Zero();   // µT, subtracted from the raw reading
  Mat3<Scalar> soft_iron = Mat3<Scalar>::Identity();  // 1, maps the offset-free reading to the field
};

// Temperature range over which a temperature model was fitted; outside it apply() flags the sample.
template <typename Scalar>
struct TemperatureRange {
  bool has_model = false;    // false: no temperature terms (bias_tc etc. are zero), no range check
  Scalar min_c = Scalar(0);  // °C
  Scalar max_c = Scalar(0);  // °C
};

template <typename Scalar>
struct Calibration {
  TriadCalibration<Scalar> acc;  // m/s²
  TriadCalibration<Scalar> gyr;  // rad/s
  TemperatureRange<Scalar> temperature;
  bool apply_acc = true;  // false: accelerometer passes through untouched
  bool apply_gyr = true;  // false: gyroscope passes through untouched
  MagCalibration<Scalar> mag;
  bool apply_mag = false;  // false: the magnetometer passes through untouched
  // 1, a rotation: a vector in the sensor's (calibrated) axes to the board's; applied to every sensor
  // after its own correction when apply_mounting (even to a sensor whose correction is not applied):
  // the magnetometer reads in the accelerometer's axes, so it turns with them.
  Mat3<Scalar> board_from_sensor = Mat3<Scalar>::Identity();
  bool apply_mounting = false;
};

using Calibrationf = Calibration<float>;
using Calibrationd = Calibration<double>;

// What apply() did with a sample.
enum class CalibrationStatus : std::uint8_t {
  Ok,                     // calibrated
  TemperatureOutOfRange,  // calibrated, but T lies outside the fitted range (model extrapolated)
  TemperatureUnknown,     // calibrated at reference_c: the sample carries no temperature (NaN)
};

// Bias of one triad at temperature t_c (°C).
template <typename Scalar>
constexpr Vec3<Scalar> bias_at(const TriadCalibration<Scalar>& c, Scalar t_c) {
  Vec3<Scalar> b = c.bias + c.bias_tc * (t_c - c.reference_c);
  for (int i = 0; i < 3; ++i) {
    const Scalar above = t_c - c.knee_c[i];
    if (above > Scalar(0)) b[i] += c.bias_tc_above_knee[i] * above;
  }
  return b;
}

// The true value for a raw reading y at temperature t_c.
template <typename Scalar>
constexpr Vec3<Scalar> apply_triad(const TriadCalibration<Scalar>& c, const Vec3<Scalar>& y, Scalar t_c) {
  Vec3<Scalar> u = c.correction * (y - bias_at(c, t_c));
  for (int i = 0; i < 3; ++i) {
    if (u[i] < Scalar(0)) u[i] *= c.negative_scale[i];
    if (c.cubic[i] != Scalar(0)) {
      // Newton on f(x) = x + k·x³ − u from x = u: |k·x²| ≤ 1e-2 for any real chip, so two steps leave
      // an error of order k³·x⁷ (below 1e-9 of full scale).
      Scalar x = u[i];
      for (int it = 0; it < 2; ++it) {
        const Scalar d = Scalar(1) + Scalar(3) * c.cubic[i] * x * x;
        if (!(d > Scalar(0.5))) break;  // outside any plausible chip: leave the linear result
        x -= (x + c.cubic[i] * x * x * x - u[i]) / d;
      }
      u[i] = x;
    }
  }
  return u;
}

// Calibrates a sample in place. A NaN temperature uses the reference temperature (and says so when a
// temperature model exists); NaN readings stay NaN (an estimator's input check skips them).
template <typename Scalar>
constexpr CalibrationStatus apply(const Calibration<Scalar>& cal, ImuSample<Scalar>& s) {
  CalibrationStatus status = CalibrationStatus::Ok;
  Scalar t_acc = cal.acc.reference_c;
  Scalar t_gyr = cal.gyr.reference_c;
  if (std::isnan(s.temperature_c)) {
    if (cal.temperature.has_model) status = CalibrationStatus::TemperatureUnknown;
  } else {
    t_acc = t_gyr = s.temperature_c;
    if (cal.temperature.has_model &&
        (s.temperature_c < cal.temperature.min_c || s.temperature_c > cal.temperature.max_c)) {
      status = CalibrationStatus::TemperatureOutOfRange;
    }
  }
  if (cal.apply_acc) s.acc_sensor_mps2 = apply_triad(cal.acc, s.acc_sensor_mps2, t_acc);
  if (cal.apply_gyr) s.gyr_sensor_radps = apply_triad(cal.gyr, s.gyr_sensor_radps, t_gyr);
  const bool mag = s.has_mag();  // NaN (no reading with this sample) stays NaN
  if (cal.apply_mag && mag) s.mag_sensor_uT = cal.mag.soft_iron * (s.mag_sensor_uT - cal.mag.hard_iron_uT);
  if (cal.apply_mounting) {
    s.acc_sensor_mps2 = cal.board_from_sensor * s.acc_sensor_mps2;
    s.gyr_sensor_radps = cal.board_from_sensor * s.gyr_sensor_radps;
    if (mag) s.mag_sensor_uT = cal.board_from_sensor * s.mag_sensor_uT;
  }
  return status;
}

}  // namespace imulab
