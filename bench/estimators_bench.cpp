// ns/sample of each estimator (per-sample update(), the core class itself, no type erasure) over the
// samples of the 22 BROAD trials loaded once; over 10 min of simulated random motion when
// ../shared/data/broad is absent. Targets: ≤ 25 ns for Complementary/Mahony/Madgwick, double;
// ≤ 130 ns for the best real-time estimator (eskf); ≤ 600 ns for the offline one. The authors'
// reference codes of Madgwick and Mahony run beside them, as the cost of the published arithmetic.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/core/estimators/complementary.hpp"
#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"
#include "imulab/core/estimators/madgwick.hpp"
#include "imulab/core/estimators/mahony.hpp"
#include "imulab/core/estimators/offline.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/hdf5/broad_hdf5.hpp"
#include "imulab/hdf5/log_io.hpp"
#include "imulab/sim/simulator.hpp"
#include "reference_ahrs.hpp"

namespace {

using namespace imulab;

struct Data {
  std::vector<ImuSampled> samples;
  std::vector<double> dt;
  std::string source;
};

const Data& data() {
  static const Data d = [] {
    Data out;
    std::vector<std::string> files;
    // $IMULAB_SHARED_DIR, else the shared/ folder beside the clone (this file is bench/ of the clone).
    const char* env = std::getenv("IMULAB_SHARED_DIR");
    const std::string dir =
        (env ? std::filesystem::path(env) : std::filesystem::path(__FILE__).parent_path() / "../../shared")
            .string() +
        "/data/broad";
    std::error_code ec;
    if (std::filesystem::is_directory(dir, ec))
      for (const auto& e : std::filesystem::directory_iterator(dir))
        if (host::is_hdf5_file(e.path().string())) files.push_back(e.path().string());
    std::vector<host::Recording> recs;
    if (files.empty()) {
      host::sim::SimConfig cfg;
      cfg.rate_hz = 285.7;
      recs.push_back(host::sim::simulate(host::sim::builtin_scenario("random-motion", {.duration_s = 600.0}),
                                         host::sim::named_model("mpu6050"), cfg));
      out.source = "simulated random motion";
    } else {
      for (const auto& f : files) recs.push_back(host::load_recording(f));
      out.source = std::to_string(files.size()) + " BROAD trials";
    }
    for (const auto& r : recs) {
      const auto dt = host::sample_steps(r);
      out.samples.insert(out.samples.end(), r.samples.begin(), r.samples.end());
      out.dt.insert(out.dt.end(), dt.begin(), dt.end());
    }
    // 6-D, as every verb without --mag gives the estimators (Stages::set_magnetometer): BROAD's trials
    // carry magnetometer readings, which would make eskf's a 9-D figure.
    for (auto& s : out.samples) s.mag_sensor_uT.setConstant(std::numeric_limits<double>::quiet_NaN());
    return out;
  }();
  return d;
}

template <typename S>
std::vector<ImuSample<S>> samples_as() {
  std::vector<ImuSample<S>> out;
  for (const auto& s : data().samples) {
    ImuSample<S> o;
    o.time_s = s.time_s;
    o.acc_sensor_mps2 = s.acc_sensor_mps2.cast<S>();
    o.gyr_sensor_radps = s.gyr_sensor_radps.cast<S>();
    out.push_back(o);
  }
  return out;
}

template <typename E>
void BM_Estimator(benchmark::State& state) {
  using S = typename E::ScalarType;
  static const std::vector<ImuSample<S>> samples = samples_as<S>();
  static const std::vector<S> dt = [] {
    std::vector<S> v;
    for (double x : data().dt) v.push_back(static_cast<S>(x));
    return v;
  }();
  std::int64_t n = 0;
  for (auto _ : state) {
    E e;
    for (std::size_t i = 0; i < samples.size(); ++i) e.update(samples[i], dt[i]);
    benchmark::DoNotOptimize(e.orientation());
    n += static_cast<std::int64_t>(samples.size());
  }
  state.SetItemsProcessed(n);
  state.SetLabel(data().source);
  state.counters["ns_per_sample"] =
      benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// The authors' reference codes (tests/support/reference_ahrs.hpp) on the same samples, at the
// estimators' defaults (Madgwick β = 0.1, Mahony Kp = 0.5, Ki = 0): what the published code costs on
// this machine, beside imulab's forms, which add the input checks and diagnostics.
template <typename R>
void BM_ReferenceCode(benchmark::State& state, R start) {
  const auto& d = data();
  std::int64_t n = 0;
  for (auto _ : state) {
    R r = start;
    for (std::size_t i = 0; i < d.samples.size(); ++i) {
      const auto& s = d.samples[i];
      r.update(s.gyr_sensor_radps.x(), s.gyr_sensor_radps.y(), s.gyr_sensor_radps.z(), s.acc_sensor_mps2.x(),
               s.acc_sensor_mps2.y(), s.acc_sensor_mps2.z(), d.dt[i]);
    }
    benchmark::DoNotOptimize(r.q0);
    n += static_cast<std::int64_t>(d.samples.size());
  }
  state.SetItemsProcessed(n);
  state.SetLabel(d.source);
  state.counters["ns_per_sample"] =
      benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// The host path the CLI uses (AnyEstimator::run, type-erased, double), for comparison.
void BM_AnyEstimatorRun(benchmark::State& state, const char* name) {
  const auto& d = data();
  std::vector<Quatd> q(d.samples.size());
  std::int64_t n = 0;
  for (auto _ : state) {
    auto e = host::make_estimator(name);
    e->run(d.samples, d.dt, q);
    benchmark::DoNotOptimize(q.data());
    n += static_cast<std::int64_t>(d.samples.size());
  }
  state.SetItemsProcessed(n);
  state.counters["ns_per_sample"] =
      benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

BENCHMARK(BM_Estimator<est::GyroIntegration<double>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::Complementary<double>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::Mahony<double>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::Madgwick<double>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::Complementary<float>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::Mahony<float>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::Madgwick<float>>)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ReferenceCode, MahonyAHRS_c, imulab::test::MahonyC{2 * 0.5, 0.0})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ReferenceCode, MadgwickAHRS_c, imulab::test::MadgwickC{0.1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::ErrorStateKf<double>>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Estimator<est::ErrorStateKf<float>>)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AnyEstimatorRun, madgwick, "madgwick")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AnyEstimatorRun, eskf, "eskf")->Unit(benchmark::kMillisecond);
// The offline smoother through the host path (forward pass with step records, RTS backward, per-sample fill,
// its storage included).
BENCHMARK_CAPTURE(BM_AnyEstimatorRun, offline, "offline")->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
