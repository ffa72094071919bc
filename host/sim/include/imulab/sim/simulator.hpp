// The simulated MPU6050: a scenario's motion truth through one drawn chip's error model, one sample at
// a time (Simulator::next, no allocation per sample) or all at once (simulate). The same generator
// feeds the command line, the tests and, later, a pseudo-terminal board and the dashboard.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "imulab/core/mpu6050.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/sim/motion.hpp"
#include "imulab/sim/random.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"

namespace imulab::host::sim {

// Settings of one run (what a board's firmware would configure, plus the seed).
struct SimConfig {
  double rate_hz = 200.0;  // Hz, output data rate (the thesis streamed at ~100–200 Hz)
  std::uint64_t seed = 1;  // draws the chip (its own stream) and the noise (another)
  mpu6050::AccelRange accel_range = mpu6050::AccelRange::G2;   // ±2 g, the thesis' setting
  mpu6050::GyroRange gyro_range = mpu6050::GyroRange::Dps250;  // ±250 °/s, the thesis' setting
  int dlpf_cfg = 0;                    // DLPF_CFG 0..6 (mpu6050::kDlpf); applied when below Nyquist
  std::optional<bool> earth_rate;      // unset: the scenario's setting
  std::optional<double> latitude_deg;  // °, unset: the scenario's
  // Redundant IMUs (the thesis' outlook): `chips` chips of the model on one board, fused into one
  // stream by RedundantSimulator / simulate(); `chip_index` is the chip a Simulator models (its own chip
  // and noise sub-streams of the seed; 0 is the single chip of every earlier run).
  int chips = 1;
  std::uint32_t chip_index = 0;
};

// The scenario's full-scale ranges (Scenario::accel_range_g, gyro_range_dps), where it states them.
void apply_ranges(const Scenario& scenario, SimConfig& config);

// Second-order Butterworth low-pass by the bilinear transform, prewarped at the cut-off (−3 dB at fc
// exactly). Transposed direct form II.
class Butterworth2 {
 public:
  Butterworth2() = default;  // pass-through
  Butterworth2(double cutoff_hz, double rate_hz);
  double step(double x) {
    const double y = b0_ * x + z1_;
    z1_ = b1_ * x - a1_ * y + z2_;
    z2_ = b2_ * x - a2_ * y;
    return y;
  }
  void prime(double x);  // state of a long run at constant input x (no start-up transient)
  // Group delay at 0 Hz in samples: Σk·b_k/Σb_k − Σk·a_k/Σa_k (the derivative of the phase of H(e^jω)).
  double dc_group_delay_samples() const;

 private:
  double b0_ = 1.0, b1_ = 0.0, b2_ = 0.0, a1_ = 0.0, a2_ = 0.0;
  double z1_ = 0.0, z2_ = 0.0;
};

// One sample: what the host sees, what the board sent, and the truth.
struct SimSample {
  ImuSampled measured;    // SI, the raw words converted back (ideal model: the truth itself)
  mpu6050::RawWords raw;  // the 7 words of registers 0x3B..0x48
  Quatd true_q_earth_sensor = Quatd::identity();
  Vec3d true_gyr_sensor_radps = Vec3d::Zero();  // ideal gyro: body rate over [t_k−1, t_k], + earth rate
  Vec3d true_acc_sensor_mps2 = Vec3d::Zero();   // specific force Rᵀ(a − g_E) at t_k
  Vec3d true_pos_earth_m = Vec3d::Zero();
  Vec3d true_vel_earth_mps = Vec3d::Zero();
  double true_temperature_c = 25.0;
  double true_time_s = 0.0;  // s, true time of the sample (host time_s adds the jitter)
  // With a magnetometer (SensorModel::mag.present), at every sample, reading or not:
  Vec3d true_mag_sensor_uT = Vec3d::Zero();  // µT, the earth's undisturbed field in the sensor frame
  double true_mag_disturbance_uT = 0.0;      // µT, |local field − earth's field| at the board
  bool true_mag_disturbed = false;           // a scheduled disturbance is active (start ≤ t < end)
};

class Simulator {
 public:
  // Draws the chip from config.seed. Throws std::invalid_argument / InputError for bad settings.
  Simulator(const Scenario& scenario, const SensorModel& model, const SimConfig& config);
  // With a given chip (e.g. read back from a log's metadata).
  Simulator(const Scenario& scenario, const SensorModel& model, const Chip& chip, const SimConfig& config);

  // The next sample that is not dropped, or nullopt at the end of the scenario.
  std::optional<SimSample> next();

  std::size_t total_ticks() const { return n_; }  // samples of the run, dropped ones included
  std::size_t ticks_done() const { return k_; }
  double duration_s() const { return motion_.duration_s(); }
  double gravity_mps2() const { return g_; }
  const Chip& chip() const { return chip_; }
  const SensorModel& model() const { return model_; }
  const SimConfig& config() const { return config_; }
  bool dlpf_applied() const { return dlpf_applied_; }
  // Run description for a log: sensor, model, seed, scenario, rate, ranges, DLPF and the chip_* keys.
  Metadata metadata() const;

 private:
  static constexpr int kMaxTerms = 16;
  struct Coeffs {  // derived once from the model and the config
    double white_sigma = 0.0;
    int terms = 0;
    std::array<double, kMaxTerms> gm_phi{}, gm_drive{};
    double rw_step = 0.0;
    Vec3d nl_k = Vec3d::Zero();  // 1/unit²
  };
  struct State {  // per sensor, copyable
    std::array<Vec3d, kMaxTerms> gm{};
    Vec3d rw = Vec3d::Zero();
    std::array<Butterworth2, 3> lp{};
    bool primed = false;
  };
  void sense_mag(SimSample& s, const MotionState& now);
  Vec3d sense(const SensorChip& chip, const SensorErrorParams& p, const Coeffs& c, State& s,
              const Vec3d& truth, double temp_c, const Vec3d* g_term);
  void setup(const Scenario& scenario);

  SensorModel model_;
  SimConfig config_;
  Chip chip_;
  Motion motion_;
  std::string scenario_name_;
  bool foot_ = false;  // the scenario has strides: metadata says mount: foot
  TemperatureProfile temperature_;
  double g_ = earth::kStandardGravity_mps2;
  Vec3d g_earth_ = Vec3d::Zero();
  Vec3d earth_rate_enu_ = Vec3d::Zero();
  bool earth_rate_on_ = false;
  double dt_nominal_ = 0.0, dt_true_ = 0.0;
  double rate_true_hz_ = 0.0;  // Hz, 1 / dt_true_
  std::size_t n_ = 0, k_ = 0, hint_ = 0;
  MotionState prev_state_;  // state at t_k−1 (before the first sample: the start, at rest)
  Coeffs gyr_c_, acc_c_;
  State gyr_s_, acc_s_;
  bool dlpf_applied_ = false;
  Rng noise_, timing_;
  // The magnetometer (its own noise stream: the IMU's draws do not change with it).
  bool mag_on_ = false;
  Vec3d mag_field_enu_uT_ = Vec3d::Zero();
  std::vector<MagDisturbance> mag_disturbances_;
  std::int64_t mag_tick_ = -1;  // the last magnetometer period that gave a reading
  Rng mag_noise_;
};

// Several chips of one model on one board, read at the same instants and fused into one stream by
// the mean of their SI outputs (each chip quantised on its own, as real chips are): independent noise
// falls as 1/√N. The motion, timing and dropped samples are the board's, common to all chips; the raw
// words are the rounded mean words; the truth is the board's. With chips = 1 it is the Simulator.
class RedundantSimulator {
 public:
  RedundantSimulator(const Scenario& scenario, const SensorModel& model, const SimConfig& config);
  std::optional<SimSample> next();
  std::size_t total_ticks() const { return sims_.front().total_ticks(); }
  std::size_t ticks_done() const { return sims_.front().ticks_done(); }
  double duration_s() const { return sims_.front().duration_s(); }
  std::size_t chips() const { return sims_.size(); }
  const Simulator& chip_simulator(std::size_t i) const { return sims_.at(i); }
  // The first chip's metadata (its chip_* keys); with several chips also `chips` and `fusion`.
  Metadata metadata() const;

 private:
  std::vector<Simulator> sims_;
};

// Names of the extra columns simulate() adds, in order: raw words acc_x_lsb..gyr_z_lsb, temp_lsb; truth
// true_gyr_*_radps, true_acc_*_mps2, true_vel_*_mps, true_temp_c.
inline constexpr std::size_t kSimExtraColumns = 17;
const std::array<std::string, kSimExtraColumns>& sim_extra_column_names();
void sim_extra_values(const SimSample& s, std::span<double, kSimExtraColumns> out);

// With a magnetometer, after those: true_mag_x_uT, true_mag_y_uT, true_mag_z_uT (the earth's field in
// the sensor frame), true_mag_disturbance_uT, true_mag_disturbed (1 while a disturbance is scheduled).
inline constexpr std::size_t kSimMagExtraColumns = 5;
const std::array<std::string, kSimMagExtraColumns>& sim_mag_extra_column_names();
void sim_mag_extra_values(const SimSample& s, std::span<double, kSimMagExtraColumns> out);

// Runs the whole scenario (config.chips chips, fused) into a Recording (samples, truth orientation and
// position, the extra columns, metadata). `progress(done, total)` is called every few thousand ticks if
// given.
Recording simulate(const Scenario& scenario, const SensorModel& model, const SimConfig& config,
                   const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace imulab::host::sim
