// The MPU6050 error model: named parameter sets, drawing a chip, chip metadata (docs/simulator.md).
#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "imulab/core/mpu6050.hpp"
#include "imulab/sim/random.hpp"
#include "imulab/sim/sensor_model.hpp"

namespace imulab::host::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;    // rad per degree
constexpr double kG = earth::kStandardGravity_mps2;  // m/s² per g

SensorModel mpu6050_model() {
  SensorModel m;
  m.name = "mpu6050";
  // Gyroscope, Product Specification rev 3.4 table 6.1.
  SensorErrorParams& g = m.gyr;
  g.noise_density = 0.005 * kDeg;               // rate noise spectral density at 10 Hz, °/s/√Hz
  g.bias_limit = Vec3d::Constant(20.0 * kDeg);  // initial ZRO tolerance ±20 °/s
  // Not in the datasheet (assumption, order of published Allan analyses of the MPU6050): flicker
  // floor 0.664·B ≈ 0.005 °/s (18 °/h), rate random walk 1e-4 °/s/√s.
  g.bias_instability = 0.0075 * kDeg;
  g.random_walk = 1e-4 * kDeg;
  // ZRO variation over −40..85 °C is ±20 °/s (≈ ±0.16 °/s/K at most); typical parts drift far less:
  // limit 0.06 °/s/K, i.e. σ = 0.02 °/s/K, about what the thesis measured (0.018 °/s/K).
  g.bias_tc_limit = 0.06 * kDeg;
  g.scale_limit = 0.03;                     // sensitivity scale factor tolerance ±3 %
  g.scale_tc_limit = 0.02 / 62.5;           // ±2 % over −40..85 °C, i.e. over ±62.5 K about the middle
  g.cross_axis_limit = 0.02;                // cross-axis sensitivity ±2 %
  g.nonlinearity = 0.002;                   // 0.2 %, best-fit straight line
  g.g_sensitivity_limit = 0.3 * kDeg / kG;  // linear acceleration sensitivity 0.1 °/s/g typical (= 1σ)
  // Accelerometer, table 6.2.
  SensorErrorParams& a = m.acc;
  a.noise_density = 400e-6 * kG;                             // power spectral density 400 µg/√Hz at 10 Hz
  a.bias_limit = Vec3d(0.050 * kG, 0.050 * kG, 0.080 * kG);  // zero-g initial tolerance ±50/±50/±80 mg
  a.bias_instability = 0.06e-3 * kG;                         // assumption (floor ≈ 0.04 mg)
  a.random_walk = 3e-5;                                      // assumption, m/s²/√s
  a.bias_tc_limit = 0.035 * kG / 70.0;                       // zero-g change ±35 mg over 0..70 °C (x, y)
  a.scale_limit = 0.03;                                      // initial calibration tolerance ±3 %
  a.scale_tc_limit = 0.0002;                                 // sensitivity change ±0.02 %/°C
  a.cross_axis_limit = 0.02;                                 // ±2 %
  a.nonlinearity = 0.005;                                    // 0.5 %
  // Temperature sensor (table 6.2): 340 LSB/°C, −521 LSB at 35 °C, linearity ±1 °C; no offset
  // tolerance is given, we take ±3 °C (σ = 1 °C).
  m.temp_offset_limit_c = 3.0;
  return m;
}

// A tactical-grade IMU for the earth-rate experiment (the thesis' outlook): figures of the order of
// the Honeywell HG1700 / KVH 1750 class — angle random walk 0.1 °/√h, bias 1 °/h, accelerometer 50 µg/√Hz,
// 1 mg bias. Not an MPU6050: its output is not quantised to the chip's 16-bit words (such units send
// 24–32-bit increments), so an earth rate far below the MPU6050's LSB stays visible.
SensorModel tactical_model() {
  SensorModel m;
  m.name = "tactical";
  m.quantise = false;
  m.dlpf = false;
  constexpr double kDegPerHour = kDeg / 3600.0;  // rad/s per °/h
  SensorErrorParams& g = m.gyr;
  g.noise_density = 0.1 * kDeg / 60.0;                // ARW 0.1 °/√h = 0.1/60 (°/s)/√Hz
  g.bias_limit = Vec3d::Constant(1.0 * kDegPerHour);  // turn-on bias ±1 °/h
  g.bias_instability = 0.1 * kDegPerHour;
  g.scale_limit = 150e-6;
  g.cross_axis_limit = 0.1e-3;
  SensorErrorParams& a = m.acc;
  a.noise_density = 50e-6 * kG;               // 50 µg/√Hz
  a.bias_limit = Vec3d::Constant(1e-3 * kG);  // ±1 mg
  a.bias_instability = 0.05e-3 * kG;
  a.scale_limit = 300e-6;
  a.cross_axis_limit = 0.1e-3;
  return m;
}

// An MPU6050 after a full calibration: the deterministic terms a calibration fits (turn-on bias,
// temperature coefficients, scale, cross-axis, nonlinearity, g-sensitivity) are gone; what no
// calibration removes stays — white noise, bias instability, bias random walk, quantisation.
SensorModel mpu6050_calibrated_model() {
  SensorModel m = mpu6050_model();
  m.name = "mpu6050-calibrated";
  for (SensorErrorParams* p : {&m.gyr, &m.acc}) {
    p->bias_limit = Vec3d::Zero();
    p->bias_tc_limit = 0.0;
    p->bias_tc_above_knee_limit = 0.0;
    p->scale_limit = 0.0;
    p->scale_tc_limit = 0.0;
    p->cross_axis_limit = 0.0;
    p->nonlinearity = 0.0;
    p->g_sensitivity_limit = 0.0;
  }
  m.temp_offset_limit_c = 0.0;
  return m;
}

SensorModel ideal_model() {
  SensorModel m;
  m.name = "ideal";
  m.quantise = false;
  m.dlpf = false;
  return m;
}

// An MPU9250: the MPU6050's gyroscope and accelerometer (the MPU9250's own differ little) with the
// AK8963 magnetometer beside them. MPU-9250 Product Specification rev 1.1, table 3: 16-bit output at
// 0.15 µT/LSB, ±4800 µT full scale (the output words reach ±32760 LSB = ±4912 µT); continuous mode 2 at
// 100 Hz (AK8963 datasheet, section 6.4). Neither gives a noise figure: 0.4 µT rms per axis is an
// assumption, within the 0.3–0.6 µT (2–4 LSB) that measurements of such boards report. The board's
// hard iron (its magnetised parts, the battery, screws) is taken as ±30 µT per axis (3σ) and its soft
// iron as ±6 % on the diagonal (which holds the AK8963's sensitivity tolerance after its factory
// adjustment) and ±3 % off it: an ellipsoid of axis ratio up to ~1.2, as a hand-held board shows.
SensorModel mpu9250_datasheet_model() {
  SensorModel m = mpu6050_model();
  m.name = "mpu9250-datasheet";
  m.mag.present = true;
  m.mag.rate_hz = 100.0;
  m.mag.noise_uT = 0.4;
  m.mag.lsb_uT = 0.15;
  m.mag.range_uT = 4912.0;
  m.mag.hard_iron_limit_uT = Vec3d::Constant(30.0);
  m.mag.soft_iron_scale_limit = 0.06;
  m.mag.soft_iron_cross_limit = 0.03;
  return m;
}

// The ideal IMU with an ideal magnetometer at 100 Hz: the truth field, no iron, no noise, no steps.
SensorModel mpu9250_ideal_model() {
  SensorModel m = ideal_model();
  m.name = "mpu9250-ideal";
  m.mag.present = true;
  return m;
}

double limited(Rng& rng, double limit) { return limit / 3.0 * std::clamp(rng.normal(), -3.0, 3.0); }

void draw_mag(const SensorModel& model, std::uint64_t seed, std::uint32_t chip_index, MagChip& c) {
  // Its own stream: the gyro and accelerometer of a seed stay the chip they were without it.
  Rng rng(seed, Stream::MagChip, chip_index);
  const MagErrorParams& p = model.mag;
  for (int k = 0; k < 3; ++k) c.hard_iron_uT[k] = limited(rng, p.hard_iron_limit_uT[k]);
  c.soft_iron.setIdentity();
  for (int k = 0; k < 3; ++k) c.soft_iron(k, k) += limited(rng, p.soft_iron_scale_limit);
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      c.soft_iron(i, j) = c.soft_iron(j, i) = limited(rng, p.soft_iron_cross_limit);
}

void draw_sensor(Rng& rng, const SensorErrorParams& p, SensorChip& c) {
  for (int k = 0; k < 3; ++k) c.bias[k] = limited(rng, p.bias_limit[k]);
  for (int k = 0; k < 3; ++k) c.bias_tc[k] = limited(rng, p.bias_tc_limit);
  for (int k = 0; k < 3; ++k) c.bias_tc_above_knee[k] = limited(rng, p.bias_tc_above_knee_limit);
  c.knee_c = p.knee_c;
  for (int k = 0; k < 3; ++k) c.scale[k] = limited(rng, p.scale_limit);
  for (int k = 0; k < 3; ++k) c.scale_tc[k] = limited(rng, p.scale_tc_limit);
  c.misalignment.setZero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) c.misalignment(i, j) = limited(rng, p.cross_axis_limit);
  for (int k = 0; k < 3; ++k) c.nonlinearity[k] = p.nonlinearity * (2.0 * rng.uniform() - 1.0);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c.g_sensitivity(i, j) = limited(rng, p.g_sensitivity_limit);
}

// ---- metadata: one-line JSON arrays

// "+ 0.0" turns −0 into 0, which reads better in a log.
std::string vec_text(const Vec3d& v) {
  return fmt::format("[{:.17g}, {:.17g}, {:.17g}]", v[0] + 0.0, v[1] + 0.0, v[2] + 0.0);
}
std::string mat_text(const Mat3d& m) {
  return fmt::format("[{}, {}, {}]", vec_text(m.row(0).transpose()), vec_text(m.row(1).transpose()),
                     vec_text(m.row(2).transpose()));
}

nlohmann::json meta_json(const Metadata& meta, const std::string& key) {
  const auto v = meta.get(key);
  if (!v) throw InputError({"metadata", 0, 0, key, ""}, "missing chip parameter");
  try {
    return nlohmann::json::parse(*v);
  } catch (const nlohmann::json::exception&) {
    throw InputError({"metadata", 0, 0, key, *v}, "not a JSON value");
  }
}
Vec3d meta_vec(const Metadata& meta, const std::string& key) {
  const auto j = meta_json(meta, key);
  if (!j.is_array() || j.size() != 3)
    throw InputError({"metadata", 0, 0, key, j.dump()}, "expected [x, y, z]");
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}
Mat3d meta_mat(const Metadata& meta, const std::string& key) {
  const auto j = meta_json(meta, key);
  if (!j.is_array() || j.size() != 3)
    throw InputError({"metadata", 0, 0, key, j.dump()}, "expected a 3×3 array");
  Mat3d m;
  for (std::size_t i = 0; i < 3; ++i) {
    if (!j[i].is_array() || j[i].size() != 3)
      throw InputError({"metadata", 0, 0, key, j.dump()}, "expected a 3×3 array");
    for (std::size_t k = 0; k < 3; ++k) m(Eigen::Index(i), Eigen::Index(k)) = j[i][k].get<double>();
  }
  return m;
}

struct SensorKeys {
  const char* prefix;  // "chip_gyr_" / "chip_acc_"
  const char* unit;    // "radps" / "mps2"
};

void write_sensor(const SensorChip& c, const SensorKeys& k, Metadata& meta) {
  const std::string p = k.prefix, u = k.unit;
  meta.set(p + "bias_" + u, vec_text(c.bias));
  meta.set(p + "bias_tc_" + u + "_per_k", vec_text(c.bias_tc));
  meta.set(p + "bias_tc_above_knee_" + u + "_per_k", vec_text(c.bias_tc_above_knee));
  meta.set(p + "knee_c", fmt::format("{:.17g}", c.knee_c));
  meta.set(p + "scale", vec_text(c.scale));
  meta.set(p + "scale_tc_per_k", vec_text(c.scale_tc));
  meta.set(p + "misalignment", mat_text(c.misalignment));
  meta.set(p + "nonlinearity_fs", vec_text(c.nonlinearity));
  if (std::string(k.unit) == "radps") meta.set(p + "g_sensitivity_radps_per_mps2", mat_text(c.g_sensitivity));
}

SensorChip read_sensor(const Metadata& meta, const SensorKeys& k) {
  const std::string p = k.prefix, u = k.unit;
  SensorChip c;
  c.bias = meta_vec(meta, p + "bias_" + u);
  c.bias_tc = meta_vec(meta, p + "bias_tc_" + u + "_per_k");
  c.bias_tc_above_knee = meta_vec(meta, p + "bias_tc_above_knee_" + u + "_per_k");
  c.knee_c = meta_json(meta, p + "knee_c").get<double>();
  c.scale = meta_vec(meta, p + "scale");
  c.scale_tc = meta_vec(meta, p + "scale_tc_per_k");
  c.misalignment = meta_mat(meta, p + "misalignment");
  c.nonlinearity = meta_vec(meta, p + "nonlinearity_fs");
  if (u == "radps") c.g_sensitivity = meta_mat(meta, p + "g_sensitivity_radps_per_mps2");
  return c;
}

constexpr SensorKeys kGyrKeys{"chip_gyr_", "radps"};
constexpr SensorKeys kAccKeys{"chip_acc_", "mps2"};

// ---- model JSON: every field by name

template <typename F>
void for_each_field(SensorErrorParams& p, F&& f) {
  f("noise_density", p.noise_density);
  f("bias_instability", p.bias_instability);
  f("bias_instability_tau_min_s", p.bias_instability_tau_min_s);
  f("bias_instability_tau_max_s", p.bias_instability_tau_max_s);
  f("random_walk", p.random_walk);
  f("bias_tc_limit", p.bias_tc_limit);
  f("knee_c", p.knee_c);
  f("bias_tc_above_knee_limit", p.bias_tc_above_knee_limit);
  f("scale_limit", p.scale_limit);
  f("scale_tc_limit", p.scale_tc_limit);
  f("cross_axis_limit", p.cross_axis_limit);
  f("nonlinearity", p.nonlinearity);
  f("g_sensitivity_limit", p.g_sensitivity_limit);
}

nlohmann::json sensor_json(SensorErrorParams p) {
  nlohmann::json j;
  for_each_field(p, [&](const char* name, double& v) { j[name] = v; });
  j["bias_limit"] = {p.bias_limit[0], p.bias_limit[1], p.bias_limit[2]};
  j["bias_instability_terms"] = p.bias_instability_terms;
  return j;
}

[[noreturn]] void model_fail(const std::string& file, const std::string& path, const nlohmann::json& v,
                             const std::string& msg) {
  throw InputError({file, 0, 0, path, v.is_null() ? std::string() : v.dump()}, msg);
}

void read_sensor_json(const nlohmann::json& j, const std::string& file, const std::string& path,
                      SensorErrorParams& p) {
  if (!j.is_object()) model_fail(file, path, j, "expected an object");
  for (const auto& item : j.items()) {
    // Named copies: clang 14 (clang-tidy) cannot capture structured bindings in a lambda.
    const std::string& key = item.key();
    const nlohmann::json& v = item.value();
    bool known = false;
    std::string where = path;
    where += '.';
    where += key;
    for_each_field(p, [&](const char* name, double& field) {
      if (key != name) return;
      known = true;
      if (!v.is_number() || !(v.get<double>() >= 0.0)) model_fail(file, where, v, "expected a number ≥ 0");
      field = v.get<double>();
    });
    if (key == "bias_limit") {
      known = true;
      if (!v.is_array() || v.size() != 3) model_fail(file, where, v, "expected [x, y, z] (each ≥ 0)");
      for (std::size_t k = 0; k < 3; ++k) {
        if (!v[k].is_number() || !(v[k].get<double>() >= 0.0))
          model_fail(file, where, v, "expected [x, y, z] (each ≥ 0)");
        p.bias_limit[Eigen::Index(k)] = v[k].get<double>();
      }
    } else if (key == "bias_instability_terms") {
      known = true;
      if (!v.is_number_integer() || v.get<int>() < 2 || v.get<int>() > 16)
        model_fail(file, where, v, "expected a whole number in 2..16");
      p.bias_instability_terms = v.get<int>();
    }
    if (!known) model_fail(file, where, v, "unknown field");
  }
  if (!(p.bias_instability_tau_max_s > p.bias_instability_tau_min_s && p.bias_instability_tau_min_s > 0.0))
    model_fail(file, path + ".bias_instability_tau_max_s", nlohmann::json(p.bias_instability_tau_max_s),
               "must exceed bias_instability_tau_min_s > 0");
}

nlohmann::json mag_json(const MagErrorParams& p) {
  return {{"present", p.present},
          {"rate_hz", p.rate_hz},
          {"noise_uT", p.noise_uT},
          {"lsb_uT", p.lsb_uT},
          {"range_uT", p.range_uT},
          {"hard_iron_limit_uT", {p.hard_iron_limit_uT[0], p.hard_iron_limit_uT[1], p.hard_iron_limit_uT[2]}},
          {"soft_iron_scale_limit", p.soft_iron_scale_limit},
          {"soft_iron_cross_limit", p.soft_iron_cross_limit}};
}

void read_mag_json(const nlohmann::json& j, const std::string& file, MagErrorParams& p) {
  if (!j.is_object()) model_fail(file, "mag", j, "expected an object");
  for (const auto& item : j.items()) {
    const std::string& key = item.key();
    const nlohmann::json& v = item.value();
    const std::string where = "mag." + key;
    if (key == "present") {
      if (!v.is_boolean()) model_fail(file, where, v, "expected true or false");
      p.present = v.get<bool>();
    } else if (key == "hard_iron_limit_uT") {
      if (!v.is_array() || v.size() != 3) model_fail(file, where, v, "expected [x, y, z] (each ≥ 0)");
      for (std::size_t k = 0; k < 3; ++k) {
        if (!v[k].is_number() || !(v[k].get<double>() >= 0.0 && v[k].get<double>() <= 1e4))
          model_fail(file, where, v, "expected [x, y, z] (each in [0, 1e4] µT)");
        p.hard_iron_limit_uT[Eigen::Index(k)] = v[k].get<double>();
      }
    } else if (key == "rate_hz" || key == "noise_uT" || key == "lsb_uT" || key == "range_uT" ||
               key == "soft_iron_scale_limit" || key == "soft_iron_cross_limit") {
      if (!v.is_number() || !(v.get<double>() >= 0.0) || !std::isfinite(v.get<double>()))
        model_fail(file, where, v, "expected a number ≥ 0");
      const double d = v.get<double>();
      if ((key == "rate_hz" || key == "range_uT") && !(d > 0.0)) model_fail(file, where, v, "must be > 0");
      if ((key == "soft_iron_scale_limit" || key == "soft_iron_cross_limit") && !(d < 0.5))
        model_fail(file, where, v, "must be below 0.5 (a soft iron near identity)");
      (key == "rate_hz"                 ? p.rate_hz
       : key == "noise_uT"              ? p.noise_uT
       : key == "lsb_uT"                ? p.lsb_uT
       : key == "range_uT"              ? p.range_uT
       : key == "soft_iron_scale_limit" ? p.soft_iron_scale_limit
                                        : p.soft_iron_cross_limit) = d;
    } else {
      model_fail(file, where, v, "unknown field");
    }
  }
}

}  // namespace

const std::vector<std::string>& named_model_names() {
  static const std::vector<std::string> names{
      "ideal",    "mpu6050",       "thesis-unit",      "mpu6050-calibrated",
      "tactical", "mpu9250-ideal", "mpu9250-datasheet"};
  return names;
}

SensorModel named_model(std::string_view name) {
  if (name == "ideal") return ideal_model();
  if (name == "mpu6050") return mpu6050_model();
  if (name == "thesis-unit") {
    SensorModel m = mpu6050_model();
    m.name = "thesis-unit";
    m.thesis_unit = true;
    return m;
  }
  if (name == "tactical") return tactical_model();
  if (name == "mpu6050-calibrated") return mpu6050_calibrated_model();
  if (name == "mpu9250-ideal") return mpu9250_ideal_model();
  if (name == "mpu9250-datasheet") return mpu9250_datasheet_model();
  throw std::invalid_argument(fmt::format(
      "unknown model '{}' (ideal, mpu6050, thesis-unit, mpu6050-calibrated, tactical, mpu9250-ideal, "
      "mpu9250-datasheet, or FILE.json)",
      name));
}

Chip draw_chip(const SensorModel& model, std::uint64_t seed, std::uint32_t chip_index) {
  Rng rng(seed, Stream::Chip, chip_index);
  Chip c;
  draw_sensor(rng, model.gyr, c.gyr);
  draw_sensor(rng, model.acc, c.acc);
  c.acc.g_sensitivity.setZero();  // drawn to keep the order fixed; an accelerometer has none
  c.temp_offset_c = limited(rng, model.temp_offset_limit_c);
  if (model.thesis_unit) {
    // The thesis' unit (chapter 6, offset vs temperature, x axis, lying flat): gyro −350 LSB at 55 °C
    // and −275 LSB at 23 °C (±250 °/s, 131 LSB/(°/s): −2.67 and −2.10 °/s), linear up to ~42 °C and
    // steeper above: −0.015 °/s/K below the knee plus −0.007 °/s/K above it gives −2.10 at 23 °C and
    // −2.67 at 55 °C. Accel +850 LSB at 58 °C and +350 LSB at 24 °C (0.51 and 0.21 m/s²), linear:
    // 8.8 mm/s² per K. The thesis read these as the flat, still output, so the offsets at 25 °C are
    // set such that the whole chip (cross-axis, g-sensitivity, nonlinearity of z) reads that.
    const Vec3d up(0.0, 0.0, kG);
    c.gyr.bias_tc.x() = -0.015 * kDeg;
    c.gyr.bias_tc_above_knee.x() = -0.007 * kDeg;
    c.gyr.knee_c = 42.0;
    c.gyr.bias.x() =
        (-2.10 - 0.015 * (kReferenceTemperatureC - 23.0)) * kDeg - (c.gyr.g_sensitivity * up).x();
    c.acc.bias_tc.x() = 0.0088;
    c.acc.bias_tc_above_knee.x() = 0.0;
    // z reads g·(1 + NL_z·(g/FS)²·4) at ±2 g, the thesis' range; cross-axis carries it into x.
    const double fs = 2.0 * kG;
    Vec3d x = up;
    for (int k = 0; k < 3; ++k) x[k] += 4.0 * c.acc.nonlinearity[k] / (fs * fs) * x[k] * x[k] * x[k];
    const Vec3d ideal_out =
        (Mat3d::Identity() + c.acc.misalignment) * (Vec3d::Ones() + c.acc.scale).asDiagonal() * x;
    c.acc.bias.x() = 0.21 + 0.0088 * (kReferenceTemperatureC - 24.0) - ideal_out.x();
    c.temp_offset_c = 0.0;  // the thesis' temperatures are its chip's own readings
  }
  if (model.mag.present) draw_mag(model, seed, chip_index, c.mag);
  return c;
}

void write_chip_metadata(const Chip& chip, Metadata& meta) {
  write_sensor(chip.gyr, kGyrKeys, meta);
  write_sensor(chip.acc, kAccKeys, meta);
  meta.set("chip_temp_offset_c", fmt::format("{:.17g}", chip.temp_offset_c + 0.0));
  if (chip.mag.hard_iron_uT != Vec3d::Zero() || chip.mag.soft_iron != Mat3d::Identity()) {
    meta.set("chip_mag_hard_iron_uT", vec_text(chip.mag.hard_iron_uT));
    meta.set("chip_mag_soft_iron", mat_text(chip.mag.soft_iron));
  }
}

Chip read_chip_metadata(const Metadata& meta) {
  Chip c;
  c.gyr = read_sensor(meta, kGyrKeys);
  c.acc = read_sensor(meta, kAccKeys);
  c.temp_offset_c = meta_json(meta, "chip_temp_offset_c").get<double>();
  if (meta.get("chip_mag_hard_iron_uT") || meta.get("chip_mag_soft_iron")) {
    c.mag.hard_iron_uT = meta_vec(meta, "chip_mag_hard_iron_uT");
    c.mag.soft_iron = meta_mat(meta, "chip_mag_soft_iron");
  }
  return c;
}

std::string model_to_json(const SensorModel& m, int indent) {
  nlohmann::json j;
  j["name"] = m.name;
  j["gyr"] = sensor_json(m.gyr);
  j["acc"] = sensor_json(m.acc);
  j["temp_offset_limit_c"] = m.temp_offset_limit_c;
  j["quantise"] = m.quantise;
  j["dlpf"] = m.dlpf;
  j["time_jitter_s"] = m.time_jitter_s;
  j["clock_drift_ppm"] = m.clock_drift_ppm;
  j["drop_probability"] = m.drop_probability;
  j["thesis_unit"] = m.thesis_unit;
  if (m.mag.present) j["mag"] = mag_json(m.mag);  // only then: the models without one stay as they were
  return j.dump(indent);
}

SensorModel parse_model_json(std::string_view text, const std::string& file) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw json_syntax_error(text, e.byte, file, e.what());
  } catch (const nlohmann::json::out_of_range& e) {  // a number beyond a double's range (1e999)
    throw InputError({file, 0, 0, "", ""}, fmt::format("a number out of range ({})", e.what()));
  }
  if (!j.is_object()) model_fail(file, "", j, "a model is an object {\"base\": ..., ...}");
  // "base" picks a named model to start from; every other field overrides it.
  SensorModel m = named_model(j.value("base", std::string("ideal")));
  m.name = file;
  for (const auto& [key, v] : j.items()) {
    if (key == "base") continue;
    if (key == "name") {
      if (!v.is_string()) model_fail(file, key, v, "expected a string");
      m.name = v.get<std::string>();
    } else if (key == "gyr") {
      read_sensor_json(v, file, key, m.gyr);
    } else if (key == "acc") {
      read_sensor_json(v, file, key, m.acc);
    } else if (key == "mag") {
      read_mag_json(v, file, m.mag);
    } else if (key == "quantise" || key == "dlpf" || key == "thesis_unit") {
      if (!v.is_boolean()) model_fail(file, key, v, "expected true or false");
      (key == "quantise" ? m.quantise : key == "dlpf" ? m.dlpf : m.thesis_unit) = v.get<bool>();
    } else if (key == "temp_offset_limit_c" || key == "time_jitter_s" || key == "clock_drift_ppm" ||
               key == "drop_probability") {
      if (!v.is_number()) model_fail(file, key, v, "expected a number");
      const double d = v.get<double>();
      if (key == "drop_probability" && !(d >= 0.0 && d < 1.0)) model_fail(file, key, v, "must be in [0, 1)");
      if (key == "clock_drift_ppm" && !(std::fabs(d) <= 1e4))
        model_fail(file, key, v, "must be within ±1e4 ppm");
      if (key != "clock_drift_ppm" && !(d >= 0.0)) model_fail(file, key, v, "must be ≥ 0");
      (key == "temp_offset_limit_c" ? m.temp_offset_limit_c
       : key == "time_jitter_s"     ? m.time_jitter_s
       : key == "clock_drift_ppm"   ? m.clock_drift_ppm
                                    : m.drop_probability) = d;
    } else {
      model_fail(file, key, v, "unknown field");
    }
  }
  return m;
}

}  // namespace imulab::host::sim
