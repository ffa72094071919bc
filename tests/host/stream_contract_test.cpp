// The dashboard's contract (stream_contract.hpp) against its schema, web/src/contract.schema.json:
// every key the schema names and no other, each of its type, with and without the optional parts
// (replay, truth, an estimator's q); the schema check itself catches a key added, dropped or retyped.
// And the values: the status says what the pipeline says, time stamps keep µs and sequence numbers
// stay exact however long the run, angles follow the Euler ZYX definition.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "imulab/pipeline/stream_contract.hpp"
#include "json_schema.hpp"
#include "test_paths.hpp"

namespace imulab::host {
namespace {

using nlohmann::json;
using test::JsonSchema;

const JsonSchema& schema() {
  static const JsonSchema s =
      JsonSchema::load(std::string(imulab::test::source_dir()) + "/web/src/contract.schema.json");
  return s;
}

std::string joined(const std::vector<std::string>& errors) {
  std::string s;
  for (const auto& e : errors) s += e + "\n";
  return s;
}

DashboardStatus example_status(bool playback) {
  DashboardStatus s;
  PipelineStatus& p = s.pipeline;
  p.source_kind = "replay";
  p.source_description = "run.csv at 2×";
  p.running = true;
  p.samples = 1234;
  p.rate_hz = 199.5;
  p.sequence_gaps = 1;
  p.lost_samples = 2;
  p.time_gaps = 3;
  p.sequence_restarts = 4;
  p.wire = {10, 11, 12, 13};
  p.recording = true;
  p.recording_path = "/tmp/somewhere/rec-1.csv";
  p.recorded_rows = 77;
  p.stream_clients = 2;
  p.stream_dropped = 5;
  p.frames_published = 99;
  p.calibration = "gyro bias [0.1, 0.2, 0.3] °/s (rest)";
  p.processing_load = 0.25;
  p.sensor_delay = "4.8 ms, DLPF_CFG 3 (gyro 42 Hz, 4.8 ms)";
  s.estimators = {{1, "madgwick", {{"beta", 0.1}}}, {2, "vqf", {}}};
  if (playback) s.playback = PlaybackState{true, 2.0, 1.5, 10.0};
  return s;
}

TEST(StreamContract, StatusFollowsTheSchema) {
  for (const bool playback : {true, false}) {
    const json j = json::parse(status_json(example_status(playback)));
    EXPECT_EQ(joined(schema().errors(j, "Status")), "") << j.dump(2);
  }
  EXPECT_EQ(joined(schema().errors(json::parse(status_json({})), "Status")), "");
}

TEST(StreamContract, StatusCarriesThePipelinesValues) {
  const json j = json::parse(status_json(example_status(true)));
  EXPECT_EQ(j["source"]["kind"], "replay");
  EXPECT_EQ(j["source"]["description"], "run.csv at 2×");
  EXPECT_EQ(j["samples"], 1234);
  EXPECT_EQ(j["rate_hz"], 199.5);
  EXPECT_EQ(j["sequence_restarts"], 4);
  EXPECT_EQ(j["wire"], json({{"bytes", 10}, {"frames", 11}, {"crc_errors", 12}, {"dropped_bytes", 13}}));
  EXPECT_EQ(j["recording"]["file"], "rec-1.csv");  // the name only: the page never sees a path
  EXPECT_EQ(j["recording"]["rows"], 77);
  EXPECT_EQ(j["stream"], json({{"clients", 2}, {"dropped", 5}, {"frames", 99}}));
  EXPECT_EQ(j["sensor_delay"], "4.8 ms, DLPF_CFG 3 (gyro 42 Hz, 4.8 ms)");
  EXPECT_EQ(j["load"], 0.25);
  EXPECT_EQ(j["estimators"][0]["params"]["beta"], 0.1);
  EXPECT_EQ(j["estimators"][1]["name"], "vqf");
  EXPECT_EQ(j["replay"], json({{"paused", true}, {"speed", 2.0}, {"position_s", 1.5}, {"duration_s", 10.0}}));
  EXPECT_TRUE(json::parse(status_json(example_status(false)))["replay"].is_null());
}

TEST(StreamContract, SchemaCheckCatchesDrift) {
  const json good = json::parse(status_json(example_status(true)));
  json added = good;
  added["wire"]["parity_errors"] = 0;
  const auto a = schema().errors(added, "Status");
  ASSERT_EQ(a.size(), 1u);
  EXPECT_EQ(a[0], "Status.wire: 'parity_errors' is not in the schema");
  json dropped = good;
  dropped.erase("sensor_delay");
  const auto d = schema().errors(dropped, "Status");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0], "Status: 'sensor_delay' is missing");
  json retyped = good;
  retyped["recording"]["active"] = 1;
  EXPECT_EQ(schema().errors(retyped, "Status").size(), 1u);
  json fractional = good;
  fractional["samples"] = 12.5;  // a counter is an integer
  EXPECT_EQ(schema().errors(fractional, "Status").size(), 1u);
}

// q for a rotation by `deg` about a unit axis.
Quatd about(double x, double y, double z, double deg) {
  const double h = deg * M_PI / 360.0;
  return {std::cos(h), x * std::sin(h), y * std::sin(h), z * std::sin(h)};
}

ProcessedSample sample(double t, std::uint32_t seq, const Quatd& q, bool truth) {
  ProcessedSample p;
  p.raw.imu.time_s = t;
  p.raw.imu.sequence = seq;
  p.raw.imu.acc_sensor_mps2 = {0.1234567, -9.80665, 3.0};
  p.raw.imu.gyr_sensor_radps = {0.01, 0.02, -0.03};
  p.corrected = p.raw.imu;
  if (truth) p.raw.truth_q_earth_sensor = q;
  p.q_earth_sensor[0] = q;
  p.q_earth_sensor[1] = Quatd::identity();
  p.diag[0].gyr_bias_radps = {0.01F, -0.02F, 0.0F};
  p.diag[0].acc_norm_rel_error = 0.125F;
  p.diag[0].rest = seq % 2 == 1;
  p.diag[1].status = seq % 2 == 0 ? est::UpdateStatus::AccRejected : est::UpdateStatus::Ok;
  p.estimators = 2;
  return p;
}

TEST(StreamContract, FrameFollowsTheSchema) {
  // Five hours into a run at 1 kHz: time stamps above 10^4 s, sequence numbers above 10^7. The middle
  // sample has no reference (NaN: null in the columns), none has a temperature.
  const std::vector<ProcessedSample> samples = {sample(18000.001234, 18000001, about(0, 0, 1, 30), true),
                                                sample(18000.002234, 18000002, about(1, 0, 0, 20), false),
                                                sample(18000.003234, 4000000000U, about(0, 1, 0, 10), true)};
  const std::vector<std::pair<int, std::string>> est = {{3, "madgwick"}, {4, "vqf"}};
  const std::vector<EstimatorCounters> counters = {{3000, 1, 2, 4, 3}, {3000, 0, 0, 0, 40}};
  FrameContent f{7, samples, est, 1.7e12, 4.5, counters};
  const json j = json::parse(frame_json(f, example_status(true)));
  EXPECT_EQ(joined(schema().errors(j, "Frame")), "") << j.dump(2).substr(0, 2000);
  EXPECT_EQ(j["frame"], 7);
  EXPECT_EQ(j["n"], 3);
  EXPECT_EQ(j["status"], json::parse(status_json(example_status(true))));  // one status shape

  // µs time stamps and exact sequence numbers (six significant digits would give 18000.0 and 1.8e7).
  EXPECT_NEAR(j["t"][0].get<double>(), 18000.001234, 0.5e-6);
  EXPECT_NEAR(j["t"][2].get<double>() - j["t"][1].get<double>(), 1e-3, 1e-6);
  EXPECT_EQ(j["seq"][1].get<std::uint64_t>(), 18000002u);
  EXPECT_EQ(j["seq"][2].get<std::uint64_t>(), 4000000000u);
  EXPECT_NEAR(j["acc"][0][0].get<double>(), 0.1234567, 1e-6);
  EXPECT_TRUE(j["temp"][0].is_null());

  // Euler ZYX: a rotation about z is yaw, about x roll, about y pitch.
  const auto& m = j["est"][0];
  EXPECT_EQ(m["id"], 3);
  EXPECT_NEAR(m["yaw"][0].get<double>(), 30.0, 1e-4);
  EXPECT_NEAR(m["roll"][0].get<double>(), 0.0, 1e-4);
  EXPECT_NEAR(m["roll"][1].get<double>(), 20.0, 1e-4);
  EXPECT_NEAR(m["pitch"][2].get<double>(), 10.0, 1e-4);
  EXPECT_NEAR(m["q"][0].get<double>(), std::cos(5.0 * M_PI / 180.0), 1e-6);
  EXPECT_NEAR(j["est"][1]["yaw"][2].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(j["truth"]["yaw"][0].get<double>(), 30.0, 1e-4);
  EXPECT_TRUE(j["truth"]["roll"][1].is_null());
  EXPECT_NEAR(j["truth"]["q"][2].get<double>(), std::sin(5.0 * M_PI / 180.0), 1e-6);

  // The diagnostics: per sample the bias (rad/s, x y z), |a|'s relative error, the rest and
  // rejection flags as 0/1; the counters once.
  EXPECT_EQ(m["gyr_bias"].size(), 3u);
  EXPECT_NEAR(m["gyr_bias"][0][2].get<double>(), 0.01, 1e-8);
  EXPECT_NEAR(m["gyr_bias"][1][0].get<double>(), -0.02, 1e-8);
  EXPECT_EQ(m["gyr_bias"][2], json({0, 0, 0}));
  EXPECT_EQ(m["acc_norm_rel_error"], json({0.125, 0.125, 0.125}));
  EXPECT_EQ(m["rest"], json({1, 0, 0}));  // sequence 18000001 odd, the others even
  EXPECT_EQ(m["acc_rejected"], json({0, 0, 0}));
  EXPECT_EQ(j["est"][1]["acc_rejected"], json({0, 1, 1}));
  EXPECT_EQ(m["counters"], json({{"samples", 3000},
                                 {"skipped_nonfinite", 1},
                                 {"skipped_dt", 2},
                                 {"skipped_range", 4},
                                 {"acc_rejected", 3}}));
  EXPECT_EQ(j["est"][1]["counters"]["acc_rejected"], 40);
}

TEST(StreamContract, AnEmptyFrameFollowsTheSchema) {
  const std::vector<std::pair<int, std::string>> est = {{1, "madgwick"}};
  FrameContent f{1, {}, est, 1.7e12, 0.0, {}};
  const json j = json::parse(frame_json(f, example_status(false)));
  EXPECT_EQ(joined(schema().errors(j, "Frame")), "") << j.dump(2);
  EXPECT_FALSE(j["est"][0].contains("q"));         // no sample: no orientation after it
  EXPECT_TRUE(j["est"][0]["counters"].is_null());  // none given: unknown, not zero
  EXPECT_EQ(j["est"][0]["rest"], json::array());
  EXPECT_FALSE(j.contains("truth"));
}

}  // namespace
}  // namespace imulab::host
