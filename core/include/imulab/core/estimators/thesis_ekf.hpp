// The thesis' quaternion EKF as printed (thesis ch. 5.4.1, eqs. 5-1 … 5-6, and table 1), kept
// faithful so that its behaviour, good and bad, can be shown. Corrected form: quaternion_ekf.hpp.
//
//   input     u = qΔ = exp(ω·dt), the gyro increment as a rotation              (ch. 5.4.1)
//   predict   x⁻ = x⁺ ⊗ qΔ                                                     (5-1)
//             P⁻ = F·P⁺·Fᵀ + Q,  F = ∂(x ⊗ qΔ)/∂x, the right-multiplication matrix of qΔ  (5-2)
//   measure   [dyn_acc = 1] a_n = C(x⁻)·a − G, a_stat = a − C(x⁻)ᵀ·a_n          (5-3, 5-4)
//             roll = atan2(a_y, a_z), pitch = atan2(−a_x, √(a_y² + a_z²))       (5-5, 5-6, atan2 forms)
//             z = q(roll, pitch, yaw = 0), the yaw "hard-coded" to 0
//   update    H = I:  K = P⁻·(P⁻ + R)⁻¹,  x⁺ = x⁻ + K·(z − x⁻),  P⁺ = (I − K)·P⁻   (4-7 … 4-9)
//
// What is not in the thesis and why:
// - x⁺ is renormalised (with status: a degenerate sum keeps x⁻), since the additive update leaves the
//   unit sphere and the next DCM would be skewed; the thesis' filter needed the same to stay usable.
// - P⁺ is computed in Joseph form (I−K)P⁻(I−K)ᵀ + K·R·Kᵀ and symmetrised: equal to (4-9) for this K,
//   but it cannot lose symmetry or positivity by rounding. The gain uses an LDLT solve.
// - Zero or saturated accelerometer readings skip the update (prediction only).
// The sign ambiguity (z and −z are the same orientation, but x⁻ − z is not small when they lie in
// opposite hemispheres) is kept, as printed. So is the self-cancelling dynamic-acceleration step:
// a_stat = a − Cᵀ(C·a − G) = Cᵀ·G exactly, the predicted gravity direction, so with dyn_acc = 1 the
// roll/pitch innovation is zero up to rounding and only the yaw pull towards 0 remains.
//
// Diagnostics.innovation: (roll_z − roll⁻, pitch_z − pitch⁻, 0 − yaw⁻) in rad, wrapped to (−π, π].
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <string_view>

#include "imulab/core/earth.hpp"
#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/rotation.hpp"

namespace imulab::est {

template <typename Scalar>
class ThesisEkf {
 public:
  using ScalarType = Scalar;
  using Mat4 = Eigen::Matrix<Scalar, 4, 4>;
  using Vec4 = Eigen::Matrix<Scalar, 4, 1>;
  static constexpr std::string_view kName = "thesis-ekf";
  static constexpr std::string_view kSummary =
      "thesis ch. 5 quaternion EKF as printed (accel roll/pitch quaternion, yaw = 0, H = I)";

  // The thesis' GUI edits the diagonals of Q and R (ch. 5.4.1.1, fig. 33); one value for all four
  // quaternion components here, which keeps P a multiple of I (F is orthogonal).
  struct Params {
    Scalar q_diag = Scalar(1e-6);   // 1 (quaternion component²) per step, diagonal of Q
    Scalar r_diag = Scalar(1e-3);   // 1 (quaternion component²), diagonal of R
    Scalar p0_diag = Scalar(1e-2);  // 1, diagonal of the initial P
    Scalar dyn_acc = Scalar(0);     // 0/1: apply the dynamic-acceleration removal of (5-3, 5-4)
    Scalar gravity_mps2 = Scalar(earth::kStandardGravity_mps2);  // m/s², |G| in (5-3)
    Scalar acc_sat_mps2 = Scalar(
        19.6);  // m/s², full scale (the thesis' ±2 g range): a sample reaching it only predicts (0 = off)
    InputLimits<Scalar> limits{};  // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 6> kParams{{
      {"q_diag", "1", "diagonal of Q (system covariance per step, quaternion components)", &Params::q_diag,
       Scalar(0), Scalar(1)},
      {"r_diag", "1", "diagonal of R (covariance of the accel roll/pitch quaternion)", &Params::r_diag,
       Scalar(1e-12), Scalar(1e3)},
      {"p0_diag", "1", "diagonal of the initial covariance P", &Params::p0_diag, Scalar(1e-12), Scalar(1e3)},
      {"dyn_acc", "0/1", "thesis dynamic-acceleration removal (5-3, 5-4); cancels itself", &Params::dyn_acc,
       Scalar(0), Scalar(1)},
      {"gravity", "m/s^2", "gravity magnitude G", &Params::gravity_mps2, Scalar(1), Scalar(100)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
  }};

  struct State {
    Quaternion<Scalar> q = Quaternion<Scalar>::identity();  // q_earth_sensor, the state x
    Mat4 p = Mat4::Identity();                              // 1, covariance of x
    bool initialised = false;  // false: the first usable accel sample sets roll/pitch (yaw 0)
  };

  ThesisEkf() : ThesisEkf(Params{}) {}
  explicit ThesisEkf(const Params& p) : params_(p) { reset(); }

  // The Jacobian (5-2): ∂(x ⊗ qΔ)/∂x, i.e. x ⊗ qΔ = F(qΔ)·x with x as [w x y z].
  static Mat4 jacobian_f(const Quaternion<Scalar>& d) {
    Mat4 f;
    f << d.w, -d.x, -d.y, -d.z,  //
        d.x, d.w, d.z, -d.y,     //
        d.y, -d.z, d.w, d.x,     //
        d.z, d.y, -d.x, d.w;
    return f;
  }
  // The system function (5-1).
  static Quaternion<Scalar> f(const Quaternion<Scalar>& x, const Quaternion<Scalar>& d) {
    return multiply(x, d);
  }

  UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    ++diag_.samples;
    const UpdateStatus in = check_input(s, dt, params_.limits);
    if (in != UpdateStatus::Ok) {
      count(diag_, in);
      return in;
    }
    const Vec3<Scalar>& a = s.acc_sensor_mps2;
    // Zero (below 1 % of g: no direction worth measuring) or saturated: prediction only.
    const Scalar amax = a.cwiseAbs().maxCoeff();
    const bool acc_ok =
        amax >= Scalar(0.01) * params_.gravity_mps2 && !at_full_scale(amax, params_.acc_sat_mps2);
    if (!st_.initialised) {
      st_.initialised = true;
      if (acc_ok) {
        const TiltFromAccel<Scalar> t = tilt_from_accel(a);
        st_.q = to_quaternion(EulerZyx<Scalar>{t.roll_rad, t.pitch_rad, Scalar(0)});
      }
    }
    // Prediction (5-1, 5-2).
    const Quaternion<Scalar> d = exp_map(Vec3<Scalar>(s.gyr_sensor_radps * dt));
    const Mat4 fj = jacobian_f(d);
    const QuatResult<Scalar> pred = normalise(f(st_.q, d));
    if (pred.ok()) st_.q = pred.q;
    st_.p = fj * st_.p * fj.transpose();
    st_.p.diagonal().array() += params_.q_diag;
    if (!acc_ok) {
      count(diag_, UpdateStatus::AccRejected);
      return UpdateStatus::AccRejected;
    }
    // Measurement (5-3 … 5-6).
    Vec3<Scalar> a_stat = a;
    if (params_.dyn_acc >= Scalar(0.5)) {
      const Mat3<Scalar> c = to_rotation_matrix(st_.q);
      const Vec3<Scalar> a_n = c * a - Vec3<Scalar>(Scalar(0), Scalar(0), params_.gravity_mps2);  // (5-3)
      a_stat = a - c.transpose() * a_n;                                                           // (5-4)
    }
    const TiltFromAccel<Scalar> t = tilt_from_accel(a_stat);
    if (t.status != MathStatus::Ok) {
      count(diag_, UpdateStatus::AccRejected);
      return UpdateStatus::AccRejected;
    }
    const Quaternion<Scalar> z = to_quaternion(EulerZyx<Scalar>{t.roll_rad, t.pitch_rad, Scalar(0)});
    const EulerZyx<Scalar> e = to_euler_zyx(st_.q);
    diag_.innovation = Vec3<Scalar>(wrap_pi(t.roll_rad - e.roll_rad), wrap_pi(t.pitch_rad - e.pitch_rad),
                                    wrap_pi(-e.yaw_rad));
    diag_.acc_norm_rel_error = std::fabs(a.norm() - params_.gravity_mps2) / params_.gravity_mps2;
    // Update with H = I (4-7 … 4-9): K = P⁻ S⁻¹, S = P⁻ + R symmetric, so K = (S⁻¹ P⁻)ᵀ.
    Mat4 sm = st_.p;
    sm.diagonal().array() += params_.r_diag;
    // Column by column: a matrix right-hand side takes Eigen's blocked solver, which may allocate.
    const Eigen::LDLT<Mat4> ldlt(sm);
    Mat4 k;
    for (int j = 0; j < 4; ++j) k.row(j) = ldlt.solve(Vec4(st_.p.col(j))).transpose();
    const Vec4 x(st_.q.w, st_.q.x, st_.q.y, st_.q.z);
    const Vec4 nu = Vec4(z.w, z.x, z.y, z.z) - x;
    const Vec4 xp = x + k * nu;
    const QuatResult<Scalar> upd = normalise(Quaternion<Scalar>{xp(0), xp(1), xp(2), xp(3)});
    if (upd.ok()) st_.q = upd.q;  // a degenerate sum (x⁻ ≈ −z with K ≈ I/2) keeps x⁻
    const Mat4 ik = Mat4::Identity() - k;
    Mat4 p = ik * st_.p * ik.transpose() + params_.r_diag * k * k.transpose();
    st_.p = Scalar(0.5) * (p + p.transpose());
    count(diag_, UpdateStatus::Ok);
    return UpdateStatus::Ok;
  }

  Quaternion<Scalar> orientation() const { return st_.q; }
  const Mat4& covariance() const { return st_.p; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // q and P kept: no jump in the output
  const State& state() const { return st_; }
  void set_state(const State& s) { st_ = s; }
  void reset() {
    st_ = State{};
    st_.p = params_.p0_diag * Mat4::Identity();
    diag_ = {};
  }
  void reset(const Quaternion<Scalar>& q) {
    reset();
    const QuatResult<Scalar> n = normalise(q);
    if (n.ok()) st_.q = n.q;
    st_.initialised = true;
  }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  Params params_;
  State st_;
  Diagnostics<Scalar> diag_;
};

static_assert(OrientationEstimator<ThesisEkf<double>>);
static_assert(OrientationEstimator<ThesisEkf<float>>);

}  // namespace imulab::est
