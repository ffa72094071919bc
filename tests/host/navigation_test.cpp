// Strapdown navigation on the simulator: WGS84 gravity against published values, the thesis'
// error growth and tilt coupling against their closed forms, the drop test, ZUPT on a hand-carried
// walk, redundant chips and the earth rate. Tolerances come from the physics stated beside each.
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imulab/analysis/navigation.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/simulator.hpp"

namespace {

namespace nav = imulab::host::nav;
namespace sim = imulab::host::sim;
using imulab::host::Recording;
using imulab::host::Vec3d;

constexpr double kDeg = std::numbers::pi / 180.0;

Recording run(const sim::Scenario& sc, const std::string& model, std::uint64_t seed = 1, int chips = 1,
              std::optional<double> latitude = std::nullopt, bool earth_rate = false) {
  sim::SimConfig cfg;
  cfg.seed = seed;
  cfg.chips = chips;
  cfg.latitude_deg = latitude;
  if (earth_rate) cfg.earth_rate = true;
  return sim::simulate(sc, sim::named_model(model), cfg);
}

// NIMA TR8350.2 (3rd ed.), table 3.4: normal gravity at the equator and at the poles.
TEST(Navigation, NormalGravityWgs84) {
  EXPECT_NEAR(nav::normal_gravity_mps2(0.0), 9.7803253359, 1e-10);
  EXPECT_NEAR(nav::normal_gravity_mps2(90.0), 9.8321849378, 1e-9);
  EXPECT_NEAR(nav::normal_gravity_mps2(-90.0), 9.8321849378, 1e-9);
  // The simulator's gravity at a latitude is the same Somigliana formula (height 0).
  sim::EarthModel e;
  e.latitude_deg = 53.55;
  EXPECT_NEAR(nav::normal_gravity_mps2(53.55), sim::gravity_mps2(e), 1e-12);
  // Height term: the free-air gradient near the surface is −3.086e-6 s⁻² (a textbook figure,
  // 2γ/a·(1 + f + m − 2f sin²φ) at 45°); 1000 m → −3.086 mm/s² to a few µm/s².
  const double dg = nav::normal_gravity_mps2(45.0, 1000.0) - nav::normal_gravity_mps2(45.0, 0.0);
  EXPECT_NEAR(dg, -3.086e-3, 5e-6);
  EXPECT_THROW(nav::normal_gravity_mps2(91.0), std::invalid_argument);
  EXPECT_THROW(nav::normal_gravity_mps2(10.0, 1e6), std::invalid_argument);
  // Earth rate: 7.292115e-5 rad/s = 4.178e-3 °/s (docs/thesis.md), below one MPU6050 LSB at ±250 °/s.
  EXPECT_NEAR(imulab::earth::kRate_radps / kDeg, 4.178e-3, 1e-6);
  EXPECT_LT(imulab::earth::kRate_radps / kDeg, 250.0 / 32768.0);
}

// Thesis figure 2: a constant 0.1 m/s² error gives ½·b·t² = 5 m after 10 s (the issue: within 1 %),
// and an uncorrected 1° tilt leaks g·sin θ: ½·g·sin(1°)·t² (within 2 %). The trapezoidal rule is exact
// for a constant acceleration, so the error is rounding only; the bounds are what we assert.
TEST(Navigation, ErrorGrowthAndTiltCoupling) {
  const auto rows = nav::error_growth({});
  ASSERT_EQ(rows.size(), 11U);
  const auto& last = rows.back();
  EXPECT_NEAR(last.t_s, 10.0, 1e-9);
  EXPECT_NEAR(last.bias_error_m, 5.0, 0.01 * 5.0);
  const double tilt = 0.5 * imulab::earth::kStandardGravity_mps2 * std::sin(1.0 * kDeg) * 100.0;
  EXPECT_NEAR(last.tilt_error_m, tilt, 0.02 * tilt);
  // With the MPU6050's accelerometer noise on top (the thesis' noisy simulation): a velocity random
  // walk, 1σ = N·√(t³/3) = 7.2 cm per axis at 10 s; the other axes add in quadrature only (< 1 mm).
  const double sigma = 400e-6 * 9.80665 * std::sqrt(1000.0 / 3.0);
  EXPECT_NEAR(last.noise_sigma_m, sigma, 1e-9);
  EXPECT_NEAR(last.noisy_error_m, 5.0, 4.0 * sigma);
  for (const auto& r : rows) {
    EXPECT_NEAR(r.bias_error_m, 0.5 * 0.1 * r.t_s * r.t_s, 1e-6 + 0.01 * r.bias_analytic_m);
    EXPECT_NEAR(r.tilt_error_m, r.tilt_analytic_m, 1e-6 + 0.02 * r.tilt_analytic_m);
  }
}

// With the ideal sensor the gyro integrator reproduces the simulator's orientation (its rate is defined
// to carry q_k−1 to q_k), so strapdown with it equals strapdown with the truth, and both follow the
// walk's truth to the integration error of the trapezoidal rule on smooth motion (sub-millimetre).
TEST(Navigation, IdealWalkFollowsTruth) {
  const Recording rec = run(sim::builtin_scenario("walk"), "ideal");
  nav::NavParams p;
  auto est = imulab::host::make_estimator("gyro");
  const auto r = nav::navigate(rec, *est, p);
  ASSERT_EQ(r.states.size(), rec.size());
  ASSERT_TRUE(r.report.aligned);
  double worst = 0.0;
  for (std::size_t i = 0; i < rec.size(); ++i)
    worst = std::max(worst, (r.states[i].pos_m - rec.truth_pos_m[i]).norm());
  EXPECT_LT(worst, 1e-3);
}

// The ZUPT criterion on the 60 s hand-carried walk (4 × 5 m, rests and turns), a calibrated
// MPU6050 (noise, bias instability and random walk stay), truth orientation: with ZUPT the final error
// ≤ 2 % of the 20 m. Physics: a velocity random walk N_a = 400 µg/√Hz gives σ_p = N_a·√(T³/3) per axis
// over one 8 s leg, 5 cm (the linear de-drift between rests halves it: N_a·√(T³/12)), i.e. ≤ 10 cm
// over four independent legs; without ZUPT the same noise and
// the bias terms act for 60 s (σ ≈ 1 m from the noise alone), so it is several times larger.
TEST(Navigation, ZuptWalk) {
  const Recording rec = run(sim::builtin_scenario("walk"), "mpu6050-calibrated");
  nav::NavParams p;
  const auto without = nav::navigate(rec, rec.truth_q_earth_sensor, p);
  p.zupt = true;
  const auto with = nav::navigate(rec, rec.truth_q_earth_sensor, p);
  const double e_with = (with.states.back().pos_m - rec.truth_pos_m.back()).norm();
  const double e_without = (without.states.back().pos_m - rec.truth_pos_m.back()).norm();
  EXPECT_LE(e_with, 0.02 * 20.0);
  EXPECT_GT(e_without, 3.0 * e_with);
  // Rest detection: the truth rests 3 + 3×(2 + 2) + 7 = 22 s (turns are motion); the window blurs
  // each edge by up to half its 0.25 s.
  const double rest_s = static_cast<double>(with.report.rest_samples) / 200.0;
  EXPECT_NEAR(rest_s, 22.0, 1.5);
  std::printf("walk 20 m: final error with ZUPT %.3f m, without %.3f m (%.1f×)\n", e_with, e_without,
              e_without / e_with);
}

// The same walk with an estimator's orientation instead of the truth (the criterion: ≤ 2 % of
// the 20 m with ZUPT): the gyro integrator after the alignment, ZUPT levelling the attitude and
// re-estimating the gyro bias at every rest, and the velocity left at the end of each motion removed as
// a linear drift. Budget per 8 s leg and axis (σ), N_a = 400 µg/√Hz, N_g = 0.005 °/s/√Hz, 2–3 s rests:
// the levelling's constant tilt error is a constant acceleration error, removed by the de-drift; the
// velocity random walk's bridge N_a·√(T³/12) = 2.6 cm; the rest's gyro-bias error N_g/√T_r drifting the
// tilt, g·b·T³/12 = 2 cm; the angle random walk ≈ 2 cm — about 4 cm, 8 cm over four legs, ~0.12 m
// radial over three axes, so 0.4 m is above a 3σ bound. Without the de-drift the levelling's error
// stays (≈ 0.3 m σ); without the levelling the gyro's bias instability tilts it far more.
TEST(Navigation, ZuptWalkWithGyroEstimator) {
  const Recording rec = run(sim::builtin_scenario("walk"), "mpu6050-calibrated");
  nav::NavParams p;
  p.zupt = true;
  auto est = imulab::host::make_estimator("gyro");
  const auto full = nav::navigate(rec, *est, p);
  p.zupt_drift = false;
  const auto levelled = nav::navigate(rec, *est, p);
  p.rest_level = false;
  const auto plain = nav::navigate(rec, *est, p);
  const double e_full = (full.states.back().pos_m - rec.truth_pos_m.back()).norm();
  const double e_levelled = (levelled.states.back().pos_m - rec.truth_pos_m.back()).norm();
  const double e_plain = (plain.states.back().pos_m - rec.truth_pos_m.back()).norm();
  EXPECT_LE(e_full, 0.02 * 20.0);
  EXPECT_LT(e_levelled, 0.05 * 20.0);
  EXPECT_LT(e_levelled, e_plain);
  EXPECT_EQ(full.report.levellings, 8U);  // 3 s start, 3 × (before and after a turn), 7 s end
  // Motions between two rests: 4 legs and 3 turns.
  EXPECT_EQ(full.report.drift_corrections, 7U);
  std::printf(
      "walk, gyro estimator + ZUPT: %.3f m levelled and de-drifted, %.3f m levelled only, %.3f m "
      "neither\n",
      e_full, e_levelled, e_plain);
}

// The default estimator on the same walk. Its bounded-motion pseudo-measurement (velocity ~ N(0, 2 m/s))
// is a hand-held prior: over an 8 s leg it reads the travelled velocity as a tilt and leans up to 3.4°,
// so the rest after each leg is hidden from the detector (g·2.5° = 0.43 m/s² > 0.12) and the legs' ends
// are off by metres mid-walk. With that prior wide (motion_vel = 1000 m/s) it is the gyro integrator
// between rests plus its own bias estimate, and the budget above holds.
TEST(Navigation, ZuptWalkWithDefaultEstimator) {
  const Recording rec = run(sim::builtin_scenario("walk"), "mpu6050-calibrated");
  nav::NavParams p;
  p.zupt = true;
  auto est = imulab::host::make_estimator(imulab::host::kDefaultEstimator);
  const auto dflt = nav::navigate(rec, *est, p);
  auto wide = imulab::host::make_estimator(imulab::host::kDefaultEstimator);
  wide->set_param("motion_vel", 1000.0);
  const auto r = nav::navigate(rec, *wide, p);
  const double e_dflt = (dflt.states.back().pos_m - rec.truth_pos_m.back()).norm();
  const double e_wide = (r.states.back().pos_m - rec.truth_pos_m.back()).norm();
  EXPECT_LE(e_wide, 0.02 * 20.0);
  EXPECT_EQ(r.report.levellings, 8U);
  std::printf("walk, %s + ZUPT: %.3f m with motion_vel = 1000 m/s, %.3f m at its defaults\n",
              std::string(imulab::host::kDefaultEstimator).c_str(), e_wide, e_dflt);
}

// The drop from 30 m (thesis outlook) with the full MPU6050 model: fall time within 1 % of √(2h/g)
// and height within 2 %. Sampling at 200 Hz resolves the fall's ends to a sample (5 ms of 2.47 s).
TEST(Navigation, DropFrom30m) {
  sim::ScenarioOptions o;
  o.height_m = 30.0;
  const Recording rec = run(sim::builtin_scenario("drop", o), "mpu6050");
  const auto d = nav::analyse_drop(rec);
  const double t_true = std::sqrt(2.0 * 30.0 / 9.80665);
  EXPECT_NEAR(d.fall_time_s, t_true, 0.01 * t_true);
  EXPECT_NEAR(d.height_m, 30.0, 0.02 * 30.0);
  EXPECT_NEAR(d.start_s, 1.0, 0.01);  // the scenario holds 1 s first
  // No free fall in a still recording: a clear error.
  EXPECT_THROW(nav::analyse_drop(run(sim::builtin_scenario("static-tilt"), "mpu6050")),
               std::invalid_argument);
}

// Four chips fused: white noise density 2.0 ± 0.2 × lower (1/√4). The differences estimator has a
// relative standard error of 1/√(2·M) ≈ 0.6 % with M = 12 000 samples; the single chip's density also
// matches the model's datasheet figure within 5 % (quantisation adds < 0.2 % of variance).
TEST(Navigation, RedundantChipsNoise) {
  sim::ScenarioOptions o;
  o.duration_s = 60.0;
  const auto sc = sim::builtin_scenario("static-tilt", o);
  const Recording one = run(sc, "mpu6050", 3, 1);
  const Recording four = run(sc, "mpu6050", 3, 4);
  const auto m = sim::named_model("mpu6050");
  for (int axis = 0; axis < 3; ++axis) {
    for (int sensor = 0; sensor < 2; ++sensor) {
      auto density = [&](const Recording& r) {
        std::vector<double> x;
        for (const auto& s : r.samples)
          x.push_back(sensor == 0 ? s.gyr_sensor_radps[axis] : s.acc_sensor_mps2[axis]);
        return nav::white_noise_density(x, 200.0);
      };
      const double n1 = density(one), n4 = density(four);
      const double datasheet = sensor == 0 ? m.gyr.noise_density : m.acc.noise_density;
      EXPECT_NEAR(n1, datasheet, 0.05 * datasheet) << "sensor " << sensor << " axis " << axis;
      EXPECT_NEAR(n1 / n4, 2.0, 0.2) << "sensor " << sensor << " axis " << axis;
    }
  }
  // One chip of the fused board is the same chip as a single-chip run with the same seed.
  sim::SimConfig cfg;
  cfg.seed = 3;
  cfg.chips = 4;
  const sim::RedundantSimulator board(sc, m, cfg);
  EXPECT_EQ(board.chips(), 4U);
  EXPECT_EQ(board.chip_simulator(0).chip().gyr.bias, sim::draw_chip(m, 3).gyr.bias);
  EXPECT_NE(board.chip_simulator(1).chip().gyr.bias, board.chip_simulator(0).chip().gyr.bias);
}

// Earth rate: a tactical-grade gyro lying still at 53.55° N for 60 s, integrated without a gyro-bias
// alignment. Uncompensated, the north component Ω_E·cos φ tilts the attitude linearly, θ = Ω_N·t, and
// the leaked gravity gives a horizontal error g·Ω_N·t³/6 (the integral of ½·g·θ' t² terms); the
// compensation removes it, leaving the chip's bias (±1 °/h against Ω_N = 8.9 °/h) and accelerometer
// terms: below a quarter of it. (The yaw from Ω_E·sin φ turns the tilt axis by 0.2° only.)
TEST(Navigation, EarthRateTacticalGyro) {
  constexpr double lat = 53.55;
  sim::ScenarioOptions o;
  o.duration_s = 60.0;
  const Recording rec = run(sim::builtin_scenario("static-tilt", o), "tactical", 1, 1, lat, true);
  nav::NavParams p;
  p.latitude_deg = lat;
  p.align_gyro_bias = false;
  auto est = imulab::host::make_estimator("gyro");
  const auto off = nav::navigate(rec, *est, p);
  p.earth_rate = true;
  const auto on = nav::navigate(rec, *est, p);
  auto horizontal = [](const nav::NavResult& r) {
    return std::hypot(r.states.back().pos_m.x(), r.states.back().pos_m.y());
  };
  const double t = rec.samples.back().time_s;
  const double expected =
      nav::normal_gravity_mps2(lat) * imulab::earth::kRate_radps * std::cos(lat * kDeg) * t * t * t / 6.0;
  // Both runs carry the same chip bias; their difference is the earth rate's effect alone (the
  // Coriolis term at these speeds is < 1 mm).
  const Vec3d diff = off.states.back().pos_m - on.states.back().pos_m;
  EXPECT_NEAR(std::hypot(diff.x(), diff.y()), expected, 0.03 * expected);
  EXPECT_LT(horizontal(on), 0.25 * expected);
  std::printf(
      "earth rate, tactical gyro, 60 s: horizontal error %.2f m uncompensated (g·Ω_N·t³/6 = %.2f m), "
      "%.2f m compensated\n",
      horizontal(off), expected, horizontal(on));
}

TEST(Navigation, BadParametersAreRefused) {
  const Recording rec = run(sim::builtin_scenario("static-tilt"), "ideal");
  nav::NavParams p;
  p.earth_rate = true;  // without a latitude
  auto est = imulab::host::make_estimator(imulab::host::kDefaultEstimator);
  EXPECT_THROW(nav::navigate(rec, *est, p), std::invalid_argument);
  nav::NavParams q;
  std::vector<imulab::Quatd> too_few(3);
  EXPECT_THROW(nav::navigate(rec, too_few, q), std::invalid_argument);
}

}  // namespace
