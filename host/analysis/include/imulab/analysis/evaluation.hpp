// Orientation error metrics exactly as the BROAD benchmark defines them (Laidig et al., Data 6(7)
// 2021, section 4; core/orientation_error.hpp), and running an estimator over a recording.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "imulab/core/orientation_error.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/io/stream_clock.hpp"

namespace imulab::host {

// The three error angles of one sample, rad (core/orientation_error.hpp).
using ErrorAngles = imulab::ErrorAngles<double>;
using imulab::error_angles;

// RMS errors of one trial, degrees.
struct TrialErrors {
  double inclination_deg = 0.0;
  double heading_deg = 0.0;
  double total_deg = 0.0;
  std::size_t samples = 0;  // samples that entered the RMS (movement and not NaN)
};

// RMS over the samples where movement[i] is true, ignoring NaN errors. An empty `movement` means
// every sample counts. No sample left → NaN. Sizes must match (std::invalid_argument otherwise).
TrialErrors broad_errors(std::span<const Quatd> q_est, std::span<const Quatd> q_ref,
                         std::span<const std::uint8_t> movement);

// The estimator over every sample of `rec` with sample_steps()' dt (io/stream_clock.hpp), in
// AnyEstimator::run's devirtualised loop; returns the orientation after each sample. The estimator
// keeps its final state and diagnostics. The verbs run the pipeline (imulab/pipeline/stages.hpp);
// this is its plain reference, which the tests compare it with. The samples go in as they are: a
// recording with magnetometer readings runs 9-D here (the stages give them only with
// set_magnetometer).
std::vector<Quatd> run_estimator(AnyEstimator& estimator, const Recording& rec);

// How far a reference quaternion's norm may be from 1 (float32 storage rounds it by ~1e-7).
inline constexpr double kReferenceNormTolerance = 1e-3;

// Why `rec`'s reference cannot score an estimate, or nullopt when it can: it has none; a finite
// reference sample has a norm outside 1 ± kReferenceNormTolerance (not a unit quaternion: an all-zero
// reference, columns in another order or unit); no finite reference sample is left in the evaluated
// (movement) samples. The reason names the first offending sample and its norm.
std::optional<std::string> reference_problem(const Recording& rec);

// run_estimator + broad_errors against rec.truth_q_earth_sensor and rec.movement. Throws
// std::invalid_argument naming the recording when it has no reference orientation.
TrialErrors evaluate(AnyEstimator& estimator, const Recording& rec);

}  // namespace imulab::host
