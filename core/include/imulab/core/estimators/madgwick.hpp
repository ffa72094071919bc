// Madgwick's gradient-descent orientation filter, IMU (6D) form: S. O. H. Madgwick, "An efficient
// orientation filter for inertial and inertial/magnetic sensor arrays", report, Univ. of Bristol,
// 2010, sec. 3 (eqs. 25, 26, 33, 42, 43), as in the author's reference code MadgwickAHRS.c
// (MadgwickAHRSupdateIMU): q̇ = ½ q ⊗ ω − β ∇f/|∇f|, q ← (q + q̇·dt)/|·|.
// The report's ^S_E q is our q_earth_sensor: its f_g compares R(q)ᵀ·(0, 0, 1) with the normalised
// accelerometer, i.e. earth z up, the ENU convention of imulab.
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <array>
#include <string_view>

#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"

namespace imulab::est {

template <typename Scalar>
class Madgwick {
 public:
  using ScalarType = Scalar;
  static constexpr std::string_view kName = "madgwick";
  static constexpr std::string_view kSummary = "Madgwick 2010 gradient-descent filter, IMU (gyro + accel)";

  struct Params {
    Scalar beta = Scalar(0.1);         // rad/s, gradient step: the gyro error it cancels (report eq. 50)
    Scalar init_from_acc = Scalar(0);  // 1 = start from the first accelerometer tilt, 0 = from identity
    Scalar acc_sat_mps2 = Scalar(0);   // m/s², full scale: a sample at it is not used (0 = no check)
    InputLimits<Scalar> limits{};      // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 3> kParams{{
      {"beta", "rad/s", "gradient-descent gain: larger follows the accelerometer faster", &Params::beta,
       Scalar(0), Scalar(10)},
      {"init_from_acc", "0/1", "1: start from the first accelerometer tilt; 0: start from identity",
       &Params::init_from_acc, Scalar(0), Scalar(1)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
  }};

  struct State {
    Quaternion<Scalar> q_earth_sensor = Quaternion<Scalar>::identity();
    bool started = false;  // the first usable sample has been seen (for init_from_acc)
  };

  Madgwick() = default;
  explicit Madgwick(const Params& p) : params_(p) {}

  IMULAB_FLATTEN UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    const detail::UpdateStart<Scalar> start = detail::begin_update(s, dt, params_, state_, diag_);
    if (start.status != UpdateStatus::Ok) return start.status;
    const detail::AccUse<Scalar>& acc = start.acc;
    UpdateStatus st = UpdateStatus::Ok;
    const Quaternion<Scalar>& q = state_.q_earth_sensor;
    Quaternion<Scalar> qdot = detail::half_rate_product(q, s.gyr_sensor_radps);  // eq. 12
    if (acc.usable) {
      // f_g (eq. 25) and ∇f = J_gᵀ f_g (eqs. 26, 34), written out as in MadgwickAHRS.c.
      const Scalar ax = acc.dir.x(), ay = acc.dir.y(), az = acc.dir.z();
      const Scalar fx = Scalar(2) * (q.x * q.z - q.w * q.y) - ax;
      const Scalar fy = Scalar(2) * (q.w * q.x + q.y * q.z) - ay;
      const Scalar fz = Scalar(2) * (Scalar(0.5) - q.x * q.x - q.y * q.y) - az;
      const Scalar s0 = -Scalar(2) * q.y * fx + Scalar(2) * q.x * fy;
      const Scalar s1 = Scalar(2) * q.z * fx + Scalar(2) * q.w * fy - Scalar(4) * q.x * fz;
      const Scalar s2 = -Scalar(2) * q.w * fx + Scalar(2) * q.z * fy - Scalar(4) * q.y * fz;
      const Scalar s3 = Scalar(2) * q.x * fx + Scalar(2) * q.y * fy;
      const Scalar n2 = s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3;
      diag_.innovation = Vec3<Scalar>(fx, fy, fz);
      if (n2 > imulab::detail::Eps<Scalar>::eps *
                   imulab::detail::Eps<Scalar>::eps) {                     // at the optimum ∇f = 0: no step
        const Scalar k = params_.beta * std::sqrt(n2) * (Scalar(1) / n2);  // eq. 33 normalised, eq. 42
        qdot = {qdot.w - k * s0, qdot.x - k * s1, qdot.y - k * s2, qdot.z - k * s3};
      }
    } else {
      st = UpdateStatus::AccRejected;
    }
    state_.q_earth_sensor = detail::euler_step(q, qdot, dt);  // eq. 43, renormalised
    count(diag_, st);
    return st;
  }

  Quaternion<Scalar> orientation() const { return state_.q_earth_sensor; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // no coefficients: the state carries on as it is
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

static_assert(OrientationEstimator<Madgwick<double>>);
static_assert(OrientationEstimator<Madgwick<float>>);

}  // namespace imulab::est
