// 9-D estimation: the magnetometer in eskf (heading from the field's horizontal direction, disturbance
// rejection with learnt norm and dip, bounded rejection), and the MARG forms of Madgwick and Mahony
// against the authors' reference codes (tests/support/reference_ahrs.hpp). Synthetic samples made
// here: a constant earth field rotated into the sensor frame by a known motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "core_test_util.hpp"
#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/madgwick.hpp"
#include "imulab/core/estimators/mahony.hpp"
#include "imulab/core/estimators/offline.hpp"
#include "imulab/core/orientation_error.hpp"
#include "imulab/core/rotation.hpp"
#include "reference_ahrs.hpp"

namespace imulab::test {
namespace {

using Vec3d = Vec3<double>;
constexpr double kG = 9.80665;
constexpr double kRate = 100.0;  // Hz
constexpr double kDeg = 180.0 / std::numbers::pi;
using Eskf = est::ErrorStateKf<double>;

// An earth field of 49 µT with a dip of 65° (central Europe), pointing north (ENU y) and down.
Vec3d earth_field() {
  const double dip = deg_to_rad(65.0);
  return {0.0, 49.0 * std::cos(dip), -49.0 * std::sin(dip)};
}

// A known motion: every axis turning (peaks 46–57 °/s), no linear acceleration, exact gyro (the filter
// integrates what the truth integrates), magnetometer = Rᵀ·(field + disturbance(t)) + 0.2 µT noise
// (a consumer magnetometer's rms noise). NaN readings when `mag` is false.
struct Motion {
  std::vector<ImuSampled> samples;
  std::vector<Quatd> truth;
};
template <typename Disturbance>
Motion make_motion(double seconds, Disturbance disturbance_earth_uT, double turn = 1.0, bool mag = true) {
  std::mt19937 rng(kSeed);
  std::normal_distribution<double> noise(0.0, 0.2);
  Motion m;
  Quatd q = from_axis_angle<double>(Vec3d(1, 2, 3).normalized(), 0.4).q;
  const auto n = static_cast<std::size_t>(seconds * kRate);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = double(i) / kRate;
    const Vec3d w =
        turn * Vec3d(0.8 * std::sin(0.7 * t), 0.9 * std::sin(1.1 * t + 1), 1.0 * std::sin(0.5 * t + 2));
    q = est::detail::integrate_body_rate(q, w, 1.0 / kRate);
    ImuSampled s;
    s.time_s = t;
    s.gyr_sensor_radps = w;
    s.acc_sensor_mps2 = rotate_inverse(q, Vec3d(0, 0, kG));
    if (mag)
      s.mag_sensor_uT = rotate_inverse(q, Vec3d(earth_field() + disturbance_earth_uT(t))) +
                        Vec3d(noise(rng), noise(rng), noise(rng));
    m.samples.push_back(s);
    m.truth.push_back(q);
  }
  return m;
}
Vec3d no_disturbance(double /*t*/) { return Vec3d::Zero(); }

double heading_error_deg(const Quatd& est, const Quatd& ref) {
  return kDeg * error_angles(est, ref).heading_rad;
}

TEST(NineD, HeadingFromAWrongStartConvergesAndStays) {
  const Motion m = make_motion(60.0, no_disturbance);
  Eskf e;
  // Started 90° off in heading (a tilt-only start has no heading at all).
  e.reset(multiply(from_axis_angle<double>(Vec3d::UnitZ(), deg_to_rad(90.0)).q, m.truth[0]));
  double worst_after_2s = 0.0;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    e.update(m.samples[i], 1.0 / kRate);
    if (double(i) / kRate >= 2.0)
      worst_after_2s = std::max(worst_after_2s, heading_error_deg(e.orientation(), m.truth[i]));
  }
  // 1°: the filter's own steady-state heading std √(σ_g·σ_m) = √(0.003·0.1) rad ≈ 1.0° bounds what a
  // noise-free gyro and 0.2 µT noise (0.01° of heading per reading) leave.
  EXPECT_LT(worst_after_2s, 1.0);
  EXPECT_NEAR(e.diagnostics().mag_norm_uT, 49.0, 0.5);  // learnt: within 1 % (the noise is 0.4 %)
  EXPECT_NEAR(e.diagnostics().mag_dip_deg, 65.0, 0.5);
  EXPECT_EQ(e.diagnostics().mag_rejected, 0U);
  EXPECT_FALSE(e.diagnostics().mag_disturbed);
}

// A field 14.4° west of true north (the WMM dipole's at 50° N 10° E; the motion's truth is against
// true north): with mag_declination the filter heads to true north, as its truth does; at 0 it heads
// to magnetic north and is off by the declination.
TEST(NineD, TheDeclinationTurnsTheHeadingFromMagneticToTrueNorth) {
  const double d = deg_to_rad(-14.4);
  const Vec3d west = rotate(from_axis_angle<double>(Vec3d::UnitZ(), -d).q, earth_field());  // turned west
  ASSERT_NEAR(std::atan2(west.x(), west.y()), d, 1e-12);
  const Motion m = make_motion(40.0, [&](double) { return Vec3d(west - earth_field()); });
  auto worst_after_2s = [&](double declination) {
    Eskf::Params p;
    p.mag_declination = declination;
    Eskf e(p);
    double worst = 0.0, last = 0.0;
    for (std::size_t i = 0; i < m.samples.size(); ++i) {
      e.update(m.samples[i], 1.0 / kRate);
      last = heading_error_deg(e.orientation(), m.truth[i]);
      if (double(i) / kRate >= 2.0) worst = std::max(worst, last);
    }
    return std::pair{worst, last};
  };
  EXPECT_LT(worst_after_2s(d).first, 1.0);  // as HeadingFromAWrongStartConvergesAndStays
  EXPECT_NEAR(worst_after_2s(0.0).second, 14.4, 1.0);
}

TEST(NineD, AMagnetIsFlaggedWithinATenthOfASecondRejectedAndTheFlagClearsAfter) {
  // +30 µT towards east for 5 s from t = 30 s (a magnet brought near): the field's norm +20 %, its
  // horizontal direction 55° off north.
  const double on = 30.0, off = 35.0;
  const Motion m =
      make_motion(60.0, [&](double t) { return t >= on && t < off ? Vec3d(30, 0, 0) : Vec3d::Zero(); });
  Eskf e;
  double flagged_at = -1, cleared_at = -1, worst = 0.0;
  std::uint64_t rejected_before = 0;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    const double t = double(i) / kRate;
    e.update(m.samples[i], 1.0 / kRate);
    const bool flag = e.diagnostics().mag_disturbed;
    if (t < on) rejected_before = e.diagnostics().mag_rejected;
    if (t >= on && flagged_at < 0 && flag) flagged_at = t;
    if (t >= off && cleared_at < 0 && !flag) cleared_at = t;
    if (t >= 5.0) worst = std::max(worst, heading_error_deg(e.orientation(), m.truth[i]));
  }
  EXPECT_EQ(rejected_before, 0U);
  // The current norm is low-passed with τ = 0.05 s: a 20 % step crosses the 10 % threshold after
  // τ·ln 2 = 0.035 s; one sample more.
  ASSERT_GE(flagged_at, on);
  EXPECT_LE(flagged_at - on, 0.1);
  // Back below the threshold after 0.035 s, then mag_min_undisturbed (0.5 s) of agreement.
  ASSERT_GE(cleared_at, off);
  EXPECT_LE(cleared_at - off, 0.6);
  // What was rejected: the disturbed 5 s (500 readings) and the 0.5 s of agreement after them.
  EXPECT_GE(e.diagnostics().mag_rejected, 500U);
  EXPECT_LE(e.diagnostics().mag_rejected, 560U);
  EXPECT_LT(worst, 2.0);                                // a 55° wrong field never reaches the heading
  EXPECT_NEAR(e.diagnostics().mag_norm_uT, 49.0, 0.5);  // not learnt from the magnet
}

TEST(NineD, AFieldThatStaysDifferentIsLearntAfterTheNewFieldTimeWhileTurning) {
  // From t = 10 s a different homogeneous field for good (another room): 25 % stronger, its north 15°
  // further east. Disturbed at first; steady while the sensor turns (> 20 °/s), it is learnt after
  // mag_new (20 s) and used again: the rejection is bounded.
  const Vec3d f = earth_field();
  const Vec3d turned = rotate(from_axis_angle<double>(Vec3d::UnitZ(), deg_to_rad(-15.0)).q, Vec3d(1.25 * f));
  const Motion m = make_motion(60.0, [&](double t) { return t >= 10.0 ? Vec3d(turned - f) : Vec3d::Zero(); });
  Eskf e;
  double cleared_at = -1;
  bool flagged = false;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    const double t = double(i) / kRate;
    e.update(m.samples[i], 1.0 / kRate);
    flagged = flagged || e.diagnostics().mag_disturbed;
    if (flagged && cleared_at < 0 && !e.diagnostics().mag_disturbed) cleared_at = t;
  }
  ASSERT_TRUE(flagged);
  ASSERT_GT(cleared_at, 10.0);
  // 20 s of turning faster than 20 °/s: the motion's rate |ω| is above it most of the time, so the
  // count takes 20–26 s (measured: the rate dips below 20 °/s for short spells).
  EXPECT_GE(cleared_at, 30.0);
  EXPECT_LE(cleared_at, 40.0);
  EXPECT_NEAR(e.diagnostics().mag_norm_uT, 1.25 * 49.0, 1.0);
}

// A magnet carried with the sensor (hard iron): 26.9 µT added in the sensor frame from t = 10 s to
// t = 80 s of a 120 s motion, the readings' norm swinging by ±26.9 µT as the sensor turns (±55 % of
// the field: flagged by the norm test almost all the time).
template <typename Scalar>
struct CarriedMagnet {
  Vec3<Scalar> h_at_40s = Vec3<Scalar>::Zero();  // µT, the estimate 30 s after the magnet came
  double held_at = -1;                           // s, when the estimate was first in use
  double dropped_at = -1;                        // s, when it was dropped after the magnet went
  double worst_heading_deg = 0;                  // after 2 s
  std::uint64_t rejected_40_80 = 0;              // readings rejected while the estimate is in use
  bool flag_at_79s = true;
};
const Vec3d kCarried(20.0, -10.0, 15.0);  // µT, sensor frame
constexpr double kCarriedOn = 10.0, kCarriedOff = 80.0;
template <typename Scalar>
CarriedMagnet<Scalar> carry_a_magnet() {
  Motion m = make_motion(120.0, no_disturbance);
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    const double t = double(i) / kRate;
    if (t >= kCarriedOn && t < kCarriedOff) m.samples[i].mag_sensor_uT += kCarried;
  }
  est::ErrorStateKf<Scalar> e;
  CarriedMagnet<Scalar> r;
  std::uint64_t rejected_at_40 = 0;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    const double t = double(i) / kRate;
    ImuSample<Scalar> s;
    s.gyr_sensor_radps = m.samples[i].gyr_sensor_radps.cast<Scalar>();
    s.acc_sensor_mps2 = m.samples[i].acc_sensor_mps2.cast<Scalar>();
    s.mag_sensor_uT = m.samples[i].mag_sensor_uT.cast<Scalar>();
    e.update(s, Scalar(1.0 / kRate));
    const Vec3<Scalar>& h = e.state().mag_hi_uT;
    if (r.held_at < 0 && !h.isZero()) r.held_at = t;
    if (t >= kCarriedOff && r.dropped_at < 0 && h.isZero()) r.dropped_at = t;
    if (i == std::size_t(40.0 * kRate)) {
      r.h_at_40s = h;
      rejected_at_40 = e.diagnostics().mag_rejected;
    }
    if (i == std::size_t(79.0 * kRate)) r.flag_at_79s = e.diagnostics().mag_disturbed;
    if (i == std::size_t(kCarriedOff * kRate) - 1)
      r.rejected_40_80 = e.diagnostics().mag_rejected - rejected_at_40;
    const Quaternion<Scalar> q = e.orientation();
    if (t >= 2.0)
      r.worst_heading_deg =
          std::max(r.worst_heading_deg,
                   heading_error_deg(Quatd{double(q.w), double(q.x), double(q.y), double(q.z)}, m.truth[i]));
  }
  return r;
}

TEST(NineD, AMagnetCarriedWithTheSensorIsFoundBySphereFitAndItsReadingsAreUsed) {
  const CarriedMagnet<double> r = carry_a_magnet<double>();
  // Found once one of the two sums holds only readings with the magnet and they spread enough: at most
  // a window (20 s) after it came.
  ASSERT_GT(r.held_at, kCarriedOn);
  EXPECT_LE(r.held_at, kCarriedOn + 20.0);
  // The fit's std: the 0.2 µT noise on |m|²'s 2ρ·δ, over n ≥ 1000 readings spread by s ≈ 20 µT (std
  // per direction) about the centre: σ_c ≈ ρ·σ/(√n·s) ≈ 49·0.2/(32·20) = 0.015 µT; 0.1 µT is 6σ
  // (and 0.3° of heading on the 20.7 µT horizontal field).
  EXPECT_LT((r.h_at_40s - kCarried).norm(), 0.1);
  // Used: no reading rejected from t = 40 s until the magnet goes, and the flag down (without the
  // estimate the norm test rejects them for mag_max_reject, 60 s).
  EXPECT_EQ(r.rejected_40_80, 0U);
  EXPECT_FALSE(r.flag_at_79s);
  // The magnet taken off: the readings leave the sphere by 26.9 µT, and the low-passed misfit
  // (τ = mag_min_undisturbed, 0.5 s) crosses 1.5 µT after τ·ln(1/(1 − (1.5/26.9)²)) ≈ 2 ms; a filter
  // step (20 ms) later the estimate is dropped.
  ASSERT_GE(r.dropped_at, kCarriedOff);
  EXPECT_LE(r.dropped_at - kCarriedOff, 0.05);
  // The heading never follows the magnet (the 55 % norm change is rejected until the fit holds).
  EXPECT_LT(r.worst_heading_deg, 2.0);
}

// A board whose magnetometer has hard iron from its very first reading (an uncalibrated chip: the
// simulated datasheet MPU-9250's own offset is ~30 µT): the first reading teaches the filter a wrong
// norm, dip and heading. Once the fit holds, the corrected readings disagree with what was learnt, so
// it was learnt from the offset: learnt again from them, the heading set from them. Before, the flag
// stayed up until the new-field rule (20 s of turning) and the heading was still 30° off a minute in.
TEST(NineD, HardIronFromTheFirstReadingIsFoundAndTheFieldAndHeadingLearntAgain) {
  Motion m = make_motion(90.0, no_disturbance);
  for (ImuSampled& x : m.samples) x.mag_sensor_uT += kCarried;
  Eskf e;
  double held_at = -1, worst_after = 0;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    const double t = double(i) / kRate;
    e.update(m.samples[i], 1.0 / kRate);
    if (held_at < 0 && !e.state().mag_hi_uT.isZero()) held_at = t;
    if (held_at >= 0 && t >= held_at + 2.0)
      worst_after = std::max(worst_after, std::fabs(heading_error_deg(e.orientation(), m.truth[i])));
  }
  ASSERT_GT(held_at, 0.0);
  EXPECT_LE(held_at, 20.0);  // the first window of readings, as when it comes later
  // The field learnt is the earth's (49 µT, dip 65°): the norm within the 0.2 µT noise's effect on a
  // low-passed mean, the dip within 0.5°.
  EXPECT_NEAR(e.diagnostics().mag_norm_uT, 49.0, 0.3);
  EXPECT_NEAR(e.diagnostics().mag_dip_deg, 65.0, 0.5);
  EXPECT_FALSE(e.diagnostics().mag_disturbed);
  // Two seconds after the fit holds the heading is the corrected readings' (the fit's 0.015 µT on a
  // 20.7 µT horizontal field) and stays within 2°.
  EXPECT_LT(worst_after, 2.0);
}

TEST(NineD, TheSphereFitHoldsInFloat) {
  // The same in float (Cortex-M3): the sums are of readings scaled to ~1, so float's 1e-7 leaves the
  // fit's 0.015 µT std as it is.
  const CarriedMagnet<float> r = carry_a_magnet<float>();
  ASSERT_GT(r.held_at, kCarriedOn);
  EXPECT_LE(r.held_at, kCarriedOn + 20.0);
  EXPECT_LT((r.h_at_40s.cast<double>() - kCarried).norm(), 0.1);
  EXPECT_EQ(r.rejected_40_80, 0U);
  EXPECT_LT(r.worst_heading_deg, 2.0);
}

TEST(NineD, AFieldDisturbedInTheEarthFrameLeavesTheHardIronAtZero) {
  // A magnet on the table (+30 µT east, earth frame) for 25 s, longer than the fit's window: the
  // readings Rᵀ·(b + d) lie on a sphere about 0, so no fit has a centre beyond the 4.9 µT the norm
  // test tolerates, and the windows that straddle its coming or going do not lie on one sphere.
  const Motion m =
      make_motion(60.0, [](double t) { return t >= 10.0 && t < 35.0 ? Vec3d(30, 0, 0) : Vec3d::Zero(); });
  Eskf e;
  double largest = 0.0;
  for (const ImuSampled& s : m.samples) {
    e.update(s, 1.0 / kRate);
    largest = std::max(largest, e.state().mag_hi_uT.norm());
  }
  EXPECT_EQ(largest, 0.0);
}

TEST(NineD, TheMagnetometerNeverTiltsTheEstimate) {
  // At rest, a field reading tilted 10° about east against the truth (a mounting error of the
  // magnetometer): a heading-only update leaves the inclination to the accelerometer, whose reading is
  // exact, so the 9-D tilt equals the 6-D tilt.
  const Quatd q0 = from_axis_angle<double>(Vec3d(1, 2, 0).normalized(), deg_to_rad(20.0)).q;
  const Quatd tilt = from_axis_angle<double>(Vec3d::UnitX(), deg_to_rad(10.0)).q;
  Eskf six, nine;
  double worst = 0.0;
  for (int i = 0; i < 3000; ++i) {
    ImuSampled s;
    s.acc_sensor_mps2 = rotate_inverse(q0, Vec3d(0, 0, kG));
    six.update(s, 1.0 / kRate);
    s.mag_sensor_uT = rotate_inverse(q0, rotate(tilt, earth_field()));
    nine.update(s, 1.0 / kRate);
    worst = std::max(worst, kDeg * error_angles(nine.orientation(), six.orientation()).inclination_rad);
  }
  // The heading update moves the bias and velocity through their correlations with the heading (not
  // the tilt directly); at rest that leaves the tilt within a hundredth of a degree.
  EXPECT_LT(worst, 0.01);
  EXPECT_LT(kDeg * error_angles(nine.orientation(), q0).inclination_rad, 0.01);
}

TEST(NineD, ReadingsThatAreNoneZeroOrNotFiniteLeaveTheSixDOutputBitForBit) {
  const Motion m = make_motion(20.0, no_disturbance, 1.0, false);
  Eskf ref;
  est::Madgwick<double> mad_ref;
  est::Mahony<double> mah_ref;
  std::vector<Eskf> e(3);
  std::vector<est::Madgwick<double>> mad(3);
  std::vector<est::Mahony<double>> mah(3);
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const Vec3d bad[3] = {Vec3d::Zero(), Vec3d(inf, 1, 1), Vec3d(1, nan, 1)};
  for (const ImuSampled& s : m.samples) {
    ref.update(s, 0.01);
    mad_ref.update(s, 0.01);
    mah_ref.update(s, 0.01);
    for (int k = 0; k < 3; ++k) {
      ImuSampled b = s;
      b.mag_sensor_uT = bad[k];
      e[std::size_t(k)].update(b, 0.01);
      mad[std::size_t(k)].update(b, 0.01);
      mah[std::size_t(k)].update(b, 0.01);
    }
  }
  for (std::size_t k = 0; k < 3; ++k) {
    const auto same = [](const Quatd& a, const Quatd& b) {
      return a.w == b.w && a.x == b.x && a.y == b.y && a.z == b.z;
    };
    EXPECT_TRUE(same(e[k].orientation(), ref.orientation())) << k;
    EXPECT_TRUE(same(mad[k].orientation(), mad_ref.orientation())) << k;
    EXPECT_TRUE(same(mah[k].orientation(), mah_ref.orientation())) << k;
    EXPECT_EQ(e[k].diagnostics().mag_norm_uT, 0.0);
  }
}

TEST(NineD, TheSmootherUsesTheReadingsToo) {
  // A gyro bias of 0.5 °/s the filter does not know: the magnetometer holds the heading in both
  // passes; the smoother's heading is no worse than the forward filter's.
  Motion m = make_motion(60.0, no_disturbance, 0.3);
  for (auto& s : m.samples) s.gyr_sensor_radps += Vec3d(0.0087, -0.0087, 0.0087);
  std::vector<double> dt(m.samples.size(), 1.0 / kRate);
  std::vector<Quatd> q(m.samples.size());
  est::OfflineSmoother<double> sm;
  std::vector<est::OfflineSmoother<double>::Step> steps(sm.steps_needed(m.samples, dt));
  ASSERT_TRUE(sm.smooth(m.samples, dt, q, steps));
  Eskf f;
  ErrorRms<double> rf, rs;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    f.update(m.samples[i], dt[i]);
    if (double(i) / kRate < 5.0) continue;
    rf.add(f.orientation(), m.truth[i]);
    rs.add(q[i], m.truth[i]);
  }
  // Without readings the heading would drift by 0.5 °/s·55 s ≈ 27°.
  EXPECT_LT(kDeg * rf.heading_rad(), 1.5);
  EXPECT_LE(kDeg * rs.heading_rad(), kDeg * rf.heading_rad());
}

// The MARG forms against the authors' codes, whose earth frame has x north (NWU): imulab's ENU
// orientation is q_ENU_NWU ⊗ q (+90° about z) of theirs, started alike.
template <typename E, typename R>
double marg_worst(E e, R ref, int steps = 20000) {
  const Quatd enu_nwu = from_axis_angle<double>(Vec3d::UnitZ(), deg_to_rad(90.0)).q;
  e.reset(enu_nwu);
  std::mt19937 rng(kSeed);
  Vec3d w = Vec3d::Zero();
  double worst = 0.0;
  for (int i = 0; i < steps; ++i) {
    w = 0.99 * w + random_vec<double>(rng, 0.1);
    ImuSampled s;
    s.gyr_sensor_radps = w;
    s.acc_sensor_mps2 = random_vec<double>(rng, 2.0) + rotate_inverse(e.orientation(), Vec3d(0, 0, kG));
    s.mag_sensor_uT = random_vec<double>(rng, 3.0) + rotate_inverse(e.orientation(), earth_field());
    const double dt = 1.0 / 285.7;
    e.update(s, dt);
    ref.update(w.x(), w.y(), w.z(), s.acc_sensor_mps2.x(), s.acc_sensor_mps2.y(), s.acc_sensor_mps2.z(),
               s.mag_sensor_uT.x(), s.mag_sensor_uT.y(), s.mag_sensor_uT.z(), dt);
    const Quatd r = multiply(enu_nwu, Quatd{ref.q0, ref.q1, ref.q2, ref.q3});
    const double sign = r.w * e.orientation().w + r.x * e.orientation().x + r.y * e.orientation().y +
                                    r.z * e.orientation().z <
                                0
                            ? -1.0
                            : 1.0;
    const Quatd q = e.orientation();
    worst = std::max({worst, std::fabs(q.w - sign * r.w), std::fabs(q.x - sign * r.x),
                      std::fabs(q.y - sign * r.y), std::fabs(q.z - sign * r.z)});
  }
  return worst;
}

TEST(NineD, MadgwickMargMatchesMadgwickAHRScWithEquation46sFactorTwo) {
  est::Madgwick<double>::Params p;
  p.beta = 0.05;
  // The same algebra in another arrangement, 20 000 steps: rounding only.
  EXPECT_LT(marg_worst(est::Madgwick<double>(p), MadgwickMargC{0.05, true}), 1e-9);
  // The published code's b, half of eq. 46's, gives another filter: the oracle tells them apart.
  EXPECT_GT(marg_worst(est::Madgwick<double>(p), MadgwickMargC{0.05, false}), 1e-3);
}

TEST(NineD, MahonyMargMatchesMahonyAHRSc) {
  est::Mahony<double>::Params p;
  p.kp = 0.3;
  p.ki = 0.02;
  EXPECT_LT(marg_worst(est::Mahony<double>(p), MahonyMargC{2 * 0.3, 2 * 0.02}), 1e-9);
}

}  // namespace
}  // namespace imulab::test
