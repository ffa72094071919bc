// The magnetometer ellipsoid fit (host::fit_magnetometer) on simulated boards: hard and soft iron
// recovered, the quality figures, and the refusals with their reasons.
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imulab/calib/mag_calibration.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/sim/simulator.hpp"

namespace {

using namespace imulab;
using namespace imulab::host;

constexpr double kDeg = 180.0 / std::numbers::pi;

Recording run(const std::string& scenario, const std::string& model, std::uint64_t seed) {
  sim::SimConfig c;
  c.seed = seed;
  c.rate_hz = 100.0;  // the magnetometer's rate: every sample a reading
  return sim::simulate(sim::builtin_scenario(scenario), sim::named_model(model), c);
}

const std::vector<double>& column(const Recording& r, const std::string& name) {
  for (const auto& e : r.extra)
    if (e.name == name) return e.values;
  throw std::runtime_error("no column " + name);
}

std::string refusal(const std::vector<ImuSampled>& samples, const MagFitParams& p = {}) {
  try {
    fit_magnetometer(samples, p);
  } catch (const CalibrationError& e) {
    return e.what();
  }
  return "accepted";
}

// Points on the Fibonacci lattice of the unit sphere: as even as n points get.
std::vector<Vec3d> fibonacci(std::size_t n) {
  std::vector<Vec3d> p;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (std::size_t i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n);
    const double r = std::sqrt(1.0 - z * z), a = golden * static_cast<double>(i);
    p.emplace_back(r * std::cos(a), r * std::sin(a), z);
  }
  return p;
}

// The bar: a board tumbled through ≥ 70 % of the sphere; its hard iron within 1 % of the field,
// its soft iron within 1 % (up to the one scale no fit without a reference can know: the fit keeps
// the ellipsoid's volume), and every calibrated direction within 0.5° of the true field's. The
// directions are compared noise-free (the chip's S·B + h for the truth B, through the fit), as the
// 0.4 µT noise alone turns a single reading by ~0.5°. Four seeds: four boards, four tumbles' noise.
TEST(MagCalibration, TumbleRecoversHardAndSoftIronOnSeveralBoards) {
  for (std::uint64_t seed : {1U, 2U, 3U, 4U}) {
    const auto rec = run("mag-tumble", "mpu9250-datasheet", seed);
    const sim::Chip chip = sim::read_chip_metadata(rec.meta);
    const MagFitResult r = fit_magnetometer(rec.samples);
    const double field =
        rec.samples.empty() ? 0.0 : sim::builtin_scenario("mag-tumble").mag_field_enu_uT().norm();
    EXPECT_GE(r.quality.coverage_percent, 70.0) << seed;
    EXPECT_LE((r.cal.hard_iron_uT - chip.mag.hard_iron_uT).norm(), 0.01 * field) << seed;
    const Mat3<double> product = r.cal.soft_iron * chip.mag.soft_iron;
    const double scale = std::cbrt(product.determinant());
    EXPECT_LE((product / scale - Mat3<double>::Identity()).cwiseAbs().maxCoeff(), 0.01) << seed;
    EXPECT_NEAR(r.field_uT, scale * field, 0.01 * field) << seed;
    EXPECT_NEAR(r.cal.soft_iron.determinant(), 1.0, 1e-9) << seed;
    const auto& tx = column(rec, "true_mag_x_uT");
    const auto& ty = column(rec, "true_mag_y_uT");
    const auto& tz = column(rec, "true_mag_z_uT");
    double worst_deg = 0.0;
    for (std::size_t i = 0; i < rec.samples.size(); ++i) {
      const Vec3d b(tx[i], ty[i], tz[i]);
      const Vec3d m = r.cal.soft_iron * (chip.mag.soft_iron * b + chip.mag.hard_iron_uT - r.cal.hard_iron_uT);
      worst_deg =
          std::max(worst_deg, std::acos(std::clamp(m.normalized().dot(b.normalized()), -1.0, 1.0)) * kDeg);
    }
    EXPECT_LE(worst_deg, 0.5) << seed;
    // The quality figures of a clean fit: the noise's 0.4 µT of 50 µT is 0.8 %; the raw ellipsoid's is
    // the iron's (its hard iron about the mean, its soft iron's ±6 %).
    EXPECT_LT(r.quality.fit_error_percent, 1.5) << seed;
    EXPECT_LT(r.quality.variance_percent, 1.5) << seed;
    EXPECT_GT(r.raw_quality.variance_percent, r.quality.variance_percent) << seed;
  }
}

// A turn about the vertical keeps the readings on one circle: the fit refuses and says why.
TEST(MagCalibration, RefusesAPlanarRotationWithItsReason) {
  const auto rec = run("mag-planar", "mpu9250-datasheet", 1);
  const std::string why = refusal(rec.samples);
  EXPECT_NE(why.find("lie near a plane"), std::string::npos) << why;
  EXPECT_NE(why.find("turn the board about all its axes"), std::string::npos) << why;
}

TEST(MagCalibration, RefusesTooFewNoneAndTooLittleOfTheSphere) {
  const auto rec = run("mag-tumble", "mpu9250-datasheet", 1);
  std::vector<ImuSampled> few(rec.samples.begin(), rec.samples.begin() + 150);
  EXPECT_NE(refusal(few).find("150 magnetometer readings; the fit needs at least 200"), std::string::npos)
      << refusal(few);
  std::vector<ImuSampled> none(rec.samples.begin(), rec.samples.begin() + 500);
  for (auto& s : none) s.mag_sensor_uT = Vec3d::Constant(std::nan(""));
  EXPECT_NE(refusal(none).find("no magnetometer readings"), std::string::npos);
  // An exact sphere (50 µT about a 20 µT hard iron), but only the cap z > 0.5 of it: a quarter of the
  // surface. Its planarity passes; its coverage does not.
  std::vector<ImuSampled> cap;
  for (const Vec3d& u : fibonacci(4000)) {
    if (u.z() <= 0.5) continue;
    ImuSampled s;
    s.mag_sensor_uT = 50.0 * u + Vec3d(20.0, -10.0, 5.0);
    cap.push_back(s);
  }
  const std::string why = refusal(cap);
  EXPECT_NE(why.find("% of the sphere"), std::string::npos) << why;
  MagFitParams lenient;
  lenient.min_coverage_percent = 20.0;
  const MagFitResult r = fit_magnetometer(cap, lenient);  // the exact cap does fix its sphere
  EXPECT_NEAR((r.cal.hard_iron_uT - Vec3d(20.0, -10.0, 5.0)).norm(), 0.0, 1e-6);
  EXPECT_NEAR(r.field_uT, 50.0, 1e-6);
  EXPECT_LE(r.quality.coverage_percent, 30.0);
}

// A magnet passing and a ferrous table during the tumble: the readings are no longer one ellipsoid,
// and the fit says so instead of returning a calibration bent by them.
TEST(MagCalibration, RefusesARecordingWithADisturbance) {
  const auto rec = run("mag-disturbed", "mpu9250-datasheet", 1);
  const std::string why = refusal(rec.samples);
  EXPECT_NE(why.find("do not lie on one ellipsoid"), std::string::npos) << why;
  EXPECT_NE(why.find("magnet"), std::string::npos) << why;
  // Without the disturbed stretches (its truth column) the same recording calibrates.
  const auto& flag = column(rec, "true_mag_disturbed");
  std::vector<ImuSampled> clean;
  for (std::size_t i = 0; i < rec.samples.size(); ++i)
    if (flag[i] == 0.0) clean.push_back(rec.samples[i]);
  const MagFitResult r = fit_magnetometer(clean);
  EXPECT_LT(r.quality.fit_error_percent, 1.5);
}

// The figures' definitions on exact data: the Fibonacci lattice hits every equal-area bin, as evenly as
// 100 bins of 4π/100 sr allow (1000 points each ± 1 %), and on a sphere of the field's radius the
// variance and fit error are 0 and the wobble (the bins' mean offsets) below 1 %.
TEST(MagCalibration, QualityFiguresOnAnExactSphere) {
  std::vector<int> count(kSphereBins, 0);
  for (const Vec3d& u : fibonacci(100000)) ++count[static_cast<std::size_t>(sphere_bin(u))];
  for (int b = 0; b < kSphereBins; ++b) {
    EXPECT_NEAR(count[static_cast<std::size_t>(b)], 1000, 10) << b;
    EXPECT_EQ(sphere_bin(sphere_bin_centre(b)), b);
  }
  std::vector<Vec3d> m;
  for (const Vec3d& u : fibonacci(5000)) m.push_back(48.0 * u);
  const MagQuality q = mag_quality(m, 48.0);
  EXPECT_EQ(q.bins_hit, 100);
  EXPECT_EQ(q.gaps_percent, 0.0);
  EXPECT_NEAR(q.variance_percent, 0.0, 1e-9);
  EXPECT_NEAR(q.fit_error_percent, 0.0, 1e-9);
  EXPECT_LT(q.wobble_percent, 1.0);
  EXPECT_NEAR(q.mean_field_uT, 48.0, 1e-9);
  // Shifted by d = 5 % of the field along z: binned by direction, a point at u lies at ≈ (F + d·u_z)·u,
  // so a bin's offset is radial, d·u_z·u, and their mean d·E[u_z·u] = d/3 along z: 1.67 %.
  for (auto& v : m) v += Vec3d(0.0, 0.0, 2.4);
  EXPECT_NEAR(mag_quality(m, 48.0).wobble_percent, 100.0 * 2.4 / 3.0 / 48.0, 0.1);
}

}  // namespace
