// The BROAD benchmark on the one road (Laidig et al., Data 6(7) 2021, section 4): a folder's trials,
// one estimator over a trial through the stages into BroadErrorSink, and the mean over trials. `imulab
// eval` and the Python module both score through these, so they give the same numbers.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

// The BROAD-layout HDF5 files of `dir`, sorted by path. Throws std::invalid_argument when `dir` is not
// a folder or holds none.
std::vector<std::string> benchmark_files(const std::string& dir);

// A trial with only what the metrics need: samples, reference orientation, movement flags (no
// positions or extra columns, and no magnetometer unless `magnetometer`: a third less decompression).
std::shared_ptr<const Recording> load_benchmark_trial(const std::string& path, bool magnetometer = false);

// `estimator` (reset by the caller, or fresh) over `trial`, unpaced through the stages, scored against
// its reference in its movement phases. `magnetometer`: the stages give the estimator the trial's
// magnetometer readings (9-D; Stages::set_magnetometer); std::invalid_argument naming the trial's
// file when it has none.
TrialErrors evaluate_trial(const std::shared_ptr<const Recording>& trial, AnyEstimator& estimator,
                           bool magnetometer = false);

// The mean of each RMSE over the trials; samples is their sum.
TrialErrors mean_errors(std::span<const TrialErrors> trials);

}  // namespace imulab::host
