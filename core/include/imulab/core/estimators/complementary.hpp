// Complementary filter: gyroscope integration blended with the accelerometer tilt by a first-order
// low-pass of time constant tau_s. The published form followed is the `ahrs` package's
// Complementary filter (M. Garcia, ahrs.filters.Complementary; also W. Higgins, "A comparison of
// complementary and Kalman filtering", IEEE TAES 11(3), 1975):
//   q = normalise((1 − α)·q_ω + α·q_am),   α = dt / (tau_s + dt)  (gain α per sample, rate-independent),
// with one change for the 6D case: q_am is not an accelerometer quaternion with yaw = 0 (blending that
// in would drag the heading to 0), but the predicted orientation corrected by the tilt the
// accelerometer reports, q_am = q_c ⊗ q_ω with q_c the shortest rotation taking R(q_ω)·â to e_z (up).
// Then (1 − α)·q_ω + α·q_c ⊗ q_ω = ((1 − α)·1 + α·q_c) ⊗ q_ω: the same linear blend, applied to the
// tilt error only, so heading is left to the gyroscope. Header only, float or double, no heap.
#pragma once

#include <array>
#include <string_view>

#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"

namespace imulab::est {

template <typename Scalar>
class Complementary {
 public:
  using ScalarType = Scalar;
  static constexpr std::string_view kName = "complementary";
  static constexpr std::string_view kSummary =
      "complementary filter: gyro integration + accelerometer tilt, low-pass time constant tau_s";

  struct Params {
    Scalar tau_s = Scalar(2);  // s, time constant of the accelerometer tilt low-pass (0 = tilt from acc)
    Scalar init_from_acc = Scalar(1);  // 1 = start from the first accelerometer tilt, 0 = from identity
    Scalar acc_sat_mps2 = Scalar(0);   // m/s², full scale: a sample at it is not used (0 = no check)
    InputLimits<Scalar> limits{};      // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 3> kParams{{
      {"tau_s", "s", "time constant of the accelerometer correction (gain dt/(tau_s+dt) per sample)",
       &Params::tau_s, Scalar(0), Scalar(10000)},
      {"init_from_acc", "0/1", "1: start from the first accelerometer tilt; 0: start from identity",
       &Params::init_from_acc, Scalar(0), Scalar(1)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
  }};

  struct State {
    Quaternion<Scalar> q_earth_sensor = Quaternion<Scalar>::identity();
    bool started = false;
  };

  Complementary() = default;
  explicit Complementary(const Params& p) : params_(p) {}

  IMULAB_FLATTEN UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    const detail::UpdateStart<Scalar> start = detail::begin_update(s, dt, params_, state_, diag_);
    if (start.status != UpdateStatus::Ok) return start.status;
    const detail::AccUse<Scalar>& acc = start.acc;
    UpdateStatus st = UpdateStatus::Ok;
    // The gyro step, q ⊗ exp(ω·dt): a product of unit quaternions, unit to rounding, so it is not
    // renormalised here but once, after the blend (the bench: 53 → 48 ns); the previous q is the
    // fallback when a step cannot be normalised.
    const Quaternion<Scalar>& q = state_.q_earth_sensor;
    const Quaternion<Scalar> qw = multiply(q, detail::exp_step(Vec3<Scalar>(s.gyr_sensor_radps * dt)));
    if (!acc.usable) {
      state_.q_earth_sensor = detail::renormalised_or(qw, q);
      count(diag_, UpdateStatus::AccRejected);
      return UpdateStatus::AccRejected;
    }
    const Vec3<Scalar> a = rotate(qw, acc.dir);  // measured up, earth frame
    // q_c ∝ [1 + a·e_z, a × e_z] (the shortest rotation a → e_z), unnormalised: |q_c|² = 2(1 + a_z).
    Quaternion<Scalar> qc{Scalar(1) + a.z(), a.y(), -a.x(), Scalar(0)};
    const Scalar n2 = Scalar(2) * qc.w;
    if (n2 > Scalar(1e-3)) {  // away from 180°: closed form
      const Scalar inv = std::sqrt(n2) * (Scalar(1) / n2);
      qc = {qc.w * inv, qc.x * inv, qc.y * inv, Scalar(0)};
    } else {  // upside down: the axis needs the careful construction
      qc = detail::tilt_from_acc(a);
    }
    diag_.innovation = Vec3<Scalar>(a.y(), -a.x(), Scalar(0));  // sin(tilt error) × axis, earth frame
    const Scalar alpha = dt / (params_.tau_s + dt);
    const Quaternion<Scalar> blend{Scalar(1) - alpha + alpha * qc.w, alpha * qc.x, alpha * qc.y, Scalar(0)};
    state_.q_earth_sensor = detail::renormalised_or(multiply(blend, qw), q);
    count(diag_, st);
    return st;
  }

  Quaternion<Scalar> orientation() const { return state_.q_earth_sensor; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // α is per sample (dt): nothing else to rebuild
  const State& state() const { return state_; }
  void set_state(const State& s) {
    state_ = s;
    state_.q_earth_sensor = detail::unit_or_identity(s.q_earth_sensor);
  }
  void reset() { state_ = State{}; }
  void reset(const Quaternion<Scalar>& q) { state_ = {detail::unit_or_identity(q), true}; }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  Params params_{};
  State state_{};
  Diagnostics<Scalar> diag_{};
};

static_assert(OrientationEstimator<Complementary<double>>);
static_assert(OrientationEstimator<Complementary<float>>);

}  // namespace imulab::est
