// Orientation error metrics exactly as the BROAD benchmark defines them (Laidig et al., Data 6(7)
// 2021; ../shared/data/broad/README.md "Error metrics"), and running an estimator over a recording.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "imulab/host/estimator_registry.hpp"
#include "imulab/host/recording.hpp"

namespace imulab::host {

// The three error angles of one sample, rad. NaN when either quaternion is NaN or zero.
struct ErrorAngles {
  double total_rad = 0.0;        // 2·acos(|w|)
  double heading_rad = 0.0;      // 2·atan(|z / w|), the rotation about the vertical
  double inclination_rad = 0.0;  // 2·acos(√(w² + z²)), √ clipped to [0, 1]
};

// e = q_est ⊗ q_ref⁻¹ (both normalised first, inverse = conjugate), normalised; (w, x, y, z) = e.
ErrorAngles error_angles(const Quatd& q_est, const Quatd& q_ref);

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

// dt for every sample from the sample times: dt[i] = t[i] − t[i−1]; the first sample gets the
// nominal step (1/sample_rate_hz from the metadata) or else t[1] − t[0]. Steps the estimator refuses
// (≤ 0, NaN, too long) are passed on as they are, so it skips and counts them.
std::vector<double> sample_steps(const Recording& rec);

// The estimator over every sample of `rec` (per-sample update(), see AnyEstimator::run); returns the
// orientation after each sample. The estimator keeps its final state and diagnostics.
std::vector<Quatd> run_estimator(AnyEstimator& estimator, const Recording& rec);

// run_estimator + broad_errors against rec.truth_q_earth_sensor and rec.movement. Throws
// std::invalid_argument naming the recording when it has no reference orientation.
TrialErrors evaluate(AnyEstimator& estimator, const Recording& rec);

}  // namespace imulab::host
