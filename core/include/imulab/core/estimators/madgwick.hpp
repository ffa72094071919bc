// Madgwick's gradient-descent orientation filter, IMU (6D) form: S. O. H. Madgwick, "An efficient
// orientation filter for inertial and inertial/magnetic sensor arrays", report, Univ. of Bristol,
// 2010, sec. 3 (eqs. 25, 26, 33, 42, 43), as in the author's reference code MadgwickAHRS.c
// (MadgwickAHRSupdateIMU): q̇ = ½ q ⊗ ω − β ∇f/|∇f|, q ← (q + q̇·dt)/|·|.
// The report's ^S_E q is our q_earth_sensor: its f_g compares R(q)ᵀ·(0, 0, 1) with the normalised
// accelerometer, i.e. earth z up, the ENU convention of imulab.
// MARG (9D) form, on samples with a magnetometer reading (report sec. 3.3, eqs. 29–34, 45, 46, as
// MadgwickAHRSupdate): the measured field in the earth frame h = R(q)·m̂ (eq. 45) gives the reference
// b = (√(h_x² + h_y²), 0, h_z) in the report's frame, north on x (eq. 46; north on y in ENU),
// f_b = R(q)ᵀ·b − m̂ and ∇f = J_gᵀ f_g + J_bᵀ f_b (eq. 34), computed in that frame (marg_gradient).
// The widely copied C code computes b_x and b_z where its names and the report say 2·b_x and 2·b_z
// (`_2bx = sqrt(hx² + hy²)`: a factor 2 short; BROAD issue #1, x-io issue #2): here eq. 46's.
// Samples without a reading (NaN) run the IMU form above, bit for bit.
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <array>
#include <cmath>
#include <string_view>

#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"

namespace imulab::est {

template <typename Scalar>
class Madgwick {
 public:
  using ScalarType = Scalar;
  static constexpr std::string_view kName = "madgwick";
  static constexpr std::string_view kSummary =
      "Madgwick 2010 gradient-descent filter, IMU (gyro + accel) and MARG (+ magnetometer)";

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
      Scalar s0 = -Scalar(2) * q.y * fx + Scalar(2) * q.x * fy;  // replaced by MARG's (below) with a reading
      Scalar s1 = Scalar(2) * q.z * fx + Scalar(2) * q.w * fy - Scalar(4) * q.x * fz;
      Scalar s2 = -Scalar(2) * q.w * fx + Scalar(2) * q.z * fy - Scalar(4) * q.y * fz;
      Scalar s3 = Scalar(2) * q.x * fx + Scalar(2) * q.y * fy;
      const Scalar mn = s.has_mag() ? s.mag_sensor_uT.norm() : Scalar(0);
      if (mn > Scalar(0) && std::isfinite(mn))
        marg_gradient(q, acc.dir, s.mag_sensor_uT / mn, s0, s1, s2, s3);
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

  // ∇f = J_gᵀ f_g + J_bᵀ f_b of MARG (eqs. 25, 29–34, 45, 46) as MadgwickAHRSupdate computes it, with
  // eq. 46's 2·b_x and 2·b_z. Its polynomials are not the same functions of q in another earth frame off
  // the unit sphere (1 − 2(y² + z²) is one only where |q| = 1), and the gradient in R⁴ is theirs, so
  // the published filter is the one computed in its own frame, north on x (NWU, z up): q_NWU =
  // r* ⊗ q with r = +90° about z, and ∇f turned back, r ⊗ ∇f. (The IMU form's polynomials are the
  // same in every frame turned about z: it needs no turn.)
  static void marg_gradient(const Quaternion<Scalar>& q_enu, const Vec3<Scalar>& a, const Vec3<Scalar>& m,
                            Scalar& g0, Scalar& g1, Scalar& g2, Scalar& g3) {
    const Scalar h = std::sqrt(Scalar(0.5));
    const Quaternion<Scalar> r{h, Scalar(0), Scalar(0), h};  // q_ENU_NWU
    const Quaternion<Scalar> qn = multiply(conjugate(r), q_enu);
    const Scalar q0 = qn.w, q1 = qn.x, q2 = qn.y, q3 = qn.z;
    const Scalar two(2);
    // h = q ⊗ m ⊗ q* (eq. 45), b = (√(h_x² + h_y²), 0, h_z) (eq. 46); tb = 2·b.
    const Vec3<Scalar> hm = rotate(qn, m);
    const Scalar tbx = two * std::sqrt(hm.x() * hm.x() + hm.y() * hm.y()), tbz = two * hm.z();
    const Scalar fbx = tbx * (Scalar(0.5) - q2 * q2 - q3 * q3) + tbz * (q1 * q3 - q0 * q2) - m.x();
    const Scalar fby = tbx * (q1 * q2 - q0 * q3) + tbz * (q0 * q1 + q2 * q3) - m.y();
    const Scalar fbz = tbx * (q0 * q2 + q1 * q3) + tbz * (Scalar(0.5) - q1 * q1 - q2 * q2) - m.z();
    const Scalar fx = two * (q1 * q3 - q0 * q2) - a.x(), fy = two * (q0 * q1 + q2 * q3) - a.y();
    const Scalar fz = Scalar(1) - two * q1 * q1 - two * q2 * q2 - a.z();
    const Scalar s0 =
        -two * q2 * fx + two * q1 * fy - tbz * q2 * fbx + (-tbx * q3 + tbz * q1) * fby + tbx * q2 * fbz;
    const Scalar s1 = two * q3 * fx + two * q0 * fy - Scalar(4) * q1 * fz + tbz * q3 * fbx +
                      (tbx * q2 + tbz * q0) * fby + (tbx * q3 - two * tbz * q1) * fbz;
    const Scalar s2 = -two * q0 * fx + two * q3 * fy - Scalar(4) * q2 * fz +
                      (-two * tbx * q2 - tbz * q0) * fbx + (tbx * q1 + tbz * q3) * fby +
                      (tbx * q0 - two * tbz * q2) * fbz;
    const Scalar s3 = two * q1 * fx + two * q2 * fy + (-two * tbx * q3 + tbz * q1) * fbx +
                      (-tbx * q0 + tbz * q2) * fby + tbx * q1 * fbz;
    const Quaternion<Scalar> g = multiply(r, Quaternion<Scalar>{s0, s1, s2, s3});
    g0 = g.w, g1 = g.x, g2 = g.y, g3 = g.z;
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
