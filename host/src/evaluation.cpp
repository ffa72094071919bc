#include "imulab/host/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "imulab/core/quaternion.hpp"

namespace imulab::host {

ErrorAngles error_angles(const Quatd& q_est, const Quatd& q_ref) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  const QuatResult<double> a = normalise(q_est);
  const QuatResult<double> b = normalise(q_ref);
  if (!a.ok() || !b.ok()) return {nan, nan, nan};
  const QuatResult<double> e = normalise(multiply(a.q, conjugate(b.q)));
  if (!e.ok()) return {nan, nan, nan};
  const double w = e.q.w, z = e.q.z;
  ErrorAngles r;
  r.total_rad = 2.0 * std::acos(std::min(1.0, std::fabs(w)));
  r.heading_rad = 2.0 * std::atan(std::fabs(z / w));  // w = 0: atan(inf) = π/2, a half turn
  r.inclination_rad = 2.0 * std::acos(std::clamp(std::sqrt(w * w + z * z), 0.0, 1.0));
  return r;
}

TrialErrors broad_errors(std::span<const Quatd> q_est, std::span<const Quatd> q_ref,
                         std::span<const std::uint8_t> movement) {
  if (q_est.size() != q_ref.size() || (!movement.empty() && movement.size() != q_est.size()))
    throw std::invalid_argument("broad_errors: estimate, reference and movement differ in length");
  // Each signal ignores its own NaN samples (numpy nanmean of the squares, as the benchmark).
  double s_inc = 0.0, s_head = 0.0, s_tot = 0.0;
  std::size_t n_inc = 0, n_head = 0, n_tot = 0;
  for (std::size_t i = 0; i < q_est.size(); ++i) {
    if (!movement.empty() && movement[i] == 0) continue;
    const ErrorAngles e = error_angles(q_est[i], q_ref[i]);
    if (!std::isnan(e.inclination_rad)) {
      s_inc += e.inclination_rad * e.inclination_rad;
      ++n_inc;
    }
    if (!std::isnan(e.heading_rad)) {
      s_head += e.heading_rad * e.heading_rad;
      ++n_head;
    }
    if (!std::isnan(e.total_rad)) {
      s_tot += e.total_rad * e.total_rad;
      ++n_tot;
    }
  }
  constexpr double deg = 180.0 / std::numbers::pi;
  auto rms = [](double s, std::size_t n) {
    return n ? std::sqrt(s / static_cast<double>(n)) : std::numeric_limits<double>::quiet_NaN();
  };
  return {deg * rms(s_inc, n_inc), deg * rms(s_head, n_head), deg * rms(s_tot, n_tot), n_tot};
}

std::vector<double> sample_steps(const Recording& rec) {
  const auto& s = rec.samples;
  std::vector<double> dt(s.size());
  if (s.empty()) return dt;
  const auto rate = rec.nominal_rate_hz();
  if (rate && *rate > 0.0) {
    dt[0] = 1.0 / *rate;
  } else {
    dt[0] = s.size() > 1 ? s[1].time_s - s[0].time_s : 0.0;
  }
  for (std::size_t i = 1; i < s.size(); ++i) dt[i] = s[i].time_s - s[i - 1].time_s;
  return dt;
}

std::vector<Quatd> run_estimator(AnyEstimator& estimator, const Recording& rec) {
  const std::vector<double> dt = sample_steps(rec);
  std::vector<Quatd> q(rec.samples.size());
  estimator.run(rec.samples, dt, q);
  return q;
}

TrialErrors evaluate(AnyEstimator& estimator, const Recording& rec) {
  if (!rec.has_truth())
    throw std::invalid_argument(rec.source + ": no reference orientation to evaluate against");
  const std::vector<Quatd> q = run_estimator(estimator, rec);
  return broad_errors(q, rec.truth_q_earth_sensor, rec.movement);
}

}  // namespace imulab::host
