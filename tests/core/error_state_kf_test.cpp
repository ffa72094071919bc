// ErrorStateKf and the offline smoother: the block-wise filter against its dense reference, rest
// (tilt and all three bias components), bounded-velocity motion, bad input, and the smoother's gain.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core_test_util.hpp"
#include "eskf_dense_reference.hpp"
#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/offline.hpp"
#include "imulab/core/rotation.hpp"

namespace {

using imulab::EulerZyx;
using imulab::ImuSample;
using imulab::Quaternion;
using imulab::Vec3;
using imulab::est::ErrorStateKf;
using imulab::est::OfflineSmoother;
using imulab::est::UpdateStatus;
using imulab::test::kSeed;

constexpr double kG = imulab::earth::kStandardGravity_mps2;  // the filter's default g
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Angle between the vertical axes of two orientations (rad): the inclination error.
double inclination_error(const Quaternion<double>& a, const Quaternion<double>& b) {
  const Vec3<double> ua = imulab::rotate_inverse(a, Vec3<double>::UnitZ());
  const Vec3<double> ub = imulab::rotate_inverse(b, Vec3<double>::UnitZ());
  return std::atan2(ua.cross(ub).norm(), ua.dot(ub));
}

template <typename S>
Quaternion<double> to_d(const Quaternion<S>& q) {
  return {double(q.w), double(q.x), double(q.y), double(q.z)};
}

// A hand-held motion with its truth: still for `still_s`, then smooth rotations about all axes and a
// velocity v(t) = V·sin(2π f t) per axis (bounded, as the filter's motion model assumes), sampled at
// `rate_hz`, with a constant gyro bias, a gyro scale error per axis (measured = (1 + scale)·true) and
// white noise of the given densities.
struct Motion {
  std::vector<ImuSample<double>> samples;
  std::vector<Quaternion<double>> truth;
  double dt = 0.0;
};

Motion make_motion(double duration_s, double still_s, double rate_hz, const Vec3<double>& bias_radps,
                   double gyr_nd, double acc_nd,
                   const Quaternion<double>& q_start = imulab::to_quaternion(EulerZyx<double>{0.3, -0.2,
                                                                                              0.5}),
                   double rate_amp_radps = 1.0, double vel_amp_mps = 0.3,
                   const Vec3<double>& gyr_scale = Vec3<double>::Zero()) {
  Motion m;
  m.dt = 1.0 / rate_hz;
  std::mt19937 rng(kSeed);
  std::normal_distribution<double> n(0.0, 1.0);
  const double sg = gyr_nd * std::sqrt(rate_hz), sa = acc_nd * std::sqrt(rate_hz);
  Quaternion<double> q = q_start;
  const std::size_t count = static_cast<std::size_t>(duration_s * rate_hz);
  for (std::size_t i = 0; i < count; ++i) {
    const double t = static_cast<double>(i) * m.dt;
    const double on = t < still_s ? 0.0 : 1.0;
    const Vec3<double> w =
        on * rate_amp_radps *
        Vec3<double>(std::sin(0.7 * t), std::sin(1.1 * t + 1.0), 0.8 * std::sin(0.5 * t + 2.0));
    q = imulab::normalise(imulab::multiply(q, imulab::exp_map(Vec3<double>(w * m.dt)))).q;
    const Vec3<double> a_lin = on * vel_amp_mps *
                               Vec3<double>(2 * kPi * 0.4 * std::cos(2 * kPi * 0.4 * t),
                                            2 * kPi * 0.3 * std::cos(2 * kPi * 0.3 * t + 1.0),
                                            2 * kPi * 0.5 * std::cos(2 * kPi * 0.5 * t + 2.0));
    ImuSample<double> s;
    s.time_s = t;
    s.gyr_sensor_radps = (Vec3<double>::Ones() + gyr_scale).cwiseProduct(w) + bias_radps +
                         sg * Vec3<double>(n(rng), n(rng), n(rng));
    s.acc_sensor_mps2 = imulab::rotate_inverse(q, Vec3<double>(a_lin + Vec3<double>(0, 0, kG))) +
                        sa * Vec3<double>(n(rng), n(rng), n(rng));
    m.samples.push_back(s);
    m.truth.push_back(q);
  }
  return m;
}

template <typename E>
std::vector<Quaternion<double>> run(E& e, const Motion& m) {
  std::vector<Quaternion<double>> out;
  for (const auto& s : m.samples) {
    e.update(s, m.dt);
    out.push_back(e.orientation());
  }
  return out;
}

double rms_inclination_deg(const std::vector<Quaternion<double>>& q, const Motion& m, std::size_t from) {
  double sum = 0.0;
  for (std::size_t i = from; i < q.size(); ++i) sum += std::pow(inclination_error(q[i], m.truth[i]), 2);
  return std::sqrt(sum / static_cast<double>(q.size() - from)) / kDeg;
}

// The block-wise products are the dense Φ·P·Φᵀ and P − P Hᵀ S⁻¹ H P regrouped: equal up to rounding
// (the dense reference uses the Joseph form, equal in exact arithmetic for the optimal gain).
TEST(ErrorStateKf, BlockFormEqualsTheDenseReference) {
  const Vec3<double> scale(0.004, -0.003, 0.005);
  const Motion m = make_motion(60.0, 3.0, 200.0, Vec3<double>(0.01, -0.02, 0.015), 1e-3, 0.02,
                               imulab::to_quaternion(EulerZyx<double>{0.3, -0.2, 0.5}), 1.0, 0.3, scale);
  ErrorStateKf<double>::Params every_sample;
  every_sample.update_s = 0.0;
  every_sample.gyr_scale_p0 = 1e-4;  // the scale estimate at work (default 3e-6), and gated by rate
  ErrorStateKf<double> fast(every_sample);
  imulab::test::DenseEskf<double> dense(every_sample);
  double worst_q = 0.0, worst_p = 0.0;
  for (const auto& s : m.samples) {
    ASSERT_EQ(fast.update(s, m.dt), dense.update(s, m.dt));
    worst_q = std::max(worst_q, imulab::test::orientation_distance(fast.orientation(), dense.orientation()));
    const auto pf = fast.covariance();
    const auto& pd = dense.state().p;
    worst_p = std::max(worst_p, (pf - pd).cwiseAbs().maxCoeff() / pd.cwiseAbs().maxCoeff());
    ASSERT_EQ(fast.diagnostics().rest, dense.diagnostics().rest);
  }
  EXPECT_LT(worst_q, 1e-9);
  EXPECT_LT(worst_p, 1e-9);
  EXPECT_LT((fast.bias() - dense.state().bias_radps).norm(), 1e-10);
  EXPECT_LT((fast.gyr_scale() - dense.state().gyr_scale).norm(), 1e-10);
  EXPECT_GT((fast.gyr_scale() - Vec3<double>::Ones()).norm(), 1e-3);  // it did move
}

// A gyro whose scale is off by 1.5–2.5 % (the MPU6050 allows ±3 %), rotating at up to 1 rad/s about
// every axis for 3 minutes: with the scale estimated (the prior of an uncalibrated chip, σ ≈ 3 %),
// each axis' correction k = 1/(1 + s) lands within three of its own standard deviations, those are
// below 0.2 % (a tenth of the error), and the tilt is better than with the scale not estimated (each
// 1 % at 1 rad/s is 0.6 °/s of rate error the accelerometer must pull back).
TEST(ErrorStateKf, EstimatesTheGyroScaleErrorWithinItsOwnUncertainty) {
  const Vec3<double> scale(0.02, -0.015, 0.025);
  const Motion m =
      make_motion(180.0, 5.0, 200.0, Vec3<double>(0.3, -0.2, 0.4) * kDeg, 0.005 * kDeg, 400e-6 * 9.81,
                  imulab::to_quaternion(EulerZyx<double>{0.3, -0.2, 0.5}), 1.0, 0.3, scale);
  ErrorStateKf<double>::Params with, without;
  with.gyr_scale_p0 = 1e-3;
  without.gyr_scale_p0 = 0.0;
  ErrorStateKf<double> fw(with), fo(without);
  const auto qw = run(fw, m);
  const auto qo = run(fo, m);
  const auto p = fw.covariance();
  for (int k = 0; k < 3; ++k) {
    const double truth = 1.0 / (1.0 + scale(k)), sigma = std::sqrt(p(9 + k, 9 + k));
    EXPECT_LT(sigma, 2e-3) << "axis " << k;  // a tenth of the error it started from
    EXPECT_NEAR(fw.gyr_scale()(k), truth, 3.0 * sigma) << "axis " << k << ", sigma " << sigma;
  }
  EXPECT_EQ(fo.gyr_scale(), Vec3<double>::Ones());
  const std::size_t half = m.samples.size() / 2;  // after the estimate has settled
  const double e_with = rms_inclination_deg(qw, m, half), e_without = rms_inclination_deg(qo, m, half);
  EXPECT_LT(e_with, e_without) << "with " << e_with << "°, without " << e_without << "°";
  RecordProperty("incl_rms_with_scale_deg", std::to_string(e_with));
  RecordProperty("incl_rms_without_scale_deg", std::to_string(e_without));
}

// Still, tilted, with a gyro bias on every axis: the tilt within 0.1° and, since rest is detected and
// ω_m = b is then measured directly, all three bias components (heading's too) within 0.02 °/s: the
// prior's weight after 30 s of rest is r·dt/(t·P₀) ≈ 0.5 % of the 0.8 °/s start error, the noise's
// share σ_g/√t ≈ 0.001 °/s.
template <typename S>
void converges_at_rest() {
  const Vec3<double> bias = Vec3<double>(0.5, -0.3, 0.8) * kDeg;
  const Quaternion<double> q0 = imulab::to_quaternion(EulerZyx<double>{30 * kDeg, -20 * kDeg, 0.4});
  const Motion m = make_motion(30.0, 30.0, 200.0, bias, 0.005 * kDeg, 400e-6 * 9.81, q0);
  ErrorStateKf<S> e;
  for (const auto& s : m.samples) {
    ImuSample<S> x;
    x.acc_sensor_mps2 = s.acc_sensor_mps2.cast<S>();
    x.gyr_sensor_radps = s.gyr_sensor_radps.cast<S>();
    e.update(x, S(m.dt));
  }
  EXPECT_LT(inclination_error(to_d(e.orientation()), q0) / kDeg, 0.1);
  EXPECT_TRUE(e.diagnostics().rest);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(double(e.bias()(k)) / kDeg, bias(k) / kDeg, 0.02) << "axis " << k;
}
TEST(ErrorStateKf, ConvergesToTiltAndAllBiasComponentsAtRestDouble) { converges_at_rest<double>(); }
TEST(ErrorStateKf, ConvergesToTiltAndAllBiasComponentsAtRestFloat) { converges_at_rest<float>(); }

// Moving with 0.3 m/s of velocity amplitude (up to 0.94 m/s² of linear acceleration, ~5° if taken for
// gravity) and 1 rad/s rates after a 5 s rest: the error stays well below what the accelerations
// would cause, and the smoother is better than the forward pass. (Not by the 1/√2 of two independent
// estimates: both passes misread the same deterministic accelerations, so their errors correlate;
// measured 0.207° → 0.190°. On BROAD, with real noise, the gain is larger: see the eval tests.)
TEST(ErrorStateKf, BoundedUnderMotionAndTheSmootherBeatsTheForwardPass) {
  const Motion m =
      make_motion(120.0, 5.0, 200.0, Vec3<double>(0.3, -0.2, 0.4) * kDeg, 0.005 * kDeg, 400e-6 * 9.81);
  ErrorStateKf<double> f;
  const auto qf = run(f, m);
  const double fwd = rms_inclination_deg(qf, m, 0);
  EXPECT_LT(fwd, 1.0);
  for (const auto& q : qf) ASSERT_LT(std::fabs(imulab::norm(q) - 1.0), 1e-9);

  OfflineSmoother<double> sm;
  std::vector<double> dt(m.samples.size(), m.dt);
  std::vector<Quaternion<double>> qs(m.samples.size());
  std::vector<OfflineSmoother<double>::Pass> scratch(m.samples.size());
  ASSERT_TRUE(sm.smooth(m.samples, dt, qs, scratch));
  const double off = rms_inclination_deg(qs, m, 0);
  EXPECT_LT(off, fwd) << "forward " << fwd << "°, smoothed " << off << "°";
  RecordProperty("forward_incl_rms_deg", std::to_string(fwd));
  RecordProperty("smoothed_incl_rms_deg", std::to_string(off));
  // Mismatched sizes: refused, output untouched.
  std::vector<Quaternion<double>> shorter(3);
  EXPECT_FALSE(sm.smooth(m.samples, dt, shorter, scratch));
}

// The smoother's fusion written out (3×3 LDLᵀ, small-angle series) against its obvious form (Eigen's
// LDLT, log_map, exp_map) on random covariances and pass differences: the same fused orientation to
// 1e-12 per component, from differences of 0.001° to 20° (past the series' 0.1 rad range, where both
// take the general maps) and with the latency extrapolation on; an indefinite sum keeps q_f in both.
TEST(OfflineSmoother, FastFusionMatchesTheReference) {
  using Sm = OfflineSmoother<double>;
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(-4.0, 1.3);  // log10 of the difference in degrees
  const auto random_spd = [&](double scale) {
    Eigen::Matrix3d a;
    for (int i = 0; i < 9; ++i) a(i / 3, i % 3) = g(rng);
    return Eigen::Matrix3d(scale * (a * a.transpose() + 0.05 * Eigen::Matrix3d::Identity()));
  };
  double worst = 0.0;
  for (int n = 0; n < 2000; ++n) {
    Sm::Pass f;
    f.q = imulab::exp_map(Vec3<double>(g(rng), g(rng), g(rng)));
    f.p = Sm::upper(random_spd(std::pow(10.0, -6.0 + 3.0 * (n % 7) / 6.0)));
    f.rate_radps = {float(g(rng)), float(g(rng)), float(g(rng))};
    const Vec3<double> dir = Vec3<double>(g(rng), g(rng), g(rng)).normalized();
    const Quaternion<double> qb =
        imulab::multiply(imulab::exp_map(Vec3<double>(dir * std::pow(10.0, u(rng)) * kDeg)), f.q);
    const Eigen::Matrix3d pb = random_spd(std::pow(10.0, -6.0 + 3.0 * (n % 5) / 4.0));
    const double latency = n % 3 == 0 ? 0.004 : 0.0;
    const Quaternion<double> a = Sm::fuse(f, qb, pb, latency);
    const Quaternion<double> b = Sm::fuse_reference(f, qb, pb, latency);
    const double d =
        std::max({std::fabs(a.w - b.w), std::fabs(a.x - b.x), std::fabs(a.y - b.y), std::fabs(a.z - b.z)});
    worst = std::max(worst, d);
    ASSERT_LT(d, 1e-12) << "case " << n;
  }
  RecordProperty("worst_component_difference", std::to_string(worst));
  Sm::Pass f;
  f.q = imulab::exp_map(Vec3<double>(0.1, 0.2, 0.3));
  f.p = {1e-4F, 0, 0, -1e-4F, 0, 1e-4F};  // the sum with P_b below is indefinite
  const Quaternion<double> qb = imulab::multiply(imulab::exp_map(Vec3<double>(0.01, 0, 0)), f.q);
  const Eigen::Matrix3d pb = 1e-5 * Eigen::Matrix3d::Identity();
  for (const Quaternion<double>& q : {Sm::fuse(f, qb, pb, 0.0), Sm::fuse_reference(f, qb, pb, 0.0)})
    EXPECT_EQ(std::max({std::fabs(q.w - f.q.w), std::fabs(q.x - f.q.x), std::fabs(q.y - f.q.y),
                        std::fabs(q.z - f.q.z)}),
              0.0);
}

// The filter step at 50 Hz (update_s = 20 ms, the default) on 1 kHz input: the covariance and the
// corrections run at every twentieth sample with Φ from the accumulated sums and each correction worth
// twenty samples' information. First-order in the 20 ms step, so its accuracy is that of the filter run at
// every sample: its RMS inclination error within 5 % (+0.005°) of it, and the two within 0.05° of
// each other during the motion (a correction arrives at most 19 ms late).
TEST(ErrorStateKf, FilterStepAtFiftyHzIsAsAccurateAsAtEverySample) {
  const Motion m =
      make_motion(60.0, 5.0, 1000.0, Vec3<double>(0.3, -0.2, 0.4) * kDeg, 0.005 * kDeg, 400e-6 * 9.81);
  ErrorStateKf<double>::Params every;
  every.update_s = 0.0;
  ErrorStateKf<double> e_every(every), e_step;
  ASSERT_DOUBLE_EQ(e_step.params().update_s, 0.02);
  const auto q_every = run(e_every, m);
  const auto q_step = run(e_step, m);
  const double rms_every = rms_inclination_deg(q_every, m, 0);
  const double rms_step = rms_inclination_deg(q_step, m, 0);
  EXPECT_LT(rms_step, 1.05 * rms_every + 0.005)
      << "every sample " << rms_every << "°, 50 Hz " << rms_step << "°";
  // Pointwise over the motion (from 5 s; the start, where the first zero-velocity updates pull the
  // initial tilt in, differs by up to 0.2° for a moment) and as an RMS over the whole run.
  double worst = 0.0, sum = 0.0;
  const auto motion_from = static_cast<std::size_t>(5.0 / m.dt);
  for (std::size_t i = 0; i < q_step.size(); ++i) {
    const double d = inclination_error(q_step[i], q_every[i]);
    sum += d * d;
    if (i >= motion_from) worst = std::max(worst, d);
  }
  const double rms_diff = std::sqrt(sum / double(q_step.size()));
  EXPECT_LT(worst / kDeg, 0.05);
  EXPECT_LT(rms_diff / kDeg, 0.01);
  RecordProperty("rms_difference_deg", std::to_string(rms_diff / kDeg));
  RecordProperty("every_sample_incl_rms_deg", std::to_string(rms_every));
  RecordProperty("fifty_hz_incl_rms_deg", std::to_string(rms_step));
  RecordProperty("worst_difference_deg", std::to_string(worst / kDeg));
}

TEST(ErrorStateKf, BadSamplesAreSkippedCountedAndNeverReachTheState) {
  const Motion m = make_motion(10.0, 2.0, 200.0, Vec3<double>::Zero(), 1e-3, 0.02);
  ErrorStateKf<double>::Params p;
  p.acc_sat_mps2 = 2.0 * 9.81;
  ErrorStateKf<double> e(p);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    ImuSample<double> s = m.samples[i];
    double dt = m.dt;
    UpdateStatus expect = UpdateStatus::Ok;
    if (i == 500) s.gyr_sensor_radps.y() = nan, expect = UpdateStatus::SkippedNonFinite;
    if (i == 600) s.acc_sensor_mps2.x() = inf, expect = UpdateStatus::SkippedNonFinite;
    if (i == 700) dt = 0.0, expect = UpdateStatus::SkippedBadDt;
    if (i == 800) dt = -m.dt, expect = UpdateStatus::SkippedBadDt;
    if (i == 900) dt = 3600.0, expect = UpdateStatus::SkippedBadDt;  // a gap, not integrated over
    if (i == 1000) s.acc_sensor_mps2.z() = 3.0 * 9.81, expect = UpdateStatus::AccRejected;  // saturated
    const auto before = e.state();
    const auto p_before = e.covariance();
    const UpdateStatus st = e.update(s, dt);
    if (expect != UpdateStatus::Ok) {
      EXPECT_EQ(st, expect) << i;
      if (expect != UpdateStatus::AccRejected) {
        EXPECT_EQ(e.state().q_earth_sensor, before.q_earth_sensor) << i;
        EXPECT_EQ(e.covariance(), p_before) << i;
        EXPECT_EQ(e.state().n_sum, before.n_sum) << i;
      }
    }
    ASSERT_TRUE(imulab::is_finite(e.orientation())) << i;
    ASSERT_TRUE(e.covariance().allFinite()) << i;
  }
  const auto& d = e.diagnostics();
  EXPECT_EQ(d.skipped_nonfinite, 2U);
  EXPECT_EQ(d.skipped_dt, 3U);
  EXPECT_EQ(d.acc_rejected, 1U);
  EXPECT_EQ(d.samples, m.samples.size());
}

// set_params keeps the state: a parameter dragged on the page never makes the output jump.
TEST(ErrorStateKf, SetParamsKeepsTheStateAndLatencyExtrapolatesTheOutput) {
  const Motion m = make_motion(10.0, 1.0, 200.0, Vec3<double>::Zero(), 1e-3, 0.02);
  ErrorStateKf<double> e;
  for (const auto& s : m.samples) e.update(s, m.dt);
  const Quaternion<double> q = e.orientation();
  auto p = e.params();
  p.motion_vel = 0.5;
  e.set_params(p);
  EXPECT_EQ(e.orientation(), q);
  // latency: the output is the filtered orientation turned on by the last rate over that time.
  p.latency_s = 0.004;
  e.set_params(p);
  const Vec3<double> w = e.state().rate_radps;
  const double turned = imulab::test::orientation_distance(e.orientation(), e.filtered_orientation());
  EXPECT_NEAR(turned, w.norm() * 0.004, 1e-12);
}

// The rate gate: with every axis turning slower than gyr_scale_rate (0.5 rad/s rms; here at most
// 0.3 rad/s peak) the scale is a consider state, never corrected, however wide its prior, while
// the same motion turned three times faster corrects it.
TEST(ErrorStateKf, ScaleIsNotCorrectedBelowTheRateGate) {
  const Vec3<double> scale(0.02, -0.015, 0.025);
  const auto q0 = imulab::to_quaternion(EulerZyx<double>{0.3, -0.2, 0.5});
  ErrorStateKf<double>::Params p;
  p.gyr_scale_p0 = 1e-3;
  for (const double amp : {0.3, 0.9}) {
    const Motion m =
        make_motion(60.0, 2.0, 200.0, Vec3<double>::Zero(), 0.005 * kDeg, 400e-6 * 9.81, q0, amp, 0.3, scale);
    ErrorStateKf<double> e(p);
    run(e, m);
    if (amp < 0.5) {
      EXPECT_EQ(e.gyr_scale(), Vec3<double>::Ones());
    } else {
      EXPECT_GT((e.gyr_scale() - Vec3<double>::Ones()).cwiseAbs().minCoeff(), 1e-3);
    }
  }
}

// set_state does not let NaN in: not in q, the velocity, the bias or the scale, and a scale past the
// ±10 % guard is held at it; the filter then runs on with a finite, unit orientation.
TEST(ErrorStateKf, SetStateRefusesNaNAndHoldsTheScaleGuard) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ErrorStateKf<double> e;
  auto s = e.state();
  s.q_earth_sensor = {nan, 0.0, 0.0, 0.0};
  s.vel_mps = Vec3<double>(nan, 0.0, 0.0);
  s.bias_radps = Vec3<double>(0.0, nan, 0.0);
  s.gyr_scale = Vec3<double>(1.0, 1.0, nan);
  e.set_state(s);
  EXPECT_EQ(e.state().q_earth_sensor, Quaternion<double>::identity());
  EXPECT_EQ(e.state().vel_mps, Vec3<double>::Zero());
  EXPECT_EQ(e.state().bias_radps, Vec3<double>::Zero());
  EXPECT_EQ(e.gyr_scale(), Vec3<double>::Ones());
  s = e.state();
  s.gyr_scale = Vec3<double>(2.0, 0.5, 1.05);
  e.set_state(s);
  EXPECT_EQ(e.gyr_scale(), Vec3<double>(1.1, 0.9, 1.05));
  const Motion m = make_motion(5.0, 1.0, 200.0, Vec3<double>::Zero(), 1e-3, 0.02);
  for (const auto& x : m.samples) e.update(x, m.dt);
  EXPECT_TRUE(std::isfinite(imulab::norm(e.orientation())));
  EXPECT_NEAR(imulab::norm(e.orientation()), 1.0, 1e-9);
}

}  // namespace
