// Speed of the raw-log CSV reader. Without arguments: Google Benchmark on a 60 s, 1 kHz log (in memory
// and from a file in /tmp). Modes for scripts/bench-csv-vs-pandas:
//   csv_read_bench --generate FILE [--seconds S] [--rate HZ]   writes a raw log (fixed seed)
//   csv_read_bench --read FILE [--repeat N] [--threads N] [--into samples|columns]
//                                                              times read_csv (samples, the default) or
//                                                              read_csv_columns (Python's read), MB/s
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

#include "imulab/core/mpu6050.hpp"
#include "imulab/io/csv_log.hpp"

namespace {

using imulab::host::Recording;

// A board lying still-ish, tilted a little, with sensor noise, quantised to MPU6050 LSBs (±2 g,
// ±250 °/s) and converted to SI as the driver would: the numbers have the digits a real log has.
Recording generate(double seconds, double rate_hz) {
  namespace m = imulab::mpu6050;
  const auto n = static_cast<std::size_t>(seconds * rate_hz);
  Recording r;
  r.meta.set("sensor", "MPU6050");
  r.meta.set("sample_rate_hz", std::to_string(rate_hz));
  r.meta.set("accel_range_g", "2");
  r.meta.set("gyro_range_dps", "250");
  r.meta.set("source", "csv_read_bench synthetic");
  r.has_sequence = r.has_device_time = r.has_temperature = true;
  r.samples.resize(n);
  std::mt19937_64 rng(20240601);
  std::normal_distribution<double> acc_noise(0.0, 0.03);  // g
  std::normal_distribution<double> gyr_noise(0.0, 0.08);  // °/s
  std::normal_distribution<double> jitter(0.0, 3.0);      // µs
  const double tilt = 0.05;                               // rad
  double temp_c = 24.0;
  for (std::size_t i = 0; i < n; ++i) {
    auto& s = r.samples[i];
    s.time_s = static_cast<double>(i) / rate_hz;
    s.sequence = static_cast<std::uint32_t>(i);
    s.device_time_us =
        1'234'567 + static_cast<std::uint64_t>(static_cast<double>(i) * 1e6 / rate_hz + 50.0 + jitter(rng));
    const double wobble = 0.02 * std::sin(2.0 * std::numbers::pi * 0.3 * s.time_s);
    const double g[3] = {std::sin(tilt + wobble), -std::sin(0.5 * tilt), std::cos(tilt + wobble)};
    for (int k = 0; k < 3; ++k) {
      const double lsb = m::accel_mps2_to_lsb((g[k] + acc_noise(rng)) * imulab::earth::kStandardGravity_mps2,
                                              m::AccelRange::G2);
      s.acc_sensor_mps2[k] = m::accel_lsb_to_mps2(lsb, m::AccelRange::G2);
      const double bias_dps = 0.4 * (k - 1);
      const double rate = (bias_dps + gyr_noise(rng)) * std::numbers::pi / 180.0;
      s.gyr_sensor_radps[k] =
          m::gyro_lsb_to_radps(m::gyro_radps_to_lsb(rate, m::GyroRange::Dps250), m::GyroRange::Dps250);
    }
    temp_c += 1e-6;  // slow warm-up
    s.temperature_c = m::temperature_lsb_to_c(m::temperature_c_to_lsb(temp_c));
  }
  return r;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const std::string& sample_text() {
  static const std::string text = [] {
    const std::string path = "/tmp/imulab_csv_read_bench_" + std::to_string(::getpid()) + ".csv";
    imulab::host::write_csv(path, generate(60.0, 1000.0));
    std::string t = slurp(path);
    std::remove(path.c_str());
    return t;
  }();
  return text;
}

const std::string& sample_file() {
  static const std::string path = [] {
    const std::string p = "/tmp/imulab_csv_read_bench_file_" + std::to_string(::getpid()) + ".csv";
    std::ofstream(p, std::ios::binary) << sample_text();
    std::atexit([] { std::remove(sample_file().c_str()); });
    return p;
  }();
  return path;
}

void BM_ReadCsvText(benchmark::State& state) {
  const std::string& text = sample_text();
  imulab::host::CsvReadOptions opt;
  opt.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    auto r = imulab::host::read_csv_text(text, "bench", opt);
    benchmark::DoNotOptimize(r.samples.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(text.size()));
  state.counters["rows/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 60000.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadCsvText)->ArgName("threads")->Arg(1)->Arg(2)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_ReadCsvFile(benchmark::State& state) {
  const std::string& path = sample_file();
  imulab::host::CsvReadOptions opt;
  opt.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    auto r = imulab::host::read_csv(path, opt);
    benchmark::DoNotOptimize(r.samples.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(sample_text().size()));
}
BENCHMARK(BM_ReadCsvFile)->ArgName("threads")->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_WriteCsv(benchmark::State& state) {
  static const Recording r = generate(60.0, 1000.0);
  const std::string path = "/tmp/imulab_csv_write_bench_" + std::to_string(::getpid()) + ".csv";
  for (auto _ : state) imulab::host::write_csv(path, r);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(sample_text().size()));
  std::remove(path.c_str());
}
BENCHMARK(BM_WriteCsv)->Unit(benchmark::kMillisecond);

int usage() {
  std::fprintf(stderr,
               "usage: csv_read_bench [benchmark options]\n"
               "       csv_read_bench --generate FILE [--seconds S] [--rate HZ]\n"
               "       csv_read_bench --read FILE [--repeat N] [--threads N] [--into samples|columns]\n");
  return 2;
}

// Times read_csv (or read_csv_columns) on a file: median of `repeat` runs, as MB/s (10^6 bytes) and rows.
int read_mode(const std::string& path, int repeat, unsigned threads, bool columns) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    std::perror(path.c_str());
    return 1;
  }
  imulab::host::CsvReadOptions opt;
  opt.threads = threads;
  std::vector<double> seconds;
  std::size_t rows = 0;
  for (int k = 0; k < repeat; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    if (columns) {
      rows = imulab::host::read_csv_columns(path, opt).rows;
    } else {
      rows = imulab::host::read_csv(path, opt).size();
    }
    const auto t1 = std::chrono::steady_clock::now();
    seconds.push_back(std::chrono::duration<double>(t1 - t0).count());
  }
  std::sort(seconds.begin(), seconds.end());
  const double median = seconds[seconds.size() / 2];
  const double mb = static_cast<double>(st.st_size) / 1e6;
  std::printf("imulab %s: %zu rows, %.1f MB, median %.3f s of %d -> %.1f MB/s\n",
              columns ? "read_csv_columns" : "read_csv", rows, mb, median, repeat, mb / median);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && (std::string_view(argv[1]) == "--generate" || std::string_view(argv[1]) == "--read")) {
    if (argc < 3) return usage();
    const std::string mode = argv[1], path = argv[2];
    double seconds = 3600.0, rate = 1000.0;
    int repeat = 3;
    unsigned threads = 0;
    bool columns = false;
    for (int i = 3; i + 1 < argc; i += 2) {
      const std::string_view opt = argv[i];
      if (opt == "--seconds")
        seconds = std::atof(argv[i + 1]);
      else if (opt == "--rate")
        rate = std::atof(argv[i + 1]);
      else if (opt == "--repeat")
        repeat = std::max(1, std::atoi(argv[i + 1]));
      else if (opt == "--threads")
        threads = static_cast<unsigned>(std::atoi(argv[i + 1]));
      else if (opt == "--into" &&
               (std::string_view(argv[i + 1]) == "samples" || std::string_view(argv[i + 1]) == "columns"))
        columns = std::string_view(argv[i + 1]) == "columns";
      else
        return usage();
    }
    try {
      if (mode == "--read") return read_mode(path, repeat, threads, columns);
      imulab::host::write_csv(path, generate(seconds, rate));
      std::printf("wrote %s: %.0f s at %.0f Hz\n", path.c_str(), seconds, rate);
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "csv_read_bench: %s\n", e.what());
      return 1;
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
