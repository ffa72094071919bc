// The simulated magnetometer: the earth's dipole field against WMM2025, the AK8963 model (rate,
// quantisation, noise, iron), the disturbances' truth, the scenario file's magnetic section, and the
// MPU6050 models left as they were.
#include <cmath>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "imulab/core/geomagnetic.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/sim/simulator.hpp"

namespace {

using namespace imulab;
using namespace imulab::host::sim;
using host::Vec3d;

constexpr double kDeg = 180.0 / std::numbers::pi;

const std::vector<double>& column(const host::Recording& r, const std::string& name) {
  for (const auto& e : r.extra)
    if (e.name == name) return e.values;
  throw std::runtime_error("no column " + name);
}

host::Recording run(const std::string& scenario, const std::string& model, std::uint64_t seed = 1,
                    const ScenarioOptions& o = {}) {
  SimConfig c;
  c.seed = seed;
  return simulate(builtin_scenario(scenario, o), named_model(model), c);
}

// The dipole's own geometry, exact: at the geomagnetic pole the field is vertical with 2·B0, on the
// geomagnetic equator horizontal with B0 (B = B0·(2 cos θm, sin θm) in the dipole's frame). The pole
// from WMM2025's coefficients is the report's 80.8° N, 72.8° W (printed to 0.1°).
TEST(Geomagnetic, DipoleIsVerticalTwiceB0AtItsPoleHorizontalB0OnItsEquator) {
  const auto pole = geomagnetic::dipole_north_pole();
  EXPECT_NEAR(pole.latitude_deg, 80.8, 0.05);
  EXPECT_NEAR(pole.longitude_deg, -72.8, 0.05);
  EXPECT_NEAR(pole.equator_field_uT, 29.735, 0.001);
  const Vec3d at_pole = geomagnetic::dipole_field_enu_uT(pole.latitude_deg, pole.longitude_deg);
  EXPECT_NEAR(geomagnetic::dip_deg(at_pole), 90.0, 1e-6);
  EXPECT_NEAR(at_pole.norm(), 2.0 * pole.equator_field_uT, 1e-9);
  // 90° of arc from the pole along its meridian: on the geomagnetic equator.
  const Vec3d at_equator = geomagnetic::dipole_field_enu_uT(pole.latitude_deg - 90.0, pole.longitude_deg);
  EXPECT_NEAR(geomagnetic::dip_deg(at_equator), 0.0, 1e-6);
  EXPECT_NEAR(at_equator.norm(), pole.equator_field_uT, 1e-9);
  // (a/r)³: at one earth radius up, an eighth.
  EXPECT_NEAR(geomagnetic::dipole_field_enu_uT(50.0, 10.0, geomagnetic::kWmmReferenceRadius_m).norm(),
              geomagnetic::dipole_field_enu_uT(50.0, 10.0).norm() / 8.0, 1e-12);
}

// Against the full WMM2025 at stated places. The tolerance is what degree 1 leaves out: the
// Lowes–Mauersberger spectrum of WMM2025's degrees 2–12, Σ (n+1)·Σm (g² + h²), gives a non-dipole field
// of ≈ 12 µT rms over the surface; allowed are twice that in strength and the angle it can turn the
// field by, asin(24 µT / F), in dip. (The largest misfits sit over Asia: 43° N 93° E is one of them.)
TEST(Geomagnetic, DegreeOneAgainstPublishedWmm2025) {
  struct Place {
    double lat, lon, height_m, f_nT, dip_deg;  // dip NaN: not published with it
  };
  // NOAA NCEI, WMM2025_TestValues.txt (2025.0): 89° N 121° W at 28 km, 43° N 93° E at 65 km; and the
  // WMM2025 at Kassel (51.32° N 9.49° E, 0 m, 2026.2) as a reference implementation gives it.
  const Place places[] = {{89.0, -121.0, 28000.0, 56214.42, 88.47},
                          {43.0, 93.0, 65000.0, 55626.62, 64.10},
                          {51.32, 9.49, 0.0, 49528.84, std::nan("")}};
  constexpr double kNonDipole_uT = 24.0;
  for (const auto& p : places) {
    const Vec3d b = geomagnetic::dipole_field_enu_uT(p.lat, p.lon, p.height_m);
    const double f_uT = p.f_nT * 1e-3;
    EXPECT_NEAR(b.norm(), f_uT, kNonDipole_uT) << p.lat << ", " << p.lon;
    if (!std::isnan(p.dip_deg)) {
      EXPECT_NEAR(geomagnetic::dip_deg(b), p.dip_deg, std::asin(kNonDipole_uT / f_uT) * kDeg) << p.lat;
    }
  }
  // Central Europe, where the dipole is close: the simulator's default place (50° N, 10° E) reads
  // ~50 µT with a dip of ~67° (the WMM: ~49 µT, ~66°).
  const Vec3d europe = geomagnetic::dipole_field_enu_uT(50.0, 10.0);
  EXPECT_NEAR(europe.norm(), 49.5, 1.0);
  EXPECT_NEAR(geomagnetic::dip_deg(europe), 67.4, 1.0);
}

// The MPU6050 models have no magnetometer and their output does not change: the same seed gives the
// same gyro and accelerometer words with and without the magnetometer (it draws from its own streams).
TEST(SimMagnetometer, MpuSixThousandFiftyModelsStayWithoutAndUnchanged) {
  const auto plain = run("random-motion", "mpu6050", 3, {.duration_s = 2.0});
  const auto nine = run("random-motion", "mpu9250-datasheet", 3, {.duration_s = 2.0});
  EXPECT_FALSE(plain.has_mag);
  EXPECT_EQ(plain.extra.size(), kSimExtraColumns);
  EXPECT_FALSE(plain.meta.get("mag_rate_hz").has_value());
  EXPECT_EQ(plain.meta.get("model_params")->find("\"mag\""), std::string::npos);
  EXPECT_TRUE(nine.has_mag);
  EXPECT_EQ(nine.extra.size(), kSimExtraColumns + kSimMagExtraColumns);
  ASSERT_EQ(plain.samples.size(), nine.samples.size());
  for (std::size_t i = 0; i < plain.samples.size(); ++i) {
    ASSERT_EQ(plain.samples[i].acc_sensor_mps2, nine.samples[i].acc_sensor_mps2) << i;
    ASSERT_EQ(plain.samples[i].gyr_sensor_radps, nine.samples[i].gyr_sensor_radps) << i;
    ASSERT_FALSE(plain.samples[i].has_mag());
  }
}

// The ideal magnetometer reads the truth at 100 Hz (every other sample of a 200 Hz IMU, NaN between),
// and the truth is the earth's field turned into the sensor frame.
TEST(SimMagnetometer, IdealReadsTheFieldInTheSensorFrameAtItsOwnRate) {
  const auto r =
      run("static-tilt", "mpu9250-ideal", 1, {.roll_deg = 30.0, .yaw_deg = 40.0, .duration_s = 2.0});
  const Vec3d field = builtin_scenario("static-tilt").mag_field_enu_uT();
  const auto& tx = column(r, "true_mag_x_uT");
  const auto& ty = column(r, "true_mag_y_uT");
  const auto& tz = column(r, "true_mag_z_uT");
  std::size_t readings = 0;
  for (std::size_t i = 0; i < r.samples.size(); ++i) {
    const auto& s = r.samples[i];
    const Vec3d truth(tx[i], ty[i], tz[i]);
    EXPECT_NEAR((truth - rotate_inverse(r.truth_q_earth_sensor[i], field)).norm(), 0.0, 1e-9);
    EXPECT_EQ(s.has_mag(), i % 2 == 0) << i;
    if (!s.has_mag()) continue;
    ++readings;
    EXPECT_NEAR((s.mag_sensor_uT - truth).norm(), 0.0, 1e-9) << i;
  }
  EXPECT_EQ(readings, 200U);  // 2 s at 100 Hz
  EXPECT_EQ(r.meta.get("sensor").value_or(""), "MPU9250");
}

// The datasheet model: 0.15 µT steps, the board's iron m = S·B + h (S and h from the log's chip
// metadata), white noise of 0.4 µT per axis: the residual's σ within 8 % (2000 readings per axis: the
// standard error of a σ is 1/√(2·2000) ≈ 1.6 %, the 0.15 µT step adds 0.15²/12 in variance).
TEST(SimMagnetometer, DatasheetModelQuantisesAddsIronAndNoise) {
  const auto r = run("static-tilt", "mpu9250-datasheet", 5, {.duration_s = 20.0});
  const Chip chip = read_chip_metadata(r.meta);
  EXPECT_GT(chip.mag.hard_iron_uT.norm(), 0.0);
  EXPECT_NEAR((chip.mag.soft_iron - chip.mag.soft_iron.transpose()).norm(), 0.0, 0.0);
  const auto& tx = column(r, "true_mag_x_uT");
  const auto& ty = column(r, "true_mag_y_uT");
  const auto& tz = column(r, "true_mag_z_uT");
  double s2 = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.samples.size(); ++i) {
    if (!r.samples[i].has_mag()) continue;
    const Vec3d m = r.samples[i].mag_sensor_uT;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(m[a] / 0.15, std::round(m[a] / 0.15), 1e-6);
    const Vec3d expected = chip.mag.soft_iron * Vec3d(tx[i], ty[i], tz[i]) + chip.mag.hard_iron_uT;
    s2 += (m - expected).squaredNorm();
    n += 3;
  }
  ASSERT_EQ(n, 3U * 2000U);
  const double sigma = std::sqrt(s2 / static_cast<double>(n));
  EXPECT_NEAR(sigma, std::sqrt(0.4 * 0.4 + 0.15 * 0.15 / 12.0), 0.08 * 0.4);
}

// mag-disturbed: the flag is 1 exactly while a disturbance is scheduled (20–30 s the magnet, 40–50 s
// the table); the disturbance's size is the dipole's μ0/(4π)·|3r̂(r̂·m) − m|/r³ at the board's truth
// position, and on the table |K·B + h| (the table's soft and hard iron).
TEST(SimMagnetometer, DisturbanceTruthAtTheScheduledTimes) {
  const Scenario sc = builtin_scenario("mag-disturbed");
  ASSERT_EQ(sc.magnetic.disturbances.size(), 3U);
  SimConfig c;
  c.rate_hz = 100.0;
  const auto r = simulate(sc, named_model("mpu9250-ideal"), c);
  const auto& flag = column(r, "true_mag_disturbed");
  const auto& size = column(r, "true_mag_disturbance_uT");
  const Vec3d field = sc.mag_field_enu_uT();
  const MagDisturbance& table = sc.magnetic.disturbances[2];
  const double on_table = (table.soft_iron * field + table.hard_iron_uT).norm();
  double closest = 0.0;
  for (std::size_t i = 0; i < r.samples.size(); ++i) {
    const double t = r.samples[i].time_s;
    const bool magnet = t >= 20.0 && t < 30.0, tab = t >= 40.0 && t < 50.0;
    ASSERT_EQ(flag[i], (magnet || tab) ? 1.0 : 0.0) << t;
    if (!magnet && !tab) {
      ASSERT_EQ(size[i], 0.0) << t;
    }
    if (tab) {
      ASSERT_NEAR(size[i], on_table, 1e-9) << t;
    }
    if (magnet) {
      const MagDisturbance& d = sc.magnetic.disturbances[t < 25.0 ? 0 : 1];
      const double u = (t - d.start_s) / (d.end_s - d.start_s);
      const Vec3d rv = r.truth_pos_m[i] - (d.from_m + u * (d.to_m - d.from_m));
      const Vec3d rh = rv.normalized();
      const double expected =
          1e-7 * 1e6 * (3.0 * rh * rh.dot(d.moment_Am2) - d.moment_Am2).norm() / std::pow(rv.norm(), 3);
      ASSERT_NEAR(size[i], expected, 1e-9 * expected) << t;
      closest = std::max(closest, size[i]);
    }
  }
  EXPECT_GT(closest, 100.0);  // the magnet at ~8 cm swamps the earth's ~50 µT
}

TEST(SimMagnetometer, ScenarioFileMagneticSectionParsesAndRefusesNonsense) {
  const std::string ok = R"({"segments": [{"type": "hold", "duration": 5}],
    "magnetic": {"latitude_deg": -33.9, "longitude_deg": 18.4, "disturbances": [
      {"type": "magnet", "start_s": 1, "end_s": 2, "moment_Am2": [0, 0, 2], "from_m": [0.5, 0, 0], "to_m": [0.1, 0, 0]},
      {"type": "table", "start_s": 3, "end_s": 4, "hard_iron_uT": [1, 2, 3],
       "soft_iron": [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.2]]}]}})";
  const Scenario sc = parse_scenario_json(ok, "m.json");
  ASSERT_EQ(sc.magnetic.disturbances.size(), 2U);
  EXPECT_EQ(sc.magnetic.disturbances[0].kind, MagDisturbanceKind::Magnet);
  EXPECT_EQ(sc.magnetic.disturbances[0].moment_Am2, Vec3d(0, 0, 2));
  EXPECT_EQ(sc.magnetic.disturbances[1].soft_iron(2, 2), 0.2);
  EXPECT_NEAR(sc.mag_field_enu_uT().norm(), geomagnetic::dipole_field_enu_uT(-33.9, 18.4).norm(), 1e-12);
  EXPECT_GT(sc.mag_field_enu_uT().z(), 0.0);  // the southern hemisphere: the field points up
  const auto refused = [](const std::string& text, const std::string& what) {
    try {
      parse_scenario_json(text, "m.json");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const host::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const std::string head = R"({"segments": [{"type": "hold", "duration": 5}], "magnetic": )";
  refused(head + R"({"disturbances": [{"type": "magnet", "start_s": 2, "end_s": 1}]}})", "end_s");
  refused(head + R"({"disturbances": [{"type": "fridge", "start_s": 0, "end_s": 1}]}})", "magnet");
  refused(
      head +
          R"({"disturbances": [{"type": "table", "start_s": 0, "end_s": 1, "soft_iron": [[-1, 0, 0], [0, 0, 0], [0, 0, 0]]}]}})",
      "det");
  refused(head + R"({"latitude_deg": 95}})", "±90");
  refused(head + R"({"declination": 3}})", "unknown key");
}

}  // namespace
