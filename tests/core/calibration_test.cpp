// core/calibration.hpp: applying bias, scale, misalignment, nonlinearity, the three-point piecewise
// correction and the temperature model, in float and double, against the forward error model of the
// simulator written out by hand (docs/simulator.md, "Sensor error model").
#include "imulab/core/calibration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include <Eigen/LU>

#include "core_test_util.hpp"

namespace imulab {
namespace {

template <typename S>
class CalibrationTest : public ::testing::Test {};
TYPED_TEST_SUITE(CalibrationTest, test::Scalars);

// Forward model in double: y = (I + M)·((1 + s)∘(x + k∘x³)) + b + b_T·ΔT + b_K·max(0, T − knee).
struct Forward {
  Mat3<double> m;
  Vec3<double> s, k, b, bt, bk;
  double knee = 42.0;
  Vec3<double> operator()(const Vec3<double>& x, double t) const {
    Vec3<double> u = x;
    for (int i = 0; i < 3; ++i) u[i] += k[i] * x[i] * x[i] * x[i];
    u = (Mat3<double>::Identity() + m) * (Vec3<double>::Ones() + s).cwiseProduct(u);
    Vec3<double> bias = b + bt * (t - 25.0);
    if (t > knee) bias += bk * (t - knee);
    return u + bias;
  }
  // The exact inverse of the linear part as a calibration (the cubic to first order).
  template <typename S>
  TriadCalibration<S> inverse() const {
    TriadCalibration<S> c;
    const Mat3<double> lin = (Mat3<double>::Identity() + m) * (Vec3<double>::Ones() + s).asDiagonal();
    c.correction = lin.inverse().template cast<S>();
    c.bias = b.cast<S>();
    c.bias_tc = bt.cast<S>();
    c.bias_tc_above_knee = bk.cast<S>();
    c.knee_c = Vec3<S>::Constant(S(knee));
    c.cubic = k.cast<S>();
    return c;
  }
};

Forward mpu6050_like(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Forward f;
  f.m = Mat3<double>::Zero();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (r != c) f.m(r, c) = 0.02 * u(rng);                        // ±2 % cross-axis
  f.s = Vec3<double>(0.03 * u(rng), 0.03 * u(rng), 0.03 * u(rng));  // ±3 % scale
  const double fs = 2.0 * 9.80665;
  f.k = Vec3<double>(u(rng), u(rng), u(rng)) * (4.0 * 0.005 / (fs * fs));  // ±0.5 % FS nonlinearity
  f.b = Vec3<double>(0.5 * u(rng), 0.5 * u(rng), 0.8 * u(rng));            // ±50/80 mg
  f.bt = Vec3<double>(u(rng), u(rng), u(rng)) * 0.005;                     // m/s²/K
  f.bk = Vec3<double>(u(rng), u(rng), u(rng)) * 0.002;
  return f;
}

TYPED_TEST(CalibrationTest, IdentityLeavesTheSampleAlone) {
  using S = TypeParam;
  Calibration<S> cal;
  ImuSample<S> s;
  s.acc_sensor_mps2 = Vec3<S>(S(0.1), S(-0.2), S(9.8));
  s.gyr_sensor_radps = Vec3<S>(S(0.01), S(0.02), S(-0.03));
  s.temperature_c = S(31);
  const auto before = s;
  EXPECT_EQ(apply(cal, s), CalibrationStatus::Ok);
  EXPECT_EQ(s.acc_sensor_mps2, before.acc_sensor_mps2);
  EXPECT_EQ(s.gyr_sensor_radps, before.gyr_sensor_radps);
}

// The inverse model recovers the true vector over ±2 g and 20…60 °C. The cubic is inverted by Newton;
// a first-order inverse x = u − k·u³ would leave 3k²x⁵ = 0.023 m/s² at 2 g with k = 4·0.5 %/(2 g)², so
// 2e-6 m/s² in double proves the iteration; float is held to its rounding (~20 ulp of 20 m/s²).
TYPED_TEST(CalibrationTest, InvertsTheForwardErrorModel) {
  using S = TypeParam;
  std::mt19937 rng(test::kSeed);
  std::uniform_real_distribution<double> ux(-2.0 * 9.80665, 2.0 * 9.80665), ut(20.0, 60.0);
  const double tol = std::is_same_v<S, float> ? 2e-5 * 20.0 : 2e-6;
  double worst = 0.0;
  for (int n = 0; n < 200; ++n) {
    const Forward f = mpu6050_like(rng);
    Calibration<S> cal;
    cal.acc = f.inverse<S>();
    for (int j = 0; j < 20; ++j) {
      const Vec3<double> x(ux(rng), ux(rng), ux(rng));
      const double t = ut(rng);
      ImuSample<S> s;
      s.acc_sensor_mps2 = f(x, t).cast<S>();
      s.temperature_c = S(t);
      apply(cal, s);
      worst = std::max(worst, (s.acc_sensor_mps2.template cast<double>() - x).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_LT(worst, tol);
}

// Three-point (thesis): per axis readings r₋, r₀, r₊ at −1 g, 0, +1 g map back to −g, 0, +g exactly,
// with separate scales on each side of r₀.
TYPED_TEST(CalibrationTest, ThreePointPiecewiseHitsItsThreePoints) {
  using S = TypeParam;
  const double g = 9.80665;
  const Vec3<double> r0(0.21, -0.3, 0.5), rp(10.1, 9.6, 10.4), rm(-9.5, -10.2, -9.1);
  TriadCalibration<S> c;
  c.bias = r0.cast<S>();
  Mat3<double> k = Mat3<double>::Zero();
  Vec3<double> neg;
  for (int i = 0; i < 3; ++i) {
    k(i, i) = g / (rp[i] - r0[i]);
    neg[i] = (rp[i] - r0[i]) / (r0[i] - rm[i]);
  }
  c.correction = k.cast<S>();
  c.negative_scale = neg.cast<S>();
  const S tol = std::is_same_v<S, float> ? S(1e-5) : S(1e-12);
  for (int i = 0; i < 3; ++i) {
    Vec3<S> y = r0.cast<S>();
    y[i] = S(rp[i]);
    EXPECT_NEAR(double(apply_triad(c, y, S(25))[i]), g, double(tol) * g);
    y[i] = S(rm[i]);
    EXPECT_NEAR(double(apply_triad(c, y, S(25))[i]), -g, double(tol) * g);
    EXPECT_NEAR(double(apply_triad(c, Vec3<S>(r0.cast<S>()), S(25))[i]), 0.0, double(tol) * g);
  }
}

TYPED_TEST(CalibrationTest, TemperatureRangeAndUnknownTemperatureAreFlagged) {
  using S = TypeParam;
  Calibration<S> cal;
  cal.temperature = {true, S(23), S(55)};
  cal.gyr.bias = Vec3<S>(S(-0.0366), S(0), S(0));
  cal.gyr.bias_tc = Vec3<S>(S(-2.6e-4), S(0), S(0));
  ImuSample<S> s;
  s.temperature_c = S(40);
  EXPECT_EQ(apply(cal, s), CalibrationStatus::Ok);
  // bias at 40 °C: −0.0366 − 2.6e-4·15
  EXPECT_NEAR(double(s.gyr_sensor_radps[0]), 0.0366 + 2.6e-4 * 15.0, 1e-6);
  s = {};
  s.temperature_c = S(60);
  EXPECT_EQ(apply(cal, s), CalibrationStatus::TemperatureOutOfRange);
  s = {};
  EXPECT_EQ(apply(cal, s), CalibrationStatus::TemperatureUnknown);  // NaN temperature: the reference
  EXPECT_NEAR(double(s.gyr_sensor_radps[0]), 0.0366, 1e-6);
  cal.temperature.has_model = false;
  s = {};
  EXPECT_EQ(apply(cal, s), CalibrationStatus::Ok);
}

TYPED_TEST(CalibrationTest, NanReadingsStayNanAndSwitchesHold) {
  using S = TypeParam;
  Calibration<S> cal;
  cal.acc.bias = Vec3<S>::Constant(S(0.1));
  cal.gyr.bias = Vec3<S>::Constant(S(0.1));
  cal.apply_gyr = false;
  ImuSample<S> s;
  s.acc_sensor_mps2[1] = std::numeric_limits<S>::quiet_NaN();
  s.gyr_sensor_radps = Vec3<S>::Constant(S(1));
  apply(cal, s);
  EXPECT_TRUE(std::isnan(s.acc_sensor_mps2[1]));
  EXPECT_EQ(s.gyr_sensor_radps, Vec3<S>::Constant(S(1)));
}

// The magnetometer: m = S·(y − h) on a sample with a reading (the two published forms' one model),
// then the mounting turns it with the other sensors; a sample without a reading (NaN) stays without,
// and a board without the magnetometer section leaves the reading as it was.
TYPED_TEST(CalibrationTest, MagnetometerHardSoftIronThenMounting) {
  using S = TypeParam;
  Calibration<S> cal;
  cal.apply_acc = cal.apply_gyr = false;
  ImuSample<S> s;
  s.mag_sensor_uT = Vec3<S>(S(30), S(-5), S(-40));
  ImuSample<S> untouched = s;
  apply(cal, untouched);
  EXPECT_EQ(untouched.mag_sensor_uT, s.mag_sensor_uT);
  cal.apply_mag = true;
  cal.mag.hard_iron_uT = Vec3<S>(S(10), S(-2), S(4));
  cal.mag.soft_iron << S(1.02), S(0.01), S(0), S(0.01), S(0.97), S(0.02), S(0), S(0.02), S(1.01);
  // y − h = (20, −3, −44); S·(y − h) by hand.
  const Vec3<S> expected(S(1.02 * 20 - 0.01 * 3), S(0.01 * 20 - 0.97 * 3 - 0.02 * 44),
                         S(-0.02 * 3 - 1.01 * 44));
  ImuSample<S> m = s;
  apply(cal, m);
  EXPECT_LT(double((m.mag_sensor_uT - expected).norm()), 1e-4);
  cal.apply_mounting = true;
  cal.board_from_sensor << S(0), S(-1), S(0), S(1), S(0), S(0), S(0), S(0), S(1);  // 90° about z
  ImuSample<S> turned = s;
  apply(cal, turned);
  EXPECT_LT(double((turned.mag_sensor_uT - Vec3<S>(-expected.y(), expected.x(), expected.z())).norm()), 1e-4);
  ImuSample<S> none;  // no reading with this sample
  apply(cal, none);
  EXPECT_FALSE(none.has_mag());
}

}  // namespace
}  // namespace imulab
