// `imulab calibrate`, `tilt-test` and `--calibration` end to end on simulated recordings (fixed seeds).
#include <cmath>
#include <fstream>
#include <string>
#include <utility>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "run_imulab.hpp"
#include "shared_data.hpp"

namespace {

using imulab::test::imulab;
using imulab::test::quote;

std::string fmt_roll(double roll, const std::string& out) {
  return "simulate --scenario static-tilt --model thesis-unit --seed 1 --roll " + std::to_string(roll) +
         " --out " + quote(out);
}

nlohmann::json json_of(const std::string& out) {
  const auto at = out.find('{');
  return nlohmann::json::parse(out.substr(at == std::string::npos ? 0 : at));
}

// The issue's tilt test: a thesis-unit chip at 30° and 45° roll. Uncalibrated a systematic error of
// the order the thesis saw (−1.2 … −3.6 % at 30°); calibrated from the cube-26 poses (the first pose
// level) |error| ≤ 0.05°.
TEST(CalibrateCli, TiltTestThesisUnitBeforeAndAfterCalibration) {
  imulab::test::TempDir dir;
  const std::string poses = dir.file("poses.csv"), cal = dir.file("cal.json");
  ASSERT_EQ(imulab("simulate --scenario cube-26 --model thesis-unit --seed 1 --out " + quote(poses)).status,
            0);
  const auto c =
      imulab("calibrate accel --in " + quote(poses) + " --out " + quote(cal) + " --level-first-pose");
  ASSERT_EQ(c.status, 0) << c.out;
  for (double roll : {30.0, 45.0}) {
    const std::string t = dir.file("tilt.csv");
    ASSERT_EQ(imulab(fmt_roll(roll, t)).status, 0);
    const auto raw =
        imulab("tilt-test --json --in " + quote(t) + " --reference roll=" + std::to_string(roll), false);
    ASSERT_EQ(raw.status, 0) << raw.out;
    const auto jr = json_of(raw.out);
    ASSERT_EQ(jr["segments"].size(), 1U);
    const double rel = jr["segments"][0]["relative_error"].get<double>();
    EXPECT_LT(rel, -0.01) << roll;  // a systematic error of percent order, as the thesis measured
    EXPECT_GT(rel, -0.06) << roll;
    const auto calib =
        imulab("tilt-test --json --in " + quote(t) + " --reference roll=" + std::to_string(roll) +
                   " --calibration " + quote(cal),
               false);
    ASSERT_EQ(calib.status, 0) << calib.out;
    const auto jc = json_of(calib.out);
    const auto& s = jc["segments"][0];
    EXPECT_LE(std::abs(s["error_deg"].get<double>()), 0.05) << roll;
    EXPECT_NEAR(s["roll_deg"].get<double>(), roll, 0.05);
    EXPECT_NEAR(s["relative_error"].get<double>(), s["error_deg"].get<double>() / roll, 1e-12);
  }
}

// The issue's chip (thesis-unit, seed 7): after its 26-pose accelerometer calibration the tilt test at
// roll 30° read pitch −0.6°, the accelerometer's frame leaning against the board. `calibrate mounting`
// from the flat-then-on-its-edge poses, merged into the file, brings roll and pitch within 0.05° at 30°
// and 45° (the file then says "mounting" in the log's calibration_applied).
TEST(CalibrateCli, MountingFromReferencePosesPutsTheTiltTestWithinFiveHundredths) {
  imulab::test::TempDir dir;
  const std::string poses = dir.file("poses.csv"), ref = dir.file("ref.csv"), cal = dir.file("cal.json");
  const std::string chip = " --model thesis-unit --seed 7 --out ";
  ASSERT_EQ(imulab("simulate --scenario cube-26" + chip + quote(poses)).status, 0);
  ASSERT_EQ(imulab("simulate --scenario mounting" + chip + quote(ref)).status, 0);
  ASSERT_EQ(imulab("calibrate accel --in " + quote(poses) + " --out " + quote(cal)).status, 0);
  const std::string tilt = dir.file("tilt.csv");
  ASSERT_EQ(imulab("simulate --scenario static-tilt --roll 30" + chip + quote(tilt)).status, 0);
  const auto before = imulab(
      "tilt-test --json --in " + quote(tilt) + " --reference roll=30 --calibration " + quote(cal), false);
  ASSERT_EQ(before.status, 0) << before.out;
  EXPECT_GT(std::abs(json_of(before.out)["segments"][0]["pitch_error_deg"].get<double>()), 0.3);

  const auto m = imulab("calibrate mounting --merge --angle 90 --in " + quote(ref) + " --out " + quote(cal));
  ASSERT_EQ(m.status, 0) << m.out;
  EXPECT_NE(m.out.find("the accelerometer calibration of"), std::string::npos) << m.out;
  std::ifstream in(cal);
  const auto file = nlohmann::json::parse(in);
  EXPECT_EQ(file["mounting"]["method"].get<std::string>(), "reference-poses");
  EXPECT_EQ(file["accelerometer"]["method"].get<std::string>(), "multi-position");  // kept by --merge
  for (double roll : {30.0, 45.0}) {
    ASSERT_EQ(
        imulab("simulate --scenario static-tilt --roll " + std::to_string(roll) + chip + quote(tilt)).status,
        0);
    const auto after =
        imulab("tilt-test --json --in " + quote(tilt) + " --reference roll=" + std::to_string(roll) +
                   " --calibration " + quote(cal),
               false);
    ASSERT_EQ(after.status, 0) << after.out;
    const auto j = json_of(after.out);
    const auto& seg = j["segments"][0];
    EXPECT_LE(std::abs(seg["error_deg"].get<double>()), 0.05) << roll;
    EXPECT_LE(std::abs(seg["pitch_error_deg"].get<double>()), 0.05) << roll;
  }
  // One pose is not a mounting: the message says what to do.
  const auto one = imulab("calibrate mounting --in " + quote(tilt) + " --out " + quote(dir.file("m.json")));
  EXPECT_NE(one.status, 0);
  EXPECT_NE(one.out.find("turn the board about its x axis"), std::string::npos) << one.out;
}

TEST(CalibrateCli, GyroThenAccelMergeIntoOneFileThatInfoApplies) {
  imulab::test::TempDir dir;
  const std::string still = dir.file("still.csv"), cal = dir.file("cal.json"), poses = dir.file("p.csv");
  ASSERT_EQ(imulab("simulate --scenario static-tilt --duration 20 --seed 4 --out " + quote(still)).status, 0);
  ASSERT_EQ(imulab("simulate --scenario multi-position --duration 4 --seed 4 --out " + quote(poses)).status,
            0);
  const auto g = imulab("calibrate gyro --in " + quote(still) + " --out " + quote(cal));
  ASSERT_EQ(g.status, 0) << g.out;
  const auto a = imulab("calibrate accel --merge --in " + quote(poses) + " --out " + quote(cal));
  ASSERT_EQ(a.status, 0) << a.out;
  EXPECT_NE(a.out.find("three-point"), std::string::npos) << a.out;  // reported beside it
  const auto info = imulab("info --json " + quote(still) + " --calibration " + quote(cal), false);
  ASSERT_EQ(info.status, 0) << info.out;
  const auto j = json_of(info.out);
  // Calibrated at rest: gyro means within the bias instability, |acc| within 1 mg of g on z.
  for (const char* ax : {"x", "y", "z"})
    EXPECT_NEAR(j["gyr_radps"][ax]["mean"].get<double>(), 0.0, 0.01 * M_PI / 180.0) << ax;
  EXPECT_NEAR(j["acc_mps2"]["z"]["mean"].get<double>(), 9.80665, 9.80665e-3);
  EXPECT_EQ(j["metadata"]["calibration"].get<std::string>(), cal);
}

// The magnetometer end to end: simulate a tumbled MPU9250 → calibrate mag (both published forms printed
// and in the file) → a still recording of the same board read through the file. Level and facing
// north-east-up's x (yaw 0), the sensor frame is ENU: the calibrated mean must point along the
// simulator's field (50° N, 10° E dipole) within 0.5° and have its strength within the soft iron's
// unknown scale (the fit keeps the ellipsoid's volume; the board's soft iron is ±6 % per axis: 10 %).
// A turn about one axis is refused with its reason.
TEST(CalibrateCli, MagFromATumbleCalibratesTheMagnetometerOnTheRoad) {
  imulab::test::TempDir dir;
  const std::string tumble = dir.file("tumble.csv"), still = dir.file("still.csv"),
                    cal = dir.file("cal.json"), planar = dir.file("planar.csv"), orient = dir.file("q.csv");
  const std::string board = " --model mpu9250-datasheet --seed 2 --rate 100 --out ";
  ASSERT_EQ(imulab("simulate --scenario mag-tumble" + board + quote(tumble)).status, 0);
  ASSERT_EQ(imulab("simulate --scenario static-tilt --duration 5" + board + quote(still)).status, 0);
  ASSERT_EQ(imulab("simulate --scenario mag-planar" + board + quote(planar)).status, 0);
  const auto c = imulab("calibrate mag --in " + quote(tumble) + " --out " + quote(cal));
  ASSERT_EQ(c.status, 0) << c.out;
  EXPECT_NE(c.out.find("softIronMatrix"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("MATLAB magcal"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("coverage"), std::string::npos) << c.out;
  std::ifstream in(cal);
  const auto file = nlohmann::json::parse(in);
  ASSERT_TRUE(file["magnetometer"].is_object());
  EXPECT_TRUE(file["magnetometer"]["models"]["fusion"].is_object());
  EXPECT_GE(file["report"]["magnetometer"]["quality"]["coverage_percent"].get<double>(), 70.0);

  const auto info = imulab("info --json " + quote(still) + " --calibration " + quote(cal), false);
  ASSERT_EQ(info.status, 0) << info.out;
  const auto j = json_of(info.out);
  const double m[3] = {j["mag_uT"]["x"]["mean"].get<double>(), j["mag_uT"]["y"]["mean"].get<double>(),
                       j["mag_uT"]["z"]["mean"].get<double>()};
  // WMM2025's dipole at 50° N 10° E (core/geomagnetic.hpp), east, north, up in µT.
  const double theta = 40.0 * M_PI / 180.0, lam = 10.0 * M_PI / 180.0;
  const double g1 = -1410.8 * std::cos(lam) + 4545.4 * std::sin(lam);
  const double b[3] = {(-1410.8 * std::sin(lam) - 4545.4 * std::cos(lam)) * 1e-3,
                       (29351.8 * std::sin(theta) + g1 * std::cos(theta)) * 1e-3,
                       2.0 * (-29351.8 * std::cos(theta) + g1 * std::sin(theta)) * 1e-3};
  const double nm = std::sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]);
  const double nb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
  const double angle_deg = std::acos((m[0] * b[0] + m[1] * b[1] + m[2] * b[2]) / (nm * nb)) * 180.0 / M_PI;
  EXPECT_LT(angle_deg, 0.5) << m[0] << " " << m[1] << " " << m[2];
  EXPECT_NEAR(nm / nb, 1.0, 0.1);
  const auto f = imulab("filter --in " + quote(still) + " --estimator mahony --calibration " + quote(cal) +
                        " --out " + quote(orient));
  EXPECT_EQ(f.status, 0) << f.out;

  const auto p = imulab("calibrate mag --in " + quote(planar) + " --out " + quote(dir.file("p.json")));
  EXPECT_NE(p.status, 0);
  EXPECT_NE(p.out.find("lie near a plane"), std::string::npos) << p.out;
  const auto none = imulab("calibrate mag --in " + quote(still) + " --out " + quote(dir.file("n.json")));
  EXPECT_NE(none.status, 0);  // a still board covers one point of the sphere
  EXPECT_NE(none.out.find("the board did not turn"), std::string::npos) << none.out;
}

TEST(CalibrateCli, BadInputGivesAClearMessageNotAFit) {
  imulab::test::TempDir dir;
  const std::string six = dir.file("six.csv"), cal = dir.file("cal.json");
  // Six poses are fewer than the nine parameters (the motion-only cases are host tests).
  ASSERT_EQ(imulab("simulate --scenario six-position --duration 2 --out " + quote(six)).status, 0);
  const auto few = imulab("calibrate accel --in " + quote(six) + " --out " + quote(cal));
  EXPECT_NE(few.status, 0);
  EXPECT_NE(few.out.find("distinct poses"), std::string::npos) << few.out;
  EXPECT_NE(few.out.find("need ≥ 9"), std::string::npos) << few.out;
  const auto noref = imulab("tilt-test --in " + quote(six) + " --reference yaw=3");
  EXPECT_NE(noref.status, 0);
  EXPECT_NE(noref.out.find("unknown key 'yaw'"), std::string::npos) << noref.out;
  const auto notcal = imulab("info " + quote(six) + " --calibration " + quote(six));
  EXPECT_NE(notcal.status, 0);
  EXPECT_NE(notcal.out.find("not valid JSON"), std::string::npos) << notcal.out;
}

// Several coolings fitted together (`--in A --in B`): the same recording twice is its own mean, so the
// slopes are those of the single fit, and the report counts two recordings. A fit that takes one
// recording says so when given two.
TEST(CalibrateCli, TemperatureTakesSeveralCoolingsGyroTakesOne) {
  imulab::test::TempDir dir;
  const std::string cool = dir.file("cool.csv"), one = dir.file("one.json"), two = dir.file("two.json");
  ASSERT_EQ(imulab("simulate --scenario cooling --model thesis-unit --rate 20 --seed 2 --out " + quote(cool))
                .status,
            0);
  const auto a = imulab("calibrate temperature --json --in " + quote(cool) + " --out " + quote(one));
  ASSERT_EQ(a.status, 0) << a.out;
  const auto b = imulab("calibrate temperature --json --in " + quote(cool) + " --in " + quote(cool) +
                        " --out " + quote(two));
  ASSERT_EQ(b.status, 0) << b.out;
  const auto ja = json_of(a.out), jb = json_of(b.out);
  EXPECT_EQ(ja["recordings"].get<int>(), 1);
  EXPECT_EQ(jb["recordings"].get<int>(), 2);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(jb["gyroscope_radps"][k]["slope_per_k"].get<double>(),
                ja["gyroscope_radps"][k]["slope_per_k"].get<double>(), 1e-12)
        << k;
  const auto g =
      imulab("calibrate gyro --in " + quote(cool) + " --in " + quote(cool) + " --out " + quote(one));
  EXPECT_NE(g.status, 0);
  EXPECT_NE(g.out.find("takes one --in (got 2)"), std::string::npos) << g.out;
}

// `allan` assumes a still board; it says when the recording is not, on stderr and in --json. Still
// recordings of three chips (white noise, flicker, random walk, quantisation) pass both tests (steps of
// the 1-s means beyond 8 σ of their noise, gravity's direction off by more than 2°); a 1° turn of
// 2 s halfway and a nudge of 0.5° are both caught, at the time they happened.
TEST(AllanCli, WarnsWhenTheRecordingIsNotStill) {
  imulab::test::TempDir dir;
  const std::string log = dir.file("still.csv");
  for (int seed : {1, 2, 3}) {
    ASSERT_EQ(imulab("simulate --scenario static-tilt --duration 150 --rate 100 --seed " +
                     std::to_string(seed) + " --out " + quote(log))
                  .status,
              0);
    const auto r = imulab("allan --json --in " + quote(log), true);
    ASSERT_EQ(r.status, 0) << r.out;
    const auto j = json_of(r.out);
    EXPECT_TRUE(j["stillness"]["still"].get<bool>()) << "seed " << seed << ": " << j["stillness"].dump();
    EXPECT_EQ(r.out.find("not a still recording"), std::string::npos) << r.out.substr(0, 400);
  }
  const std::string scenario = dir.file("turn.json");
  for (const auto& [what, segment] :
       {std::pair<std::string, std::string>{
            "turn", R"({"type": "rotate_to", "roll": 1, "pitch": 0, "yaw": 0, "duration": 2})"},
        {"nudge", R"({"type": "rotate_to", "roll": 0.5, "pitch": 0, "yaw": 0, "duration": 0.3})"}}) {
    {
      std::ofstream f(scenario);
      f << R"({"name": "turn", "segments": [{"type": "hold", "duration": 75}, )" << segment
        << R"(, {"type": "hold", "duration": 75}]})";
    }
    ASSERT_EQ(
        imulab("simulate --scenario " + quote(scenario) + " --rate 100 --seed 1 --out " + quote(log)).status,
        0);
    const auto r = imulab("allan --json --in " + quote(log), true);
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_NE(r.out.find("not a still recording"), std::string::npos) << what;
    const auto s = json_of(r.out)["stillness"];
    EXPECT_FALSE(s["still"].get<bool>()) << what;
    ASSERT_GE(s["steps"].get<int>(), 1) << what << ": " << s.dump();
    // The first step ends a window within the motion's second.
    EXPECT_NEAR(s["first_step_s"].get<double>(), 76.0, 2.0) << what;
  }
}

}  // namespace
