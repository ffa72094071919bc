// Mahony's explicit complementary filter, IMU (6D) form: R. Mahony, T. Hamel, J.-M. Pflimlin,
// "Nonlinear complementary filters on the special orthogonal group", IEEE TAC 53(5), 2008, eq. 32
// ("explicit complementary filter with bias correction") with the single vector direction v₀ = up:
//   ω_mes = â × v̂,   v̂ = R(q)ᵀ·e_z,
//   q̇ = ½ q ⊗ (ω_y + Kp·ω_mes + ∫Ki·ω_mes dt),
// in quaternion form as in Madgwick's reference code MahonyAHRS.c (MahonyAHRSupdateIMU), whose
// twoKp = 2·Kp and twoKi = 2·Ki act on the half error: Kp here is the paper's k_P and equals the `k_P`
// of the python `ahrs` package, so "Kp = 0.3" means the same in all three. Default Kp = 0.5, Ki = 0 as
// MahonyAHRS.c (twoKpDef = 2·0.5, twoKiDef = 2·0). Integration: q ← (q + q̇·dt)/|·|, as that code.
// MARG (9D) form, on samples with a magnetometer reading: eq. 32c with a second direction, the
// field, ω_mes = â × v̂ + m̂ × ŵ, ŵ = R(q)ᵀ·b, b = (0, √(h_x² + h_y²), h_z) from h = R(q)·m̂ (north on y,
// ENU), as MahonyAHRSupdate (whose b has north on x) and the `ahrs` package's Mahony with a
// magnetometer: both directions weighted 1. Samples without a reading (NaN) run the IMU form, bit for bit.
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <array>
#include <cmath>
#include <string_view>

#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"

namespace imulab::est {

template <typename Scalar>
class Mahony {
 public:
  using ScalarType = Scalar;
  static constexpr std::string_view kName = "mahony";
  static constexpr std::string_view kSummary =
      "Mahony 2008 explicit complementary filter (Kp, Ki), IMU and MARG";

  struct Params {
    Scalar kp = Scalar(0.5);  // rad/s per unit error (|â × v̂| = sin of the tilt error), proportional
    Scalar ki = Scalar(0);    // rad/s² per unit error, integral: the gyro bias estimate
    Scalar init_from_acc = Scalar(0);  // 1 = start from the first accelerometer tilt, 0 = from identity
    Scalar acc_sat_mps2 = Scalar(0);   // m/s², full scale: a sample at it is not used (0 = no check)
    InputLimits<Scalar> limits{};      // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 4> kParams{{
      {"kp", "rad/s", "proportional gain on the tilt error a x v (paper's k_P)", &Params::kp, Scalar(0),
       Scalar(100)},
      {"ki", "rad/s^2", "integral gain: gyro bias estimation (0 = off, integral cleared)", &Params::ki,
       Scalar(0), Scalar(100)},
      {"init_from_acc", "0/1", "1: start from the first accelerometer tilt; 0: start from identity",
       &Params::init_from_acc, Scalar(0), Scalar(1)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
  }};

  struct State {
    Quaternion<Scalar> q_earth_sensor = Quaternion<Scalar>::identity();
    Vec3<Scalar> integral_radps = Vec3<Scalar>::Zero();  // rad/s, ∫Ki·ω_mes dt (= −gyro bias)
    bool started = false;
  };

  Mahony() = default;
  explicit Mahony(const Params& p) : params_(p) {}

  IMULAB_FLATTEN UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    const detail::UpdateStart<Scalar> start = detail::begin_update(s, dt, params_, state_, diag_);
    if (start.status != UpdateStatus::Ok) return start.status;
    const detail::AccUse<Scalar>& acc = start.acc;
    UpdateStatus st = UpdateStatus::Ok;
    const Quaternion<Scalar>& q = state_.q_earth_sensor;
    Vec3<Scalar> w = s.gyr_sensor_radps;
    if (acc.usable) {
      // v̂ = R(q)ᵀ e_z, the estimated up direction in the sensor frame; ω_mes = â × v̂ (eq. 32c).
      const Vec3<Scalar> v(Scalar(2) * (q.x * q.z - q.w * q.y), Scalar(2) * (q.w * q.x + q.y * q.z),
                           q.w * q.w - q.x * q.x - q.y * q.y + q.z * q.z);
      Vec3<Scalar> e = acc.dir.cross(v);
      const Scalar mn = s.has_mag() ? s.mag_sensor_uT.norm() : Scalar(0);
      if (mn > Scalar(0) && std::isfinite(mn)) {
        const Vec3<Scalar> m = s.mag_sensor_uT / mn;
        const Vec3<Scalar> h = rotate(q, m);
        const Vec3<Scalar> b(Scalar(0), std::sqrt(h.x() * h.x() + h.y() * h.y()), h.z());
        e += m.cross(rotate_inverse(q, b));  // m̂ × ŵ
      }
      diag_.innovation = e;
      if (params_.ki > Scalar(0)) {
        state_.integral_radps += (params_.ki * dt) * e;  // eq. 32d (b̂̇ = −k_I ω_mes)
        w += state_.integral_radps;
      } else {
        state_.integral_radps.setZero();  // as MahonyAHRS.c: no integral windup while Ki = 0
      }
      w += params_.kp * e;
    } else {
      w += state_.integral_radps;  // keep the bias estimate in the prediction
      st = UpdateStatus::AccRejected;
    }
    state_.q_earth_sensor = detail::euler_step(q, detail::half_rate_product(q, w), dt);
    diag_.gyr_bias_radps = -state_.integral_radps;
    count(diag_, st);
    return st;
  }

  Quaternion<Scalar> orientation() const { return state_.q_earth_sensor; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // the bias integral and q carry on unchanged
  const State& state() const { return state_; }
  void set_state(const State& s) {
    state_ = s;
    state_.q_earth_sensor = detail::unit_or_identity(s.q_earth_sensor);
    if (!is_finite(state_.integral_radps)) state_.integral_radps.setZero();
  }
  void reset() { state_ = State{}; }
  void reset(const Quaternion<Scalar>& q) {
    state_ = State{};
    state_.q_earth_sensor = detail::unit_or_identity(q);
    state_.started = true;
  }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  Params params_{};
  State state_{};
  Diagnostics<Scalar> diag_{};
};

static_assert(OrientationEstimator<Mahony<double>>);
static_assert(OrientationEstimator<Mahony<float>>);

}  // namespace imulab::est
