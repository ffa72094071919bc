// The live pipeline: a replayed simulated recording gives bit for bit what the batch path gives
// (same dt rule, same estimator), every sample reaches the recorder and the sinks, a live parameter
// change does not make the orientation jump, the stream hub drops for a stalled client without
// slowing the others, and the simulated board keeps real-time pace.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/estimators/sensor_delay.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/pipeline/pipeline.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::host {
namespace {

using namespace std::chrono_literals;

Recording sim_recording(double duration_s, double rate_hz = 200.0, int dlpf_cfg = 0) {
  sim::ScenarioOptions so;
  so.duration_s = duration_s;
  sim::SimConfig cfg;
  cfg.rate_hz = rate_hz;
  cfg.seed = 7;
  cfg.dlpf_cfg = dlpf_cfg;
  return sim::simulate(sim::builtin_scenario("random-motion", so), sim::named_model("mpu6050"), cfg);
}

// Collects what the pipeline hands its sinks.
class Collect final : public SampleSink {
 public:
  void on_samples(std::span<const ProcessedSample> s) override {
    std::lock_guard lock(mutex);
    samples.insert(samples.end(), s.begin(), s.end());
  }
  std::size_t size() {
    std::lock_guard lock(mutex);
    return samples.size();
  }
  std::mutex mutex;
  std::vector<ProcessedSample> samples;
};

void wait_for(const std::function<bool()>& done, std::chrono::seconds limit = 20s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!done() && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(5ms);
}

double angle_deg(const Quatd& a, const Quatd& b) {
  const double d = std::abs(a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z);
  return 2.0 * std::acos(std::min(1.0, d)) * 180.0 / M_PI;
}

TEST(Pipeline, ReplayEqualsTheBatchPathBitForBit) {
  const Recording rec = sim_recording(10.0);
  auto batch_est = make_estimator(kDefaultEstimator);
  const std::vector<Quatd> expected = run_estimator(*batch_est, rec);

  Pipeline p;
  auto sink = std::make_shared<Collect>();
  p.add_sink(sink);
  p.set_source(std::make_unique<ReplaySource>(rec, 1000.0));
  p.start();
  wait_for([&] { return sink->size() >= rec.size() && !p.status().running; });
  const PipelineStatus st = p.status();
  p.stop();
  ASSERT_EQ(sink->size(), rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    const auto& s = sink->samples[i];
    ASSERT_EQ(s.estimators, 1U);
    ASSERT_EQ(s.raw.imu.sequence, rec.samples[i].sequence) << i;
    ASSERT_EQ(s.q_earth_sensor[0].w, expected[i].w) << i;
    ASSERT_EQ(s.q_earth_sensor[0].x, expected[i].x) << i;
    ASSERT_EQ(s.q_earth_sensor[0].y, expected[i].y) << i;
    ASSERT_EQ(s.q_earth_sensor[0].z, expected[i].z) << i;
    ASSERT_TRUE(s.raw.has_truth());
  }
  EXPECT_EQ(st.samples, rec.size());
  EXPECT_EQ(st.sequence_gaps, 0U);
  EXPECT_FALSE(st.running);  // the replay has ended
  EXPECT_EQ(st.last_error, "the source has ended");
}

TEST(Pipeline, RecordsEverySampleAsALogTheReaderAccepts) {
  const Recording rec = sim_recording(5.0);
  const auto path = std::filesystem::temp_directory_path() / "imulab_pipeline_rec.csv";
  Pipeline p;
  auto replay = std::make_unique<ReplaySource>(rec, 1000.0);
  replay->set_paused(true);
  p.set_source(std::move(replay));
  p.start_recording(path.string());
  p.start();
  p.with_source([](Source& s) { s.playback()->set_paused(false); });
  wait_for([&] { return p.status().samples >= rec.size(); });
  EXPECT_EQ(p.stop_recording(), path.string());
  p.stop();
  const Recording back = read_csv(path.string());
  ASSERT_EQ(back.size(), rec.size());
  for (std::size_t i = 0; i < rec.size(); i += 97) {
    EXPECT_EQ(back.samples[i].sequence, rec.samples[i].sequence);
    EXPECT_DOUBLE_EQ(back.samples[i].time_s, rec.samples[i].time_s);
    EXPECT_DOUBLE_EQ(back.samples[i].acc_sensor_mps2.z(), rec.samples[i].acc_sensor_mps2.z());
  }
  ASSERT_TRUE(back.has_truth());
  EXPECT_NEAR(angle_deg(back.truth_q_earth_sensor[100], rec.truth_q_earth_sensor[100]), 0.0, 1e-6);
  EXPECT_EQ(back.meta.get("calibration_applied").value_or(""), "none");
  std::filesystem::remove(path);
}

// A recording made through the pipeline carries every running estimator's output as columns, and
// they are what the estimator gives over the recorded raw samples: q bit for bit (doubles in shortest
// round-trip form), the diagnostics to the float they are kept in (bit for bit as floats).
TEST(Pipeline, RecordsTheEstimatorsOutputsAsColumnsEqualToARunOverTheRawSamples) {
  const Recording rec = sim_recording(5.0);
  const auto path = std::filesystem::temp_directory_path() / "imulab_pipeline_est_rec.csv";
  Pipeline p(PipelineOptions{30.0, {{"madgwick", {}}, {"eskf", {}}}});
  auto replay = std::make_unique<ReplaySource>(rec, 1000.0);
  replay->set_paused(true);
  p.set_source(std::move(replay));
  p.start_recording(path.string());
  p.start();
  p.with_source([](Source& s) { s.playback()->set_paused(false); });
  wait_for([&] { return p.status().samples >= rec.size(); });
  const std::vector<EstimatorSlot> slots = p.estimators();
  EXPECT_EQ(p.stop_recording(), path.string());
  p.stop();
  const Recording back = read_csv(path.string());
  std::filesystem::remove(path);
  ASSERT_EQ(back.size(), rec.size());
  ASSERT_EQ(slots.size(), 2U);
  const auto column = [&](const std::string& name) -> const std::vector<double>& {
    for (const auto& e : back.extra)
      if (e.name == name) return e.values;
    throw std::runtime_error("the recording has no column " + name);
  };
  for (const auto& slot : slots) {
    SCOPED_TRACE(slot.name);
    // The parameters the pipeline ran it with (the sensor's delay among them), as the file says.
    EXPECT_TRUE(back.meta.get(fmt::format("est{}_{}_params_at_start", slot.id, slot.name)).has_value());
    auto est = make_estimator(slot.name, slot.params);
    RecordingSource source(back);
    Stages stages(source);
    AnyEstimator* estimators[] = {est.get()};
    std::vector<ProcessedSample> again;
    CallbackSink keep(
        [&](std::span<const ProcessedSample> s) { again.insert(again.end(), s.begin(), s.end()); });
    SampleSink* sinks[] = {&keep};
    run_to_end(source, stages, estimators, sinks);
    ASSERT_EQ(again.size(), back.size());
    const std::string pre = fmt::format("est{}_{}_", slot.id, slot.name);
    const auto& qw = column(pre + "qw");
    const auto& qz = column(pre + "qz");
    const auto& bx = column(pre + "gyr_bias_x_radps");
    const auto& rest = column(pre + "rest");
    const auto& rejected = column(pre + "acc_rejected");
    const auto& err = column(pre + "acc_norm_rel_error");
    for (std::size_t i = 0; i < back.size(); ++i) {
      const ProcessedSample& s = again[i];
      ASSERT_EQ(qw[i], s.q_earth_sensor[0].w) << i;
      ASSERT_EQ(qz[i], s.q_earth_sensor[0].z) << i;
      ASSERT_EQ(static_cast<float>(bx[i]), s.diag[0].gyr_bias_radps[0]) << i;
      ASSERT_EQ(rest[i], s.diag[0].rest ? 1.0 : 0.0) << i;
      ASSERT_EQ(rejected[i], s.diag[0].acc_rejected() ? 1.0 : 0.0) << i;
      ASSERT_EQ(static_cast<float>(err[i]), s.diag[0].acc_norm_rel_error) << i;
    }
  }
  // The eskf estimates a bias, the madgwick none: the columns are not all zero by construction.
  const auto& eskf_bx = column(fmt::format("est{}_eskf_gyr_bias_x_radps", slots[1].id));
  EXPECT_NE(eskf_bx.back(), 0.0);
}

// The columns are those of the estimators running at the start: one removed during the recording
// has empty fields from then on, one added is not written.
TEST(Pipeline, ARecordedEstimatorRemovedLaterLeavesItsColumnsEmpty) {
  const Recording rec = sim_recording(4.0);
  const auto path = std::filesystem::temp_directory_path() / "imulab_pipeline_est_removed.csv";
  Pipeline p(PipelineOptions{30.0, {{"madgwick", {}}, {"mahony", {}}}});
  auto replay = std::make_unique<ReplaySource>(rec, 1.0);
  p.set_source(std::move(replay));
  p.start_recording(path.string());
  p.start();
  wait_for([&] { return p.status().samples >= 100; });
  const int mahony = p.estimators()[1].id;
  p.remove_estimator(mahony);
  const int added = p.add_estimator({"eskf", {}});
  wait_for([&] { return p.status().samples >= 300; });
  p.stop_recording();
  p.stop();
  const Recording back = read_csv(path.string());
  std::filesystem::remove(path);
  std::size_t filled = 0, empty = 0;
  bool madgwick_always = true;
  for (const auto& e : back.extra) {
    EXPECT_EQ(e.name.find(fmt::format("est{}_", added)), std::string::npos) << e.name;
    if (e.name == fmt::format("est{}_mahony_qw", mahony))
      for (double v : e.values) (std::isnan(v) ? empty : filled) += 1;
    if (e.name == fmt::format("est{}_madgwick_qw", mahony - 1))
      for (double v : e.values) madgwick_always = madgwick_always && !std::isnan(v);
  }
  EXPECT_GE(filled, 100U);
  EXPECT_GT(empty, 0U);
  EXPECT_EQ(filled + empty, back.size());
  EXPECT_TRUE(madgwick_always);
}

// A looped replay starts the stream again at each loop: time goes back to the recording's start, the
// estimators start afresh (the second pass gives bit for bit the first), and no gap or restart of
// the device's counter is counted.
TEST(Pipeline, ALoopedReplayStartsAgainWithoutAGap) {
  const Recording rec = sim_recording(2.0);  // 400 samples at 200 Hz
  Pipeline p;
  auto sink = std::make_shared<Collect>();
  p.add_sink(sink);
  p.set_source(std::make_unique<ReplaySource>(rec, 200.0, true));
  p.start();
  wait_for([&] { return sink->size() >= 2 * rec.size() + 10; });
  const PipelineStatus st = p.status();
  p.stop();
  ASSERT_GE(sink->size(), 2 * rec.size());
  const std::size_t n = rec.size();
  for (std::size_t i = 0; i < n; ++i) {
    const auto& a = sink->samples[i];
    const auto& b = sink->samples[n + i];
    ASSERT_EQ(b.raw.imu.time_s, a.raw.imu.time_s) << i;
    ASSERT_EQ(b.dt_s, a.dt_s) << i;
    ASSERT_EQ(b.q_earth_sensor[0].w, a.q_earth_sensor[0].w) << i;
    ASSERT_EQ(b.q_earth_sensor[0].x, a.q_earth_sensor[0].x) << i;
    ASSERT_EQ(b.q_earth_sensor[0].z, a.q_earth_sensor[0].z) << i;
  }
  EXPECT_EQ(st.time_gaps, 0U);
  EXPECT_EQ(st.sequence_gaps, 0U);
  EXPECT_EQ(st.lost_samples, 0U);
  EXPECT_EQ(st.sequence_restarts, 0U);
  EXPECT_GE(st.samples, 2 * n);  // the samples go on counting
}

// A seek starts the stream again where it lands: what follows is what the batch path gives over the
// recording from that sample on, as a stream of its own.
TEST(Pipeline, ASeekStartsTheStreamAgainWhereItLands) {
  const Recording rec = sim_recording(4.0);
  auto replay = std::make_unique<ReplaySource>(rec, 1000.0);
  replay->set_paused(true);
  Pipeline p;
  auto sink = std::make_shared<Collect>();
  p.add_sink(sink);
  p.set_source(std::move(replay));
  p.start();
  p.with_source([](Source& s) {
    s.playback()->set_position_s(2.5);
    s.playback()->set_paused(false);
  });
  const std::size_t from = 500;  // 2.5 s at 200 Hz from t = 0
  ASSERT_EQ(rec.samples[from].time_s - rec.samples[0].time_s, 2.5);
  wait_for([&] { return sink->size() >= rec.size() - from && !p.status().running; });
  p.stop();
  Recording tail = rec;
  tail.samples.erase(tail.samples.begin(), tail.samples.begin() + from);
  tail.truth_q_earth_sensor.clear();
  tail.truth_pos_m.clear();
  tail.extra.clear();
  auto est = make_estimator(kDefaultEstimator);
  const std::vector<Quatd> expected = run_estimator(*est, tail);
  ASSERT_EQ(sink->size(), tail.size());
  for (std::size_t i = 0; i < tail.size(); ++i) {
    ASSERT_EQ(sink->samples[i].raw.imu.sequence, tail.samples[i].sequence) << i;
    ASSERT_EQ(sink->samples[i].q_earth_sensor[0].w, expected[i].w) << i;
    ASSERT_EQ(sink->samples[i].q_earth_sensor[0].y, expected[i].y) << i;
  }
  EXPECT_EQ(p.status().time_gaps, 0U);
}

TEST(Pipeline, LiveParameterChangeDoesNotJump) {
  const Recording rec = sim_recording(20.0);
  Pipeline p;
  auto sink = std::make_shared<Collect>();
  p.add_sink(sink);
  p.set_source(std::make_unique<ReplaySource>(rec, 200.0));
  p.start();
  wait_for([&] { return sink->size() >= rec.size() / 2; });
  const auto slots = p.estimators();
  ASSERT_EQ(slots.size(), 1U);
  const ParamDesc& first = estimator_info(slots[0].name).params.at(0);
  const double value =
      first.default_value == first.max ? first.min : std::min(first.max, first.default_value * 2.0 + 0.01);
  p.set_estimator_param(slots[0].id, first.name, value);
  EXPECT_THROW(p.set_estimator_param(slots[0].id, first.name, first.max + 1.0 + std::abs(first.max)),
               std::invalid_argument);
  EXPECT_THROW(p.set_estimator_param(999, first.name, value), std::invalid_argument);
  wait_for([&] { return sink->size() >= rec.size(); });
  p.stop();
  ASSERT_EQ(sink->size(), rec.size());
  // The orientation moves at most what the motion turns it between two samples (random motion stays
  // well below 720 °/s, i.e. 3.6° per 5 ms sample) plus a correction step: a jump would exceed it.
  // From 2 s on: the first rest (at 1.5 s) measures the chip's turn-on bias and takes back, in one
  // step, the heading that bias turned until then.
  double worst = 0.0;
  for (std::size_t i = 400; i < sink->samples.size(); ++i)
    worst = std::max(worst,
                     angle_deg(sink->samples[i].q_earth_sensor[0], sink->samples[i - 1].q_earth_sensor[0]));
  EXPECT_LT(worst, 4.0);
  const auto after = p.estimators();
  EXPECT_EQ(after[0].params[0].value, value);
}

// Adding, switching and removing estimators while a replay runs leaves the first one alone: its output
// over the whole replay is bit for bit that of the same estimator run alone over the recording (it was
// never restarted), and its id and tuned parameter stay.
TEST(Pipeline, ChangingOneEstimatorLeavesTheOthersRunning) {
  const Recording rec = sim_recording(6.0);
  const std::vector<ParamValue> tuned{{"beta", 0.3}};
  auto alone = make_estimator("madgwick", tuned);
  const std::vector<Quatd> expected = run_estimator(*alone, rec);

  Pipeline p({30.0, {{"madgwick", tuned}, {"mahony", {}}}});
  const int first = p.estimators().at(0).id;
  const int second = p.estimators().at(1).id;
  auto sink = std::make_shared<Collect>();
  p.add_sink(sink);
  p.set_source(std::make_unique<ReplaySource>(rec, 4.0));
  p.start();
  wait_for([&] { return sink->size() >= rec.size() / 4; });
  const int added = p.add_estimator({"complementary", {}});
  wait_for([&] { return sink->size() >= rec.size() / 2; });
  const int switched = p.replace_estimator(second, {"eskf", {}});
  EXPECT_NE(switched, second);
  EXPECT_THROW(p.replace_estimator(999, {"eskf", {}}), std::invalid_argument);
  EXPECT_THROW(p.replace_estimator(first, {"no-such-filter", {}}), std::invalid_argument);
  wait_for([&] { return sink->size() >= 3 * rec.size() / 4; });
  p.remove_estimator(added);
  EXPECT_THROW(p.remove_estimator(added), std::invalid_argument);
  wait_for([&] { return sink->size() >= rec.size() && !p.status().running; });
  const auto slots = p.estimators();
  p.stop();
  ASSERT_EQ(sink->size(), rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    const Quatd& q = sink->samples[i].q_earth_sensor[0];
    ASSERT_TRUE(q.w == expected[i].w && q.x == expected[i].x && q.y == expected[i].y && q.z == expected[i].z)
        << "sample " << i << " of " << rec.size();
  }
  ASSERT_EQ(slots.size(), 2U);
  EXPECT_EQ(slots[0].id, first);
  EXPECT_EQ(slots[1].id, switched);
  EXPECT_EQ(slots[1].name, "eskf");
  for (const auto& v : slots[0].params) {
    if (v.name == "beta") {
      EXPECT_EQ(v.value, 0.3);
    }
  }
}

// A source that stops sending (a paused replay here, a silent port or a stopped board alike) reads
// 0 Hz within a second and says for how long nothing has come: the rate used to stay at its last value.
TEST(Pipeline, ASilentSourceReadsZeroHertzAndSaysSinceWhen) {
  Pipeline p;
  p.set_source(std::make_unique<ReplaySource>(sim_recording(20.0), 1.0));
  p.start();
  wait_for([&] { return p.status().rate_hz > 150.0; });
  EXPECT_LT(p.status().idle_s, 0.5);
  p.with_source([](Source& s) { s.playback()->set_paused(true); });
  std::this_thread::sleep_for(1500ms);
  const PipelineStatus s = p.status();
  p.stop();
  EXPECT_EQ(s.rate_hz, 0.0);
  EXPECT_GT(s.idle_s, 1.2);
  EXPECT_LT(s.idle_s, 3.0);
}

TEST(Pipeline, RunsSeveralEstimatorsAndRejectsBadOnes) {
  Pipeline p;
  EXPECT_THROW(p.add_estimator({"no-such-filter", {}}), std::invalid_argument);
  EXPECT_THROW(p.replace_estimators({}), std::invalid_argument);
  const auto& all = list_estimators();
  std::vector<EstimatorSpec> specs;
  for (std::size_t i = 0; i < all.size() && i < kMaxEstimators; ++i) specs.push_back({all[i].name, {}});
  p.replace_estimators(specs);
  EXPECT_EQ(p.estimators().size(), specs.size());
  const Recording rec = sim_recording(3.0);
  auto sink = std::make_shared<Collect>();
  p.add_sink(sink);
  p.set_source(std::make_unique<ReplaySource>(rec, 1000.0));
  p.start();
  wait_for([&] { return sink->size() >= rec.size(); });
  p.stop();
  ASSERT_EQ(sink->size(), rec.size());
  for (std::size_t k = 0; k < specs.size(); ++k) {
    const Quatd q = sink->samples.back().q_earth_sensor[k];
    EXPECT_NEAR(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z, 1.0, 1e-6) << specs[k].name;
  }
}

double param_of(const Pipeline& p, std::size_t slot, std::string_view name) {
  const auto slots = p.estimators();  // a copy: the loop must not run over a temporary's member
  for (const auto& v : slots.at(slot).params)
    if (v.name == name) return v.value;
  return std::nan("");
}
double latency_of(const Pipeline& p, std::size_t slot) { return param_of(p, slot, "latency"); }

// A source just set is shown with nothing counted until it runs: the status used to name the new
// source beside the old one's sample count (the page then measured the new board's samples from
// the old count).
TEST(Pipeline, ASourceJustSetShowsNoneOfTheOldSourcesCounts) {
  const Recording rec = sim_recording(5.0);
  Pipeline p;
  p.set_source(std::make_unique<ReplaySource>(rec, 1000.0));
  p.start();
  wait_for([&] { return p.status().samples >= 1000; });
  p.with_source([](Source& s) { dynamic_cast<ReplaySource&>(s).set_paused(true); });
  auto next = std::make_unique<ReplaySource>(rec, 1.0);
  next->set_paused(true);
  const std::string described = next->describe();
  p.set_source(std::move(next));
  const PipelineStatus s = p.status();  // before or after the loop takes the new source over
  EXPECT_EQ(s.source_description, described);
  EXPECT_EQ(s.samples, 0U);
  EXPECT_EQ(s.sequence_gaps, 0U);
  p.stop();
}

// A source that states its DLPF setting (here the simulator's, as a board's device info does) gives
// every estimator with a `latency` that was not given one the gyro delay of that setting (register
// map rev. 4.2, register 26); a latency the user gave stays, before and after; a source that states
// none (DLPF_CFG 0's 256 Hz is above a 200 Hz board's Nyquist rate: the simulator does not apply it)
// puts the default back.
TEST(Pipeline, EstimatorsTakeTheDelayTheSourceStates) {
  Pipeline p({30.0, {{"eskf", {}}, {"eskf", {{"latency", 0.001}}}, {"mahony", {}}}});
  const auto delay_s = [](int cfg) { return mpu6050::kDlpf[std::size_t(cfg)].gyro_delay_ms * 1e-3; };
  p.set_source(std::make_unique<ReplaySource>(sim_recording(4.0, 200.0, 3), 1.0, true));
  p.start();
  wait_for([&] { return !p.status().sensor_delay.empty(); });
  EXPECT_NE(p.status().sensor_delay.find("DLPF_CFG 3"), std::string::npos) << p.status().sensor_delay;
  EXPECT_DOUBLE_EQ(latency_of(p, 0), delay_s(3));
  EXPECT_DOUBLE_EQ(latency_of(p, 1), 0.001);
  EXPECT_TRUE(std::isnan(latency_of(p, 2)));  // Mahony has none
  // An estimator added while the source runs starts with it; one the user sets keeps the value.
  const int added = p.add_estimator({"offline", {}});
  EXPECT_DOUBLE_EQ(latency_of(p, 3), delay_s(3));
  p.set_estimator_param(added, "latency", 0.0);
  p.set_source(std::make_unique<ReplaySource>(sim_recording(4.0, 200.0, 6), 1.0, true));
  wait_for([&] { return p.status().sensor_delay.find("DLPF_CFG 6") != std::string::npos; });
  EXPECT_DOUBLE_EQ(latency_of(p, 0), delay_s(6));
  EXPECT_DOUBLE_EQ(latency_of(p, 1), 0.001);
  EXPECT_DOUBLE_EQ(latency_of(p, 3), 0.0);
  p.set_source(std::make_unique<ReplaySource>(sim_recording(4.0, 200.0, 0), 1.0, true));
  wait_for([&] { return p.status().sensor_delay.empty(); });
  EXPECT_EQ(p.status().sensor_delay, "");
  EXPECT_DOUBLE_EQ(latency_of(p, 0), 0.0);
  EXPECT_DOUBLE_EQ(latency_of(p, 1), 0.001);
  p.stop();
}

// A simulated MPU-9250's log states the field it simulated against true north: the 9-D estimators
// head to true north with its declination (as `filter` does), unless the user set theirs.
TEST(Pipeline, EstimatorsTakeTheDeclinationOfTheFieldTheSourceStates) {
  Pipeline p({30.0, {{"eskf", {}}, {"eskf", {{"mag_declination", 0.1}}}, {"madgwick", {}}}});
  sim::SimConfig cfg;
  cfg.rate_hz = 100.0;
  const Recording tumble = sim::simulate(sim::builtin_scenario("mag-tumble", {.duration_s = 3.0}),
                                         sim::named_model("mpu9250-ideal"), cfg);
  const auto field = tumble.meta.get("mag_field_enu_uT");
  ASSERT_TRUE(field.has_value());
  const double d = *stated_declination(tumble.meta);
  EXPECT_NEAR(d * 180.0 / 3.141592653589793, -14.386, 0.001);  // the WMM dipole's at 50° N 10° E
  p.set_source(std::make_unique<ReplaySource>(tumble, 1.0, true));
  p.start();
  wait_for([&] { return param_of(p, 0, "mag_declination") != 0.0; });
  EXPECT_DOUBLE_EQ(param_of(p, 0, "mag_declination"), d);
  EXPECT_DOUBLE_EQ(param_of(p, 1, "mag_declination"), 0.1);
  EXPECT_TRUE(std::isnan(param_of(p, 2, "mag_declination")));                   // Madgwick has none
  p.set_source(std::make_unique<ReplaySource>(sim_recording(2.0), 1.0, true));  // an MPU6050: no field
  wait_for([&] { return param_of(p, 0, "mag_declination") == 0.0; });
  EXPECT_DOUBLE_EQ(param_of(p, 1, "mag_declination"), 0.1);
  p.stop();
}

TEST(StreamHub, StalledClientIsDroppedWithoutBlockingOthers) {
  StreamHub hub;
  auto stalled = hub.subscribe(8, 0.0);
  auto reader = hub.subscribe(8, 0.0);
  std::size_t got = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 1000; ++i) {
    hub.publish(std::make_shared<const std::string>(std::to_string(i)));
    while (auto m = reader->pop(0ms)) ++got;
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(got, 1000U);
  EXPECT_EQ(stalled->dropped(), 1000U - 8U);
  EXPECT_EQ(reader->dropped(), 0U);
  EXPECT_LT(elapsed, 1.0);  // 1000 publishes never waited on the stalled client
  EXPECT_EQ(hub.dropped_total(), 992U);
  // The stalled client still holds the newest 8.
  EXPECT_EQ(*stalled->pop(0ms), "992");
  hub.unsubscribe(stalled);
  EXPECT_EQ(hub.clients(), 1U);
  EXPECT_EQ(hub.dropped_total(), 992U);
}

// A stalled client held its 120 frames whatever their size: the bytes are bounded too, newest kept.
TEST(StreamHub, AStalledClientHoldsAtMostItsBytes) {
  StreamHub hub;
  auto stalled = hub.subscribe(120, 0.0);
  const std::size_t big = StreamClient::kMaxQueuedBytes / 3 + 1;  // two fit, three do not
  for (char c : {'a', 'b', 'c', 'd'}) hub.publish(std::make_shared<const std::string>(big, c));
  EXPECT_EQ(stalled->dropped(), 2U);
  EXPECT_EQ(stalled->pop(0ms)->front(), 'c');
  EXPECT_EQ(stalled->pop(0ms)->front(), 'd');
  EXPECT_EQ(stalled->pop(0ms), nullptr);
}

TEST(StreamHub, DecimatesToTheClientsRate) {
  StreamHub hub;
  auto slow = hub.subscribe(1000, 10.0);  // at most 10 messages per second
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < 500ms) {
    hub.publish(std::make_shared<const std::string>("x"));
    std::this_thread::sleep_for(2ms);
  }
  std::size_t got = 0;
  while (slow->pop(0ms)) ++got;
  EXPECT_GE(got, 4U);
  EXPECT_LE(got, 7U);  // 10/s over 0.5 s, with the 0.9 margin
}

TEST(SimulatedSource, KeepsRealTimePace) {
  SimulatedSource::Options o;
  o.duration_s = 60.0;
  o.config.rate_hz = 1000.0;
  SimulatedSource src(o);
  std::vector<SourceSample> out;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < 500ms) src.read(out, 10ms);
  // 0.5 s of wall time releases 0.5 s of samples at 1 kHz (±20 for the read granularity).
  EXPECT_NEAR(static_cast<double>(out.size()), 500.0, 20.0);
  for (std::size_t i = 1; i < out.size(); ++i) ASSERT_GT(out[i].imu.time_s, out[i - 1].imu.time_s);
}

TEST(ReplaySource, ValidatesSpeedAndPauses) {
  const Recording rec = sim_recording(2.0);
  ReplaySource r(rec, 1.0);
  EXPECT_THROW(r.set_speed(0.0), std::invalid_argument);
  EXPECT_THROW(r.set_speed(-1.0), std::invalid_argument);
  EXPECT_THROW(r.set_speed(NAN), std::invalid_argument);
  EXPECT_THROW(r.set_speed(5000.0), std::invalid_argument);
  r.set_paused(true);
  std::vector<SourceSample> out;
  for (int i = 0; i < 5; ++i) EXPECT_EQ(r.read(out, 10ms), ReadStatus::Ok);
  EXPECT_TRUE(out.empty());
  r.set_paused(false);
  r.set_speed(1000.0);
  while (r.read(out, 10ms) == ReadStatus::Ok) {
  }
  EXPECT_EQ(out.size(), rec.size());
  EXPECT_THROW(ReplaySource(Recording{}, 1.0), std::invalid_argument);
}

// A replay whose reader falls far behind (a slow machine, heavy estimators) loses no sample: it plays
// on from where it is. It used to drop every sample more than kMaxBacklogSamples behind its clock
// (under AddressSanitizer, 219 of 1400 in the pipeline test of several estimators).
TEST(ReplaySource, AReaderFarBehindGetsEverySampleInOrder) {
  const Recording rec = sim_recording(20.0);  // 4000 samples at 200 Hz: 20 ms at 1000×
  ReplaySource r(rec, 1000.0);
  std::vector<SourceSample> out, batch;
  for (ReadStatus st = ReadStatus::Ok; st == ReadStatus::Ok;) {
    batch.clear();
    st = r.read(batch, 10ms);
    out.insert(out.end(), batch.begin(), batch.end());
    std::this_thread::sleep_for(50ms);  // 50 ms at 1000× and 200 Hz: 10 000 samples behind
  }
  ASSERT_EQ(out.size(), rec.size());
  for (std::size_t i = 0; i < out.size(); ++i) ASSERT_EQ(out[i].imu.sequence, rec.samples[i].sequence) << i;
  EXPECT_EQ(r.counters().dropped_backlog, 0U);
}

// A seek goes to the first sample at or after the position and marks it as a new stream's first;
// a position that is not finite or outside the recording is refused, naming it.
TEST(ReplaySource, SeeksToAPositionWithinTheRecording) {
  const Recording rec = sim_recording(2.0);  // 200 Hz: a sample every 5 ms
  ReplaySource r(rec, 1000.0);
  const double d = r.duration_s();
  for (const double bad : {-0.001, d + 0.001, double(NAN), double(INFINITY)}) {
    try {
      r.set_position_s(bad);
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fmt::format("{}", bad)), std::string::npos) << e.what();
    }
  }
  r.set_position_s(1.2371);  // between two samples: the next one, 1.24 s
  EXPECT_NEAR(r.position_s(), 1.24, 1e-9);
  std::vector<SourceSample> out;
  r.read(out, 10ms);
  ASSERT_FALSE(out.empty());
  EXPECT_TRUE(out[0].restart);
  EXPECT_NEAR(out[0].imu.time_s - rec.samples[0].time_s, 1.24, 1e-9);
  for (std::size_t i = 1; i < out.size(); ++i) ASSERT_FALSE(out[i].restart) << i;
  r.set_position_s(d);  // the last sample
  EXPECT_NEAR(r.position_s(), d, 1e-12);
  r.set_position_s(0.0);
  EXPECT_EQ(r.position_s(), 0.0);
}

// A replay offers its playback controls through the Source interface, a live source offers none.
TEST(ReplaySource, OffersPlaybackThroughTheSourceInterface) {
  const Recording rec = sim_recording(2.0);
  ReplaySource r(rec, 2.0);
  Source& as_source = r;
  ASSERT_NE(as_source.playback(), nullptr);
  as_source.playback()->set_paused(true);
  EXPECT_TRUE(r.paused());
  EXPECT_EQ(as_source.playback()->speed(), 2.0);
  EXPECT_NEAR(as_source.playback()->duration_s(), rec.samples.back().time_s - rec.samples.front().time_s,
              1e-12);
  SimulatedSource sim({});
  EXPECT_EQ(static_cast<Source&>(sim).playback(), nullptr);
}

}  // namespace
}  // namespace imulab::host
