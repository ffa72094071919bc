// The calibration file: round trip, every error names file and field, applying to a recording.
#include "imulab/io/calibration_file.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

namespace imulab::host {
namespace {

CalibrationFile example() {
  CalibrationFile c;
  c.sensor_id = "sim seed 7";
  c.created_utc = "2026-12-14T05:00:00Z";
  c.source = "mp.csv";
  c.acc_method = "multi-position";
  c.gyr_method = "rest";
  c.cal.acc.bias = Vec3d(0.21, -0.1, 0.35);
  c.cal.acc.correction << 1.01, -0.002, 0.001, 0.0, 0.99, 0.003, 0.0, 0.0, 1.005;
  c.cal.acc.cubic = Vec3d(1e-5, -2e-5, 0.0);
  c.cal.gyr.bias = Vec3d(-0.0366, 0.01, 0.002);
  c.cal.gyr.bias_tc = Vec3d(-2.6e-4, 1e-5, 0.0);
  c.cal.gyr.bias_tc_above_knee = Vec3d(-1.2e-4, 0.0, 0.0);
  c.cal.gyr.knee_c = Vec3d(42.0, 1000.0, 1000.0);
  c.cal.temperature = {true, 23.1, 57.0};
  c.report_json = R"({"residual_rms_mps2": 0.0012})";
  return c;
}

TEST(CalibrationFile, RoundTripKeepsEveryParameterExactly) {
  const CalibrationFile a = example();
  const CalibrationFile b = parse_calibration_json(calibration_to_json(a), "x.json");
  EXPECT_EQ(b.sensor_id, a.sensor_id);
  EXPECT_EQ(b.acc_method, "multi-position");
  EXPECT_EQ(b.gyr_method, "rest");
  EXPECT_EQ(b.cal.acc.bias, a.cal.acc.bias);  // shortest round-trip numbers: exact
  EXPECT_EQ(b.cal.acc.correction, a.cal.acc.correction);
  EXPECT_EQ(b.cal.acc.cubic, a.cal.acc.cubic);
  EXPECT_EQ(b.cal.gyr.bias_tc_above_knee, a.cal.gyr.bias_tc_above_knee);
  EXPECT_EQ(b.cal.gyr.knee_c, a.cal.gyr.knee_c);
  EXPECT_TRUE(b.cal.temperature.has_model);
  EXPECT_EQ(b.cal.temperature.max_c, 57.0);
  EXPECT_NE(b.report_json.find("residual_rms_mps2"), std::string::npos);
}

std::string error_of(const std::string& text) {
  try {
    parse_calibration_json(text, "cal.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(CalibrationFile, ErrorsNameTheFileAndTheField) {
  const std::string head = R"({"format": "imulab-calibration", "version": 1, )";
  EXPECT_NE(error_of(head + R"("gyroscope": {"bias_radps": [1, 2]}})").find("gyroscope.bias_radps"),
            std::string::npos);
  EXPECT_NE(error_of(head + R"("gyroscope": {"bias_radps": [1, "a", 2]}})").find("gyroscope.bias_radps[1]"),
            std::string::npos);
  EXPECT_NE(error_of(head + R"("gyroscope": {"bias_dps": [1, 2, 3]}})").find("unknown key"),
            std::string::npos);
  EXPECT_NE(
      error_of(head + R"("accelerometer": {"correction": [[1,0,0],[0,-1,0],[0,0,1]]}})").find("determinant"),
      std::string::npos);
  EXPECT_NE(error_of(R"({"format": "imulab-calibration", "version": 1})").find("nothing to apply"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"format": "imulab-calibration", "version": 2, "gyroscope": {}})").find("version"),
            std::string::npos);
  const std::string broken = error_of("{\n  \"format\": \n}");
  EXPECT_NE(broken.find("cal.json:3:"), std::string::npos) << broken;
  EXPECT_NE(
      error_of(head + R"("temperature_range_c": [50, 20], "gyroscope": {}})").find("temperature_range_c"),
      std::string::npos);
}

// The mounting section: a rotation round-trips exactly and turns both sensors after their triads; a
// matrix that is not a proper rotation (a reflection, a scale) is refused, naming the field.
TEST(CalibrationFile, TheMountingIsARotationAppliedToBothSensorsAfterTheirTriads) {
  CalibrationFile a = example();
  a.cal.temperature = {};
  a.cal.apply_mounting = true;
  a.mounting_method = "reference-poses";
  a.cal.board_from_sensor = Eigen::AngleAxisd(0.02, Vec3d(0.3, -0.2, 0.9).normalized()).toRotationMatrix();
  const CalibrationFile b = parse_calibration_json(calibration_to_json(a), "x.json");
  EXPECT_TRUE(b.cal.apply_mounting);
  EXPECT_EQ(b.mounting_method, "reference-poses");
  EXPECT_EQ(b.cal.board_from_sensor, a.cal.board_from_sensor);
  ImuSampled s;
  s.acc_sensor_mps2 = Vec3d(0.5, -1.0, 9.7);
  s.gyr_sensor_radps = Vec3d(0.1, 0.2, -0.3);
  s.temperature_c = 25.0;
  ImuSampled triads_only = s;
  Calibrationd no_mount = b.cal;
  no_mount.apply_mounting = false;
  apply(no_mount, triads_only);
  apply(b.cal, s);
  EXPECT_LT((s.acc_sensor_mps2 - a.cal.board_from_sensor * triads_only.acc_sensor_mps2).norm(), 1e-12);
  EXPECT_LT((s.gyr_sensor_radps - a.cal.board_from_sensor * triads_only.gyr_sensor_radps).norm(), 1e-12);
  EXPECT_EQ(CalibrationCorrection(b, "x").applied(), "accelerometer,gyroscope,mounting");

  const std::string head = R"({"format": "imulab-calibration", "version": 1, "mounting": )";
  const std::string flip = error_of(head + R"({"board_from_sensor": [[1,0,0],[0,1,0],[0,0,-1]]}})");
  EXPECT_NE(flip.find("mounting.board_from_sensor"), std::string::npos) << flip;
  EXPECT_NE(flip.find("not a rotation"), std::string::npos) << flip;
  const std::string scaled = error_of(head + R"({"board_from_sensor": [[1.01,0,0],[0,1,0],[0,0,1]]}})");
  EXPECT_NE(scaled.find("not a rotation"), std::string::npos) << scaled;
  EXPECT_NE(error_of(head + R"({"method": "x"}})").find("mounting.board_from_sensor"), std::string::npos);
  // A mounting alone is something to apply.
  EXPECT_NO_THROW((void)parse_calibration_json(head + R"({"board_from_sensor": [[0,-1,0],[1,0,0],[0,0,1]]}})",
                                               "cal.json"));
}

// The magnetometer section: hard and soft iron round-trip exactly, the file carries both published
// forms (Fusion's S·(u − h), MATLAB magcal's (m − b)·A with A = Sᵀ), and a section that is not a fit of a
// working board (asymmetric, not positive definite, a hard iron beyond the range, missing keys) is refused
// naming the field.
TEST(CalibrationFile, TheMagnetometerSectionRoundTripsAndIsValidated) {
  CalibrationFile a;
  a.cal.apply_acc = a.cal.apply_gyr = false;
  a.cal.apply_mag = true;
  a.mag_method = "ellipsoid";
  a.mag_field_uT = 49.7;
  a.cal.mag.hard_iron_uT = Vec3d(12.5, -3.25, 40.125);
  a.cal.mag.soft_iron << 1.02, 0.013, -0.004, 0.013, 0.97, 0.021, -0.004, 0.021, 1.01;
  const std::string text = calibration_to_json(a);
  const CalibrationFile b = parse_calibration_json(text, "m.json");
  EXPECT_TRUE(b.cal.apply_mag);
  EXPECT_EQ(b.mag_method, "ellipsoid");
  EXPECT_EQ(b.mag_field_uT, 49.7);
  EXPECT_EQ(b.cal.mag.hard_iron_uT, a.cal.mag.hard_iron_uT);
  EXPECT_EQ(b.cal.mag.soft_iron, a.cal.mag.soft_iron);
  EXPECT_EQ(CalibrationCorrection(b, "m").applied(), "magnetometer");
  const auto j = nlohmann::json::parse(text);
  EXPECT_EQ(j["magnetometer"]["models"]["fusion"]["hardIronOffset_uT"][2].get<double>(), 40.125);
  EXPECT_EQ(j["magnetometer"]["models"]["fusion"]["softIronMatrix"][0][1].get<double>(), 0.013);
  EXPECT_EQ(j["magnetometer"]["models"]["matlab_magcal"]["A"][1][2].get<double>(), 0.021);
  EXPECT_EQ(j["magnetometer"]["models"]["matlab_magcal"]["b_uT"][0].get<double>(), 12.5);
  EXPECT_EQ(j["magnetometer"]["models"]["matlab_magcal"]["expmfs_uT"].get<double>(), 49.7);

  const std::string head = R"({"format": "imulab-calibration", "version": 1, "magnetometer": )";
  const auto err = [&](const std::string& section) { return error_of(head + section + "}"); };
  const std::string asym =
      err(R"({"hard_iron_uT": [0, 0, 0], "soft_iron": [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]})");
  EXPECT_NE(asym.find("magnetometer.soft_iron"), std::string::npos) << asym;
  EXPECT_NE(asym.find("not symmetric"), std::string::npos) << asym;
  const std::string indefinite =
      err(R"({"hard_iron_uT": [0, 0, 0], "soft_iron": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]})");
  EXPECT_NE(indefinite.find("not positive definite"), std::string::npos) << indefinite;
  const std::string far =
      err(R"({"hard_iron_uT": [0, 6000, 0], "soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]})");
  EXPECT_NE(far.find("magnetometer.hard_iron_uT[1]"), std::string::npos) << far;
  EXPECT_NE(err(R"({"soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]})").find("hard_iron_uT"),
            std::string::npos);
  EXPECT_NE(err(R"({"hard_iron_uT": [0, 0, 0]})").find("soft_iron"), std::string::npos);
  EXPECT_NE(err(R"({"hard_iron_uT": [0, "x", 0], "soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]})")
                .find("magnetometer.hard_iron_uT[1]"),
            std::string::npos);
  EXPECT_NE(err(R"({"hard_iron_uT": [0, 0, 0], "soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "scale": 2})")
                .find("unknown key"),
            std::string::npos);
  // A magnetometer alone is something to apply.
  EXPECT_NO_THROW((void)parse_calibration_json(
      head + R"({"hard_iron_uT": [1, 2, 3], "soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}})", "m.json"));
}

// A number beyond a double's range is an InputError naming the file and the number, not nlohmann's
// out_of_range escaping the loader (found by the calibration fuzz target).
TEST(CalibrationFile, ANumberBeyondADoubleIsAnInputError) {
  const std::string head = R"({"format": "imulab-calibration", "version": 1, )";
  const std::string e = error_of(head + R"("gyroscope": {"bias_radps": [0, 0, 1e999]}})");
  EXPECT_NE(e.find("cal.json"), std::string::npos) << e;
  EXPECT_NE(e.find("1e999"), std::string::npos) << e;
}

// A bias no MPU6050 range could have measured (beyond ±2000 °/s, ±16 g) is refused, naming the
// component; one at the edge of the widest range is a calibration. (1e308 rad/s used to be applied.)
TEST(CalibrationFile, ABiasBeyondTheWidestFullScaleIsRefused) {
  const std::string head = R"({"format": "imulab-calibration", "version": 1, )";
  const std::string gyro = error_of(head + R"("gyroscope": {"bias_radps": [0, 1e308, 0]}})");
  EXPECT_NE(gyro.find("gyroscope.bias_radps[1]"), std::string::npos) << gyro;
  EXPECT_NE(gyro.find("full scale"), std::string::npos) << gyro;
  const std::string acc = error_of(head + R"("accelerometer": {"bias_mps2": [0, 0, -157]}})");
  EXPECT_NE(acc.find("accelerometer.bias_mps2[2]"), std::string::npos) << acc;
  EXPECT_NO_THROW(
      (void)parse_calibration_json(head + R"("gyroscope": {"bias_radps": [34.9, -34.9, 0]}})", "cal.json"));
  EXPECT_NO_THROW(
      (void)parse_calibration_json(head + R"("accelerometer": {"bias_mps2": [156.9, 0, 0]}})", "cal.json"));
}

TEST(CalibrationFile, ApplyCalibratesEverySampleWarnsOutsideTheRangeAndRefusesTwice) {
  Recording rec;
  rec.has_temperature = true;
  for (int i = 0; i < 10; ++i) {
    ImuSampled s;
    s.temperature_c = 20.0 + 4.0 * i;  // 20 … 56 °C: 20 lies below the range 23.1 … 57
    s.gyr_sensor_radps = Vec3d(-0.0366 - 2.6e-4 * (s.temperature_c - 25.0), 0.01, 0.002);
    if (s.temperature_c > 42.0) s.gyr_sensor_radps[0] += -1.2e-4 * (s.temperature_c - 42.0);
    rec.samples.push_back(s);
  }
  CalibrationFile cal = example();
  cal.cal.gyr.bias_tc[1] = 0.0;
  const ApplyReport rep = apply_calibration(rec, cal, "cal.json");
  EXPECT_EQ(rep.out_of_range, 1U);
  EXPECT_NE(rep.warning().find("outside the temperature model"), std::string::npos);
  for (const auto& s : rec.samples) EXPECT_NEAR(s.gyr_sensor_radps.norm(), 0.0, 1e-15);
  EXPECT_EQ(rec.meta.get("calibration").value_or(""), "cal.json");
  EXPECT_THROW(apply_calibration(rec, cal, "cal.json"), InputError);
}

TEST(CalibrationFile, SaveAndLoadThroughTheFileSystem) {
  const auto path = (std::filesystem::temp_directory_path() / "imulab_cal_file_test.json").string();
  save_calibration(path, example());
  const auto c = load_calibration(path);
  EXPECT_EQ(c.cal.gyr.bias, example().cal.gyr.bias);
  std::filesystem::remove(path);
  EXPECT_THROW(load_calibration(path), InputError);
}

}  // namespace
}  // namespace imulab::host
