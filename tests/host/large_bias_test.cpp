// An uncalibrated gyro through eskf at its defaults: the simulator's MPU6050 with the datasheet's
// turn-on zero-rate output (±20 °/s, product specification rev. 3.4, 6.1, drawn as 3σ) and everything
// else calibrated, since the accelerometer's own zero-g offsets (±50 mg) tilt any estimate by up to
// ~1° and no gyro handling can remove that. The inclination error falls below 1° within 10 s of the
// first rest, and within 60 s of continuous motion when there is no rest at all.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <string>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/core/conventions.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::host {
namespace {

sim::SensorModel uncalibrated_gyro() {
  sim::SensorModel m = sim::named_model("mpu6050-calibrated");
  m.gyr.bias_limit = sim::named_model("mpu6050").gyr.bias_limit;
  return m;
}

// Hand-held motion: random rotations of 45 °/s RMS and accelerations of 1 m/s² RMS up to 2 Hz.
constexpr const char* kMotion =
    R"({"type": "random", "duration": DUR, "gyro_rms_dps": 45, "acc_rms_mps2": 1.0, "bandwidth_hz": 2})";

std::string motion(int seconds) {
  std::string m = kMotion;
  m.replace(m.find("DUR"), 3, std::to_string(seconds));
  return m;
}

struct Case {
  const char* name;
  std::string segments;
  double from_s;  // the error is below 1° from here on
};

// The seeds of 1–60 whose drawn zero-rate outputs are the largest (the worst cases, not chosen by
// the filter's result); the test checks that they are large.
constexpr std::uint64_t kSeeds[] = {52, 23, 26, 3, 17, 1, 11, 32};

TEST(LargeGyroBias, EskfLevelsWithinTenSecondsOfRestOrAMinuteOfMotion) {
  const sim::SensorModel model = uncalibrated_gyro();
  const Case cases[] = {
      {"rest first", R"({"type": "hold", "duration": 10}, )" + motion(50), 10.0},
      {"rest after motion", motion(20) + R"(, {"type": "hold", "duration": 10}, )" + motion(30), 30.0},
      {"motion only", motion(90), 60.0},
  };
  double largest_dps = 0.0;
  for (const std::uint64_t seed : kSeeds) {
    const sim::Chip chip = sim::draw_chip(model, seed);
    largest_dps = std::max(largest_dps, rad_to_deg(chip.gyr.bias.cwiseAbs().maxCoeff()));
    for (const Case& c : cases) {
      const sim::Scenario sc = sim::parse_scenario_json(
          std::string(R"({"name": "large bias", "segments": [)") + c.segments + "]}", "test scenario");
      sim::SimConfig cfg;
      cfg.seed = seed;
      const Recording rec = sim::simulate(sc, model, cfg);
      for (const Precision p : {Precision::Double, Precision::Float}) {
        auto e = make_estimator("eskf", {}, p);
        const auto q = run_estimator(*e, rec);
        double worst = 0.0;
        for (std::size_t i = 0; i < q.size(); ++i)
          if (rec.samples[i].time_s >= c.from_s)
            worst = std::max(worst, error_angles(q[i], rec.truth_q_earth_sensor[i]).inclination_rad);
        EXPECT_LT(rad_to_deg(worst), 1.0)
            << c.name << ", seed " << seed << (p == Precision::Float ? " float" : " double") << ", bias "
            << rad_to_deg(chip.gyr.bias.x()) << " " << rad_to_deg(chip.gyr.bias.y()) << " "
            << rad_to_deg(chip.gyr.bias.z()) << " °/s";
      }
    }
  }
  EXPECT_GT(largest_dps, 17.0);  // the seeds do draw biases near the datasheet's 20 °/s
}

}  // namespace
}  // namespace imulab::host
