// The one road's rules and its batch runner: the dt rule and the gap rule on hand-made streams, the
// batch road against the plain reference loop (run_estimator), bit for bit, and a CSV streamed in
// small chunks against the same file read whole, with errors naming the file's own line.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/csv_chunks.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/io/stream_clock.hpp"
#include "imulab/pipeline/sinks.hpp"
#include "imulab/pipeline/source.hpp"
#include "imulab/pipeline/stages.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::host {
namespace {

Recording sim_recording(double duration_s, double rate_hz = 200.0) {
  sim::ScenarioOptions so;
  so.duration_s = duration_s;
  sim::SimConfig cfg;
  cfg.rate_hz = rate_hz;
  cfg.seed = 11;
  return sim::simulate(sim::builtin_scenario("random-motion", so), sim::named_model("mpu6050"), cfg);
}

TEST(StepClock, FirstStepIsTheNominalOneOrZeroWithoutARate) {
  StepClock with(200.0);
  EXPECT_DOUBLE_EQ(with.step(5.0), 0.005);
  EXPECT_DOUBLE_EQ(with.step(5.004), 5.004 - 5.0);
  StepClock without;
  EXPECT_EQ(without.step(5.0), 0.0);  // estimators skip it and start on the next sample
  EXPECT_DOUBLE_EQ(without.step(5.01), 5.01 - 5.0);
  EXPECT_EQ(without.time_gaps(), 0U);  // no nominal step: nothing to call a gap
}

TEST(StepClock, AGapIsAStepAboveThreeNominalStepsOrNotPositive) {
  StepClock c(100.0);  // nominal 10 ms
  c.step(0.0);
  c.step(0.01);
  c.step(0.0399);  // 2.99 steps: no gap
  EXPECT_EQ(c.time_gaps(), 0U);
  c.step(0.0701);  // 3.02 steps
  EXPECT_EQ(c.time_gaps(), 1U);
  c.step(0.0701);  // zero step
  c.step(0.05);    // backwards
  EXPECT_EQ(c.time_gaps(), 3U);
  EXPECT_TRUE(std::isnan(c.step(NAN)));  // passed on: the estimator refuses and counts it
}

TEST(SequenceCounter, CountsLossesWrapsWithoutAGapAndTellsRestarts) {
  SequenceCounter s;
  for (std::uint32_t q : {10U, 11U, 14U, 15U}) s.add(q);  // 12, 13 lost
  EXPECT_EQ(s.gaps(), 1U);
  EXPECT_EQ(s.lost(), 2U);
  SequenceCounter w;
  for (std::uint32_t q : {0xFFFFFFFEU, 0xFFFFFFFFU, 0U, 1U}) w.add(q);  // the 32-bit wrap
  EXPECT_EQ(w.gaps(), 0U);
  EXPECT_EQ(w.lost(), 0U);
  EXPECT_EQ(w.restarts(), 0U);
  SequenceCounter r;
  for (std::uint32_t q : {500U, 501U, 3U, 4U}) r.add(q);  // the device restarted its counter
  EXPECT_EQ(r.restarts(), 1U);
  EXPECT_EQ(r.lost(), 0U);  // a restart is no loss of 2³² − 498 samples
}

TEST(Stages, TheBatchRoadEqualsThePlainLoopBitForBit) {
  const Recording rec = sim_recording(8.0);
  auto reference = make_estimator(kDefaultEstimator);
  const std::vector<Quatd> expected = run_estimator(*reference, rec);

  RecordingSource source(rec);
  Stages stages(source);
  auto est = make_estimator(kDefaultEstimator);
  OrientationCollector q;
  AnyEstimator* estimators[] = {est.get()};
  SampleSink* sinks[] = {&q};
  const StreamCounters c = run_to_end(source, stages, estimators, sinks, 1000);
  ASSERT_EQ(q.orientations().size(), rec.size());
  EXPECT_EQ(c.samples, rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    ASSERT_EQ(q.orientations()[i].w, expected[i].w) << i;
    ASSERT_EQ(q.orientations()[i].x, expected[i].x) << i;
    ASSERT_EQ(q.orientations()[i].y, expected[i].y) << i;
    ASSERT_EQ(q.orientations()[i].z, expected[i].z) << i;
  }
}

// Every processed sample carries what each estimator said about it: the update's status (an
// accelerometer sample that cannot be gravity rejected, a NaN skipped), the acceleration's relative
// error from g, and the counters after it.
TEST(Stages, EachSampleCarriesItsEstimatorsDiagnostics) {
  constexpr double g = 9.80665;
  std::vector<SourceSample> in(6);
  for (std::size_t i = 0; i < in.size(); ++i) {
    in[i].imu.time_s = 0.005 * static_cast<double>(i);
    in[i].imu.sequence = static_cast<std::uint32_t>(i);
    in[i].imu.acc_sensor_mps2 = {0.0, 0.0, g};
  }
  in[2].imu.acc_sensor_mps2 = {0.0, 0.0, 0.0};  // free fall: no direction of gravity
  in[3].imu.acc_sensor_mps2 = {0.0, 0.0, 1.25 * g};
  in[4].imu.gyr_sensor_radps = {NAN, 0.0, 0.0};
  Stages stages(200.0);
  auto madgwick = make_estimator("madgwick");
  auto eskf = make_estimator("eskf");
  AnyEstimator* estimators[] = {madgwick.get(), eskf.get()};
  std::vector<ProcessedSample> out;
  stages.process(in, estimators, out);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t k = 0; k < 2; ++k) {
    SCOPED_TRACE(k);
    EXPECT_FALSE(out[1].diag[k].acc_rejected());
    EXPECT_TRUE(out[2].diag[k].acc_rejected());
    EXPECT_EQ(out[2].diag[k].acc_norm_rel_error, 1.0F);  // | 0 − g | / g
    EXPECT_FALSE(out[3].diag[k].acc_rejected());
    EXPECT_NEAR(out[3].diag[k].acc_norm_rel_error, 0.25F, 1e-6F);  // float: 2⁻²⁴ relative
    EXPECT_EQ(out[4].diag[k].status, est::UpdateStatus::SkippedNonFinite);
    EXPECT_EQ(out[5].diag[k].status, est::UpdateStatus::Ok);
    EXPECT_EQ(out[5].diag[k].acc_norm_rel_error, 0.0F);
    const EstimatorCounters c = counters_of(*estimators[k]);
    EXPECT_EQ(c.samples, 6U);
    EXPECT_EQ(c.acc_rejected, 1U);
    EXPECT_EQ(c.skipped_nonfinite, 1U);
    EXPECT_EQ(c.skipped_dt, 0U);
  }
}

// On a board at rest the error-state filter's bias estimate, carried sample by sample, goes to the
// simulated chip's gyro offset (the mean of the measured rate less the true one: bias, its
// temperature part and the g-sensitivity, all of what the filter can see), and its rest flag is set
// once the conditions have held for rest_min.
TEST(Stages, AtRestTheEskfsBiasGoesToTheChipsAndItsRestFlagIsSet) {
  sim::ScenarioOptions so;
  so.duration_s = 30.0;
  sim::SimConfig cfg;
  cfg.rate_hz = 200.0;
  cfg.seed = 5;
  cfg.earth_rate = false;
  const Recording rec =
      sim::simulate(sim::builtin_scenario("static-tilt", so), sim::named_model("mpu6050"), cfg);
  const auto column = [&](const std::string& name) -> const std::vector<double>& {
    for (const auto& e : rec.extra)
      if (e.name == name) return e.values;
    throw std::runtime_error("no column " + name);
  };
  Vec3d offset = Vec3d::Zero();
  for (int a = 0; a < 3; ++a) {
    const auto& truth = column(fmt::format("true_gyr_{}_radps", "xyz"[a]));
    for (std::size_t i = 0; i < rec.size(); ++i) offset[a] += rec.samples[i].gyr_sensor_radps[a] - truth[i];
  }
  offset /= static_cast<double>(rec.size());

  RecordingSource source(rec);
  Stages stages(source);
  // The MPU6050's zero-rate offset (up to ±20 °/s) is above the rest detector's default threshold:
  // a board that was never calibrated is only still "at rest" with a threshold above its offset.
  const double th = 4.0 * offset.norm();
  auto eskf = make_estimator("eskf", std::vector<ParamValue>{{"rest_th_gyr", th}});
  AnyEstimator* estimators[] = {eskf.get()};
  std::vector<ProcessedSample> all;
  CallbackSink keep([&](std::span<const ProcessedSample> s) { all.insert(all.end(), s.begin(), s.end()); });
  SampleSink* sinks[] = {&keep};
  run_to_end(source, stages, estimators, sinks);
  ASSERT_EQ(all.size(), rec.size());

  // One LSB of the ±250 °/s range (1/131 °/s): the sensor's resolution, far below the offset itself.
  const double lsb = 1.0 / 131.0 * M_PI / 180.0;
  ASSERT_GT(offset.norm(), 10.0 * lsb);
  ASSERT_LE(offset.norm(), 0.25 * th);
  const auto bias = [&](std::size_t i) {
    const auto& b = all[i].diag[0].gyr_bias_radps;
    return Vec3d(static_cast<double>(b[0]), static_cast<double>(b[1]), static_cast<double>(b[2]));
  };
  EXPECT_EQ(bias(0), Vec3d::Zero());  // it starts without one
  // From all of the offset at the start to within 1 % of it after 28 s of rest (the filter is still
  // converging: 0.45 % here), and in every axis on the right side.
  const Vec3d last = bias(all.size() - 1);
  EXPECT_LT((last - offset).norm(), 0.01 * offset.norm()) << last.transpose() << " vs " << offset.transpose();
  EXPECT_LT((last - offset).norm(), 0.1 * (bias(all.size() / 4) - offset).norm() + 5.0 * lsb);

  double rest_min = 0.0;
  for (const auto& p : eskf->params())
    if (p.name == "rest_min") rest_min = p.value;
  ASSERT_GT(rest_min, 0.0);
  std::size_t first_rest = all.size();
  for (std::size_t i = 0; i < all.size() && first_rest == all.size(); ++i)
    if (all[i].diag[0].rest) first_rest = i;
  ASSERT_LT(first_rest, all.size()) << "no rest detected on a board at rest";
  // The conditions hold from the first sample on (the detector's low-passes start at it), so rest
  // begins rest_min after it, to one step; and stays.
  EXPECT_NEAR(all[first_rest].raw.imu.time_s - all[0].raw.imu.time_s, rest_min, 1.5 / cfg.rate_hz);
  for (std::size_t i = first_rest; i < all.size(); ++i) ASSERT_TRUE(all[i].diag[0].rest) << i;
  for (std::size_t i = 0; i < all.size(); ++i) ASSERT_FALSE(all[i].diag[0].acc_rejected()) << i;
}

TEST(Stages, TheStreamedErrorMetricsAreTheBenchmarksOnTheWholeTrial) {
  Recording rec = sim_recording(6.0);
  rec.movement.assign(rec.size(), 1);
  for (std::size_t i = 0; i < rec.size() / 3; ++i) rec.movement[i] = 0;  // a rest phase left out
  auto reference = make_estimator("madgwick");
  const TrialErrors want =
      broad_errors(run_estimator(*reference, rec), rec.truth_q_earth_sensor, rec.movement);

  RecordingSource source(rec);
  Stages stages(source);
  auto est = make_estimator("madgwick");
  BroadErrorSink errors;
  AnyEstimator* estimators[] = {est.get()};
  SampleSink* sinks[] = {&errors};
  run_to_end(source, stages, estimators, sinks, 333);
  EXPECT_EQ(errors.samples(), want.samples);
  EXPECT_EQ(errors.inclination_deg(), want.inclination_deg);  // same sums in the same order
  EXPECT_EQ(errors.heading_deg(), want.heading_deg);
  EXPECT_EQ(errors.total_deg(), want.total_deg);
}

TEST(CsvChunkReader, SmallChunksGiveTheWholeFilesSamples) {
  const Recording rec = sim_recording(5.0);
  const auto path = std::filesystem::temp_directory_path() / "imulab_chunks.csv";
  write_csv(path.string(), rec);
  const Recording whole = read_csv(path.string());
  CsvChunkReader reader(path.string(), {}, 4096);  // ~30 rows a chunk
  Recording chunk;
  std::size_t n = 0, chunks = 0;
  while (reader.next(chunk)) {
    ++chunks;
    for (std::size_t i = 0; i < chunk.size(); ++i, ++n) {
      ASSERT_LT(n, whole.size());
      ASSERT_EQ(chunk.samples[i].time_s, whole.samples[n].time_s) << n;
      ASSERT_EQ(chunk.samples[i].sequence, whole.samples[n].sequence) << n;
      ASSERT_EQ(chunk.samples[i].acc_sensor_mps2, whole.samples[n].acc_sensor_mps2) << n;
      ASSERT_EQ(chunk.samples[i].gyr_sensor_radps, whole.samples[n].gyr_sensor_radps) << n;
      ASSERT_EQ(chunk.truth_q_earth_sensor[i].w, whole.truth_q_earth_sensor[n].w) << n;
    }
  }
  EXPECT_EQ(n, whole.size());
  EXPECT_GT(chunks, 10U);
  EXPECT_EQ(reader.metadata().get("sample_rate_hz"), whole.meta.get("sample_rate_hz"));
  std::filesystem::remove(path);
}

TEST(CsvChunkReader, AnErrorInALaterChunkNamesTheFilesLine) {
  const auto path = std::filesystem::temp_directory_path() / "imulab_chunks_bad.csv";
  {
    std::ofstream f(path);
    f << "# sensor: MPU6050\ntime_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n";
    for (int i = 0; i < 2000; ++i) f << i * 0.005 << ",0,0,9.8,0,0," << (i == 1500 ? "abc" : "0") << "\n";
  }
  CsvChunkReader reader(path.string(), {}, 4096);
  Recording chunk;
  try {
    while (reader.next(chunk)) {
    }
    FAIL() << "the bad value was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().line, 2U + 1500U + 1U) << e.what();  // 2 prologue lines, then row 1500
    EXPECT_EQ(e.where().value, "abc") << e.what();
  }
  std::filesystem::remove(path);
}

// Whether an unknown column holds text is the file's first row's say: a column of a note and then
// numbers stays skipped in every chunk, and one of numbers that later holds text is refused by the
// chunks as by the whole file (each chunk used to decide on its own first row: columns that came and
// went between chunks; found by the csv fuzz target).
TEST(CsvChunkReader, EveryChunkSkipsTheTextColumnsOfTheFilesFirstRow) {
  const auto path = std::filesystem::temp_directory_path() / "imulab_chunks_text.csv";
  auto write = [&](const char* first_note, const char* later_note) {
    std::ofstream f(path);
    f << "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,note\n";
    for (int i = 0; i < 2000; ++i)
      f << i * 0.005 << ",0,0,9.8,0,0,0," << (i == 0 ? first_note : later_note) << "\n";
  };
  write("start", "7");
  const Recording whole = read_csv(path.string());
  ASSERT_TRUE(whole.extra.empty());
  ASSERT_EQ(whole.meta.get("csv_skipped_text_columns"), "note");
  CsvChunkReader reader(path.string(), {}, 4096);
  Recording chunk;
  std::size_t n = 0, chunks = 0;
  while (reader.next(chunk)) {
    ++chunks;
    EXPECT_TRUE(chunk.extra.empty()) << "chunk " << chunks;
    EXPECT_EQ(chunk.meta.get("csv_skipped_text_columns"), "note") << "chunk " << chunks;
    n += chunk.size();
  }
  EXPECT_EQ(n, 2000U);
  EXPECT_GT(chunks, 10U);

  write("7", "later");
  EXPECT_THROW((void)read_csv(path.string()), InputError);
  CsvChunkReader numbers(path.string(), {}, 4096);
  try {
    while (numbers.next(chunk)) {
    }
    FAIL() << "text in a column of numbers was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().line, 3U) << e.what();  // the header, the first row, then the first text
    EXPECT_EQ(e.where().value, "later") << e.what();
  }
  std::filesystem::remove(path);
}

TEST(CsvChunkReader, ARateGivenTimeContinuesAcrossChunks) {
  const auto path = std::filesystem::temp_directory_path() / "imulab_chunks_rate.csv";
  {
    std::ofstream f(path);
    f << "ax,ay,az,gx,gy,gz\n";
    for (int i = 0; i < 3000; ++i) f << "0,0,16384,0,0," << i % 7 << "\n";
  }
  CsvReadOptions o;
  o.rate_hz = 250.0;
  for (const char* col : {"acc_x=ax:lsb2g", "acc_y=ay:lsb2g", "acc_z=az:lsb2g", "gyr_x=gx:lsb250dps",
                          "gyr_y=gy:lsb250dps", "gyr_z=gz:lsb250dps"})
    o.mappings.push_back(parse_column_mapping(col));
  const Recording whole = read_csv(path.string(), o);
  CsvChunkReader reader(path.string(), o, 4096);
  Recording chunk;
  std::size_t n = 0;
  while (reader.next(chunk))
    for (const auto& s : chunk.samples) ASSERT_EQ(s.time_s, whole.samples[n++].time_s) << n;
  EXPECT_EQ(n, 3000U);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace imulab::host
