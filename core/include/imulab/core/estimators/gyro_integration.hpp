// Gyroscope integration only: q ← q ⊗ exp(ω·dt) (conventions.hpp). The baseline every estimator that
// corrects with the accelerometer must beat (issue 4: 22.23° mean inclination RMSE on BROAD).
// Also the helpers the classic filters share (accelerometer check, body-rate step).
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <array>
#include <cmath>
#include <string_view>

#include "imulab/core/earth.hpp"
#include "imulab/core/estimators/estimator.hpp"

namespace imulab::est {
namespace detail {

template <typename Scalar>
inline constexpr Scalar kStandardGravity = Scalar(earth::kStandardGravity_mps2);  // m/s²

// p/|p| without normalise()'s four divisions and finiteness checks (too slow for a per-sample step).
// On the hot paths |p| ≈ 1, so a squared norm outside (1e-6, 1e6) means something broke (NaN and
// Inf fail the test too): then `fallback`.
//
// Near |p| = 1 the factor (1 + x)^(−½), x = |p|² − 1, is its series
// 1 − x/2 + 3x²/8 − 5x³/16 + 35x⁴/128: a few multiplications instead of a square root and a
// division, which on a scalar FPU are the slowest part of a step. Where each form is exact depends
// on the precision (ε = 2.2e-16 in double, 1.2e-7 in float):
// - the first term alone while its first omitted term 3x²/8 < ε/2: |x| < 2⁻²⁶ in double, 2⁻¹² in
//   float. A product of two unit quaternions is unit to a few ulp, so it is always there;
// - the five terms while 63x⁵/256 < ε: |x| < 2⁻¹⁰ in double, 2⁻⁵ in float (a first-order step at
//   sample rate stays that close).
template <typename Scalar>
struct RenormLimits {
  static constexpr bool kDouble = sizeof(Scalar) >= sizeof(double);
  static constexpr Scalar one_term = kDouble ? Scalar(1.0 / 67108864.0) : Scalar(1.0 / 4096.0);
  static constexpr Scalar five_terms = kDouble ? Scalar(1.0 / 1024.0) : Scalar(1.0 / 32.0);
};

template <typename Scalar>
Quaternion<Scalar> renormalised_or(const Quaternion<Scalar>& p, const Quaternion<Scalar>& fallback) {
  const Scalar n2 = squared_norm(p);
  const Scalar x = n2 - Scalar(1);
  Scalar inv;
  if (std::fabs(x) < RenormLimits<Scalar>::one_term) {
    inv = Scalar(1) - Scalar(0.5) * x;
  } else if (std::fabs(x) < RenormLimits<Scalar>::five_terms) {
    // Estrin's grouping, (1 − x/2) + x²·(3/8 − 5x/16) + x⁴·35/128: the three parts can be computed
    // side by side (half the dependent steps of Horner's form); the bench measured no difference.
    const Scalar x2 = x * x;
    inv = (Scalar(1) - Scalar(0.5) * x) + x2 * (Scalar(0.375) - Scalar(0.3125) * x) +
          (x2 * x2) * Scalar(0.2734375);
  } else {
    if (!(n2 > Scalar(1e-6) && n2 < Scalar(1e6))) return fallback;  // NaN fails too
    inv = Scalar(1) / std::sqrt(n2);
  }
  return {p.w * inv, p.x * inv, p.y * inv, p.z * inv};
}

// exp of the rotation vector of one sample step. Below θ = 0.1 rad (28 rad/s at 286 Hz) by the
// Taylor series of cos(θ/2) and sin(θ/2)/θ to θ⁶, whose first omitted terms, θ⁸/10321920 and
// θ⁸/185794560, stay below 1e-15 there: no sin, cos or sqrt per sample. Larger steps, and NaN, take
// exp_map.
template <typename Scalar>
Quaternion<Scalar> exp_step(const Vec3<Scalar>& v) {
  const Scalar t2 = v.squaredNorm();
  if (!(t2 < Scalar(0.01))) return exp_map(v);
  // Multiplications by the reciprocals: a division by a constant that is not a power of two stays a
  // division (the compiler may not round differently), and six of them per sample fill the divider.
  constexpr Scalar r8 = Scalar(1.0 / 8.0), r48 = Scalar(1.0 / 48.0), r120 = Scalar(1.0 / 120.0);
  constexpr Scalar r24 = Scalar(1.0 / 24.0), r80 = Scalar(1.0 / 80.0), r168 = Scalar(1.0 / 168.0);
  const Scalar w = Scalar(1) - t2 * r8 * (Scalar(1) - t2 * r48 * (Scalar(1) - t2 * r120));
  const Scalar k = Scalar(0.5) * (Scalar(1) - t2 * r24 * (Scalar(1) - t2 * r80 * (Scalar(1) - t2 * r168)));
  return {w, k * v.x(), k * v.y(), k * v.z()};
}

// q ⊗ exp(ω·dt) renormalised (the closed-form step, exact for a rate constant over the step). A
// result that cannot be normalised keeps q, so the state never takes a NaN.
template <typename Scalar>
Quaternion<Scalar> integrate_body_rate(const Quaternion<Scalar>& q, const Vec3<Scalar>& w_radps, Scalar dt) {
  return renormalised_or(multiply(q, exp_step(Vec3<Scalar>(w_radps * dt))), q);
}

// q + q̇·dt renormalised (first-order step of the reference codes of Madgwick and Mahony), by
// renormalised_or: a sum that is not finite or has lost its length keeps q, so the state never takes
// a NaN.
template <typename Scalar>
Quaternion<Scalar> euler_step(const Quaternion<Scalar>& q, const Quaternion<Scalar>& qdot, Scalar dt) {
  return renormalised_or(
      Quaternion<Scalar>{q.w + qdot.w * dt, q.x + qdot.x * dt, q.y + qdot.y * dt, q.z + qdot.z * dt}, q);
}

// ½ q ⊗ [0, ω]: the quaternion derivative of a body rate (Madgwick 2010, eq. 3).
template <typename Scalar>
constexpr Quaternion<Scalar> half_rate_product(const Quaternion<Scalar>& q, const Vec3<Scalar>& w) {
  const Scalar h = Scalar(0.5);
  return {h * (-q.x * w.x() - q.y * w.y() - q.z * w.z()), h * (q.w * w.x() + q.y * w.z() - q.z * w.y()),
          h * (q.w * w.y() - q.x * w.z() + q.z * w.x()), h * (q.w * w.z() + q.x * w.y() - q.y * w.x())};
}

// What the accelerometer sample is good for: its direction when |a| is above rounding level and no
// axis reaches the full scale `sat_mps2` (0 = no saturation check).
template <typename Scalar>
struct AccUse {
  bool usable = false;
  Vec3<Scalar> dir = Vec3<Scalar>::Zero();  // unit, sensor frame
  Scalar rel_error = Scalar(0);             // | |a| − g | / g
};

template <typename Scalar>
AccUse<Scalar> check_acc(const Vec3<Scalar>& a, Scalar sat_mps2) {
  AccUse<Scalar> u;
  const Scalar n = a.norm();
  constexpr Scalar inv_g = Scalar(1.0 / earth::kStandardGravity_mps2);
  u.rel_error = std::fabs(n - kStandardGravity<Scalar>) * inv_g;
  if (!(n > Scalar(1e-6) * kStandardGravity<Scalar>)) return u;  // zero: free fall or a dead sensor
  if (at_full_scale(a.cwiseAbs().maxCoeff(), sat_mps2)) return u;
  u.usable = true;
  u.dir = a * (Scalar(1) / n);
  return u;
}

// A unit start orientation, or the identity when q cannot be normalised.
template <typename Scalar>
Quaternion<Scalar> unit_or_identity(const Quaternion<Scalar>& q) {
  const QuatResult<Scalar> r = normalise(q);
  return r.ok() ? r.q : Quaternion<Scalar>::identity();
}

// The tilt that maps the measured specific-force direction (sensor) onto earth up (ENU z), heading 0.
template <typename Scalar>
Quaternion<Scalar> tilt_from_acc(const Vec3<Scalar>& acc_dir_sensor) {
  const QuatResult<Scalar> r = from_two_vectors(acc_dir_sensor, specific_force_at_rest_enu_dir<Scalar>());
  return r.ok() ? r.q : Quaternion<Scalar>::identity();
}

// The start every classic filter's update() shares: the input check (skipped samples are counted and
// returned as the status), the accelerometer check, and the first-sample initialisation from the
// accelerometer tilt when Params::init_from_acc is set. `State` needs q_earth_sensor and started.
template <typename Scalar>
struct UpdateStart {
  UpdateStatus status = UpdateStatus::Ok;  // not Ok: return it at once
  AccUse<Scalar> acc{};
};

template <typename Scalar, typename Params, typename State>
UpdateStart<Scalar> begin_update(const ImuSample<Scalar>& s, Scalar dt, const Params& p, State& state,
                                 Diagnostics<Scalar>& diag) {
  ++diag.samples;
  UpdateStart<Scalar> out;
  out.status = check_input(s, dt, p.limits);
  if (out.status != UpdateStatus::Ok) {
    count(diag, out.status);
    return out;
  }
  out.acc = check_acc(s.acc_sensor_mps2, p.acc_sat_mps2);
  diag.acc_norm_rel_error = out.acc.rel_error;
  if (!state.started && out.acc.usable) {
    state.started = true;
    if (p.init_from_acc > Scalar(0.5)) state.q_earth_sensor = tilt_from_acc(out.acc.dir);
  }
  return out;
}

}  // namespace detail

template <typename Scalar>
class GyroIntegration {
 public:
  using ScalarType = Scalar;
  static constexpr std::string_view kName = "gyro";
  static constexpr std::string_view kSummary = "gyroscope integration only, q ← q ⊗ exp(ω·dt) (baseline)";

  struct Params {
    InputLimits<Scalar> limits{};  // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 0> kParams{};

  struct State {
    Quaternion<Scalar> q_earth_sensor = Quaternion<Scalar>::identity();
  };

  GyroIntegration() = default;
  explicit GyroIntegration(const Params& p) : params_(p) {}

  IMULAB_FLATTEN UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    ++diag_.samples;
    const UpdateStatus st = check_input(s, dt, params_.limits);
    if (st == UpdateStatus::Ok)
      state_.q_earth_sensor = detail::integrate_body_rate(state_.q_earth_sensor, s.gyr_sensor_radps, dt);
    count(diag_, st);
    return st;
  }

  Quaternion<Scalar> orientation() const { return state_.q_earth_sensor; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }
  const State& state() const { return state_; }
  void set_state(const State& s) { state_.q_earth_sensor = detail::unit_or_identity(s.q_earth_sensor); }
  void reset() { state_ = State{}; }
  void reset(const Quaternion<Scalar>& q) { state_.q_earth_sensor = detail::unit_or_identity(q); }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  Params params_{};
  State state_{};
  Diagnostics<Scalar> diag_{};
};

static_assert(OrientationEstimator<GyroIntegration<double>>);
static_assert(OrientationEstimator<GyroIntegration<float>>);

}  // namespace imulab::est
