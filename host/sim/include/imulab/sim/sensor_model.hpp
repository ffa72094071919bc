// The MPU6050's error model: parameters of a population of chips (SensorModel) and one chip drawn
// from it (Chip). Every term can be switched off by a zero. docs/simulator.md lists each term with its
// source (MPU-6000/MPU-6050 Product Specification rev 3.4, tables 6.1 and 6.2, and the thesis).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "imulab/core/types.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host::sim {

using Mat3d = Mat3<double>;

// Error terms of one three-axis sensor. "unit" is rad/s for the gyroscope and m/s² for the
// accelerometer. A "limit" is a datasheet tolerance (±): the chip's value is drawn from N(0, (limit/3)²)
// cut at ±limit, i.e. the tolerance is taken as 3σ. Zero switches the term off.
struct SensorErrorParams {
  double noise_density = 0.0;  // unit/√Hz, white noise; per sample σ = N·√(fs/2) (before the DLPF)
  Vec3d bias_limit = Vec3d::Zero();  // unit, turn-on bias at 25 °C, per axis
  double bias_instability = 0.0;     // unit, B of the flicker floor (Allan deviation floor ≈ 0.664·B)
  double bias_instability_tau_min_s = 1.0;     // s, shortest Gauss–Markov time constant
  double bias_instability_tau_max_s = 1000.0;  // s, longest; terms log-spaced in between
  int bias_instability_terms = 4;              // number of first-order Gauss–Markov processes (≥ 2)
  double random_walk = 0.0;                    // unit/√s, bias random walk: K·√dt·n per step
  double bias_tc_limit = 0.0;                  // unit/K, bias temperature coefficient about 25 °C
  double knee_c = 42.0;                        // °C, above it the extra slope below adds
  double bias_tc_above_knee_limit = 0.0;       // unit/K, extra slope above knee_c
  double scale_limit = 0.0;                    // fraction, scale-factor error at 25 °C
  double scale_tc_limit = 0.0;                 // 1/K, scale-factor temperature coefficient
  double cross_axis_limit = 0.0;               // fraction, each off-diagonal of the misalignment matrix
  double nonlinearity = 0.0;  // fraction of full scale: cubic y = x + k·x³, k = 4·NL/FS², drawn in ±NL
  double g_sensitivity_limit = 0.0;  // gyroscope only: (rad/s) per (m/s²), each element of the 3×3
};

// A magnetometer beside the IMU (an AK8963 as on an MPU9250), its axes those of the accelerometer (the
// driver has turned its own: on the MPU9250 the AK8963's x and y are swapped and z inverted). It reads
// m = S·(B + noise) + h, quantised and clipped, at its own rate; between readings the samples carry
// none (NaN). S is the board's soft iron (symmetric, near identity), h its hard iron (µT).
struct MagErrorParams {
  bool present = false;      // false: no magnetometer (every MPU6050 model; the outputs stay as they were)
  double rate_hz = 100.0;    // Hz, output data rate (AK8963 continuous measurement mode 2)
  double noise_uT = 0.0;     // µT, white noise σ per axis and reading
  double lsb_uT = 0.0;       // µT, quantisation step (16-bit output: 0.15 µT/LSB); 0 = none
  double range_uT = 4912.0;  // µT, ±full scale where the output clips (32760 LSB)
  Vec3d hard_iron_limit_uT = Vec3d::Zero();  // µT, board's hard iron per axis (3σ, as every "limit")
  double soft_iron_scale_limit = 0.0;        // fraction, each diagonal element of S − I
  double soft_iron_cross_limit = 0.0;        // fraction, each off-diagonal element (S symmetric)
};

// A population of chips plus the behaviour of the digital side.
struct SensorModel {
  std::string name = "custom";
  SensorErrorParams gyr, acc;
  double temp_offset_limit_c = 0.0;  // °C, error of the on-chip temperature sensor (drawn, 3σ)
  bool quantise = true;          // round to the range's LSB and clip at int16; false: measured = value itself
  bool dlpf = true;              // apply the DLPF setting (2nd-order Butterworth) when below Nyquist
  double time_jitter_s = 0.0;    // s, σ of the host receive time about the true time
  double clock_drift_ppm = 0.0;  // ppm, device clock error: its µs counter runs this much fast
  double drop_probability = 0.0;  // per sample; a dropped sample leaves a gap in the sequence
  bool thesis_unit = false;       // after drawing, pin the x-axis offsets to the thesis' figures
  MagErrorParams mag;             // the magnetometer, if the board has one
};

// The named models: "ideal", "mpu6050", "thesis-unit", "mpu6050-calibrated", "tactical", and with a
// magnetometer (an MPU9250: the MPU6050's gyro and accelerometer with an AK8963) "mpu9250-ideal" and
// "mpu9250-datasheet". Throws
// std::invalid_argument otherwise.
SensorModel named_model(std::string_view name);
const std::vector<std::string>& named_model_names();

// A model as JSON text (every field, SI units) and back; errors name the file and the field.
// `indent` < 0 gives one line (for metadata).
std::string model_to_json(const SensorModel& model, int indent = 2);
SensorModel parse_model_json(std::string_view text, const std::string& file);

// The drawn parameters of one sensor of one chip (unit as above).
struct SensorChip {
  Vec3d bias = Vec3d::Zero();                // unit, at 25 °C
  Vec3d bias_tc = Vec3d::Zero();             // unit/K
  Vec3d bias_tc_above_knee = Vec3d::Zero();  // unit/K, added above knee_c
  double knee_c = 42.0;                      // °C
  Vec3d scale = Vec3d::Zero();               // fraction (measured = (1 + scale)·true)
  Vec3d scale_tc = Vec3d::Zero();            // 1/K
  Mat3d misalignment = Mat3d::Zero();        // off-diagonal cross-axis terms, diagonal 0
  Vec3d nonlinearity = Vec3d::Zero();        // signed fraction of full scale (k = 4·NL/FS²)
  Mat3d g_sensitivity = Mat3d::Zero();       // gyroscope: (rad/s)/(m/s²), times specific force
};
// The drawn magnetometer of one board.
struct MagChip {
  Vec3d hard_iron_uT = Vec3d::Zero();   // µT
  Mat3d soft_iron = Mat3d::Identity();  // 1, symmetric
};
struct Chip {
  SensorChip gyr, acc;
  double temp_offset_c = 0.0;  // °C, added to the true die temperature by the on-chip sensor
  MagChip mag;                 // drawn (its own stream) only when the model has a magnetometer
};

// The reference temperature of biases, scale factors and their coefficients.
inline constexpr double kReferenceTemperatureC = 25.0;

// Draws a chip: the same seed gives the same chip whatever the scenario or the model's switches (all
// parameters are drawn every time, in a fixed order, from the seed's own stream, then scaled).
// `chip_index` picks one of several chips on one board (redundant IMUs): each index has its own
// sub-stream; index 0 is the single chip of every earlier run.
Chip draw_chip(const SensorModel& model, std::uint64_t seed, std::uint32_t chip_index = 0);

// Writes the chip into metadata as chip_* keys (one-line JSON arrays, SI units; chip_mag_* only with a
// magnetometer), and reads it back (the magnetometer's keys when present).
void write_chip_metadata(const Chip& chip, Metadata& meta);
Chip read_chip_metadata(const Metadata& meta);  // throws InputError for a missing or bad key

}  // namespace imulab::host::sim
