// Allan deviation of inertial sensor axes (IEEE Std 952-1997, annex C): overlapping estimator on
// log-spaced cluster times, and the noise terms read off the curve with their fit ranges — white noise
// (slope −½), bias instability (the flat floor) and random walk (slope +½). Exports the figures in the
// form Kalibr and imu_utils users expect (imu.yaml).
#pragma once

#include <array>
#include <span>
#include <string>
#include <vector>

#include "imulab/core/imu_sample.hpp"

namespace imulab::host {

struct AllanCurve {
  std::vector<double> tau_s;  // s, cluster times
  std::vector<double> adev;   // unit, overlapping Allan deviation
  std::vector<double> error;  // unit, 1σ of the estimate ≈ adev / √(2(N/m − 1)) (IEEE 952 C.2)
};

// Overlapping ADEV of a rate sampled at rate_hz, m = 1 … N/max_fraction on `points_per_decade` log steps.
AllanCurve overlapping_adev(std::span<const double> rate, double rate_hz, int points_per_decade = 10,
                            double max_fraction = 0.1);

// A noise term and where on the curve it was read.
struct NoiseTerm {
  double value = 0.0;                       // see the field comments of AllanResult
  double tau_min_s = 0.0, tau_max_s = 0.0;  // fit range
  std::size_t points = 0;                   // curve points used (0: not observable, value is a bound)
  bool bound = false;                       // true: upper bound only
};

struct AxisNoise {
  AllanCurve curve;
  NoiseTerm white;  // N: unit/√Hz as the datasheet (one-sided PSD) = √2·σ(1 s) on the −½ line
  // B: unit, √C / √(2 ln 2 / π) = √C / 0.664, C the constant of the weighted least-squares fit
  // σ²(τ) = N²/τ + C + K²τ/3 over τ ≥ 1 s (docs/calibration.md); the minimum / 0.664 when too short.
  NoiseTerm bias_instability;
  NoiseTerm random_walk;  // K: unit/√s (= unit·√Hz / s), σ = K·√(τ/3) on the +½ line
  double arw = 0.0;       // σ(τ = 1 s) on the −½ line: unit/√Hz, Kalibr's and imu_utils' noise density
  double floor = 0.0;     // unit, the curve's minimum (white noise, flicker and random walk together)
};

// Whether the board lay still, which every term read off the curves assumes. Two tests on the means
// of consecutive windows of kStillWindowS:
//   - Steps: half the mean square of the difference of consecutive window means is the Allan variance
//     at τ = window; on a still board the difference is the sensor's noise (white at τ = 1 s, where
//     flicker and random walk are far below it for a MEMS IMU), Gaussian with a σ read robustly off
//     the recording itself (1.4826 × the median |difference|, which a minority of moving windows does
//     not move). A difference beyond kStillSteps such σ on any axis (a chance of 1e-15 per test for
//     Gaussian noise) is a motion: a bump, a touch, the start or end of a turn.
//   - Tilt: a still board keeps gravity's direction in its frame, only the accelerometer's drift moves
//     the measured direction: the MPU-6050's zero-g output changes by ±35 mg over 0–70 °C (product
//     specification rev. 3.4, 6.2), 2° over the whole range and a fraction of a degree over a warm-up.
//     A window whose mean specific force lies more than kStillTiltDeg from the recording's mean
//     direction was turned; this also catches a recording that moves all along, whose steps set the
//     robust σ themselves.
inline constexpr double kStillWindowS = 1.0;  // s
inline constexpr double kStillSteps = 8.0;    // robust σ of the window-mean difference
inline constexpr double kStillTiltDeg = 2.0;  // deg
struct Stillness {
  std::size_t windows = 0;     // windows of kStillWindowS
  std::size_t steps = 0;       // consecutive windows whose means differ beyond kStillSteps σ
  double first_step_s = -1.0;  // s from the start, the end of the first such window; −1: none
  double max_tilt_deg = 0.0;   // deg, largest angle of a window's specific force to the mean's
  double max_tilt_s = -1.0;    // s from the start, the end of that window
  bool still() const { return steps == 0 && max_tilt_deg <= kStillTiltDeg; }
  std::string summary() const;  // what was found, for the warning; "" when still
};
// Both tests over the samples, in windows of kStillWindowS at rate_hz (Hz); allan_analysis runs it.
Stillness check_stillness(std::span<const ImuSampled> samples, double rate_hz);

struct AllanResult {
  double rate_hz = 0.0;
  double duration_s = 0.0;
  std::array<AxisNoise, 3> gyr, acc;  // rad/s and m/s² based units
  Stillness stillness;
};

// Both sensors, every axis. Throws CalibrationError for a recording too short (< 100 s) for any term.
AllanResult allan_analysis(std::span<const ImuSampled> samples, int points_per_decade = 10);

// Kalibr's imu.yaml (also read by imu_utils users): continuous-time noise densities and random walks,
// averaged over the axes, SI units.
std::string kalibr_imu_yaml(const AllanResult& r, const std::string& topic = "/imu0");

// The curves with their fitted lines, two plots (gyroscope, accelerometer), SVG.
void write_allan_plot(const std::string& path, const AllanResult& r);

}  // namespace imulab::host
