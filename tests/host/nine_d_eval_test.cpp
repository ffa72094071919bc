// The 6-D/9-D choice on the one road: the stages give the estimators NaN readings unless the
// magnetometer is switched on (Stages::set_magnetometer, `eval --mag`, `filter --mag`), a recording
// without one is refused naming its file, and BROAD's figures with the readings (three trials: the run
// stays short; skipped when the data is absent).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "imulab/core/estimators/gyro_integration.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/pipeline/benchmark.hpp"
#include "shared_data.hpp"

namespace imulab::host {
namespace {

// 60 s at 100 Hz turning about every axis from a heading of 60°, exact accelerometer, a field of 49 µT
// with a 65° dip, and a gyro bias of 0.5 °/s per axis: without the magnetometer nothing tells the
// filters the start's heading (they start at 0, from the accelerometer's tilt).
Recording turning_trial(bool mag) {
  Recording r;
  r.source = "synthetic-turning.csv";
  r.meta.set("sample_rate_hz", "100");
  r.has_mag = mag;
  const double dip = deg_to_rad(65.0);
  const Vec3d field(0.0, 49.0 * std::cos(dip), -49.0 * std::sin(dip));
  Quatd q = from_axis_angle<double>(Vec3d::UnitZ(), deg_to_rad(60.0)).q;
  for (int i = 0; i < 6000; ++i) {
    const double t = i / 100.0;
    const Vec3d w = 0.3 * Vec3d(0.8 * std::sin(0.7 * t), 0.9 * std::sin(1.1 * t + 1), std::sin(0.5 * t + 2));
    q = est::detail::integrate_body_rate(q, w, 0.01);
    ImuSampled s;
    s.time_s = t;
    s.gyr_sensor_radps = w + Vec3d::Constant(deg_to_rad(0.5));
    s.acc_sensor_mps2 = rotate_inverse(q, Vec3d(0, 0, 9.80665));
    if (mag) s.mag_sensor_uT = rotate_inverse(q, field);
    r.samples.push_back(s);
    r.truth_q_earth_sensor.push_back(q);
    r.movement.push_back(i >= 500 ? 1 : 0);  // scored after 5 s
  }
  return r;
}

TrialErrors run(const Recording& r, const std::string& estimator, bool mag) {
  auto e = make_estimator(estimator, {});
  return evaluate_trial(std::make_shared<const Recording>(r), *e, mag);
}

TEST(NineDRoad, WithoutTheSwitchTheReadingsNeverReachTheEstimators) {
  const Recording with = turning_trial(true), without = turning_trial(false);
  for (const std::string name : {"eskf", "offline", "madgwick", "mahony"}) {
    const TrialErrors a = run(with, name, false), b = run(without, name, false);
    // The same samples but for NaN readings: the same numbers, to the last bit.
    EXPECT_EQ(a.heading_deg, b.heading_deg) << name;
    EXPECT_EQ(a.inclination_deg, b.inclination_deg) << name;
    EXPECT_EQ(a.total_deg, b.total_deg) << name;
  }
  // Switched on, the field gives the heading the 6-D filter cannot know (60° off from the start).
  const TrialErrors six = run(with, "eskf", false), nine = run(with, "eskf", true);
  EXPECT_GT(six.heading_deg, 30.0);
  EXPECT_LT(nine.heading_deg, 1.5);  // the filter's own steady-state heading std is ≈ 1°
  EXPECT_LT(run(with, "offline", true).heading_deg, 1.5);
}

TEST(NineDRoad, ARecordingWithoutAMagnetometerIsRefusedNamingIt) {
  try {
    (void)run(turning_trial(false), "eskf", true);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("synthetic-turning.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("magnetometer"), std::string::npos) << e.what();
  }
}

// Three trials of different kinds: undisturbed slow rotation, tapping, a magnet attached at 1 cm.
TEST(NineDRoad, BroadTrialsWithTheMagnetometer) {
  for (const std::string name :
       {"02_undisturbed_slow_rotation_B", "24_disturbed_tapping_A", "32_disturbed_attached_magnet_1cm"}) {
    const std::string path = test::broad_trial(name);
    IMULAB_REQUIRE_FILE(path);
    const auto trial = load_benchmark_trial(path, true);
    ASSERT_TRUE(trial->has_mag);
    auto eskf6 = make_estimator("eskf", {});
    auto eskf9 = make_estimator("eskf", {});
    auto off9 = make_estimator("offline", {});
    const TrialErrors six = evaluate_trial(trial, *eskf6, false);
    const TrialErrors nine = evaluate_trial(trial, *eskf9, true);
    const TrialErrors smooth = evaluate_trial(trial, *off9, true);
    // Below the published means over all trials of VQF (2.436° total) and OfflineVQF (2.044°)
    // (Laidig & Seel 2023, BROAD; measured here 0.99/1.29/1.29° and 0.75/0.97/1.22°).
    EXPECT_LT(nine.total_deg, 2.436) << name;
    EXPECT_LT(smooth.total_deg, 2.044) << name;
    // The heading the readings give, against the gyro alone (6-D heading is unobservable).
    EXPECT_LT(nine.heading_deg, six.heading_deg) << name;
    // Heading only: the inclination stays the accelerometer's (within 0.05°, the bias and velocity
    // moving through their correlations with the heading).
    EXPECT_NEAR(nine.inclination_deg, six.inclination_deg, 0.05) << name;
    EXPECT_GT(eskf9->diagnostics().mag_norm_uT, 30.0) << name;  // Berlin: ≈ 44 µT in BROAD's units
  }
}

}  // namespace
}  // namespace imulab::host
