// The thesis' EKF in corrected form: a multiplicative (error-state) quaternion EKF with the gravity
// direction as measurement (docs/thesis.md, "The misprints, and the forms imulab uses").
//
// State: q = q_earth_sensor (nominal) and the 3×3 covariance P of the rotation-vector error δθ in the
// sensor frame, q_true = q ⊗ exp(δθ). Why 3 states rather than the thesis' 4: the covariance of a unit
// quaternion is singular (the norm direction carries no information) and renormalising is not a
// Kalman step; the minimal error has a full-rank P and an exact reset (F. L. Markley, "Attitude error
// representations for Kalman filtering", JGCD 26(2), 2003; J. Solà, "Quaternion kinematics for the
// error-state Kalman filter", 2017, ch. 7).
//
//   predict   q ← q ⊗ exp(ω·dt);  P ← Φ·P·Φᵀ + σ_g²·dt·I,  Φ = R(exp(ω·dt))ᵀ       (Solà eq. 270)
//   measure   z = a/|a|,  h(q) = R(q)ᵀ·e_z (the "up" specific-force direction in the sensor frame)
//             H = ∂h(q ⊗ exp(δθ))/∂δθ = [h]×   (R(q Exp δθ)ᵀ = (I − [δθ]×)·R(q)ᵀ)
//   adaptive  e = | |a| − g | / g,  R = σ_a²·(1 + k_a·e²)·I; e > acc_reject → no update
//   gate      d² = νᵀS⁻¹ν > gate → no update (ν = z − h(q), S = H P Hᵀ + R, LDLT)
//   update    δθ = K·ν without its component along h (no heading from gravity), q ← normalise(q ⊗ exp(δθ)),
//   P ← Joseph form, reset Jacobian G = I − ½[δθ]×,
//             symmetrised
//   yaw cap   the variance along h (rotation about earth vertical: yaw, unobservable from gravity) is
//             capped at yaw_var_max, and trace(P) at 3·p_max, so P stays well conditioned for 24 h.
//
// The update multiplies on the manifold, so the sign of q never matters (h(q) = h(−q)).
// Diagnostics.innovation: ν = z − h(q), dimensionless (≈ rad for small angles).
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <limits>
#include <string_view>

#include "imulab/core/earth.hpp"
#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/rotation.hpp"

namespace imulab::est {

template <typename Scalar>
class QuaternionEkf {
 public:
  using ScalarType = Scalar;
  using Mat34 = Eigen::Matrix<Scalar, 3, 4>;
  static constexpr std::string_view kName = "quaternion-ekf";
  static constexpr std::string_view kSummary =
      "multiplicative quaternion EKF, gravity-direction measurement, adaptive R, gate";

  struct Params {
    Scalar gyr_noise = Scalar(0.001);     // rad/s/√Hz, gyro noise density σ_g (covers small bias errors)
    Scalar acc_noise = Scalar(0.05);      // 1 (unit vector, ≈ rad), σ_a of the normalised accel direction
    Scalar acc_adapt_gain = Scalar(400);  // 1, k_a in R = σ_a²(1 + k_a·e²), e = | |a| − g |/g
    Scalar acc_reject = Scalar(0.5);      // 1, e above this: no accel update
    Scalar gate = Scalar(16.27);          // 1, Mahalanobis d² gate (χ²₃ at 99.9 %)
    Scalar gate_reset_s = Scalar(2);      // s, gated this long without a break: re-level from the accel
    Scalar p0 = Scalar(0.1);              // rad², initial variance per axis
    Scalar yaw_var_max = Scalar(1);       // rad², cap of the variance about the vertical (yaw)
    Scalar p_max = Scalar(1);             // rad², cap of trace(P)/3
    Scalar gravity_mps2 = Scalar(earth::kStandardGravity_mps2);  // m/s², g
    Scalar acc_sat_mps2 = Scalar(
        19.6);  // m/s², full scale (the thesis' ±2 g range): a sample reaching it only predicts (0 = off)
    InputLimits<Scalar> limits{};  // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 11> kParams{{
      {"gyr_noise", "rad/s/sqrt(Hz)", "gyro noise density (process noise)", &Params::gyr_noise, Scalar(1e-7),
       Scalar(10)},
      {"acc_noise", "1", "std of the normalised accel direction (measurement noise)", &Params::acc_noise,
       Scalar(1e-6), Scalar(10)},
      {"acc_adapt_gain", "1", "k in R = acc_noise^2 (1 + k e^2), e = ||a|-g|/g", &Params::acc_adapt_gain,
       Scalar(0), Scalar(1e8)},
      {"acc_reject", "1", "relative |a| error above which the accel is not used", &Params::acc_reject,
       Scalar(0), Scalar(10)},
      {"gate", "1", "innovation gate on the Mahalanobis distance squared", &Params::gate, Scalar(0),
       Scalar(1e12)},
      {"gate_reset", "s", "time gated without a break after which tilt is re-levelled from the accel",
       &Params::gate_reset_s, Scalar(0), Scalar(1e6)},
      {"p0", "rad^2", "initial error variance per axis", &Params::p0, Scalar(1e-12), Scalar(10)},
      {"yaw_var_max", "rad^2", "cap of the yaw (vertical) error variance", &Params::yaw_var_max, Scalar(1e-9),
       Scalar(10)},
      {"p_max", "rad^2", "cap of the mean error variance trace(P)/3", &Params::p_max, Scalar(1e-9),
       Scalar(10)},
      {"gravity", "m/s^2", "gravity magnitude g", &Params::gravity_mps2, Scalar(1), Scalar(100)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
  }};

  struct State {
    Quaternion<Scalar> q = Quaternion<Scalar>::identity();  // q_earth_sensor
    Mat3<Scalar> p = Mat3<Scalar>::Identity();              // rad², covariance of δθ (sensor frame)
    bool initialised = false;    // false: the first usable accel sample sets roll/pitch (yaw 0)
    Scalar gated_s = Scalar(0);  // s, time since the last accel sample that passed the gate
  };

  QuaternionEkf() : QuaternionEkf(Params{}) {}
  explicit QuaternionEkf(const Params& p) : params_(p) { reset(); }

  // h(q) = R(q)ᵀ·e_z = (2(xz − wy), 2(yz + wx), w² − x² − y² + z²) for unit q.
  static Vec3<Scalar> h(const Quaternion<Scalar>& q) {
    return Vec3<Scalar>(Scalar(2) * (q.x * q.z - q.w * q.y), Scalar(2) * (q.y * q.z + q.w * q.x),
                        q.w * q.w - q.x * q.x - q.y * q.y + q.z * q.z);
  }
  // ∂h/∂δθ at δθ = 0 for q ⊗ exp(δθ): [h(q)]× (the Jacobian the filter uses).
  static Mat3<Scalar> jacobian_h(const Quaternion<Scalar>& q) { return skew(h(q)); }
  // ∂h/∂(w, x, y, z) of the polynomial form above (for 4-state formulations and the tests).
  static Mat34 jacobian_h_quat(const Quaternion<Scalar>& q) {
    const Scalar w = Scalar(2) * q.w, x = Scalar(2) * q.x, y = Scalar(2) * q.y, z = Scalar(2) * q.z;
    Mat34 j;
    j << -y, z, -w, x,  //
        x, w, z, y,     //
        w, -x, -y, z;
    return j;
  }

  UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    ++diag_.samples;
    const UpdateStatus in = check_input(s, dt, params_.limits);
    if (in != UpdateStatus::Ok) {
      count(diag_, in);
      return in;
    }
    const Vec3<Scalar>& a = s.acc_sensor_mps2;
    const Scalar m = a.cwiseAbs().maxCoeff();
    const bool usable = m >= std::numeric_limits<Scalar>::min() && !at_full_scale(m, params_.acc_sat_mps2);
    const Vec3<Scalar> z = usable ? Vec3<Scalar>((a / m).normalized()) : Vec3<Scalar>::Zero();
    const Scalar e =
        usable ? std::fabs(m * (a / m).norm() - params_.gravity_mps2) / params_.gravity_mps2 : Scalar(0);
    if (!st_.initialised) {
      st_.initialised = true;
      if (usable) {
        const TiltFromAccel<Scalar> t = tilt_from_accel(a);
        st_.q = to_quaternion(EulerZyx<Scalar>{t.roll_rad, t.pitch_rad, Scalar(0)});
      }
    }
    predict(s.gyr_sensor_radps, dt);
    if (!usable || !(e <= params_.acc_reject)) return reject();
    diag_.acc_norm_rel_error = e;
    // Correction on the manifold.
    const Vec3<Scalar> hq = h(st_.q);
    const Mat3<Scalar> hj = skew(hq);
    const Vec3<Scalar> nu = z - hq;
    diag_.innovation = nu;
    const Scalar r = params_.acc_noise * params_.acc_noise * (Scalar(1) + params_.acc_adapt_gain * e * e);
    Mat3<Scalar> sm = hj * st_.p * hj.transpose();
    sm.diagonal().array() += r;
    const Eigen::LDLT<Mat3<Scalar>> ldlt(sm);
    if (ldlt.info() != Eigen::Success) return reject();
    const Scalar d2 = nu.dot(ldlt.solve(nu));
    last_d2_ = d2;
    if (!(d2 <= params_.gate)) {
      // A gate alone would lock out a filter that is far off (wrong start, a long gap): after
      // gate_reset_s the tilt is re-levelled with the shortest rotation taking h(q) onto z (yaw kept).
      st_.gated_s += dt;
      if (!(st_.gated_s > params_.gate_reset_s)) return reject();
      st_.q = normalise(multiply(st_.q, from_two_vectors(z, hq).q)).q;
      st_.p = params_.p0 * Mat3<Scalar>::Identity();
      st_.gated_s = Scalar(0);
      count(diag_, UpdateStatus::Ok);
      return UpdateStatus::Ok;
    }
    st_.gated_s = Scalar(0);
    // K = P Hᵀ S⁻¹ = (S⁻¹ H P)ᵀ, column by column (a matrix right-hand side takes Eigen's blocked
    // solver, which may allocate).
    const Mat3<Scalar> hp = hj * st_.p;
    Mat3<Scalar> k;
    for (int j = 0; j < 3; ++j) k.row(j) = ldlt.solve(Vec3<Scalar>(hp.col(j))).transpose();
    // Gravity carries no heading: the component of K·ν along h (about the vertical) comes only from
    // cross-covariances of the linearisation and would turn yaw with every tilt correction; dropped.
    const Vec3<Scalar> dtheta_full = k * nu;
    const Vec3<Scalar> dtheta = dtheta_full - dtheta_full.dot(hq) * hq;
    const QuatResult<Scalar> qn = normalise(multiply(st_.q, exp_map(dtheta)));
    if (!qn.ok()) return reject();
    st_.q = qn.q;
    const Mat3<Scalar> ik = Mat3<Scalar>::Identity() - k * hj;
    Mat3<Scalar> p = ik * st_.p * ik.transpose() + r * k * k.transpose();
    const Mat3<Scalar> g = Mat3<Scalar>::Identity() - Scalar(0.5) * skew(dtheta);  // error reset
    p = g * p * g.transpose();
    st_.p = Scalar(0.5) * (p + p.transpose());
    cap_covariance();
    count(diag_, UpdateStatus::Ok);
    return UpdateStatus::Ok;
  }

  Quaternion<Scalar> orientation() const { return st_.q; }
  const Mat3<Scalar>& covariance() const { return st_.p; }
  Scalar last_mahalanobis2() const { return last_d2_; }  // 1, d² of the last accel update tried
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // q and P kept: no jump; new noise from the next step
  const State& state() const { return st_; }
  void set_state(const State& s) { st_ = s; }
  void reset() {
    st_ = State{};
    st_.p = params_.p0 * Mat3<Scalar>::Identity();
    diag_ = {};
    last_d2_ = Scalar(0);
  }
  void reset(const Quaternion<Scalar>& q) {
    reset();
    const QuatResult<Scalar> n = normalise(q);
    if (n.ok()) st_.q = n.q;
    st_.initialised = true;
  }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  void predict(const Vec3<Scalar>& gyr_radps, Scalar dt) {
    const Quaternion<Scalar> d = exp_map(Vec3<Scalar>(gyr_radps * dt));
    const QuatResult<Scalar> qn = normalise(multiply(st_.q, d));
    if (qn.ok()) st_.q = qn.q;
    const Mat3<Scalar> phi = to_rotation_matrix(d).transpose();
    Mat3<Scalar> p = phi * st_.p * phi.transpose();
    p.diagonal().array() += params_.gyr_noise * params_.gyr_noise * dt;
    st_.p = Scalar(0.5) * (p + p.transpose());
    cap_covariance();
  }
  // Caps the variance about the vertical (direction h in the sensor frame) by a congruence
  // T P Tᵀ, T = I + (√(cap/v) − 1)·h hᵀ, which keeps P positive definite; then trace(P) ≤ 3·p_max.
  void cap_covariance() {
    const Vec3<Scalar> u = h(st_.q).normalized();
    const Scalar v = u.dot(st_.p * u);
    if (v > params_.yaw_var_max) {
      const Mat3<Scalar> t =
          Mat3<Scalar>::Identity() + (std::sqrt(params_.yaw_var_max / v) - Scalar(1)) * (u * u.transpose());
      const Mat3<Scalar> p = t * st_.p * t.transpose();
      st_.p = Scalar(0.5) * (p + p.transpose());
    }
    const Scalar tr = st_.p.trace();
    if (tr > Scalar(3) * params_.p_max) st_.p *= Scalar(3) * params_.p_max / tr;
  }
  UpdateStatus reject() {
    count(diag_, UpdateStatus::AccRejected);
    return UpdateStatus::AccRejected;
  }

  Params params_;
  State st_;
  Diagnostics<Scalar> diag_;
  Scalar last_d2_ = Scalar(0);
};

static_assert(OrientationEstimator<QuaternionEkf<double>>);
static_assert(OrientationEstimator<QuaternionEkf<float>>);

}  // namespace imulab::est
