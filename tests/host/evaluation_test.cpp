// The BROAD metrics against hand-computed cases, the estimator registry's validation, and every
// estimator on the simulated MPU6050 (fixed seeds) through the host path (registry + run_estimator).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/core/rotation.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::host {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Quatd about(const Vec3d& axis, double deg) { return from_axis_angle<double>(axis, deg_to_rad(deg)).q; }

TEST(BroadMetrics, PureYawErrorIsAllHeading) {
  const Quatd ref = to_quaternion(EulerZyxDeg<double>{20.0, -35.0, 110.0});
  const Quatd est = about(Vec3d::UnitZ(), 10.0) * ref;  // e = q_est ⊗ q_ref* = yaw 10° in the earth frame
  const ErrorAngles e = error_angles(est, ref);
  EXPECT_NEAR(rad_to_deg(e.heading_rad), 10.0, 1e-9);
  EXPECT_NEAR(rad_to_deg(e.total_rad), 10.0, 1e-9);
  EXPECT_NEAR(rad_to_deg(e.inclination_rad), 0.0, 1e-6);
}

TEST(BroadMetrics, PureTiltErrorIsAllInclination) {
  const Quatd ref = to_quaternion(EulerZyxDeg<double>{-5.0, 12.0, -70.0});
  for (const Vec3d& axis : {Vec3d(1, 0, 0), Vec3d(0, 1, 0), Vec3d(1, -2, 0)}) {
    const Quatd est = about(axis, 7.0) * ref;  // about a horizontal earth axis
    const ErrorAngles e = error_angles(est, ref);
    EXPECT_NEAR(rad_to_deg(e.inclination_rad), 7.0, 1e-9);
    EXPECT_NEAR(rad_to_deg(e.total_rad), 7.0, 1e-9);
    EXPECT_NEAR(rad_to_deg(e.heading_rad), 0.0, 1e-9);
  }
}

TEST(BroadMetrics, SignAndScaleOfTheQuaternionsDoNotMatter) {
  const Quatd ref = to_quaternion(EulerZyxDeg<double>{30.0, 10.0, 5.0});
  const Quatd est = about(Vec3d(1, 1, 0), 4.0) * about(Vec3d::UnitZ(), 3.0) * ref;
  const ErrorAngles a = error_angles(est, ref);
  const ErrorAngles b = error_angles(Quatd{-2 * est.w, -2 * est.x, -2 * est.y, -2 * est.z}, ref);
  EXPECT_NEAR(a.total_rad, b.total_rad, 1e-12);
  EXPECT_NEAR(a.heading_rad, b.heading_rad, 1e-12);
  EXPECT_NEAR(a.inclination_rad, b.inclination_rad, 1e-12);
  // Hand check of the decomposition: e = tilt 4° ⊗ yaw 3° → heading 3°, inclination 4°.
  EXPECT_NEAR(rad_to_deg(a.heading_rad), 3.0, 1e-9);
  EXPECT_NEAR(rad_to_deg(a.inclination_rad), 4.0, 1e-9);
}

TEST(BroadMetrics, RmsOverMovementSamplesIgnoringNaN) {
  const Quatd ref = Quatd::identity();
  const std::vector<Quatd> est{about(Vec3d::UnitX(), 3.0), about(Vec3d::UnitX(), 4.0),
                               about(Vec3d::UnitX(), 50.0), about(Vec3d::UnitX(), 60.0)};
  const std::vector<Quatd> refs{ref, ref, ref, Quatd{kNaN, kNaN, kNaN, kNaN}};
  const std::vector<std::uint8_t> movement{1, 1, 0, 1};  // sample 2 not evaluated, sample 3 has no reference
  const TrialErrors r = broad_errors(est, refs, movement);
  EXPECT_NEAR(r.inclination_deg, std::sqrt((9.0 + 16.0) / 2.0), 1e-9);
  EXPECT_NEAR(r.total_deg, std::sqrt((9.0 + 16.0) / 2.0), 1e-9);
  EXPECT_NEAR(r.heading_deg, 0.0, 1e-9);
  EXPECT_EQ(r.samples, 2U);
  // No movement flags: every sample counts; nothing left: NaN.
  EXPECT_NEAR(broad_errors(std::span(est).first(3), std::span(refs).first(3), {}).inclination_deg,
              std::sqrt((9.0 + 16.0 + 2500.0) / 3.0), 1e-9);
  EXPECT_TRUE(std::isnan(broad_errors(est, refs, std::vector<std::uint8_t>{0, 0, 0, 0}).total_deg));
  EXPECT_THROW(broad_errors(est, std::span(refs).first(2), {}), std::invalid_argument);
}

TEST(Registry, ListsEveryEstimatorWithItsParameters) {
  const auto& list = list_estimators();
  for (const char* name : {"madgwick", "mahony", "complementary", "gyro"}) {
    const EstimatorInfo& info = estimator_info(name);
    EXPECT_EQ(info.name, name);
    EXPECT_FALSE(info.summary.empty());
  }
  EXPECT_GE(list.size(), 4U);
  EXPECT_EQ(estimator_info("madgwick").params.at(0).name, "beta");
  EXPECT_DOUBLE_EQ(estimator_info("madgwick").params.at(0).default_value, 0.1);
  EXPECT_DOUBLE_EQ(estimator_info("mahony").params.at(0).default_value, 0.5);
  EXPECT_NO_THROW(estimator_info(std::string(kDefaultEstimator)));
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Registry, BadNamesAndValuesAreClearErrors) {
  const std::vector<ParamValue> bad_key{{"betta", 0.1}};
  const std::string k = error_of([&] { make_estimator("madgwick", bad_key); });
  EXPECT_NE(k.find("madgwick"), std::string::npos) << k;
  EXPECT_NE(k.find("betta"), std::string::npos) << k;
  EXPECT_NE(k.find("beta"), std::string::npos) << k;
  const std::vector<ParamValue> bad_value{{"beta", 50.0}};
  const std::string v = error_of([&] { make_estimator("madgwick", bad_value); });
  EXPECT_NE(v.find("50"), std::string::npos) << v;
  EXPECT_NE(v.find("[0, 10]"), std::string::npos) << v;
  const std::string n = error_of([] { make_estimator("madgwik"); });
  EXPECT_NE(n.find("madgwik"), std::string::npos) << n;
  EXPECT_NE(n.find("mahony"), std::string::npos) << n;
  EXPECT_NE(error_of([] { parse_param_assignment("beta"); }).find("KEY=VALUE"), std::string::npos);
  EXPECT_NE(error_of([] { parse_param_assignment("beta=fast"); }).find("fast"), std::string::npos);
  EXPECT_EQ(parse_param_assignment("kp=0.3").value, 0.3);
  const std::vector<ParamValue> ok{{"kp", 0.3}, {"ki", 0.0}};
  auto m = make_estimator("mahony", ok, Precision::Float);
  EXPECT_EQ(m->precision(), Precision::Float);
  EXPECT_NEAR(m->params().at(0).value, 0.3, 1e-7);
  EXPECT_EQ(m->clone()->name(), "mahony");
}

// A flag (init_from_acc, dyn_acc) took any value in [0, 1]: 0.5 was accepted and read as off.
TEST(Registry, AFlagIsZeroOrOneAndNothingBetween) {
  std::size_t flags = 0;
  for (const auto& e : list_estimators())
    for (const auto& p : e.params) {
      if (!p.flag) continue;
      ++flags;
      EXPECT_EQ(p.unit, "0/1") << e.name << " " << p.name;
      const std::vector<ParamValue> half{{p.name, 0.5}}, off{{p.name, 0.0}}, on{{p.name, 1.0}};
      const std::string why = error_of([&] { make_estimator(e.name, half); });
      EXPECT_NE(why.find("is a flag: 0 (off) or 1 (on)"), std::string::npos) << e.name << ": " << why;
      EXPECT_NO_THROW(make_estimator(e.name, off));
      EXPECT_NO_THROW(make_estimator(e.name, on));
    }
  EXPECT_GE(flags, 4U) << "init_from_acc of madgwick, mahony and complementary; thesis_ekf's dyn_acc";
}

// The accelerometer's full scale is one parameter, acc_sat_mps2 (m/s², 0 = no check), in every
// estimator that has one; it was `acc_saturation` (no way to turn it off) in the three thesis filters.
// A level board at rest, then 3 s in which the accelerometer's y component sits at a full scale of
// 8 m/s² (|a| = g, 54.6° of roll if believed): with the check the estimate stays level, without it the
// estimate follows the accelerometer.
TEST(Registry, TheAccelerometersFullScaleIsOneParameterWithZeroForOff) {
  constexpr double g = 9.80665, rate_hz = 200.0, full_scale = 8.0;
  Recording rec;
  rec.meta.set("sample_rate_hz", "200");
  for (int i = 0; i < 1000; ++i) {
    ImuSampled s;
    s.time_s = i / rate_hz;
    s.gyr_sensor_radps = Vec3d::Zero();
    s.acc_sensor_mps2 =
        i < 400 ? Vec3d(0, 0, g) : Vec3d(0, full_scale, std::sqrt(g * g - full_scale * full_scale));
    rec.samples.push_back(s);
  }
  const Quatd level = Quatd::identity();
  std::size_t with_check = 0;
  for (const auto& e : list_estimators())
    for (const auto& p : e.params) {
      if (p.name.find("sat") == std::string::npos) continue;
      ++with_check;
      EXPECT_EQ(p.name, "acc_sat_mps2") << e.name;
      EXPECT_EQ(p.unit, "m/s^2") << e.name;
      EXPECT_EQ(p.min, 0.0) << e.name << ": 0 turns the check off";
      const auto tilt_deg = [&](double sat) {
        const std::vector<ParamValue> params{{"acc_sat_mps2", sat}};
        auto est = make_estimator(e.name, params);
        const auto q = run_estimator(*est, rec);
        return rad_to_deg(error_angles(q.back(), level).inclination_rad);
      };
      EXPECT_LT(tilt_deg(full_scale), 0.5) << e.name << ": samples at full scale only predict";
      EXPECT_GT(tilt_deg(0.0), 5.0) << e.name << ": with the check off the accelerometer is believed";
    }
  EXPECT_GE(with_check, 8U) << "madgwick, mahony, complementary, kalman1d, thesis-ekf, quaternion-ekf, eskf, "
                               "offline";
  const std::vector<ParamValue> old_name{{"acc_saturation", 19.6}};
  const std::string why = error_of([&] { make_estimator("kalman1d", old_name); });
  EXPECT_NE(why.find("now called 'acc_sat_mps2'"), std::string::npos) << why;
}

// ---- Simulated scenarios with truth ----

Recording simulate(const std::string& scenario, const std::string& model, const sim::ScenarioOptions& o,
                   std::uint64_t seed = 7) {
  sim::SimConfig cfg;
  cfg.rate_hz = 200.0;
  cfg.seed = seed;
  return sim::simulate(sim::builtin_scenario(scenario, o), sim::named_model(model), cfg);
}

// Inclination RMS (deg) over samples [from, end).
double inclination_rms_deg(const std::vector<Quatd>& q, const Recording& rec, std::size_t from) {
  return broad_errors(std::span(q).subspan(from), std::span(rec.truth_q_earth_sensor).subspan(from), {})
      .inclination_deg;
}

const std::vector<std::string> kCorrecting{"madgwick", "mahony", "complementary", "eskf"};

TEST(Simulated, EveryCorrectingEstimatorConvergesToAStaticTilt) {
  const Recording rec =
      simulate("static-tilt", "ideal", {.roll_deg = 30.0, .pitch_deg = -20.0, .duration_s = 40.0});
  std::vector<std::string> names = kCorrecting;
  names.emplace_back("offline");  // its run() is the two-pass smoother
  for (const auto& name : names)
    for (const Precision p : {Precision::Double, Precision::Float}) {
      auto e = make_estimator(name, {}, p);
      const auto q = run_estimator(*e, rec);
      const double err = rad_to_deg(error_angles(q.back(), rec.truth_q_earth_sensor.back()).inclination_rad);
      EXPECT_LT(err, 0.1) << name << (p == Precision::Float ? " float" : " double");
    }
}

// The mpu6050 model's white noise and quantisation only (its bias, scale and misalignment terms would
// make the accelerometer itself report a tilt off by up to a few degrees: no 6D filter can remove that).
TEST(Simulated, ConvergesUnderMpu6050NoiseAfterAMinute) {
  sim::SensorModel m = sim::named_model("mpu6050");
  for (sim::SensorErrorParams* s : {&m.gyr, &m.acc}) {
    const double nd = s->noise_density;
    *s = sim::SensorErrorParams{};
    s->noise_density = nd;
  }
  sim::SimConfig cfg;
  cfg.seed = 11;
  const Recording rec = sim::simulate(
      sim::builtin_scenario("static-tilt", {.roll_deg = 45.0, .pitch_deg = 10.0, .duration_s = 80.0}), m,
      cfg);
  const std::size_t from = rec.size() - 20 * 200;  // the last 20 s, after a minute
  for (const auto& name : kCorrecting) {
    auto e = make_estimator(name);
    const auto q = run_estimator(*e, rec);
    const double rms = inclination_rms_deg(q, rec, from);
    EXPECT_LT(rms, 0.1) << name;
    RecordProperty(name + "_incl_rms_deg", std::to_string(rms));
  }
}

// Random motion (60 s, 60 °/s RMS, 1 m/s² RMS acceleration), started from the truth. Ideal sensor:
// gyro integration is off only by the coning of the step-mean rates (measured 0.46°), the correcting
// filters by the accelerations they take for gravity. Full mpu6050 model: its turn-on gyro bias (up
// to ±20 °/s, the datasheet ZRO tolerance) and scale errors dominate: gyro integration drifts away
// (unbounded, not checked), the correcting filters stay bounded (measured 9–13°; no gyro calibration).
TEST(Simulated, ErrorBoundedUnderRandomMotion) {
  for (const char* model : {"ideal", "mpu6050"}) {
    const bool ideal = std::string(model) == "ideal";
    const Recording rec = simulate("random-motion", model, {});
    for (const auto& name : {"madgwick", "mahony", "complementary", "eskf", "offline", "gyro"})
      for (const Precision p : {Precision::Double, Precision::Float}) {
        const bool gyro = std::string(name) == "gyro";
        if (gyro && !ideal) continue;
        auto e = make_estimator(name, {}, p);
        e->reset(rec.truth_q_earth_sensor.front());
        const auto q = run_estimator(*e, rec);
        const double rms = inclination_rms_deg(q, rec, 0);
        const double bound = gyro ? 1.0 : ideal ? 3.0 : 20.0;
        EXPECT_LT(rms, bound) << name << " " << model;
        // Bounded, not drifting: the last quarter is no worse than twice the whole run.
        EXPECT_LT(inclination_rms_deg(q, rec, rec.size() * 3 / 4), 2.0 * rms + 0.5) << name << " " << model;
        for (const Quatd& x : q) ASSERT_TRUE(is_finite(x)) << name;
      }
  }
}

TEST(Simulated, NaNSampleAndBadDtAreSkippedAndCountedOnTheHostPath) {
  Recording rec = simulate("static-tilt", "ideal", {.roll_deg = 10.0, .duration_s = 2.0});
  rec.samples[100].gyr_sensor_radps.x() = kNaN;
  rec.samples[200].time_s = rec.samples[199].time_s;          // dt = 0
  rec.samples[300].time_s = rec.samples[299].time_s - 0.001;  // dt < 0
  for (const auto& name : kCorrecting) {
    auto e = make_estimator(name);
    const auto q = run_estimator(*e, rec);
    const auto d = e->diagnostics();
    EXPECT_EQ(d.skipped_nonfinite, 1U) << name;
    EXPECT_GE(d.skipped_dt, 2U) << name;
    EXPECT_EQ(q[100], q[99]) << name;
    EXPECT_EQ(q[200], q[199]) << name;
    for (const Quatd& x : q) ASSERT_TRUE(is_finite(x)) << name;
  }
}

// set_params through the registry mid-run: the output moves by at most one step's motion.
TEST(Simulated, SetParamMidRunDoesNotJump) {
  const Recording rec = simulate("random-motion", "mpu6050", {.duration_s = 10.0});
  const auto dt = sample_steps(rec);
  for (const auto& [name, key, value] : std::vector<std::tuple<std::string, std::string, double>>{
           {"madgwick", "beta", 1.0}, {"mahony", "kp", 3.0}, {"complementary", "tau_s", 0.1}}) {
    auto e = make_estimator(name);
    const std::size_t k = rec.size() / 2;
    for (std::size_t i = 0; i < k; ++i) e->update(rec.samples[i], dt[i]);
    const Quatd before = e->orientation();
    e->set_param(key, value);
    EXPECT_EQ(e->orientation(), before);
    e->update(rec.samples[k], dt[k]);
    const double step = 2.0 * std::acos(std::min(1.0, std::fabs(dot(e->orientation(), before))));
    const double motion = rec.samples[k].gyr_sensor_radps.norm() * dt[k];
    EXPECT_LE(step, motion + 0.02) << name;  // rate step + one correction step (≤ 0.015 rad here)
  }
}

}  // namespace
}  // namespace imulab::host
