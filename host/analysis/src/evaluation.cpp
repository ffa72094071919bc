#include "imulab/analysis/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "imulab/core/orientation_error.hpp"
#include "imulab/core/quaternion.hpp"

namespace imulab::host {

TrialErrors broad_errors(std::span<const Quatd> q_est, std::span<const Quatd> q_ref,
                         std::span<const std::uint8_t> movement) {
  if (q_est.size() != q_ref.size() || (!movement.empty() && movement.size() != q_est.size()))
    throw std::invalid_argument("broad_errors: estimate, reference and movement differ in length");
  ErrorRms<double> acc;
  for (std::size_t i = 0; i < q_est.size(); ++i) {
    if (!movement.empty() && movement[i] == 0) continue;
    acc.add(q_est[i], q_ref[i]);
  }
  constexpr double deg = 180.0 / std::numbers::pi;
  return {deg * acc.inclination_rad(), deg * acc.heading_rad(), deg * acc.total_rad(),
          static_cast<std::size_t>(acc.samples())};
}

std::vector<Quatd> run_estimator(AnyEstimator& estimator, const Recording& rec) {
  const std::vector<double> dt = sample_steps(rec);
  std::vector<Quatd> q(rec.samples.size());
  estimator.run(rec.samples, dt, q);
  return q;
}

std::optional<std::string> reference_problem(const Recording& rec) {
  if (!rec.has_truth()) return "no reference orientation";
  const auto& q = rec.truth_q_earth_sensor;
  std::size_t scored = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    const double norm = std::sqrt(q[i].w * q[i].w + q[i].x * q[i].x + q[i].y * q[i].y + q[i].z * q[i].z);
    if (!std::isfinite(norm)) continue;  // a dropout of the reference
    if (std::fabs(norm - 1.0) > kReferenceNormTolerance)
      return fmt::format("reference sample {} has norm {:.6g}, not a unit quaternion (1 ± {:g})", i, norm,
                         kReferenceNormTolerance);
    scored += rec.movement.empty() || rec.movement[i] != 0 ? 1 : 0;
  }
  if (scored == 0) return "no reference sample in the evaluated (movement) samples";
  return std::nullopt;
}

TrialErrors evaluate(AnyEstimator& estimator, const Recording& rec) {
  if (!rec.has_truth())
    throw std::invalid_argument(rec.source + ": no reference orientation to evaluate against");
  const std::vector<Quatd> q = run_estimator(estimator, rec);
  return broad_errors(q, rec.truth_q_earth_sensor, rec.movement);
}

}  // namespace imulab::host
