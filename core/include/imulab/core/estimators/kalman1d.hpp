// The thesis' chapter-4 demo: a scalar Kalman filter for one angle, predicted from a rate and corrected
// by an angle measurement (thesis ch. 4.1.3, eqs. 4-1 … 4-4, and the scalar case of 4-5 … 4-9).
//
//   predict:  x⁻ = x⁺ + ω·dt                  (4-1, the mean moves by the rate increment)
//             P⁻ = P⁺ + Q                      (4-2, a fixed "system variance" per step)
//   correct:  K  = P⁻ / (P⁻ + R)               (4-7 with H = 1; R the "measurement variance")
//             x⁺ = x⁻ + K·(z − x⁻)             (4-4 = 4-8)
//             P⁺ = P⁻·R / (P⁻ + R)             (4-3 = 4-9; this form cannot turn negative by rounding)
//
// Steady state: P⁻ settles at the positive root of P⁻² − Q·P⁻ − Q·R = 0 (substitute P⁺ = P⁻R/(P⁻+R)
// into P⁻ = P⁺ + Q), P⁻∞ = (Q + √(Q² + 4QR))/2, and K∞ = P⁻∞/(P⁻∞ + R) (steady_state_gain()).
//
// Its own small API works in whatever unit the caller uses (the thesis: °, °/s, variances in °²).
// It also satisfies OrientationEstimator as a roll-only estimator (the thesis' demo is the roll angle
// from the x-axis rate): update(sample, dt) predicts with gyr.x and corrects with the accelerometer
// roll atan2(ay, az); angles in rad, so Q and R are then in rad². Pitch and yaw stay 0.
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <array>
#include <cmath>
#include <span>
#include <string_view>

#include "imulab/core/earth.hpp"
#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/rotation.hpp"

namespace imulab::est {

template <typename Scalar>
class Kalman1D {
 public:
  using ScalarType = Scalar;
  static constexpr std::string_view kName = "kalman1d";
  static constexpr std::string_view kSummary =
      "thesis ch. 4: 1-D Kalman filter of the roll angle (rate prediction, accel roll correction)";

  struct Params {
    Scalar q = Scalar(1e-6);  // unit² per step, system variance Q ("Systemvarianz"; rad² in update())
    Scalar r = Scalar(3e-3);  // unit², measurement variance R ("Messvarianz"; rad² in update())
    Scalar p0 = Scalar(1e3);  // unit², initial variance: the start value 0 is "very unlikely" (ch. 4.1.2)
    Scalar acc_sat_mps2 = Scalar(
        19.6);  // m/s², full scale (the thesis' ±2 g range): a sample reaching it only predicts (0 = off)
    InputLimits<Scalar> limits{};  // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 4> kParams{{
      {"q", "unit^2", "system variance Q per step (rad^2 for orientation use)", &Params::q, Scalar(0),
       Scalar(1e6)},
      {"r", "unit^2", "measurement variance R (rad^2 for orientation use)", &Params::r, Scalar(1e-12),
       Scalar(1e6)},
      {"p0", "unit^2", "initial variance", &Params::p0, Scalar(1e-12), Scalar(1e12)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
  }};

  struct State {
    Scalar x{0};     // unit (rad in update()), the angle estimate
    Scalar p{0};     // unit², its variance
    Scalar gain{0};  // 1, the last Kalman gain
  };

  Kalman1D() : Kalman1D(Params{}) {}
  explicit Kalman1D(const Params& p) : params_(p) { reset(); }

  // --- the 1-D demo API ---
  // x ← x + rate·dt, P ← P + Q. Non-finite input or dt: nothing changes, false.
  constexpr bool predict(Scalar rate, Scalar dt) {
    if (!std::isfinite(rate) || !std::isfinite(dt)) return false;
    st_.x += rate * dt;
    st_.p += params_.q;
    return true;
  }
  // Corrects with an angle measurement z (same unit as x). Non-finite z: nothing changes, false.
  constexpr bool correct(Scalar z) {
    if (!std::isfinite(z)) return false;
    const Scalar s = st_.p + params_.r;
    st_.gain = st_.p / s;
    st_.x += st_.gain * (z - st_.x);
    st_.p = st_.p * params_.r / s;
    return true;
  }
  constexpr bool update(Scalar rate, Scalar z, Scalar dt) {
    if (!predict(rate, dt)) return false;
    return correct(z);
  }
  constexpr Scalar angle() const { return st_.x; }
  constexpr Scalar variance() const { return st_.p; }
  constexpr Scalar gain() const { return st_.gain; }

  // K∞ = P⁻∞/(P⁻∞ + R), P⁻∞ = (Q + √(Q² + 4QR))/2 (see the header comment).
  static Scalar steady_state_gain(Scalar q, Scalar r) {
    const Scalar pm = (q + std::sqrt(q * q + Scalar(4) * q * r)) / Scalar(2);
    return pm / (pm + r);
  }

  // --- OrientationEstimator (roll only) ---
  UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    ++diag_.samples;
    const UpdateStatus in = check_input(s, dt, params_.limits);
    if (in != UpdateStatus::Ok) {
      count(diag_, in);
      return in;
    }
    predict(s.gyr_sensor_radps.x(), dt);
    st_.x = wrap_any(st_.x);
    const Vec3<Scalar>& a = s.acc_sensor_mps2;
    const Scalar amax = a.cwiseAbs().maxCoeff();  // below 1 % of g: no direction; at the range: saturated
    const bool saturated =
        at_full_scale(amax, params_.acc_sat_mps2) || !(amax >= Scalar(0.01 * earth::kStandardGravity_mps2));
    const TiltFromAccel<Scalar> tilt = tilt_from_accel(a);
    UpdateStatus st = UpdateStatus::Ok;
    if (saturated || tilt.status != MathStatus::Ok) {
      st = UpdateStatus::AccRejected;
    } else {
      // Innovation wrapped to (−π, π] so that the ±180° seam of atan2 is not a 360° jump.
      const Scalar nu = wrap_pi(tilt.roll_rad - st_.x);
      diag_.innovation = Vec3<Scalar>(nu, Scalar(0), Scalar(0));
      correct(st_.x + nu);
      st_.x = wrap_pi(st_.x);
      diag_.acc_norm_rel_error =
          std::fabs(a.norm() - Scalar(earth::kStandardGravity_mps2)) / Scalar(earth::kStandardGravity_mps2);
    }
    count(diag_, st);
    return st;
  }
  Quaternion<Scalar> orientation() const {
    return to_quaternion(EulerZyx<Scalar>{st_.x, Scalar(0), Scalar(0)});
  }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // x and P kept: no jump
  const State& state() const { return st_; }
  void set_state(const State& s) { st_ = s; }
  void reset() {
    st_ = State{Scalar(0), params_.p0, Scalar(0)};
    diag_ = {};
  }
  void reset(const Quaternion<Scalar>& q) {
    reset();
    st_.x = to_euler_zyx(q).roll_rad;
  }
  void reset_angle(Scalar x0, Scalar p0) {
    st_ = State{x0, p0, Scalar(0)};
    diag_ = {};
  }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  // x in (−π, π] for any finite x: one step may turn by up to max_gyr_radps·max_dt_s (70 rad at the
  // defaults), beyond the one turn wrap_pi takes back, and a larger x would stay out of range for good.
  static Scalar wrap_any(Scalar x) {
    if (!(std::fabs(x) < Scalar(3) * kPi<Scalar>)) x = std::remainder(x, Scalar(2) * kPi<Scalar>);
    return wrap_pi(x);
  }

  Params params_;
  State st_;
  Diagnostics<Scalar> diag_;
};

static_assert(OrientationEstimator<Kalman1D<double>>);
static_assert(OrientationEstimator<Kalman1D<float>>);

}  // namespace imulab::est
