// The simulated MPU6050, sample by sample (docs/simulator.md).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "imulab/core/quaternion.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::host::sim {

Butterworth2::Butterworth2(double fc, double fs) {
  const double k = std::tan(std::numbers::pi * fc / fs);
  const double k2 = k * k;
  const double norm = 1.0 / (1.0 + std::numbers::sqrt2 * k + k2);
  b0_ = k2 * norm;
  b1_ = 2.0 * b0_;
  b2_ = b0_;
  a1_ = 2.0 * (k2 - 1.0) * norm;
  a2_ = (1.0 - std::numbers::sqrt2 * k + k2) * norm;
}

void Butterworth2::prime(double x) {
  // Steady state of the transposed form at y = x (unit DC gain: b0 + b1 + b2 = 1 + a1 + a2).
  z2_ = (b2_ - a2_) * x;
  z1_ = (b1_ - a1_) * x + z2_;
}

double Butterworth2::dc_group_delay_samples() const {
  return (b1_ + 2.0 * b2_) / (b0_ + b1_ + b2_) - (a1_ + 2.0 * a2_) / (1.0 + a1_ + a2_);
}

namespace {

double gravity_for(const Scenario& sc, const SimConfig& cfg) {
  EarthModel e = sc.earth;
  if (cfg.latitude_deg) e.latitude_deg = cfg.latitude_deg;
  return gravity_mps2(e);
}

}  // namespace

Simulator::Simulator(const Scenario& scenario, const SensorModel& model, const SimConfig& config)
    : Simulator(scenario, model, draw_chip(model, config.seed, config.chip_index), config) {}

Simulator::Simulator(const Scenario& scenario, const SensorModel& model, const Chip& chip,
                     const SimConfig& config)
    : model_(model),
      config_(config),
      chip_(chip),
      motion_((validate(scenario, scenario.name), scenario), config.seed, gravity_for(scenario, config)),
      noise_(config.seed, Stream::Noise, config.chip_index),
      timing_(config.seed, Stream::Timing),
      mag_noise_(config.seed, Stream::MagNoise, config.chip_index) {
  setup(scenario);
}

void Simulator::setup(const Scenario& sc) {
  const SimConfig& c = config_;
  if (!(c.rate_hz > 0.0 && c.rate_hz <= 100000.0))
    throw std::invalid_argument(fmt::format("sample rate must be in (0, 100000] Hz (got {})", c.rate_hz));
  if (c.dlpf_cfg < 0 || c.dlpf_cfg > 6)
    throw std::invalid_argument(fmt::format("DLPF_CFG must be 0..6 (got {})", c.dlpf_cfg));
  if (c.latitude_deg && !(std::fabs(*c.latitude_deg) <= 90.0))
    throw std::invalid_argument(fmt::format("latitude must be within ±90° (got {})", *c.latitude_deg));
  for (const SensorErrorParams* p : {&model_.gyr, &model_.acc}) {
    if (p->bias_instability > 0.0 &&
        (p->bias_instability_terms < 2 || p->bias_instability_terms > kMaxTerms ||
         !(p->bias_instability_tau_max_s > p->bias_instability_tau_min_s &&
           p->bias_instability_tau_min_s > 0.0)))
      throw std::invalid_argument("bias instability needs 2..16 terms and 0 < tau_min < tau_max");
  }
  if (!(model_.drop_probability >= 0.0 && model_.drop_probability < 1.0))
    throw std::invalid_argument(
        fmt::format("drop probability must be in [0, 1) (got {})", model_.drop_probability));

  scenario_name_ = sc.name;
  foot_ = std::any_of(sc.segments.begin(), sc.segments.end(),
                      [](const Segment& g) { return g.type == SegmentType::Stride; });
  temperature_ = sc.temperature;
  g_ = gravity_for(sc, c);
  g_earth_ = Vec3d(0.0, 0.0, -g_);
  earth_rate_on_ = c.earth_rate.value_or(sc.earth.earth_rate);
  if (earth_rate_on_) {
    const std::optional<double> lat = c.latitude_deg ? c.latitude_deg : sc.earth.latitude_deg;
    if (!lat) throw std::invalid_argument("earth rate needs a latitude (--latitude DEG)");
    earth_rate_enu_ = earth::rate_enu_radps(*lat);
  }
  dt_nominal_ = 1.0 / c.rate_hz;
  // The device clock runs fast by δ: its nominal step dt takes dt/(1 + δ) of true time.
  dt_true_ = dt_nominal_ / (1.0 + model_.clock_drift_ppm * 1e-6);
  rate_true_hz_ = c.rate_hz * (1.0 + model_.clock_drift_ppm * 1e-6);
  n_ = static_cast<std::size_t>(std::llround(motion_.duration_s() / dt_true_));
  // Before t = 0 the motion model holds the start pose (Motion::at), so sample 0's rate is the rest's.
  prev_state_ = motion_.at(-dt_true_, hint_);

  const mpu6050::DlpfSetting& d = mpu6050::kDlpf[std::size_t(c.dlpf_cfg)];
  dlpf_applied_ =
      model_.dlpf && d.gyro_bandwidth_hz < c.rate_hz / 2.0 && d.accel_bandwidth_hz < c.rate_hz / 2.0;
  const double fs_gyr = mpu6050::full_scale_dps(c.gyro_range) * std::numbers::pi / 180.0;
  const double fs_acc = mpu6050::full_scale_g(c.accel_range) * earth::kStandardGravity_mps2;
  auto coeffs = [&](const SensorErrorParams& p, const SensorChip& chip, double fs, double bw, Coeffs& k,
                    State& s) {
    k.white_sigma = p.noise_density * std::sqrt(c.rate_hz / 2.0);
    k.terms = p.bias_instability > 0.0 ? p.bias_instability_terms : 0;
    if (k.terms > 0) {
      // Flicker (1/f) bias as a sum of first-order Gauss–Markov processes with log-spaced time
      // constants τ_i (ratio r): one-sided PSD Σ 4σ_i²τ_i/(1 + (2πfτ_i)²) ≈ σ²/(f·ln r) between
      // 1/(2πτ_max) and 1/(2πτ_min). IEEE 952's B²/(2πf) (floor 0.664·B) is two-sided — it is the S in
      // σ²(τ) = 4∫S(f)·sin⁴(πfτ)/(πfτ)² df, where white noise S = N² gives σ² = N²/τ — so the one-sided
      // B²/(πf) is matched: σ_i² = B²·ln r/π.
      const double ratio = std::pow(p.bias_instability_tau_max_s / p.bias_instability_tau_min_s,
                                    1.0 / static_cast<double>(k.terms - 1));
      const double sigma = p.bias_instability * std::sqrt(std::log(ratio) / std::numbers::pi);
      for (int i = 0; i < k.terms; ++i) {
        const double tau = p.bias_instability_tau_min_s * std::pow(ratio, static_cast<double>(i));
        const double phi = std::exp(-dt_true_ / tau);
        k.gm_phi[std::size_t(i)] = phi;
        k.gm_drive[std::size_t(i)] = sigma * std::sqrt(1.0 - phi * phi);
        for (int a = 0; a < 3; ++a) s.gm[std::size_t(i)][a] = sigma * noise_.normal();  // stationary start
      }
    }
    k.rw_step = p.random_walk * std::sqrt(dt_true_);
    // y = x + k·x³ deviates from its best (minimax) straight line x·(1 + ¾k·FS²) by k·FS³/4 at most
    // (Chebyshev: x³ − ¾FS²x equioscillates with amplitude FS³/4), so NL·FS of deviation means k = 4·NL/FS².
    for (int a = 0; a < 3; ++a) k.nl_k[a] = 4.0 * chip.nonlinearity[a] / (fs * fs);
    if (dlpf_applied_)
      for (auto& f : s.lp) f = Butterworth2(bw, c.rate_hz);
  };
  coeffs(model_.gyr, chip_.gyr, fs_gyr, d.gyro_bandwidth_hz, gyr_c_, gyr_s_);
  coeffs(model_.acc, chip_.acc, fs_acc, d.accel_bandwidth_hz, acc_c_, acc_s_);

  mag_on_ = model_.mag.present;
  if (mag_on_) {
    if (!(model_.mag.rate_hz > 0.0 && model_.mag.rate_hz <= 100000.0))
      throw std::invalid_argument(
          fmt::format("magnetometer rate must be in (0, 100000] Hz (got {})", model_.mag.rate_hz));
    Scenario where = sc;
    if (c.latitude_deg) where.earth.latitude_deg = c.latitude_deg;
    mag_field_enu_uT_ = where.mag_field_enu_uT();
    mag_disturbances_ = sc.magnetic.disturbances;
  }
}

// The local field at the board: the earth's, bent by a table and added to by magnets (ENU, µT).
void Simulator::sense_mag(SimSample& s, const MotionState& now) {
  const double t = s.true_time_s;
  Vec3d local = mag_field_enu_uT_;
  for (const MagDisturbance& d : mag_disturbances_) {
    if (!(t >= d.start_s && t < d.end_s)) continue;
    s.true_mag_disturbed = true;
    if (d.kind == MagDisturbanceKind::Table) {
      local += d.soft_iron * mag_field_enu_uT_ + d.hard_iron_uT;
      continue;
    }
    // A point dipole (μ0/4π = 1e-7 T·m/A; 1e6 µT per T) along its path; within 1 cm the point model
    // means nothing (and the field would overflow): the distance is held there.
    const double u = (t - d.start_s) / (d.end_s - d.start_s);
    const Vec3d r = now.pos_earth_m - (d.from_m + u * (d.to_m - d.from_m));
    const double dist = std::max(r.norm(), 0.01);
    const Vec3d rhat = r.norm() > 0.0 ? Vec3d(r / r.norm()) : Vec3d::UnitX();
    local += 1e-7 * 1e6 * (3.0 * rhat * rhat.dot(d.moment_Am2) - d.moment_Am2) / (dist * dist * dist);
  }
  s.true_mag_disturbance_uT = (local - mag_field_enu_uT_).norm();
  s.true_mag_sensor_uT = rotate_inverse(now.q_earth_sensor, mag_field_enu_uT_);
  // The AK8963 samples on its own clock: a reading with the first IMU sample of each of its periods.
  const auto tick = static_cast<std::int64_t>(std::floor(t * model_.mag.rate_hz + 1e-9));
  if (tick == mag_tick_) return;
  mag_tick_ = tick;
  const MagErrorParams& p = model_.mag;
  Vec3d b = rotate_inverse(now.q_earth_sensor, local);
  if (p.noise_uT > 0.0)
    for (int a = 0; a < 3; ++a) b[a] += p.noise_uT * mag_noise_.normal();
  Vec3d m = chip_.mag.soft_iron * b + chip_.mag.hard_iron_uT;
  for (int a = 0; a < 3; ++a) {
    if (p.lsb_uT > 0.0) m[a] = std::round(m[a] / p.lsb_uT) * p.lsb_uT;
    m[a] = std::clamp(m[a], -p.range_uT, p.range_uT);
  }
  s.measured.mag_sensor_uT = m;
}

Vec3d Simulator::sense(const SensorChip& chip, const SensorErrorParams& p, const Coeffs& c, State& s,
                       const Vec3d& truth, double temp_c, const Vec3d* g_term) {
  const double dt = temp_c - kReferenceTemperatureC;
  Vec3d x = truth;
  for (int a = 0; a < 3; ++a) x[a] += c.nl_k[a] * x[a] * x[a] * x[a];
  const Vec3d scale = Vec3d::Ones() + chip.scale + chip.scale_tc * dt;
  Vec3d y = x.cwiseProduct(scale);
  y += chip.misalignment * y;
  y += chip.bias + chip.bias_tc * dt;
  if (temp_c > chip.knee_c) y += chip.bias_tc_above_knee * (temp_c - chip.knee_c);
  if (g_term != nullptr) y += chip.g_sensitivity * *g_term;
  for (int i = 0; i < c.terms; ++i) {
    Vec3d& b = s.gm[std::size_t(i)];
    for (int a = 0; a < 3; ++a)
      b[a] = c.gm_phi[std::size_t(i)] * b[a] + c.gm_drive[std::size_t(i)] * noise_.normal();
    y += b;
  }
  if (p.random_walk > 0.0) {
    for (int a = 0; a < 3; ++a) s.rw[a] += c.rw_step * noise_.normal();
    y += s.rw;
  }
  if (c.white_sigma > 0.0)
    for (int a = 0; a < 3; ++a) y[a] += c.white_sigma * noise_.normal();
  if (dlpf_applied_) {
    if (!s.primed) {
      for (int a = 0; a < 3; ++a) s.lp[std::size_t(a)].prime(y[a]);
      s.primed = true;
    }
    for (int a = 0; a < 3; ++a) y[a] = s.lp[std::size_t(a)].step(y[a]);
  }
  return y;
}

std::optional<SimSample> Simulator::next() {
  while (k_ < n_) {
    const std::size_t k = k_++;
    // Divided, not multiplied by the step: k / rate is the double nearest to the sample's time
    // (k·0.001 gives 69.10000000000001 for 69.1 s).
    const double t = static_cast<double>(k) / rate_true_hz_;
    const MotionState before = prev_state_;
    prev_state_ = motion_.at(t, hint_);
    const MotionState& now = prev_state_;
    SimSample s;
    s.true_time_s = t;
    s.true_q_earth_sensor = now.q_earth_sensor;
    s.true_pos_earth_m = now.pos_earth_m;
    s.true_vel_earth_mps = now.vel_earth_mps;
    // The gyro sample at t_k is causal, as a real chip's: the constant body rate that carried q_k−1 to
    // q_k over the step ending at t_k, so that q_k = q_k−1 ⊗ exp(ω_k·dt) — the estimators' step —
    // reproduces the truth to rounding. (The rate over the step ahead would let every estimator lead
    // the truth by one sample.) The earth rate is seen through the step's starting orientation.
    s.true_gyr_sensor_radps = log_map(conjugate(before.q_earth_sensor) * now.q_earth_sensor) / dt_true_;
    if (earth_rate_on_) s.true_gyr_sensor_radps += rotate_inverse(before.q_earth_sensor, earth_rate_enu_);
    s.true_acc_sensor_mps2 = rotate_inverse(now.q_earth_sensor, Vec3d(now.acc_earth_mps2 - g_earth_));
    s.true_temperature_c = temperature_.at(t, motion_.duration_s());

    const Vec3d gyr = sense(chip_.gyr, model_.gyr, gyr_c_, gyr_s_, s.true_gyr_sensor_radps,
                            s.true_temperature_c, &s.true_acc_sensor_mps2);
    const Vec3d acc =
        sense(chip_.acc, model_.acc, acc_c_, acc_s_, s.true_acc_sensor_mps2, s.true_temperature_c, nullptr);
    const double temp = s.true_temperature_c + chip_.temp_offset_c;
    const auto ar = config_.accel_range;
    const auto gr = config_.gyro_range;
    for (std::size_t a = 0; a < 3; ++a) {
      s.raw.acc[a] = mpu6050::accel_mps2_to_lsb(acc[Eigen::Index(a)], ar);
      s.raw.gyr[a] = mpu6050::gyro_radps_to_lsb(gyr[Eigen::Index(a)], gr);
    }
    s.raw.temp = mpu6050::temperature_c_to_lsb(temp);
    if (model_.quantise) {
      s.measured = mpu6050::to_si<double>(s.raw, ar, gr);
    } else {
      s.measured.acc_sensor_mps2 = acc;
      s.measured.gyr_sensor_radps = gyr;
      s.measured.temperature_c = temp;
    }
    s.measured.sequence = static_cast<std::uint32_t>(k);
    s.measured.device_time_us =
        static_cast<std::uint64_t>(std::llround(static_cast<double>(k) * dt_nominal_ * 1e6));
    s.measured.time_s = t;
    if (mag_on_) sense_mag(s, now);
    if (model_.time_jitter_s > 0.0) s.measured.time_s += model_.time_jitter_s * timing_.normal();
    if (model_.drop_probability > 0.0 && timing_.uniform() < model_.drop_probability) continue;
    return s;
  }
  return std::nullopt;
}

Metadata Simulator::metadata() const {
  Metadata m;
  const auto& d = mpu6050::kDlpf[std::size_t(config_.dlpf_cfg)];
  m.set("sensor", mag_on_ ? "MPU9250" : "MPU6050");
  m.set("source", "simulator");
  m.set("model", model_.name);
  m.set("seed", std::to_string(config_.seed));
  m.set("scenario", scenario_name_);
  if (foot_) m.set("mount", "foot");  // strides: a foot-mounted sensor (navigate picks its detector)
  m.set("sample_rate_hz", fmt::format("{:.17g}", config_.rate_hz));
  m.set("accel_range_g", fmt::format("{}", mpu6050::full_scale_g(config_.accel_range)));
  m.set("gyro_range_dps", fmt::format("{}", mpu6050::full_scale_dps(config_.gyro_range)));
  m.set("dlpf", std::to_string(config_.dlpf_cfg));
  m.set("dlpf_applied", dlpf_applied_ ? fmt::format("yes (accel {} Hz, gyro {} Hz, 2nd-order Butterworth)",
                                                    d.accel_bandwidth_hz, d.gyro_bandwidth_hz)
                                      : std::string("no"));
  m.set("gravity_mps2", fmt::format("{:.17g}", g_));
  m.set("earth_rate", earth_rate_on_ ? "yes" : "no");
  m.set("calibration", "none");
  m.set("model_params", model_to_json(model_, -1));
  write_chip_metadata(chip_, m);
  if (mag_on_) {
    m.set("magnetometer", fmt::format("AK8963 (simulated), {} Hz", model_.mag.rate_hz));
    m.set("mag_rate_hz", fmt::format("{:.17g}", model_.mag.rate_hz));
    m.set("mag_field_enu_uT", fmt::format("[{:.17g}, {:.17g}, {:.17g}]", mag_field_enu_uT_.x(),
                                          mag_field_enu_uT_.y(), mag_field_enu_uT_.z()));
    m.set("mag_field_model", "WMM2025 degree 1 (dipole) at 2025.0");
    m.set("mag_disturbances", std::to_string(mag_disturbances_.size()));
  }
  return m;
}

const std::array<std::string, kSimExtraColumns>& sim_extra_column_names() {
  static const std::array<std::string, kSimExtraColumns> names{
      "acc_x_lsb",       "acc_y_lsb",       "acc_z_lsb",        "gyr_x_lsb",        "gyr_y_lsb",
      "gyr_z_lsb",       "temp_lsb",        "true_gyr_x_radps", "true_gyr_y_radps", "true_gyr_z_radps",
      "true_acc_x_mps2", "true_acc_y_mps2", "true_acc_z_mps2",  "true_vel_x_mps",   "true_vel_y_mps",
      "true_vel_z_mps",  "true_temp_c"};
  return names;
}

void sim_extra_values(const SimSample& s, std::span<double, kSimExtraColumns> out) {
  for (std::size_t a = 0; a < 3; ++a) {
    out[a] = s.raw.acc[a];
    out[3 + a] = s.raw.gyr[a];
    out[7 + a] = s.true_gyr_sensor_radps[Eigen::Index(a)];
    out[10 + a] = s.true_acc_sensor_mps2[Eigen::Index(a)];
    out[13 + a] = s.true_vel_earth_mps[Eigen::Index(a)];
  }
  out[6] = s.raw.temp;
  out[16] = s.true_temperature_c;
}

const std::array<std::string, kSimMagExtraColumns>& sim_mag_extra_column_names() {
  static const std::array<std::string, kSimMagExtraColumns> names{
      "true_mag_x_uT", "true_mag_y_uT", "true_mag_z_uT", "true_mag_disturbance_uT", "true_mag_disturbed"};
  return names;
}

void sim_mag_extra_values(const SimSample& s, std::span<double, kSimMagExtraColumns> out) {
  for (std::size_t a = 0; a < 3; ++a) out[a] = s.true_mag_sensor_uT[Eigen::Index(a)];
  out[3] = s.true_mag_disturbance_uT;
  out[4] = s.true_mag_disturbed ? 1.0 : 0.0;
}

RedundantSimulator::RedundantSimulator(const Scenario& scenario, const SensorModel& model,
                                       const SimConfig& config) {
  if (config.chips < 1 || config.chips > 64)
    throw std::invalid_argument(fmt::format("chips must be 1..64 (got {})", config.chips));
  sims_.reserve(std::size_t(config.chips));
  for (int i = 0; i < config.chips; ++i) {
    SimConfig c = config;
    c.chip_index = config.chip_index + static_cast<std::uint32_t>(i);
    sims_.emplace_back(scenario, model, c);
  }
}

std::optional<SimSample> RedundantSimulator::next() {
  std::optional<SimSample> s = sims_.front().next();
  if (!s || sims_.size() == 1) return s;
  // The timing stream is the board's (same seed, no sub-stream), so every chip drops the same samples.
  Vec3d acc = s->measured.acc_sensor_mps2, gyr = s->measured.gyr_sensor_radps;
  double temp = s->measured.temperature_c;
  std::array<double, 7> words{};
  auto add_words = [&words](const mpu6050::RawWords& w) {
    for (std::size_t a = 0; a < 3; ++a) {
      words[a] += w.acc[a];
      words[3 + a] += w.gyr[a];
    }
    words[6] += w.temp;
  };
  add_words(s->raw);
  for (std::size_t i = 1; i < sims_.size(); ++i) {
    const std::optional<SimSample> o = sims_[i].next();
    if (!o) throw std::logic_error("redundant chips out of step");
    acc += o->measured.acc_sensor_mps2;
    gyr += o->measured.gyr_sensor_radps;
    temp += o->measured.temperature_c;
    add_words(o->raw);
  }
  const double n = static_cast<double>(sims_.size());
  s->measured.acc_sensor_mps2 = acc / n;
  s->measured.gyr_sensor_radps = gyr / n;
  s->measured.temperature_c = temp / n;
  auto word = [n](double sum) { return static_cast<std::int16_t>(std::lround(sum / n)); };
  for (std::size_t a = 0; a < 3; ++a) {
    s->raw.acc[a] = word(words[a]);
    s->raw.gyr[a] = word(words[3 + a]);
  }
  s->raw.temp = word(words[6]);
  return s;
}

Metadata RedundantSimulator::metadata() const {
  Metadata m = sims_.front().metadata();
  if (sims_.size() > 1) {
    m.set("chips", std::to_string(sims_.size()));
    m.set("fusion", fmt::format("mean of {} chips (chip_* keys describe the first)", sims_.size()));
  }
  return m;
}

Recording simulate(const Scenario& scenario, const SensorModel& model, const SimConfig& config,
                   const std::function<void(std::size_t, std::size_t)>& progress) {
  RedundantSimulator sim(scenario, model, config);
  Recording r;
  r.source = "simulator:" + scenario.name;
  r.meta = sim.metadata();
  r.has_sequence = true;
  r.has_device_time = true;
  r.has_temperature = true;
  r.has_mag = model.mag.present;
  const std::size_t n = sim.total_ticks();
  const std::size_t columns = kSimExtraColumns + (r.has_mag ? kSimMagExtraColumns : 0);
  r.samples.reserve(n);
  r.truth_q_earth_sensor.reserve(n);
  r.truth_pos_m.reserve(n);
  r.extra.resize(columns);
  for (std::size_t c = 0; c < columns; ++c) {
    r.extra[c].name = c < kSimExtraColumns ? sim_extra_column_names()[c]
                                           : sim_mag_extra_column_names()[c - kSimExtraColumns];
    r.extra[c].values.reserve(n);
  }
  std::array<double, kSimExtraColumns + kSimMagExtraColumns> row{};
  while (auto s = sim.next()) {
    r.samples.push_back(s->measured);
    r.truth_q_earth_sensor.push_back(s->true_q_earth_sensor);
    r.truth_pos_m.push_back(s->true_pos_earth_m);
    sim_extra_values(*s, std::span<double, kSimExtraColumns>(row.data(), kSimExtraColumns));
    if (r.has_mag)
      sim_mag_extra_values(
          *s, std::span<double, kSimMagExtraColumns>(row.data() + kSimExtraColumns, kSimMagExtraColumns));
    for (std::size_t c = 0; c < columns; ++c) r.extra[c].values.push_back(row[c]);
    if (progress && (sim.ticks_done() & 0x3FFFU) == 0) progress(sim.ticks_done(), n);
  }
  if (progress) progress(n, n);
  return r;
}

void apply_ranges(const Scenario& scenario, SimConfig& config) {
  if (scenario.accel_range_g)
    for (auto r : mpu6050::kAccelRanges)
      if (mpu6050::full_scale_g(r) == *scenario.accel_range_g) config.accel_range = r;
  if (scenario.gyro_range_dps)
    for (auto r : mpu6050::kGyroRanges)
      if (mpu6050::full_scale_dps(r) == *scenario.gyro_range_dps) config.gyro_range = r;
}

}  // namespace imulab::host::sim
