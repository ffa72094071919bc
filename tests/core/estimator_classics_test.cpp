// The classic estimators (gyro integration, Madgwick, Mahony, complementary) on synthetic data made
// here: faithful to the reference codes (MadgwickAHRS.c, MahonyAHRS.c transcribed below as slow,
// obvious oracles), convergence to a static tilt, degenerate input skipped and counted, |q| = 1 over
// long runs, set_params without a jump; float and double.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core_test_util.hpp"
#include "imulab/core/estimators/complementary.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"
#include "imulab/core/estimators/madgwick.hpp"
#include "imulab/core/estimators/mahony.hpp"
#include "imulab/core/rotation.hpp"
#include "reference_ahrs.hpp"

namespace imulab::test {
namespace {

using est::UpdateStatus;
constexpr double kG = 9.80665;

// Angle between two orientations' vertical axes (the inclination error), rad, computed in double.
template <typename S>
double tilt_error(const Quaternion<S>& a, const Quaternion<S>& b) {
  const Quatd qa{double(a.w), double(a.x), double(a.y), double(a.z)};
  const Quatd qb{double(b.w), double(b.x), double(b.y), double(b.z)};
  const Vec3<double> ua = rotate_inverse(qa, Vec3<double>::UnitZ());
  const Vec3<double> ub = rotate_inverse(qb, Vec3<double>::UnitZ());
  return std::atan2(ua.cross(ub).norm(), ua.dot(ub));
}

template <typename S>
double quat_angle(const Quaternion<S>& a, const Quaternion<S>& b) {
  const double d = std::fabs(double(a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z));
  return 2.0 * std::acos(std::min(1.0, d));
}

// Specific force at rest seen by a sensor with orientation q: Rᵀ·(0, 0, g) (conventions.hpp).
template <typename S>
ImuSample<S> at_rest(const Quaternion<S>& q, const Vec3<S>& gyr = Vec3<S>::Zero()) {
  ImuSample<S> s;
  s.acc_sensor_mps2 = rotate_inverse(q, Vec3<S>(S(0), S(0), S(kG)));
  s.gyr_sensor_radps = gyr;
  return s;
}

template <typename S>
class Classics : public ::testing::Test {};
TYPED_TEST_SUITE(Classics, Scalars);

// The per-sample renormalisation's series (one term, five terms, square root by |x| = ||p|² − 1|,
// thresholds by precision) against p/|p| computed in long double: every branch within a few ulp.
TYPED_TEST(Classics, RenormalisationSeriesMatchesDivisionBySquareRoot) {
  using S = TypeParam;
  const S eps = std::numeric_limits<S>::epsilon();
  std::mt19937 rng(7);
  std::normal_distribution<double> nd;
  for (int e = -40; e <= -1; ++e) {
    for (const double m : {-1.9, -1.5, -1.0, 1.0, 1.5, 1.9}) {
      const double x = m * std::ldexp(1.0, e);  // target |p|² − 1, both sides of every threshold
      const long double c[4] = {nd(rng), nd(rng), nd(rng), nd(rng)};
      const long double n = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3]);
      const long double k = std::sqrt(1.0L + x) / n;
      const Quaternion<S> p{S(c[0] * k), S(c[1] * k), S(c[2] * k), S(c[3] * k)};
      const long double pw = p.w, px = p.x, py = p.y, pz = p.z;
      const long double pn = std::sqrt(pw * pw + px * px + py * py + pz * pz);
      const Quaternion<S> r = est::detail::renormalised_or(p, Quaternion<S>::identity());
      const long double want[4] = {pw / pn, px / pn, py / pn, pz / pn};
      const S got[4] = {r.w, r.x, r.y, r.z};
      for (int i = 0; i < 4; ++i) {
        EXPECT_NEAR(double(got[i]), double(want[i]), 4.0 * double(eps)) << "x = " << x << ", component " << i;
      }
    }
  }
}

// Each estimator type, with parameters that converge in a few seconds.
template <typename S>
auto fast_madgwick() {
  typename est::Madgwick<S>::Params p;
  p.beta = S(0.1);  // at rest it dithers by 2β·dt about the optimum (0.06° here)
  return est::Madgwick<S>(p);
}
template <typename S>
auto fast_mahony() {
  typename est::Mahony<S>::Params p;
  p.kp = S(2);
  return est::Mahony<S>(p);
}
template <typename S>
auto fast_complementary() {
  typename est::Complementary<S>::Params p;
  p.tau_s = S(0.5);
  p.init_from_acc = S(0);
  return est::Complementary<S>(p);
}

template <typename E, typename S>
void converges_to_static_tilt(E e) {
  const Quaternion<S> truth = to_quaternion(EulerZyxDeg<S>{S(30), S(-20), S(70)});
  const ImuSample<S> s = at_rest(truth);
  for (int i = 0; i < 30 * 200; ++i) ASSERT_NE(e.update(s, S(0.005)), UpdateStatus::SkippedNonFinite);
  EXPECT_LT(rad_to_deg(tilt_error(e.orientation(), truth)), 0.1) << E::kName;
}

TYPED_TEST(Classics, ConvergeToStaticTiltFromIdentity) {
  using S = TypeParam;
  converges_to_static_tilt<est::Madgwick<S>, S>(fast_madgwick<S>());
  converges_to_static_tilt<est::Mahony<S>, S>(fast_mahony<S>());
  converges_to_static_tilt<est::Complementary<S>, S>(fast_complementary<S>());
}

TYPED_TEST(Classics, InitFromAccStartsAtTheTilt) {
  using S = TypeParam;
  const Quaternion<S> truth = to_quaternion(EulerZyxDeg<S>{S(-40), S(25), S(0)});
  typename est::Madgwick<S>::Params p;
  p.init_from_acc = S(1);
  est::Madgwick<S> m(p);
  m.update(at_rest(truth), S(0.005));
  EXPECT_LT(rad_to_deg(tilt_error(m.orientation(), truth)), 0.1);  // one gradient step of 2β·dt = 0.06°
  est::Complementary<S> c;                                         // init_from_acc defaults to 1
  c.update(at_rest(truth), S(0.005));
  EXPECT_LT(rad_to_deg(tilt_error(c.orientation(), truth)), 0.01);
}

TYPED_TEST(Classics, GyroIntegrationFollowsAConstantRateExactly) {
  using S = TypeParam;
  est::GyroIntegration<S> g;
  const Vec3<S> w(S(0.3), S(-0.2), S(0.5));
  for (int i = 0; i < 1000; ++i) g.update(at_rest(Quaternion<S>::identity(), w), S(0.01));
  const Quaternion<S> expect = exp_map(Vec3<S>(w * S(10)));
  const double tol = std::is_same_v<S, float> ? 1e-4 : 1e-11;
  EXPECT_LT(quat_angle(g.orientation(), expect), tol);
}

// NaN/Inf samples and bad dt leave the state as it was and are counted; the next good sample is used.
template <typename E>
void skips_and_counts(E e) {
  using S = typename E::ScalarType;
  const Quaternion<S> truth = to_quaternion(EulerZyxDeg<S>{S(10), S(5), S(0)});
  ImuSample<S> good = at_rest(truth, Vec3<S>(S(0.1), S(0), S(0)));
  e.update(good, S(0.01));
  const Quaternion<S> before = e.orientation();
  ImuSample<S> bad = good;
  bad.gyr_sensor_radps.y() = std::numeric_limits<S>::quiet_NaN();
  EXPECT_EQ(e.update(bad, S(0.01)), UpdateStatus::SkippedNonFinite);
  bad = good;
  bad.acc_sensor_mps2.z() = std::numeric_limits<S>::infinity();
  EXPECT_EQ(e.update(bad, S(0.01)), UpdateStatus::SkippedNonFinite);
  EXPECT_EQ(e.update(good, S(0)), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(e.update(good, S(-0.01)), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(e.update(good, std::numeric_limits<S>::quiet_NaN()), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(e.update(good, S(10)), UpdateStatus::SkippedBadDt);  // a gap, not integrated over
  EXPECT_EQ(e.orientation(), before) << E::kName;
  const auto d = e.diagnostics();
  EXPECT_EQ(d.samples, 7U);
  EXPECT_EQ(d.skipped_nonfinite, 2U);
  EXPECT_EQ(d.skipped_dt, 4U);
  EXPECT_NE(e.update(good, S(0.01)), UpdateStatus::SkippedBadDt);
  EXPECT_TRUE(is_finite(e.orientation()));
  EXPECT_NE(e.orientation(), before);
}

TYPED_TEST(Classics, NonFiniteAndBadDtAreSkippedAndCounted) {
  using S = TypeParam;
  skips_and_counts(est::GyroIntegration<S>{});
  skips_and_counts(est::Madgwick<S>{});
  skips_and_counts(est::Mahony<S>{});
  skips_and_counts(est::Complementary<S>{});
}

// Zero and saturated accelerometer: prediction only (the gyro step is still taken), never NaN.
template <typename E>
void rejects_unusable_acc(E e) {
  using S = typename E::ScalarType;
  typename E::Params p = e.params();
  p.acc_sat_mps2 = S(2 * kG);
  e.set_params(p);
  ImuSample<S> s;
  s.gyr_sensor_radps = Vec3<S>(S(0), S(0), S(1));
  s.acc_sensor_mps2.setZero();
  EXPECT_EQ(e.update(s, S(0.01)), UpdateStatus::AccRejected) << E::kName;
  s.acc_sensor_mps2 = Vec3<S>(S(0), S(0), S(2 * kG));
  EXPECT_EQ(e.update(s, S(0.01)), UpdateStatus::AccRejected) << E::kName;
  s.acc_sensor_mps2 = Vec3<S>(S(1e-30), S(0), S(0));
  EXPECT_EQ(e.update(s, S(0.01)), UpdateStatus::AccRejected) << E::kName;
  EXPECT_EQ(e.diagnostics().acc_rejected, 3U);
  // Pure prediction: a yaw of 0.03 rad.
  EXPECT_NEAR(quat_angle(e.orientation(), exp_map(Vec3<S>(S(0), S(0), S(0.03)))), 0.0, 1e-5) << E::kName;
  s.acc_sensor_mps2 = Vec3<S>(S(0), S(0), S(kG));
  EXPECT_EQ(e.update(s, S(0.01)), UpdateStatus::Ok);
}

TYPED_TEST(Classics, ZeroOrSaturatedAccelOnlyPredicts) {
  using S = TypeParam;
  rejects_unusable_acc(est::Madgwick<S>{});
  rejects_unusable_acc(est::Mahony<S>{});
  rejects_unusable_acc(est::Complementary<S>{});
}

// Upside down (180° tilt error): every filter still leaves the wrong pole, without NaN.
template <typename E>
void recovers_from_upside_down(E e) {
  using S = typename E::ScalarType;
  const Quaternion<S> truth = exp_map(Vec3<S>(kPi<S>, S(0), S(0)));
  for (int i = 0; i < 20000; ++i) {
    e.update(at_rest(truth), S(0.005));
    ASSERT_TRUE(is_finite(e.orientation())) << E::kName << " at sample " << i;
  }
  EXPECT_LT(rad_to_deg(tilt_error(e.orientation(), truth)), 0.1) << E::kName;
}

TYPED_TEST(Classics, RecoverFromAHalfTurnTiltError) {
  using S = TypeParam;
  recovers_from_upside_down(fast_madgwick<S>());
  recovers_from_upside_down(fast_complementary<S>());
  // Mahony's a × v̂ vanishes exactly at 180° (a known property of the explicit complementary filter);
  // a tiny perturbation of the measurement lets it leave the unstable point.
  auto m = fast_mahony<S>();
  const Quaternion<S> truth = exp_map(Vec3<S>(kPi<S> - S(0.01), S(0), S(0)));
  for (int i = 0; i < 20000; ++i) m.update(at_rest(truth), S(0.005));
  EXPECT_LT(rad_to_deg(tilt_error(m.orientation(), truth)), 0.1);
}

// |q| stays 1 within 1e-6 over 10⁶ steps of random rates and noisy accelerations.
template <typename E>
void keeps_unit_norm(E e) {
  using S = typename E::ScalarType;
  std::mt19937 rng(kSeed);
  double worst = 0.0;
  for (int i = 0; i < 1000000; ++i) {
    ImuSample<S> s;
    s.gyr_sensor_radps = random_vec<S>(rng, 2.0);
    s.acc_sensor_mps2 = random_vec<S>(rng, 3.0) + Vec3<S>(S(0), S(0), S(kG));
    e.update(s, S(0.001));
    const Quaternion<S> q = e.orientation();
    worst = std::max(worst, std::fabs(std::sqrt(double(squared_norm(q))) - 1.0));
  }
  EXPECT_LT(worst, 1e-6) << E::kName;
}

TYPED_TEST(Classics, UnitNormOverAMillionSteps) {
  using S = TypeParam;
  keeps_unit_norm(est::GyroIntegration<S>{});
  keeps_unit_norm(est::Madgwick<S>{});
  keeps_unit_norm(est::Mahony<S>{});
  keeps_unit_norm(est::Complementary<S>{});
}

// Changing a parameter mid-run: the next output differs from the previous by at most one step's
// motion (rate·dt plus the correction of one sample, bounded by the largest gain · dt).
template <typename E>
void set_params_does_not_jump(E e, typename E::Params changed, double max_step_rad) {
  using S = typename E::ScalarType;
  const Quaternion<S> truth = to_quaternion(EulerZyxDeg<S>{S(20), S(10), S(0)});
  // Turning about the vertical at 0.2 rad/s: gyro and accelerometer agree (gravity is constant in the
  // sensor frame), so after convergence the step is the rate step plus the correction dither.
  const Vec3<S> w = rotate_inverse(truth, Vec3<S>(S(0), S(0), S(0.2)));
  for (int i = 0; i < 3000; ++i) e.update(at_rest(truth, w), S(0.01));
  const Quaternion<S> before = e.orientation();
  e.set_params(changed);
  EXPECT_EQ(e.orientation(), before) << E::kName;
  e.update(at_rest(truth, w), S(0.01));
  EXPECT_LE(quat_angle(e.orientation(), before), max_step_rad) << E::kName;
}

TYPED_TEST(Classics, SetParamsKeepsTheState) {
  using S = TypeParam;
  auto pm = typename est::Madgwick<S>::Params{};
  pm.beta = S(2);
  set_params_does_not_jump(est::Madgwick<S>{}, pm, 0.2 * 0.01 + 2.0 * 2.0 * 0.01 + 1e-5);  // + 2β·dt
  auto ph = typename est::Mahony<S>::Params{};
  ph.kp = S(5);
  ph.ki = S(1);
  set_params_does_not_jump(est::Mahony<S>{}, ph, 0.2 * 0.01 + 1e-3);
  auto pc = typename est::Complementary<S>::Params{};
  pc.tau_s = S(0.05);  // α = 1/6: at most a sixth of the (small, converged) tilt error per step
  set_params_does_not_jump(est::Complementary<S>{}, pc, 0.2 * 0.01 + 1e-3);
}

TYPED_TEST(Classics, SetParamByNameValidatesTheRange) {
  using S = TypeParam;
  typename est::Madgwick<S>::Params p;
  const std::span table{est::Madgwick<S>::kParams};
  EXPECT_TRUE(est::set_param(p, table, "beta", S(0.03)));
  EXPECT_EQ(p.beta, S(0.03));
  EXPECT_FALSE(est::set_param(p, table, "beta", S(-1)));
  EXPECT_FALSE(est::set_param(p, table, "beta", std::numeric_limits<S>::quiet_NaN()));
  EXPECT_FALSE(est::set_param(p, table, "gamma", S(1)));
  EXPECT_EQ(p.beta, S(0.03));
}

// ---- Reference codes (tests/support/reference_ahrs.hpp) as oracles ----

using imulab::test::MadgwickC;
using imulab::test::MahonyC;

// Random smooth-ish motion with noisy accelerations: the estimators against the reference codes.
template <typename E, typename R>
void matches_reference(E e, R ref, double tol) {
  std::mt19937 rng(kSeed);
  Vec3<double> w = Vec3<double>::Zero();
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i) {
    w = 0.99 * w + random_vec<double>(rng, 0.1);
    ImuSampled s;
    s.gyr_sensor_radps = w;
    s.acc_sensor_mps2 =
        random_vec<double>(rng, 2.0) + rotate_inverse(e.orientation(), Vec3<double>(0, 0, kG));
    const double dt = 1.0 / 285.7;
    e.update(s, dt);
    ref.update(w.x(), w.y(), w.z(), s.acc_sensor_mps2.x(), s.acc_sensor_mps2.y(), s.acc_sensor_mps2.z(), dt);
    const Quatd q = e.orientation();
    worst = std::max({worst, std::fabs(q.w - ref.q0), std::fabs(q.x - ref.q1), std::fabs(q.y - ref.q2),
                      std::fabs(q.z - ref.q3)});
  }
  EXPECT_LT(worst, tol) << E::kName;
}

TEST(ClassicsReference, MadgwickMatchesMadgwickAHRSc) {
  est::Madgwick<double>::Params p;
  p.beta = 0.03;
  matches_reference(est::Madgwick<double>(p), MadgwickC{0.03}, 1e-12);  // per component
}

TEST(ClassicsReference, MahonyMatchesMahonyAHRScWithTwoKpEqualTwiceKp) {
  est::Mahony<double>::Params p;
  p.kp = 0.3;
  p.ki = 0.02;
  matches_reference(est::Mahony<double>(p), MahonyC{2 * 0.3, 2 * 0.02}, 1e-12);
}

}  // namespace
}  // namespace imulab::test
