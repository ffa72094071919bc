#include "imulab/pipeline/benchmark.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include <fmt/format.h>

#include "imulab/hdf5/broad_hdf5.hpp"
#include "imulab/pipeline/sinks.hpp"
#include "imulab/pipeline/source.hpp"
#include "imulab/pipeline/stages.hpp"

namespace imulab::host {

std::vector<std::string> benchmark_files(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw std::invalid_argument(fmt::format("--dataset {}: no such directory", dir));
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string p = e.path().string();
    if (is_hdf5_file(p)) files.push_back(p);
  }
  if (files.empty())
    throw std::invalid_argument(fmt::format("--dataset {}: no BROAD-layout HDF5 files in it", dir));
  std::sort(files.begin(), files.end());
  return files;
}

std::shared_ptr<const Recording> load_benchmark_trial(const std::string& path, bool magnetometer) {
  return std::make_shared<const Recording>(
      read_broad_hdf5(path, {.magnetometer = magnetometer, .position = false, .extra = false}));
}

TrialErrors evaluate_trial(const std::shared_ptr<const Recording>& trial, AnyEstimator& estimator,
                           bool magnetometer) {
  if (magnetometer && !trial->has_mag)
    throw std::invalid_argument(fmt::format("{}: no magnetometer readings (9-D evaluation)", trial->source));
  RecordingSource source(trial);
  Stages stages(source);
  stages.set_magnetometer(magnetometer);
  BroadErrorSink errors;
  AnyEstimator* estimators[] = {&estimator};
  SampleSink* sinks[] = {&errors};
  run_to_end(source, stages, estimators, sinks);
  return {errors.inclination_deg(), errors.heading_deg(), errors.total_deg(), errors.samples()};
}

TrialErrors mean_errors(std::span<const TrialErrors> trials) {
  TrialErrors m;
  for (const auto& e : trials) {
    m.inclination_deg += e.inclination_deg;
    m.heading_deg += e.heading_deg;
    m.total_deg += e.total_deg;
    m.samples += e.samples;
  }
  const auto n = static_cast<double>(trials.size());
  m.inclination_deg /= n;
  m.heading_deg /= n;
  m.total_deg /= n;
  return m;
}

}  // namespace imulab::host
