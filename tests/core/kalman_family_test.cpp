// Kalman1D (thesis ch. 4), ThesisEkf (thesis ch. 5, as printed) and QuaternionEkf (corrected form):
// closed-form oracles, Jacobians against finite differences, degenerate input, long random walks.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <tuple>
#include <vector>

#include "core_test_util.hpp"
#include "imulab/core/estimators/kalman1d.hpp"
#include "imulab/core/estimators/quaternion_ekf.hpp"
#include "imulab/core/estimators/thesis_ekf.hpp"
#include "imulab/core/rotation.hpp"

namespace {

using imulab::EulerZyx;
using imulab::ImuSample;
using imulab::Quaternion;
using imulab::Vec3;
using imulab::est::Kalman1D;
using imulab::est::QuaternionEkf;
using imulab::est::ThesisEkf;
using imulab::est::UpdateStatus;
using imulab::test::kSeed;

constexpr double kG = 9.80665;

template <typename S>
ImuSample<S> sample(const Vec3<S>& gyr, const Vec3<S>& acc) {
  ImuSample<S> s;
  s.gyr_sensor_radps = gyr;
  s.acc_sensor_mps2 = acc;
  return s;
}
template <typename S>
Vec3<S> gravity_in_sensor(const Quaternion<S>& q) {
  return imulab::rotate_inverse(q, Vec3<S>(S(0), S(0), S(kG)));
}
// Angle between the vertical directions R(q)ᵀe_z of two orientations (rad): the inclination error.
template <typename S>
double inclination_error(const Quaternion<S>& a, const Quaternion<S>& b) {
  const Vec3<double> ha = QuaternionEkf<double>::h({double(a.w), double(a.x), double(a.y), double(a.z)});
  const Vec3<double> hb = QuaternionEkf<double>::h({double(b.w), double(b.x), double(b.y), double(b.z)});
  return std::atan2(ha.cross(hb).norm(), ha.dot(hb));
}

// ---------------------------------------------------------------------------------------------
// Kalman1D

// The fixed point of P⁻ = P⁻R/(P⁻+R) + Q is the positive root of P⁻² − QP⁻ − QR = 0; K∞ = P⁻∞/(P⁻∞+R).
// The thesis' three (Q, R) settings of figs. 22–25. The iteration contracts the gain error by about
// (1 − K∞)² per step, so 4·10⁵ steps bring even K∞ ≈ 10⁻⁴ (Q = 1e-5, R = 1000) to ~1e-35 of its start.
TEST(Kalman1D, SteadyStateGainMatchesRiccatiClosedForm) {
  struct Case {
    double q, r;
  };
  for (const Case c : {Case{0.1, 5.0}, Case{0.01, 5.0}, Case{1e-5, 1000.0}}) {
    Kalman1D<double> kf({c.q, c.r, 1e3, 19.6});
    for (int i = 0; i < 400000; ++i) kf.update(0.0, 0.0, 1.0);
    const double pm = (c.q + std::sqrt(c.q * c.q + 4 * c.q * c.r)) / 2;  // P⁻∞
    const double k_inf = pm / (pm + c.r);
    EXPECT_NEAR(kf.gain(), k_inf, 1e-9) << "Q=" << c.q << " R=" << c.r;
    EXPECT_NEAR(Kalman1D<double>::steady_state_gain(c.q, c.r), k_inf, 1e-15);
    EXPECT_NEAR(pm * pm - c.q * pm - c.q * c.r, 0.0, 1e-12 * c.q * c.r);  // the quadratic itself
    EXPECT_NEAR(kf.variance(), pm * c.r / (pm + c.r), 1e-9 * pm);         // P⁺∞
  }
}

// Demo of thesis ch. 4.1: truth 1 °/s for 45 s (dt = 1 s: the thesis gives no step; one sample per
// second is assumed), gyro noise variance σ_n² = 0.1 or 0.4 (°/s)² ("Rauschvarianz"), an angle
// measurement with variance σ_v² = 5 °², filter Q = 0.1 °² ("Systemvarianz"), R = 5 °² ("Messvarianz"),
// start 0° with P0 = 1000 °² (the start value "very unlikely", ch. 4.1.2).
// Oracle: for a linear filter the error e = x − θ obeys e⁻ = e⁺ + w, e⁺ = (1 − K)e⁻ + K·v, so its
// variance follows V⁻ = V⁺ + σ_n²dt², V⁺ = (1 − K)²V⁻ + K²σ_v², with the filter's own K sequence.
// Pure integration has variance k·σ_n²dt². Monte Carlo over N = 4000 runs: a variance estimate has
// relative standard error √(2/N) = 2.2 %; 12 % is over 5 of them.
TEST(Kalman1D, ThesisDemoErrorFarBelowIntegrationAndMatchesTheory) {
  constexpr int kRuns = 4000, kSteps = 45;
  constexpr double dt = 1.0, rate = 1.0, var_v = 5.0;
  for (const double var_n : {0.1, 0.4}) {
    std::mt19937 rng(kSeed);
    std::normal_distribution<double> nn(0.0, std::sqrt(var_n)), nv(0.0, std::sqrt(var_v));
    std::vector<double> kf_sq(kSteps, 0.0), int_sq(kSteps, 0.0), gains(kSteps, 0.0);
    for (int run = 0; run < kRuns; ++run) {
      Kalman1D<double> kf({0.1, 5.0, 1e3, 19.6});
      double integ = 0.0;
      for (int k = 0; k < kSteps; ++k) {
        const double truth = rate * dt * (k + 1);
        const double w = rate + nn(rng);
        integ += w * dt;
        kf.update(w, truth + nv(rng), dt);
        gains[k] = kf.gain();
        kf_sq[k] += (kf.angle() - truth) * (kf.angle() - truth);
        int_sq[k] += (integ - truth) * (integ - truth);
      }
    }
    double v = 0.0;  // the true start error is 0 (truth 0, x0 = 0); P0 only sets the first gain
    for (int k = 0; k < kSteps; ++k) {
      const double vm = v + var_n * dt * dt;
      v = (1 - gains[k]) * (1 - gains[k]) * vm + gains[k] * gains[k] * var_v;
      EXPECT_NEAR(kf_sq[k] / kRuns, v, 0.12 * v) << "var_n=" << var_n << " k=" << k;
      EXPECT_NEAR(int_sq[k] / kRuns, (k + 1) * var_n * dt * dt, 0.12 * (k + 1) * var_n * dt * dt);
    }
    // At 45 s, from the oracle recursion: KF 0.66 °² (σ_n² = 0.1) / 1.58 °² (0.4) vs. integration 4.5 / 18
    // °².
    const double kf_end = kf_sq[kSteps - 1] / kRuns, int_end = int_sq[kSteps - 1] / kRuns;
    std::printf("var_n=%g: KF end %.3f (theory %.3f), integration %.3f (theory %.3f)\n", var_n, kf_end, v,
                int_end, kSteps * var_n);
    EXPECT_LT(kf_end, (var_n > 0.2 ? 0.15 : 0.25) * int_end) << "var_n=" << var_n;
  }
}

// Fig. 25: Q = 1e-5, R = 1000 → K∞ = 1.0e-4: the filter trusts its prediction (the integrated rate)
// and follows a measured offset only with time constant 1/K∞ ≈ 10⁴ steps. Noise-free, rate 0, from
// steady state with an initial error of 10°: after n steps the error is 10·Π(1 − K_k) ≥ 10·(1 − K)^n
// with K ≤ K at start; for n = 45 at most 0.45 % is removed; with the fig-23 setting (K∞ = 0.132) over
// 99.8 % is removed ((1 − 0.132)^45 = 1.7e-3).
TEST(Kalman1D, TinySystemVarianceIsSlowToFollow) {
  for (const auto& [q, r, min_left, max_left] :
       {std::tuple{1e-5, 1000.0, 0.995, 1.0}, std::tuple{0.1, 5.0, 0.0, 2.0e-3}}) {
    const double pm = (q + std::sqrt(q * q + 4 * q * r)) / 2;
    Kalman1D<double> kf({q, r, 1e3, 19.6});
    kf.reset_angle(10.0, pm - q);  // P⁺∞, so the next predict gives P⁻∞
    for (int k = 0; k < 45; ++k) kf.update(0.0, 0.0, 1.0);
    EXPECT_GE(kf.angle() / 10.0, min_left) << "Q=" << q;
    EXPECT_LE(kf.angle() / 10.0, max_left) << "Q=" << q;
  }
}

TEST(Kalman1D, NonFiniteAndBadDtSkippedAndCounted) {
  Kalman1D<double> kf;
  const auto before = kf.state();
  EXPECT_FALSE(kf.predict(std::numeric_limits<double>::quiet_NaN(), 0.01));
  EXPECT_FALSE(kf.correct(std::numeric_limits<double>::infinity()));
  EXPECT_EQ(kf.state().x, before.x);
  EXPECT_EQ(kf.state().p, before.p);
  const Vec3<double> g(0, 0, kG);
  EXPECT_EQ(kf.update(sample<double>(Vec3<double>(NAN, 0, 0), g), 0.01), UpdateStatus::SkippedNonFinite);
  EXPECT_EQ(kf.update(sample<double>(Vec3<double>::Zero(), g), 0.0), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(kf.update(sample<double>(Vec3<double>::Zero(), g), -1.0), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(kf.update(sample<double>(Vec3<double>::Zero(), g), 10.0), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(kf.update(sample<double>(Vec3<double>::Zero(), Vec3<double>::Zero()), 0.01),
            UpdateStatus::AccRejected);
  EXPECT_EQ(kf.diagnostics().skipped_nonfinite, 1U);
  EXPECT_EQ(kf.diagnostics().skipped_dt, 3U);
  EXPECT_EQ(kf.diagnostics().acc_rejected, 1U);
  EXPECT_TRUE(std::isfinite(kf.angle()));
}

// ---------------------------------------------------------------------------------------------
// Jacobians against finite differences

template <typename S>
class KalmanFamilyTyped : public ::testing::Test {};
TYPED_TEST_SUITE(KalmanFamilyTyped, imulab::test::Scalars);

// (5-2): f(x, qΔ) = x ⊗ qΔ is linear in x, so a central difference is exact but for rounding:
// error ≈ ε·|f|/h per element. double h = 1e-6 → ~2e-10 (tol 1e-8); float h = 1e-2 → ~1e-5 (tol 1e-4).
TYPED_TEST(KalmanFamilyTyped, ThesisJacobianMatchesFiniteDifferences) {
  using S = TypeParam;
  const S hstep = std::is_same_v<S, float> ? S(1e-2) : S(1e-6);
  const S tol = std::is_same_v<S, float> ? S(1e-4) : S(1e-8);
  std::mt19937 rng(kSeed);
  for (int c = 0; c < 2000; ++c) {
    const Quaternion<S> x = imulab::test::random_quat<S>(rng);
    const Quaternion<S> d = imulab::exp_map(imulab::test::random_vec<S>(rng, 0.1));
    const auto f = ThesisEkf<S>::jacobian_f(d);
    for (int j = 0; j < 4; ++j) {
      S xp[4] = {x.w, x.x, x.y, x.z}, xm[4] = {x.w, x.x, x.y, x.z};
      xp[j] += hstep;
      xm[j] -= hstep;
      const Quaternion<S> fp = ThesisEkf<S>::f({xp[0], xp[1], xp[2], xp[3]}, d);
      const Quaternion<S> fm = ThesisEkf<S>::f({xm[0], xm[1], xm[2], xm[3]}, d);
      const S col[4] = {(fp.w - fm.w) / (2 * hstep), (fp.x - fm.x) / (2 * hstep), (fp.y - fm.y) / (2 * hstep),
                        (fp.z - fm.z) / (2 * hstep)};
      for (int i = 0; i < 4; ++i)
        ASSERT_NEAR(f(i, j), col[i], tol) << "case " << c << " (" << i << "," << j << ")";
    }
  }
}

// h(q ⊗ exp(δθ)) against [h]×: central difference, truncation ≈ h²/6·|h'''| (|h'''| ≤ ~1) plus rounding
// ε/h. double h = 1e-5: 2e-11 + 2e-11 (tol 1e-8). float h = 5e-3 (≈ the optimum (3ε)^(1/3)): 4e-6 + 2.4e-5
// (tol 2e-4). The polynomial form's 3×4 Jacobian: h is quadratic, so central differences are exact but
// for rounding (same tolerances as above for (5-2)).
TYPED_TEST(KalmanFamilyTyped, GravityMeasurementJacobianMatchesFiniteDifferences) {
  using S = TypeParam;
  constexpr bool kFloat = std::is_same_v<S, float>;
  const S he = kFloat ? S(5e-3) : S(1e-5), te = kFloat ? S(2e-4) : S(1e-8);
  const S hq = kFloat ? S(1e-2) : S(1e-6), tq = kFloat ? S(1e-4) : S(1e-8);
  std::mt19937 rng(kSeed + 1);
  for (int c = 0; c < 2000; ++c) {
    const Quaternion<S> q = imulab::test::random_quat<S>(rng);
    const auto j = QuaternionEkf<S>::jacobian_h(q);
    for (int k = 0; k < 3; ++k) {
      const Vec3<S> dp = he * Vec3<S>::Unit(k);
      const Vec3<S> col = (QuaternionEkf<S>::h(imulab::multiply(q, imulab::exp_map(dp))) -
                           QuaternionEkf<S>::h(imulab::multiply(q, imulab::exp_map(Vec3<S>(-dp))))) /
                          (2 * he);
      for (int i = 0; i < 3; ++i) ASSERT_NEAR(j(i, k), col(i), te) << "case " << c;
    }
    const auto jq = QuaternionEkf<S>::jacobian_h_quat(q);
    for (int k = 0; k < 4; ++k) {
      S xp[4] = {q.w, q.x, q.y, q.z}, xm[4] = {q.w, q.x, q.y, q.z};
      xp[k] += hq;
      xm[k] -= hq;
      const Vec3<S> col = (QuaternionEkf<S>::h({xp[0], xp[1], xp[2], xp[3]}) -
                           QuaternionEkf<S>::h({xm[0], xm[1], xm[2], xm[3]})) /
                          (2 * hq);
      for (int i = 0; i < 3; ++i) ASSERT_NEAR(jq(i, k), col(i), tq) << "case " << c;
    }
    // h is R(q)ᵀe_z: the rotation the library does, to rounding.
    const Vec3<S> ref = imulab::rotate_inverse(q, Vec3<S>(S(0), S(0), S(1)));
    ASSERT_LT((QuaternionEkf<S>::h(q) - ref).norm(), 8 * imulab::test::kEps<S>);
  }
}

// ---------------------------------------------------------------------------------------------
// ThesisEkf: (5-3, 5-4) cancel themselves. a_stat = a − Cᵀ(C·a − G) = Cᵀ·G up to rounding, so the
// roll/pitch of the "measurement" are those of the prediction. Rounding: a few ε·|a|/g in the
// direction (|a| ≤ 3 g here) → ~10ε, and atan2 adds ε; |pitch| < 80° keeps roll well conditioned
// (1/cos 80° = 5.8). Tolerance 1e-12 (double), 2e-5 (float).
TYPED_TEST(KalmanFamilyTyped, ThesisDynAccInnovationVanishes) {
  using S = TypeParam;
  const double tol = std::is_same_v<S, float> ? 2e-5 : 1e-12;
  std::mt19937 rng(kSeed + 2);
  typename ThesisEkf<S>::Params p;
  p.dyn_acc = S(1);
  p.gravity_mps2 = S(kG);
  for (int c = 0; c < 2000; ++c) {
    const EulerZyx<S> e{imulab::test::uniform<S>(rng, -3.1, 3.1), imulab::test::uniform<S>(rng, -1.4, 1.4),
                        imulab::test::uniform<S>(rng, -3.1, 3.1)};
    ThesisEkf<S> f(p);
    f.reset(imulab::to_quaternion(e));
    const Vec3<S> dyn = imulab::test::random_vec<S>(rng, 5.0);  // any dynamic acceleration, m/s²
    const Vec3<S> acc = gravity_in_sensor(f.orientation()) + dyn;
    if (acc.cwiseAbs().maxCoeff() >= S(19.6)) continue;
    ASSERT_EQ(f.update(sample<S>(Vec3<S>::Zero(), acc), S(0.01)), UpdateStatus::Ok);
    EXPECT_NEAR(double(f.diagnostics().innovation.x()), 0.0, tol) << "case " << c;
    EXPECT_NEAR(double(f.diagnostics().innovation.y()), 0.0, tol) << "case " << c;
  }
}

// Degenerate input for all three orientation filters: NaN/Inf and bad dt skipped (state unchanged,
// counted); zero or saturated accel → prediction only; never NaN in the state.
template <typename F>
void check_degenerate() {
  using S = typename F::ScalarType;
  F f;
  const Vec3<S> g(S(0), S(0), S(kG));
  const Vec3<S> w(S(0.1), S(0), S(0));
  ASSERT_EQ(f.update(sample<S>(w, g), S(0.01)), UpdateStatus::Ok);
  const Quaternion<S> q0 = f.orientation();
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  EXPECT_EQ(f.update(sample<S>(Vec3<S>(nan, S(0), S(0)), g), S(0.01)), UpdateStatus::SkippedNonFinite);
  EXPECT_EQ(f.update(sample<S>(w, Vec3<S>(S(0), inf, S(0))), S(0.01)), UpdateStatus::SkippedNonFinite);
  EXPECT_EQ(f.update(sample<S>(w, g), S(0)), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(f.update(sample<S>(w, g), S(-0.01)), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(f.update(sample<S>(w, g), nan), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(f.update(sample<S>(w, g), S(1e6)), UpdateStatus::SkippedBadDt);
  EXPECT_EQ(f.orientation(), q0);  // skipped: unchanged
  EXPECT_EQ(f.diagnostics().skipped_nonfinite, 2U);
  EXPECT_EQ(f.diagnostics().skipped_dt, 4U);
  // Zero and saturated accel: gyro prediction only.
  EXPECT_EQ(f.update(sample<S>(w, Vec3<S>::Zero()), S(0.01)), UpdateStatus::AccRejected);
  EXPECT_GT(imulab::angle_between(q0, f.orientation()), S(0.5e-3));  // 0.1 rad/s · 0.01 s moved
  EXPECT_EQ(f.update(sample<S>(w, Vec3<S>(S(0), S(0), S(19.61))), S(0.01)), UpdateStatus::AccRejected);
  EXPECT_EQ(f.update(sample<S>(w, Vec3<S>(S(1e-30), S(0), S(0))), S(0.01)), UpdateStatus::AccRejected);
  EXPECT_EQ(f.diagnostics().acc_rejected, 3U);
  EXPECT_TRUE(imulab::is_finite(f.orientation()));
  EXPECT_NEAR(double(imulab::norm(f.orientation())), 1.0, 1e-6);
}
TYPED_TEST(KalmanFamilyTyped, DegenerateInputThesisEkf) { check_degenerate<ThesisEkf<TypeParam>>(); }
TYPED_TEST(KalmanFamilyTyped, DegenerateInputQuaternionEkf) { check_degenerate<QuaternionEkf<TypeParam>>(); }

// ThesisEkf: an additive update with x⁻ = −z and K = I/2 sums to zero; normalise flags it and the
// filter keeps x⁻ rather than the identity or NaN.
TEST(ThesisEkf, OppositeSignSumToZeroKeepsPrediction) {
  ThesisEkf<double>::Params p;
  p.q_diag = 0.0;
  p.r_diag = 1.0;
  p.p0_diag = 1.0;  // P⁻ = I, R = I → K = I/2
  ThesisEkf<double> f(p);
  const Quaternion<double> z = imulab::to_quaternion(EulerZyx<double>{0.3, -0.2, 0.0});
  f.reset(imulab::negate(z));
  f.update(sample<double>(Vec3<double>::Zero(), gravity_in_sensor(z)), 0.01);
  EXPECT_TRUE(imulab::is_finite(f.orientation()));
  EXPECT_LT(imulab::angle_between(f.orientation(), z), 1e-9);
}

// QuaternionEkf at exactly 180° (upside down): the innovation lies along h, where [h]× has its null
// space, and the gate holds it off; after gate_reset_s it re-levels (the 180° branch of
// from_two_vectors) and then converges.
TEST(QuaternionEkf, UpsideDownStartRecoversAfterGateReset) {
  QuaternionEkf<double> f;
  f.reset(imulab::to_quaternion(EulerZyx<double>{imulab::kPi<double>, 0.0, 0.0}));
  const Quaternion<double> truth = imulab::to_quaternion(EulerZyx<double>{0.2, 0.1, 0.0});
  for (int i = 0; i < 1000; ++i)
    f.update(sample<double>(Vec3<double>::Zero(), gravity_in_sensor(truth)), 0.005);
  EXPECT_LT(inclination_error(f.orientation(), truth), 1e-6);
  EXPECT_TRUE(imulab::is_finite(f.orientation()));
}

// At rest with exact data the corrected EKF converges to the tilt from any start (synthetic; the
// simulator version is in tests/host). From the identity (36° off) with P0 = 0.1 rad² the first gains are
// near 1; 20 s at 200 Hz leave well under 0.01°.
TYPED_TEST(KalmanFamilyTyped, QuaternionEkfConvergesAtRest) {
  using S = TypeParam;
  QuaternionEkf<S> f;
  f.reset();
  const Quaternion<S> truth =
      imulab::to_quaternion(EulerZyx<S>{imulab::deg_to_rad(S(30)), imulab::deg_to_rad(S(-20)), S(0.7)});
  for (int i = 0; i < 4000; ++i) f.update(sample<S>(Vec3<S>::Zero(), gravity_in_sensor(truth)), S(0.005));
  EXPECT_LT(inclination_error(f.orientation(), truth), imulab::deg_to_rad(0.01));
}

// set_params keeps q and P (no jump), and the first step with new parameters moves the output by no
// more than a normal step: gyro increment (0.5 rad/s · 5 ms = 2.5 mrad) plus one correction, bounded
// by |ν| ≤ the 3° the simulated disturbance can cause (here: |ν| < 0.06).
TEST(QuaternionEkf, SetParamsMidRunDoesNotJump) {
  QuaternionEkf<double> f;
  std::mt19937 rng(kSeed + 3);
  Quaternion<double> truth = Quaternion<double>::identity();
  for (int i = 0; i < 2000; ++i) {
    const Vec3<double> w = imulab::test::random_vec<double>(rng, 0.5);
    truth = imulab::multiply(truth, imulab::exp_map(Vec3<double>(w * 0.005)));
    f.update(sample<double>(w, gravity_in_sensor(truth) + imulab::test::random_vec<double>(rng, 0.2)), 0.005);
  }
  const auto before = f.state();
  auto p = f.params();
  p.gyr_noise *= 10;
  p.acc_noise /= 5;
  f.set_params(p);
  EXPECT_EQ(f.state().q, before.q);
  EXPECT_EQ(f.state().p, before.p);
  const Vec3<double> w(0.5, 0, 0);
  truth = imulab::multiply(truth, imulab::exp_map(Vec3<double>(w * 0.005)));
  f.update(sample<double>(w, gravity_in_sensor(truth)), 0.005);
  EXPECT_LT(imulab::angle_between(before.q, f.orientation()), 2.5e-3 + 0.06);
  ThesisEkf<double> t;
  t.update(sample<double>(w, gravity_in_sensor(truth)), 0.005);
  const auto ts = t.state();
  auto tp = t.params();
  tp.q_diag *= 100;
  t.set_params(tp);
  EXPECT_EQ(t.state().q, ts.q);
  EXPECT_EQ(t.state().p, ts.p);
}

// Long random walk: gyro N(0, 1 rad/s) per axis, accel = gravity of a drifting truth plus N(0, 3 m/s²)
// (so updates, adaptive R and rejections all occur), every tenth accel zero. |q| − 1 stays within
// 1e-6 (normalise leaves a few ε) and P symmetric positive definite (LLT succeeds, smallest
// eigenvalue > 0), every step.
template <typename S>
void long_walk(int steps) {
  QuaternionEkf<S> f;
  std::mt19937 rng(kSeed + 4);
  std::normal_distribution<double> n(0.0, 1.0);
  Quaternion<S> truth = Quaternion<S>::identity();
  double worst_norm = 0.0, min_eig = 1e300;
  for (int i = 0; i < steps; ++i) {
    const Vec3<S> w(S(n(rng)), S(n(rng)), S(n(rng)));
    truth = imulab::normalise(imulab::multiply(truth, imulab::exp_map(Vec3<S>(w * S(0.001))))).q;
    Vec3<S> acc = gravity_in_sensor(truth) + Vec3<S>(S(3 * n(rng)), S(3 * n(rng)), S(3 * n(rng)));
    if (i % 10 == 0) acc.setZero();
    f.update(sample<S>(w, acc), S(0.001));
    worst_norm = std::max(worst_norm, std::fabs(double(imulab::norm(f.orientation())) - 1.0));
    const auto& p = f.covariance();
    ASSERT_EQ((p - p.transpose()).norm(), S(0)) << "step " << i;
    if (i % 97 == 0) {
      ASSERT_EQ(p.llt().info(), Eigen::Success) << "step " << i;
      min_eig = std::min(min_eig, double(Eigen::SelfAdjointEigenSolver<imulab::Mat3<S>>(p).eigenvalues()(0)));
    }
  }
  EXPECT_LT(worst_norm, 1e-6);
  EXPECT_GT(min_eig, 0.0);
  EXPECT_LE(double(f.covariance().trace()), 3.0 * double(f.params().p_max) * 1.0001);
}
// A million steps in the release run; 10⁵ in the debug (sanitizer) run, which is ~20× slower.
#ifdef NDEBUG
constexpr int kLongWalkSteps = 1000000;
#else
constexpr int kLongWalkSteps = 100000;
#endif
TEST(QuaternionEkf, MillionStepWalkKeepsUnitNormAndSpdCovarianceDouble) { long_walk<double>(kLongWalkSteps); }
TEST(QuaternionEkf, LongWalkKeepsUnitNormAndSpdCovarianceFloat) { long_walk<float>(200000); }

// Yaw unobservable: 24 h at rest at 1 Hz (86400 steps, the variance growth per time is what matters)
// with a large gyro noise keeps the vertical-axis variance at its cap and P well conditioned.
TEST(QuaternionEkf, YawVarianceCappedOverADay) {
  QuaternionEkf<double>::Params p;
  p.gyr_noise = 0.05;
  QuaternionEkf<double> f(p);
  const Quaternion<double> truth = imulab::to_quaternion(EulerZyx<double>{0.5, -0.3, 0.0});
  for (int i = 0; i < 86400; ++i)
    f.update(sample<double>(Vec3<double>::Zero(), gravity_in_sensor(truth)), 0.4);
  const Vec3<double> u = QuaternionEkf<double>::h(f.orientation());
  EXPECT_LE(u.dot(f.covariance() * u), p.yaw_var_max * (1 + 1e-9));
  Eigen::SelfAdjointEigenSolver<imulab::Mat3<double>> es(f.covariance());
  EXPECT_GT(es.eigenvalues()(0), 0.0);
  EXPECT_LT(es.eigenvalues()(2) / es.eigenvalues()(0), 1e8);  // condition number bounded
}

}  // namespace
