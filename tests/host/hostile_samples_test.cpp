// Hostile samples through the registry (every registered estimator, both precisions): a sample beyond
// the physically possible is skipped and counted, and the estimate does not move; the recording's
// ranges (sensor_range.hpp) narrow the input limits and set acc_sat_mps2, so that a saturated
// accelerometer does not tilt the estimate.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/core/conventions.hpp"
#include "imulab/core/earth.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/estimators/sensor_range.hpp"

namespace imulab::host {
namespace {

constexpr double kG = earth::kStandardGravity_mps2;
constexpr double kRate = 200.0;  // Hz

Metadata meta(std::initializer_list<std::pair<const char*, const char*>> kv) {
  Metadata m;
  for (const auto& [k, v] : kv) m.set(k, v);
  return m;
}

// A level board at rest: white noise on both sensors (σ 0.005 rad/s and 0.02 m/s² per sample, an
// MPU6050 at 200 Hz), fixed seed; truth the identity.
Recording level_board(double duration_s, std::uint64_t seed = 11) {
  Recording r;
  r.source = "synthetic level board";
  r.meta.set("sample_rate_hz", "200");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gyr(0.0, 0.005), acc(0.0, 0.02);
  const auto n = static_cast<std::size_t>(duration_s * kRate);
  for (std::size_t i = 0; i < n; ++i) {
    ImuSampled s;
    s.time_s = double(i) / kRate;
    s.gyr_sensor_radps = Vec3d(gyr(rng), gyr(rng), gyr(rng));
    s.acc_sensor_mps2 = Vec3d(acc(rng), acc(rng), kG + acc(rng));
    r.samples.push_back(s);
    r.truth_q_earth_sensor.push_back(Quatd::identity());
  }
  return r;
}

double inclination_deg(const Quatd& q) {
  return rad_to_deg(error_angles(q, Quatd::identity()).inclination_rad);
}

struct Hostile {
  bool acc;
  int axis;
  double value;
};

// One hostile sample at 5 s: counted as out of range (in float 1e77 rounds to Inf: counted as
// non-finite), and from it on the estimate is that of the clean run but for the one skipped step. That
// step would have turned the board by |ω|·dt ≈ 0.005 rad/s · 5 ms (1.4e-3°) and corrected it by at
// most Madgwick's β·dt = 0.1 rad/s · 5 ms (0.029°, the largest step correction at the defaults);
// the difference may then grow a little as the two runs' noise-driven errors drift: 0.1° bounds it,
// 1° (the bound) the error itself. Before the check a 1e20 rad/s step turned every estimator
// anywhere (eskf −87…130° for 35 s).
TEST(HostileSamples, EveryEstimatorSkipsAnImpossibleSampleAndStaysLevel) {
  const Recording clean = level_board(10.0);
  const std::size_t k = 1000, later = k + std::size_t(kRate);
  const Hostile cases[] = {{false, 0, 1e20}, {true, 2, 1e20}, {false, 0, -1e77}, {true, 0, 1e77}};
  for (const auto& info : list_estimators())
    for (const Precision p : {Precision::Double, Precision::Float}) {
      auto ref = make_estimator(info.name, {}, p);
      const auto q_clean = run_estimator(*ref, clean);
      for (const Hostile& h : cases) {
        Recording bad = clean;
        (h.acc ? bad.samples[k].acc_sensor_mps2 : bad.samples[k].gyr_sensor_radps)[h.axis] = h.value;
        auto e = make_estimator(info.name, {}, p);
        const auto q = run_estimator(*e, bad);
        const std::string what = info.name + (p == Precision::Float ? " float " : " double ") +
                                 (h.acc ? "acc " : "gyr ") + std::to_string(h.value);
        const auto d = e->diagnostics();
        const bool inf_in_float = p == Precision::Float && std::fabs(h.value) > 3.4e38;
        EXPECT_EQ(d.skipped_range, inf_in_float ? 0U : 1U) << what;
        EXPECT_EQ(d.skipped_nonfinite, inf_in_float ? 1U : 0U) << what;
        EXPECT_LT(inclination_deg(q[later]), 1.0) << what;
        double worst = 0.0;
        for (std::size_t i = k; i < q.size(); ++i)
          worst = std::max(worst, std::fabs(inclination_deg(q[i]) - inclination_deg(q_clean[i])));
        EXPECT_LT(worst, 0.1) << what;
        for (const Quatd& x : q) ASSERT_TRUE(is_finite(x)) << what;
      }
    }
}

// A large rate that a chip can report (50 rad/s, 2900 °/s, for one 5 ms sample: a 14° jolt) is a
// measurement, not rejected: the estimate turns with it and every correcting estimator is back within
// 1° of level 20 s later (gyro integration has nothing to come back with).
TEST(HostileSamples, ALargeInRangeRateIsUsedAndCorrectedAway) {
  Recording rec = level_board(35.0);
  const std::size_t k = 2000;
  rec.samples[k].gyr_sensor_radps.x() = 50.0;
  for (const auto& info : list_estimators()) {
    auto e = make_estimator(info.name);
    const auto q = run_estimator(*e, rec);
    EXPECT_EQ(e->diagnostics().skipped_range, 0U) << info.name;
    for (const Quatd& x : q) ASSERT_TRUE(is_finite(x)) << info.name;
    RecordProperty(info.name + "_incl_after_20s_deg", std::to_string(inclination_deg(q[k + 4000])));
    if (e->smoother()) continue;  // the smoother sees the jolt from both sides: checked by its forward filter
    EXPECT_GT(inclination_deg(q[k]), 10.0) << info.name;  // 0.25 rad turned, less one correction step
    if (info.name != "gyro") {
      EXPECT_LT(inclination_deg(q[k + 4000]), 1.0) << info.name;
    }
  }
}

// ±2 g accelerometer, a level board accelerated for 5 s by 3 g sideways and 1.5 g upwards: the true
// specific force (3 g, 0, 2.5 g) clips at the full scale (32767/16384 g) to (2 g, 0, 2 g), a
// direction 45° off vertical and nowhere near the true 50°. With acc_sat_mps2 from the log's range
// every estimator that follows it only predicts while saturated: the error stays at the level of the
// rest noise, below 1° throughout and 10 s after (madgwick's recovery time). Without it eskf takes
// the clipped force as measured and is still far off 10 s later (the issue: 7.5°, 143.8° on the way).
TEST(HostileSamples, SaturatedAccelerometerWithTheLogsRangeDoesNotTiltTheEstimate) {
  Recording rec = level_board(25.0);
  rec.meta = meta({{"sample_rate_hz", "200"}, {"accel_range_g", "2"}, {"gyro_range_dps", "250"}});
  const double clip_mps2 = 32767.0 / 16384.0 * kG;
  const std::size_t from = 1000, to = 2000, later = to + 2000;
  for (std::size_t i = from; i < to; ++i) {
    auto& a = rec.samples[i].acc_sensor_mps2;
    a.x() = std::clamp(a.x() + 3.0 * kG, -clip_mps2, clip_mps2);
    a.z() = std::clamp(a.z() + 1.5 * kG, -clip_mps2, clip_mps2);
  }
  const SensorRange range = sensor_range(rec.meta);
  for (const std::string name : {"eskf", "offline", "madgwick", "mahony", "complementary"}) {
    ASSERT_TRUE(follows_acc_range(name, {})) << name;
    for (const Precision p : {Precision::Double, Precision::Float}) {
      auto e = make_estimator(name, {}, p);
      (void)apply_sensor_range(*e, range, true);
      const auto q = run_estimator(*e, rec);
      double worst = 0.0;
      for (std::size_t i = from; i < later; ++i) worst = std::max(worst, inclination_deg(q[i]));
      RecordProperty(name + "_worst_deg", std::to_string(worst));
      EXPECT_LT(worst, 1.0) << name;
      EXPECT_LT(inclination_deg(q[later]), 1.0) << name;
      EXPECT_EQ(e->diagnostics().skipped_range, 0U) << name;  // saturated, not impossible
    }
  }
  auto plain = make_estimator("eskf");
  const auto q = run_estimator(*plain, rec);
  double worst = 0.0;
  for (std::size_t i = from; i < later; ++i) worst = std::max(worst, inclination_deg(q[i]));
  RecordProperty("eskf_without_range_worst_deg", std::to_string(worst));
  RecordProperty("eskf_without_range_after_10s_deg", std::to_string(inclination_deg(q[later])));
  EXPECT_GT(inclination_deg(q[later]), 1.0) << "the scenario does not need the saturation check";
}

TEST(SensorRange, ReadFromTheMetadataWhenItStatesThem) {
  const SensorRange r = sensor_range(meta({{"accel_range_g", "2"}, {"gyro_range_dps", "250"}}));
  ASSERT_TRUE(r.acc_full_scale_mps2 && r.gyr_full_scale_radps);
  EXPECT_DOUBLE_EQ(*r.acc_full_scale_mps2, 2.0 * kG);
  EXPECT_DOUBLE_EQ(*r.gyr_full_scale_radps, deg_to_rad(250.0));
  EXPECT_NE(r.source.find("accel ±2 g"), std::string::npos) << r.source;
  const est::InputLimits<double> l = input_limits_for(r);
  EXPECT_DOUBLE_EQ(l.max_acc_mps2, 2.0 * kG * kRangeMargin);
  EXPECT_DOUBLE_EQ(l.max_gyr_radps, deg_to_rad(250.0) * kRangeMargin);
  EXPECT_DOUBLE_EQ(l.max_dt_s, est::InputLimits<double>{}.max_dt_s);
  // The margin admits a full-scale sample after a calibration of a real chip: ±3 % sensitivity and
  // the zero-g / zero-rate offsets (150 mg of 2 g, 20 °/s of 250 °/s) added at once.
  EXPECT_GT(l.max_acc_mps2, (2.0 * 1.03 + 0.15) * kG);
  EXPECT_GT(l.max_gyr_radps, deg_to_rad(250.0 * 1.03 + 20.0));
  // A raw full-scale word counts as saturated, and so does one a calibration scaled down by 3 %.
  EXPECT_LE(2.0 * kG * kAccSatFraction, 32767.0 / 16384.0 * kG * 0.97);
}

TEST(SensorRange, NoneOrUnusableRangesLeaveTheDefaults) {
  const est::InputLimits<double> defaults{};
  for (const auto& m : {meta({}), meta({{"accel_range_g", "0"}}), meta({{"accel_range_g", "-2"}}),
                        meta({{"gyro_range_dps", "fast"}}), meta({{"gyro_range_dps", "inf"}})}) {
    const SensorRange r = sensor_range(m);
    EXPECT_FALSE(r.acc_full_scale_mps2 || r.gyr_full_scale_radps) << r.source;
    const est::InputLimits<double> l = input_limits_for(r);
    EXPECT_EQ(l.max_gyr_radps, defaults.max_gyr_radps);
    EXPECT_EQ(l.max_acc_mps2, defaults.max_acc_mps2);
  }
  EXPECT_EQ(sensor_range(meta({})).source, "");
  const SensorRange bad = sensor_range(meta({{"accel_range_g", "-2"}, {"gyro_range_dps", "500"}}));
  EXPECT_TRUE(bad.gyr_full_scale_radps.has_value());
  EXPECT_NE(bad.source.find("accel_range_g = '-2' ignored"), std::string::npos) << bad.source;
}

TEST(SensorRange, AccSatFollowsTheRangeOnlyWhereOffByDefaultAndNotSetByTheUser) {
  EXPECT_TRUE(follows_acc_range("eskf", {}));
  EXPECT_TRUE(follows_acc_range("offline", {}));
  EXPECT_TRUE(follows_acc_range("madgwick", {}));
  EXPECT_FALSE(follows_acc_range("eskf", std::vector<ParamValue>{{"acc_sat_mps2", 0.0}}));  // the user's
  EXPECT_FALSE(follows_acc_range("kalman1d", {}));  // the thesis' 19.6 m/s² default stays
  EXPECT_FALSE(follows_acc_range("gyro", {}));      // no accelerometer use
  EXPECT_THROW((void)follows_acc_range("no-such-filter", {}), std::invalid_argument);

  const SensorRange r = sensor_range(meta({{"accel_range_g", "4"}, {"gyro_range_dps", "2000"}}));
  auto sat = [](const AnyEstimator& e) {
    for (const auto& p : e.params())
      if (p.name == "acc_sat_mps2") return p.value;
    return -1.0;
  };
  auto e = make_estimator("eskf");
  const std::string note = apply_sensor_range(*e, r, true);
  EXPECT_DOUBLE_EQ(sat(*e), 4.0 * kG * kAccSatFraction);
  EXPECT_DOUBLE_EQ(e->input_limits().max_gyr_radps, deg_to_rad(2000.0) * kRangeMargin);
  EXPECT_NE(note.find("acc_sat_mps2"), std::string::npos) << note;
  EXPECT_NE(note.find("gyro ±2000 °/s"), std::string::npos) << note;
  // A user's value is kept; the limits still follow the range.
  const std::vector<ParamValue> given{{"acc_sat_mps2", 30.0}};
  auto u = make_estimator("eskf", given, Precision::Float);
  (void)apply_sensor_range(*u, r, follows_acc_range("eskf", given));
  EXPECT_DOUBLE_EQ(sat(*u), 30.0);
  EXPECT_NEAR(u->input_limits().max_acc_mps2, 4.0 * kG * kRangeMargin, 1e-4);
  // A source without ranges (the live pipeline switching sources) restores the defaults.
  EXPECT_EQ(apply_sensor_range(*e, sensor_range(meta({})), true), "");
  EXPECT_EQ(sat(*e), 0.0);
  EXPECT_EQ(e->input_limits().max_gyr_radps, est::InputLimits<double>{}.max_gyr_radps);
  EXPECT_THROW(e->set_input_limits({0.5, 0.0, 1.0}), std::invalid_argument);
}

}  // namespace
}  // namespace imulab::host
