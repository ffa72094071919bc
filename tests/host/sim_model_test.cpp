// The MPU6050 error model against its definitions: noise density, quantisation, clipping, drawn bias
// and scale, the thesis' temperature figure, the DLPF, dropped samples, jitter. Fixed seeds; every
// expected number comes from the configured parameters, the datasheet or the thesis.
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "imulab/sim/simulator.hpp"
#include "sim_support.hpp"

namespace {

using namespace imulab;
using namespace imulab::host::sim;
using host::Vec3d;

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kG = 9.80665;

std::vector<SimSample> run(const Scenario& sc, const SensorModel& m, const SimConfig& cfg) {
  return imulab::test::run_simulator(sc, m, cfg);
}

Scenario still(double seconds, double temp_c = 25.0) {
  Scenario sc = builtin_scenario("static-tilt", {.duration_s = seconds});
  sc.temperature.constant_c = temp_c;
  return sc;
}

Scenario spin(const Vec3d& axis, double rate_dps, double seconds) {
  Scenario sc;
  sc.name = "spin";
  Segment r;
  r.type = SegmentType::Rotate;
  r.axis = axis;
  r.rate_dps = rate_dps;
  r.duration_s = seconds;
  sc.segments = {r};
  return sc;
}

// A model with white noise only (plus the digital side), to measure the noise density alone.
SensorModel noise_only() {
  SensorModel m = named_model("ideal");
  const SensorModel ref = named_model("mpu6050");
  m.name = "noise-only";
  m.gyr.noise_density = ref.gyr.noise_density;
  m.acc.noise_density = ref.acc.noise_density;
  m.quantise = true;
  m.dlpf = true;
  return m;
}

// Expected output of a chip for a constant input x: (I + M)·((1 + s)∘(x + k∘x³)) + b (+ G·f), at 25 °C.
Vec3d expected_output(const SensorChip& c, const Vec3d& x, double full_scale, const Vec3d& f) {
  Vec3d y = x;
  for (int a = 0; a < 3; ++a) y[a] += 4.0 * c.nonlinearity[a] / (full_scale * full_scale) * std::pow(x[a], 3);
  y = y.cwiseProduct(Vec3d::Ones() + c.scale);
  y += c.misalignment * y;
  return y + c.bias + c.g_sensitivity * f;
}

// σ of the slowly wandering part of the bias (sum of Gauss–Markov terms, stationary variance
// B²·ln r/π each) plus the random walk over T: what a mean over a still segment cannot average out.
double wander_sigma(const SensorErrorParams& p, double seconds) {
  const double r = std::pow(p.bias_instability_tau_max_s / p.bias_instability_tau_min_s,
                            1.0 / (p.bias_instability_terms - 1));
  const double gm2 =
      p.bias_instability * p.bias_instability * std::log(r) / std::numbers::pi * p.bias_instability_terms;
  return std::sqrt(gm2 + p.random_walk * p.random_walk * seconds);
}

// Noise density from still data with the DLPF off (200 Hz < 2·260 Hz): σ of the first differences
// / √2 is the white part (the bias wander cancels in a difference), and N = σ/√(fs/2).
TEST(SimModel, NoiseDensityFromStillDataWithoutDlpf) {
  const SensorModel m = named_model("mpu6050");  // every term on
  SimConfig cfg;
  cfg.rate_hz = 200.0;
  cfg.seed = 7;
  const auto s = run(still(600.0), m, cfg);
  ASSERT_EQ(s.size(), 120000U);
  for (int a = 0; a < 3; ++a) {
    double sg = 0.0, sa = 0.0;
    for (std::size_t k = 1; k < s.size(); ++k) {
      sg += std::pow(s[k].measured.gyr_sensor_radps[a] - s[k - 1].measured.gyr_sensor_radps[a], 2);
      sa += std::pow(s[k].measured.acc_sensor_mps2[a] - s[k - 1].measured.acc_sensor_mps2[a], 2);
    }
    const double n = static_cast<double>(s.size() - 1);
    const double ng = std::sqrt(sg / n / 2.0) / std::sqrt(100.0);
    const double na = std::sqrt(sa / n / 2.0) / std::sqrt(100.0);
    EXPECT_NEAR(ng / (0.005 * kDeg), 1.0, 0.05) << "gyro axis " << a;  // datasheet 0.005 °/s/√Hz
    EXPECT_NEAR(na / (400e-6 * kG), 1.0, 0.05) << "accel axis " << a;  // datasheet 400 µg/√Hz
  }
}

// With the DLPF on (1 kHz, DLPF_CFG 3: 44/42 Hz), the Welch average of the one-sided PSD between 2 and
// 8 Hz (Hann window, 1 s segments, no overlap) is N² (the filter's gain there is 1 − (8/42)⁴ ≈ 0.9987).
TEST(SimModel, NoiseDensityFromWelchPsdWithDlpf) {
  SimConfig cfg;
  cfg.rate_hz = 1000.0;
  cfg.dlpf_cfg = 3;
  cfg.seed = 11;
  Simulator sim(still(300.0), noise_only(), cfg);
  ASSERT_TRUE(sim.dlpf_applied());
  const std::size_t seg = 1000;
  std::vector<double> win(seg);
  double w2 = 0.0;
  for (std::size_t i = 0; i < seg; ++i) {
    win[i] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(seg));
    w2 += win[i] * win[i];
  }
  std::vector<std::array<double, 6>> buf;
  buf.reserve(seg);
  double psd[6] = {0, 0, 0, 0, 0, 0};
  int averages = 0;
  while (auto s = sim.next()) {
    buf.push_back({s->measured.gyr_sensor_radps[0], s->measured.gyr_sensor_radps[1],
                   s->measured.gyr_sensor_radps[2], s->measured.acc_sensor_mps2[0],
                   s->measured.acc_sensor_mps2[1], s->measured.acc_sensor_mps2[2]});
    if (buf.size() < seg) continue;
    for (int c = 0; c < 6; ++c) {
      double mean = 0.0;
      for (const auto& r : buf) mean += r[std::size_t(c)];
      mean /= static_cast<double>(seg);
      for (int bin = 2; bin <= 8; ++bin) {  // 1 Hz bins
        std::complex<double> x = 0.0;
        for (std::size_t i = 0; i < seg; ++i)
          x += win[i] * (buf[i][std::size_t(c)] - mean) *
               std::polar(1.0,
                          -2.0 * std::numbers::pi * bin * static_cast<double>(i) / static_cast<double>(seg));
        psd[c] += 2.0 * std::norm(x) / (1000.0 * w2);
      }
    }
    averages += 7;
    buf.clear();
  }
  ASSERT_EQ(averages, 300 * 7);
  for (int c = 0; c < 6; ++c) {
    const double density = std::sqrt(psd[c] / averages);
    const double n = c < 3 ? 0.005 * kDeg : 400e-6 * kG;
    EXPECT_NEAR(density / n, 1.0, 0.05) << "channel " << c;
  }
}

// Every reading is a whole number of LSB of the chosen range: 1/65.5 °/s at ±500 °/s, 1/8192 g at ±4 g.
// Sample k's time is k / rate, the double nearest to it (k · (1/rate) drifts off it: 69.10000000000001
// for sample 69100 at 1 kHz, and a log wrote that).
TEST(SimModel, SampleTimesAreTheNearestDoublesToKOverTheRate) {
  ScenarioOptions so;
  so.duration_s = 70.0;
  SimConfig cfg;
  cfg.rate_hz = 1000.0;
  Simulator sim(builtin_scenario("static-tilt", so), named_model("ideal"), cfg);
  std::size_t k = 0, off = 0;
  while (auto s = sim.next()) {
    if (s->measured.time_s != static_cast<double>(k) / 1000.0) ++off;
    if (k == 69100) {
      EXPECT_EQ(s->measured.time_s, 69.1);
    }
    ++k;
  }
  EXPECT_EQ(k, 70000U);
  EXPECT_EQ(off, 0U);
}

TEST(SimModel, QuantisationStepIsTheRangeLsb) {
  SimConfig cfg;
  cfg.accel_range = mpu6050::AccelRange::G4;
  cfg.gyro_range = mpu6050::GyroRange::Dps500;
  const auto s = run(builtin_scenario("random-motion", {.duration_s = 10.0}), named_model("mpu6050"), cfg);
  const double lsb_g = kDeg / 65.5, lsb_a = kG / 8192.0;
  std::size_t distinct_steps = 0;
  for (std::size_t k = 1; k < s.size(); ++k) {
    for (int a = 0; a < 3; ++a) {
      const double dg = (s[k].measured.gyr_sensor_radps[a] - s[0].measured.gyr_sensor_radps[a]) / lsb_g;
      const double da = (s[k].measured.acc_sensor_mps2[a] - s[0].measured.acc_sensor_mps2[a]) / lsb_a;
      ASSERT_NEAR(dg, std::round(dg), 1e-6);
      ASSERT_NEAR(da, std::round(da), 1e-6);
      distinct_steps +=
          std::fabs(s[k].measured.gyr_sensor_radps[a] - s[k - 1].measured.gyr_sensor_radps[a]) > 0;
    }
  }
  EXPECT_GT(distinct_steps, s.size());  // not trivially constant
  // And the smallest non-zero step of a still, noisy accelerometer is exactly one LSB.
  const auto q = run(still(5.0), named_model("mpu6050"), cfg);
  double smallest = 1e9;
  for (std::size_t k = 1; k < q.size(); ++k) {
    const double d = std::fabs(q[k].measured.acc_sensor_mps2.x() - q[k - 1].measured.acc_sensor_mps2.x());
    if (d > 0) smallest = std::min(smallest, d);
  }
  EXPECT_NEAR(smallest, lsb_a, 1e-12);
}

// 400 °/s about x with the ±250 °/s range: the word sits at +32767 (and −32768 the other way).
TEST(SimModel, ClipsAtFullScale) {
  // From the second sample on: the first is causal, it covers the rest before the spin starts at 0.
  const auto up = run(spin(Vec3d::UnitX(), 400.0, 2.0), named_model("mpu6050"), {});
  for (std::size_t k = 1; k < up.size(); ++k) {
    ASSERT_EQ(up[k].raw.gyr[0], 32767);
    ASSERT_NEAR(up[k].measured.gyr_sensor_radps.x(), 32767.0 / 131.0 * kDeg, 1e-12);
  }
  const auto down = run(spin(Vec3d::UnitX(), -400.0, 2.0), named_model("mpu6050"), {});
  for (std::size_t k = 1; k < down.size(); ++k) ASSERT_EQ(down[k].raw.gyr[0], -32768);
  // The ideal model neither quantises nor clips: it reads the 400 °/s.
  const auto ideal = run(spin(Vec3d::UnitX(), 400.0, 1.0), named_model("ideal"), {});
  EXPECT_NEAR(ideal[10].measured.gyr_sensor_radps.x(), 400.0 * kDeg, 1e-12);
}

// Mean of a still segment − truth = the drawn errors (bias, cross-axis, scale, nonlinearity,
// g-sensitivity), within 4σ of what cannot average out (white noise σ/√N, bias wander, ½ LSB).
TEST(SimModel, BiasAndScaleAppearWithTheDrawnValues) {
  const SensorModel m = named_model("mpu6050");
  for (std::uint64_t seed : {3ULL, 4ULL}) {
    SimConfig cfg;
    cfg.seed = seed;
    cfg.gyro_range = mpu6050::GyroRange::Dps500;
    cfg.accel_range = mpu6050::AccelRange::G4;
    const double fs_g = 500.0 * kDeg, fs_a = 4.0 * kG;
    struct Case {
      Scenario sc;
      Vec3d rate;
      bool accel_constant;  // gravity stays on sensor z (still, or spinning about z)
    };
    const Case cases[] = {
        {still(30.0), Vec3d::Zero(), true},
        {spin(Vec3d::UnitZ(), 200.0, 30.0), Vec3d(0, 0, 200.0 * kDeg), true},
        {spin(Vec3d(1, -1, 0.5), 150.0, 30.0), Vec3d(1, -1, 0.5).normalized() * 150.0 * kDeg, false},
    };
    for (const auto& c : cases) {
      Simulator sim(c.sc, m, cfg);
      const Chip chip = sim.chip();
      Vec3d sum_g = Vec3d::Zero(), sum_a = Vec3d::Zero(), sum_f = Vec3d::Zero();
      std::size_t n = 0;
      while (auto s = sim.next()) {
        sum_g += s->measured.gyr_sensor_radps;
        sum_a += s->measured.acc_sensor_mps2;
        sum_f += s->true_acc_sensor_mps2;  // the g-sensitivity term is linear in f: its mean will do
        ++n;
      }
      const double nn = static_cast<double>(n);
      const double tol_g = 4.0 * std::sqrt(std::pow(m.gyr.noise_density * 10.0, 2) / nn +
                                           std::pow(wander_sigma(m.gyr, 30.0), 2)) +
                           0.5 * kDeg / 65.5;
      const Vec3d eg = expected_output(chip.gyr, c.rate, fs_g, sum_f / nn);
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(sum_g[a] / nn, eg[a], tol_g) << "seed " << seed << " axis " << a;
      if (c.accel_constant) {
        const Vec3d ea = expected_output(chip.acc, Vec3d(0, 0, kG), fs_a, Vec3d::Zero());
        const double tol_a = 4.0 * std::sqrt(std::pow(m.acc.noise_density * 10.0, 2) / nn +
                                             std::pow(wander_sigma(m.acc, 30.0), 2)) +
                             0.5 * kG / 8192.0;
        for (int a = 0; a < 3; ++a)
          EXPECT_NEAR(sum_a[a] / nn, ea[a], tol_a) << "seed " << seed << " axis " << a;
      }
      // The drawn errors are large against that tolerance: the check has teeth.
      EXPECT_GT((chip.gyr.bias).cwiseAbs().maxCoeff(), 20.0 * tol_g);
    }
  }
}

TEST(SimModel, SameSeedSameChipWhateverTheScenario) {
  const SensorModel m = named_model("mpu6050");
  SimConfig cfg;
  cfg.seed = 42;
  const Simulator a(still(1.0), m, cfg);
  const Simulator b(builtin_scenario("drop"), m, cfg);
  EXPECT_EQ(a.chip().gyr.bias, b.chip().gyr.bias);
  EXPECT_EQ(a.chip().acc.misalignment, b.chip().acc.misalignment);
  EXPECT_EQ(a.chip().acc.nonlinearity, b.chip().acc.nonlinearity);
  EXPECT_EQ(a.chip().temp_offset_c, b.chip().temp_offset_c);
  cfg.seed = 43;
  const Simulator c(still(1.0), m, cfg);
  EXPECT_NE(a.chip().gyr.bias, c.chip().gyr.bias);
  EXPECT_NE(a.chip().acc.bias, c.chip().acc.bias);
  // Drawn within the datasheet tolerances.
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(std::fabs(a.chip().gyr.bias[k]), 20.0 * kDeg);
    EXPECT_LE(std::fabs(a.chip().gyr.scale[k]), 0.03);
  }
  EXPECT_LE(std::fabs(a.chip().acc.bias.z()), 0.080 * kG);
}

TEST(SimModel, ChipMetadataRoundTrips) {
  const Chip c = draw_chip(named_model("mpu6050"), 5);
  host::Metadata meta;
  write_chip_metadata(c, meta);
  const Chip r = read_chip_metadata(meta);
  EXPECT_EQ(r.gyr.bias, c.gyr.bias);
  EXPECT_EQ(r.gyr.g_sensitivity, c.gyr.g_sensitivity);
  EXPECT_EQ(r.acc.misalignment, c.acc.misalignment);
  EXPECT_EQ(r.acc.scale_tc, c.acc.scale_tc);
  EXPECT_EQ(r.temp_offset_c, c.temp_offset_c);
  for (const auto& [k, v] : meta.entries()) EXPECT_EQ(v.find('\n'), std::string::npos) << k;
}

TEST(SimModel, ModelJsonRoundTripsAndNamesBadFields) {
  const SensorModel m = named_model("thesis-unit");
  const SensorModel r = parse_model_json(model_to_json(m), "m.json");
  EXPECT_EQ(r.gyr.noise_density, m.gyr.noise_density);
  EXPECT_EQ(r.acc.bias_limit, m.acc.bias_limit);
  EXPECT_EQ(r.thesis_unit, true);
  EXPECT_EQ(r.quantise, true);
  try {
    parse_model_json(R"({"base": "mpu6050", "gyr": {"noise_density": -1}})", "bad-model.json");
    FAIL() << "accepted a negative noise density";
  } catch (const host::InputError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("bad-model.json"), std::string::npos) << w;
    EXPECT_NE(w.find("gyr.noise_density"), std::string::npos) << w;
    EXPECT_NE(w.find("-1"), std::string::npos) << w;
  }
  EXPECT_THROW(parse_model_json(R"({"gyr": {"noise_densty": 1}})", "m.json"), host::InputError);
}

// The thesis' figure (chapter 6, x axis, lying flat while cooling from ~57 °C): gyro offset −2.67 °/s
// at 55 °C (−350 LSB) and −2.10 °/s at 23 °C (−275 LSB); accel offset 0.21 m/s² at 24 °C rising by
// 8.8 mm/s² per K. Averages in 1-K bins of the chip's own temperature reading.
TEST(SimModel, ThesisUnitCoolingReproducesTheThesisFigure) {
  SimConfig cfg;
  cfg.rate_hz = 100.0;
  cfg.seed = 2016;
  Simulator sim(builtin_scenario("cooling"), named_model("thesis-unit"), cfg);
  double sum_g[80] = {}, sum_a[80] = {};
  double count[80] = {};
  while (auto s = sim.next()) {
    const long bin = std::lround(s->measured.temperature_c);
    if (bin < 0 || bin >= 80) continue;
    sum_g[bin] += s->measured.gyr_sensor_radps.x() / kDeg;
    sum_a[bin] += s->measured.acc_sensor_mps2.x();
    count[bin] += 1.0;
  }
  ASSERT_GT(count[55], 100.0);
  ASSERT_GT(count[23], 100.0);
  EXPECT_NEAR(sum_g[55] / count[55], -2.67, 0.05);
  EXPECT_NEAR(sum_g[23] / count[23], -2.10, 0.05);
  // Linear below the knee, steeper above: the slope between 26 and 40 °C is −0.015 °/s/K and above
  // 44 °C −0.022 °/s/K (to within what 1-K bins of a noisy, wandering bias allow).
  const double low = (sum_g[40] / count[40] - sum_g[26] / count[26]) / 14.0;
  const double high = (sum_g[55] / count[55] - sum_g[44] / count[44]) / 11.0;
  EXPECT_NEAR(low, -0.015, 0.003);
  EXPECT_NEAR(high, -0.022, 0.003);
  EXPECT_NEAR(sum_a[24] / count[24], 0.21, 0.02);
  EXPECT_NEAR(sum_a[55] / count[55], 0.21 + 0.0088 * 31.0, 0.02);
}

// DLPF: the ramp lag of the digital Butterworth equals its DC group delay; for fc ≪ fs it is the
// analog √2/(2π·fc). Against the datasheet's delay (Register Map 4.3) the match holds only near
// 44 Hz (5.1 vs 4.9 ms): docs/simulator.md tables the comparison.
TEST(SimModel, DlpfGroupDelay) {
  const double fs = 1000.0;
  for (std::size_t cfg = 1; cfg < mpu6050::kDlpf.size(); ++cfg) {
    const double fc = mpu6050::kDlpf[cfg].accel_bandwidth_hz;
    Butterworth2 f(fc, fs);
    double y = 0.0;
    for (int k = 0; k < 20000; ++k) y = f.step(static_cast<double>(k));
    EXPECT_NEAR(19999.0 - y, f.dc_group_delay_samples(), 1e-6) << fc;
    // Analog Butterworth: τ(0) = √2/ω_c. The prewarped bilinear map s = c·(z − 1)/(z + 1),
    // c = ω_c/tan(ω_c/2fs), scales the DC delay by c/(2fs) = x/tan x, x = π·fc/fs.
    const double analog_ms = std::numbers::sqrt2 / (2.0 * std::numbers::pi * fc) * 1e3;
    const double x = std::numbers::pi * fc / fs;
    EXPECT_NEAR(f.dc_group_delay_samples() / fs * 1e3, analog_ms * x / std::tan(x), 1e-9) << fc;
  }
  // −3 dB at the cut-off exactly (prewarped bilinear transform): steady sine amplitude 1/√2.
  Butterworth2 f(44.0, fs);
  double peak = 0.0;
  for (int k = 0; k < 4000; ++k) {
    const double y = f.step(std::sin(2.0 * std::numbers::pi * 44.0 * k / fs));
    if (k > 2000) peak = std::max(peak, std::fabs(y));
  }
  EXPECT_NEAR(peak, 1.0 / std::numbers::sqrt2, 2e-3);
  EXPECT_NEAR(Butterworth2(44.0, fs).dc_group_delay_samples(), 4.9, 0.3);  // datasheet 4.9 ms at 1 kHz
}

TEST(SimModel, IdealModelIsTheTruthExactly) {
  const auto s = run(builtin_scenario("random-motion", {.duration_s = 5.0}), named_model("ideal"), {});
  for (const auto& x : s) {
    ASSERT_EQ(x.measured.gyr_sensor_radps, x.true_gyr_sensor_radps);
    ASSERT_EQ(x.measured.acc_sensor_mps2, x.true_acc_sensor_mps2);
    ASSERT_EQ(x.measured.temperature_c, x.true_temperature_c);
    ASSERT_EQ(x.measured.time_s, x.true_time_s);
  }
}

// Dropped samples leave gaps in the sequence (and device time); jitter moves only the host time.
TEST(SimModel, DroppedSamplesAndJitter) {
  SensorModel m = named_model("ideal");
  m.drop_probability = 0.1;
  m.time_jitter_s = 1e-3;
  SimConfig cfg;
  cfg.rate_hz = 100.0;
  const auto s = run(still(600.0), m, cfg);
  const double n = 60000.0;
  EXPECT_NEAR(static_cast<double>(s.size()), 0.9 * n, 4.0 * std::sqrt(n * 0.1 * 0.9));
  double sj = 0.0;
  std::size_t gaps = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(s[k].measured.device_time_us, std::uint64_t(s[k].measured.sequence) * 10000U);
    if (k > 0) {
      ASSERT_GT(s[k].measured.sequence, s[k - 1].measured.sequence);
      gaps += s[k].measured.sequence != s[k - 1].measured.sequence + 1;
    }
    sj += std::pow(s[k].measured.time_s - s[k].measured.sequence * 0.01, 2);
  }
  EXPECT_GT(gaps, 1000U);
  EXPECT_NEAR(std::sqrt(sj / static_cast<double>(s.size())) / 1e-3, 1.0, 0.02);
}

// On-chip temperature sensor: 340 LSB/°C + 36.53 °C (table 6.2), plus the chip's drawn offset.
TEST(SimModel, TemperatureSensor) {
  SimConfig cfg;
  cfg.seed = 9;
  const auto s = run(still(1.0, 31.0), named_model("mpu6050"), cfg);
  const Chip c = draw_chip(named_model("mpu6050"), 9);
  EXPECT_NE(c.temp_offset_c, 0.0);
  for (const auto& x : s) {
    EXPECT_EQ(x.raw.temp, std::lround((31.0 + c.temp_offset_c - 36.53) * 340.0));
    EXPECT_NEAR(x.measured.temperature_c, 31.0 + c.temp_offset_c, 0.5 / 340.0 + 1e-12);
  }
}

TEST(SimModel, BadSettingsAreRefused) {
  SimConfig cfg;
  cfg.rate_hz = -5.0;
  EXPECT_THROW(Simulator(still(1.0), named_model("ideal"), cfg), std::invalid_argument);
  cfg = {};
  cfg.dlpf_cfg = 7;
  EXPECT_THROW(Simulator(still(1.0), named_model("ideal"), cfg), std::invalid_argument);
  cfg = {};
  cfg.earth_rate = true;  // without a latitude
  EXPECT_THROW(Simulator(still(1.0), named_model("ideal"), cfg), std::invalid_argument);
  EXPECT_THROW(named_model("mpu9250"), std::invalid_argument);
}

}  // namespace
