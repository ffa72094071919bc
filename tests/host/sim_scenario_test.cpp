// Scenario files: every segment type parses; every error names the file, the JSON path and the value.
#include <algorithm>
#include <filesystem>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "imulab/sim/simulator.hpp"
#include "test_paths.hpp"

namespace {

using namespace imulab::host::sim;
using imulab::host::InputError;

// The message of the InputError `text` raises (empty if it parses).
std::string error_of(const std::string& text) {
  try {
    parse_scenario_json(text, "bad.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

void expect_names(const std::string& message, std::initializer_list<const char*> parts) {
  ASSERT_FALSE(message.empty()) << "no error raised";
  for (const char* p : parts)
    EXPECT_NE(message.find(p), std::string::npos) << "'" << p << "' not in: " << message;
}

TEST(SimScenario, EverySegmentTypeParses) {
  const Scenario sc = parse_scenario_json(R"({
    "segments": [
      {"type": "hold", "duration": 1, "roll": 10},
      {"type": "rotate_to", "pitch": 20, "duration": 2},
      {"type": "rotate", "axis": [1, 0, 0], "rate_dps": 30, "duration": 3, "frame": "earth"},
      {"type": "translate", "profile": "shake", "amplitude_m": 0.01, "frequency_hz": 2, "duration": 2.1},
      {"type": "translate", "profile": "slide", "distance_m": 0.3, "duration": 2, "axis": [0, 1, 0]},
      {"type": "free_fall", "height_m": 0.5},
      {"type": "random", "duration": 10, "gyro_rms_dps": 30, "acc_rms_mps2": 0.5}
    ],
    "temperature": {"profile": "ramp", "start_c": 20, "end_c": 30},
    "earth_rate": {"latitude_deg": 45}
  })",
                                          "ok.json");
  ASSERT_EQ(sc.segments.size(), 7U);
  EXPECT_EQ(sc.segments[0].pose_deg->roll_deg, 10.0);
  EXPECT_EQ(sc.segments[2].frame, RotateFrame::Earth);
  EXPECT_DOUBLE_EQ(sc.segments[3].duration_s, 2.0);  // 2.1 s at 2 Hz rounds to 4 whole cycles
  EXPECT_EQ(sc.segments[5].height_m.value(), 0.5);
  EXPECT_EQ(sc.temperature.kind, TemperatureKind::Ramp);
  EXPECT_TRUE(sc.earth.earth_rate);
  // Free fall of 0.5 m takes √(2·0.5/g) plus the 20 ms impact.
  EXPECT_NEAR(sc.duration_s(9.80665), 1 + 2 + 3 + 2 + 2 + std::sqrt(1.0 / 9.80665) + 0.02 + 10, 1e-12);
}

TEST(SimScenario, ErrorsNameFilePathAndValue) {
  expect_names(
      error_of(R"({"segments": [{"type": "hold", "duration": 1}, {"type": "hold", "duration": -2}]})"),
      {"bad.json", "segments[1].duration", "-2"});
  expect_names(error_of(R"({"segments": [{"type": "hold", "duration": "5"}]})"),
               {"bad.json", "segments[0].duration", "\"5\"", "number"});
  expect_names(error_of(R"({"segments": [{"type": "spin", "duration": 1}]})"),
               {"bad.json", "segments[0].type", "spin", "unknown segment type"});
  expect_names(
      error_of(R"({"segments": [{"type": "rotate", "duration": 1, "rate_dps": 5, "axes": [1,0,0]}]})"),
      {"bad.json", "segments[0].axes", "unknown key"});
  expect_names(
      error_of(R"({"segments": [{"type": "rotate", "duration": 1, "rate_dps": 5, "axis": [0,0,0]}]})"),
      {"segments[0].axis", "non-zero"});
  expect_names(
      error_of(R"({"segments": [{"type": "rotate", "duration": 1, "rate_dps": 5, "frame": "body"}]})"),
      {"segments[0].frame", "body"});
  expect_names(
      error_of(
          R"({"segments": [{"type": "hold", "duration": 1}, {"type": "hold", "duration": 1, "roll": 5}]})"),
      {"segments[1].roll", "first segment"});
  expect_names(error_of(R"({"segments": [{"type": "rotate_to", "duration": 1, "pitch": 95}]})"),
               {"segments[0].pitch", "95"});
  expect_names(error_of(R"({"segments": [{"type": "free_fall"}]})"), {"segments[0]", "height_m"});
  expect_names(error_of(R"({"segments": [{"type": "random", "duration": 4, "blend_s": 3}]})"),
               {"segments[0].blend_s", "3"});
  expect_names(error_of(R"({"segments": []})"), {"segments", "at least one"});
  expect_names(error_of(R"({"segment": []})"), {"segment", "unknown key"});
  expect_names(
      error_of(R"({"segments": [{"type": "hold", "duration": 1}], "temperature": {"profile": "wave"}})"),
      {"temperature.profile", "wave"});
  expect_names(
      error_of(R"({"segments": [{"type": "hold", "duration": 1}], "earth_rate": {"enabled": true}})"),
      {"earth_rate.latitude_deg"});
  // Broken JSON: the line and column where the parser stopped.
  expect_names(error_of("{\n  \"segments\": [\n    {\"type\": \"hold\",, }\n  ]\n}"),
               {"bad.json:3:", "not valid JSON"});
}

// A number beyond a double's range is valid JSON: nlohmann's out_of_range escaped the loader (the
// calibration loader had the same, found by its fuzz target). A model file named no line at all.
TEST(SimScenario, ANumberBeyondADoubleAndAModelsSyntaxErrorAreInputErrors) {
  expect_names(error_of(R"({"segments": [{"type": "static", "duration_s": 1e999}]})"),
               {"bad.json", "out of range"});
  try {
    parse_model_json("{\n  \"gyr\": {\"noise_density\": 1e999}\n}", "m.json");
    FAIL() << "accepted 1e999";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos) << e.what();
  }
  try {
    parse_model_json("{\n  \"gyr\": {\"noise_density\" 1}\n}", "m.json");
    FAIL() << "accepted a syntax error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().line, 2U) << e.what();
  }
}

TEST(SimScenario, MissingFileIsNamed) {
  try {
    load_scenario_file("/nonexistent/dir/s.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/s.json"), std::string::npos);
  }
}

TEST(SimScenario, ReadyScenariosAndTheirOptions) {
  for (const auto& name : builtin_scenario_names()) {
    const Scenario sc = builtin_scenario(name);
    EXPECT_FALSE(sc.segments.empty()) << name;
    EXPECT_NO_THROW(validate(sc, name));
  }
  EXPECT_EQ(builtin_scenario("static-tilt").duration_s(9.8), 10.0);
  EXPECT_EQ(builtin_scenario("constant-rate").duration_s(9.8), 45.0);
  EXPECT_EQ(builtin_scenario("cooling").duration_s(9.8), 2400.0);
  EXPECT_EQ(builtin_scenario("random-motion").duration_s(9.8), 64.0);
  EXPECT_THROW(builtin_scenario("static-tilt", {.height_m = 2.0}), std::invalid_argument);
  EXPECT_THROW(builtin_scenario("drop", {.duration_s = 2.0}), std::invalid_argument);
  EXPECT_THROW(builtin_scenario("six-position", {.roll_deg = 2.0}), std::invalid_argument);
  EXPECT_THROW(builtin_scenario("static-tilt", {.duration_s = -1.0}), std::invalid_argument);
  try {
    builtin_scenario("tilt");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("static-tilt"), std::string::npos);  // lists the ready ones
  }
}

// No ready scenario drives the chip past the ranges it is simulated at (the thesis' ±2 g, ±250 °/s,
// or those the scenario states): clipped samples are an error no estimator can undo (mag-tumble's
// tumble at ±250 °/s left a 6-D eskf 6–26° off). The ideal chip's samples are the true rate and
// specific force; 5 % of margin for the chip's scale and cross-axis errors (the datasheet's ±3 %, ±2 %).
// A drop ends on the table: its impact (35 g) saturates the accelerometer as a real one does, and
// `navigate --drop` reads the free fall before it.
TEST(SimScenario, NoReadyScenarioClipsTheChip) {
  for (const auto& name : builtin_scenario_names()) {
    const Scenario sc = builtin_scenario(name);
    for (std::uint64_t seed : {1U, 2U}) {
      SimConfig cfg;
      cfg.rate_hz = name == "cooling" ? 10.0 : 200.0;
      cfg.seed = seed;
      apply_ranges(sc, cfg);
      const double gyr_fs = imulab::mpu6050::full_scale_dps(cfg.gyro_range) * std::numbers::pi / 180.0;
      const double acc_fs = imulab::mpu6050::full_scale_g(cfg.accel_range) * 9.80665;
      double gyr = 0.0, acc = 0.0;
      for (const auto& x : simulate(sc, named_model("ideal"), cfg).samples) {
        gyr = std::max(gyr, x.gyr_sensor_radps.cwiseAbs().maxCoeff());
        acc = std::max(acc, x.acc_sensor_mps2.cwiseAbs().maxCoeff());
      }
      EXPECT_LT(gyr, 0.95 * gyr_fs) << name << " seed " << seed << ": " << gyr * 180.0 / std::numbers::pi
                                    << " °/s";
      if (name != "drop") {
        EXPECT_LT(acc, 0.95 * acc_fs) << name << " seed " << seed << ": " << acc << " m/s²";
      }
    }
  }
}

TEST(SimScenario, ExampleFilesParseAndRun) {
  const std::filesystem::path dir = std::filesystem::path(imulab::test::source_dir()) / "scenarios";
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".json") continue;
    ++files;
    const Scenario sc = load_scenario_file(e.path().string());
    SimConfig cfg;
    cfg.rate_hz = 50.0;
    Simulator sim(sc, named_model("mpu6050"), cfg);
    std::size_t n = 0;
    while (sim.next()) ++n;
    EXPECT_EQ(n, sim.total_ticks()) << e.path();
  }
  EXPECT_GE(files, 3);
}

}  // namespace
