// The slow obvious ErrorStateKf: the same equations with dense 12×12 matrices (Φ·P·Φᵀ, Joseph-form
// updates with the scale's consider rows zeroed in the gain), as the reference the block-wise
// core/estimators/error_state_kf.hpp is compared against. Same Params (the core class' own; it runs at every
// sample, as the core class does with update_s = 0).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <string_view>

#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"
#include "imulab/core/rotation.hpp"

namespace imulab::test {
using namespace imulab::est;

template <typename Scalar>
class DenseEskf {
 public:
  using ScalarType = Scalar;
  static constexpr int kN = 12;  // [δθ, δv, δb, δk]
  using MatN = Eigen::Matrix<Scalar, kN, kN>;
  using VecN = Eigen::Matrix<Scalar, kN, 1>;
  static constexpr std::string_view kName = "eskf";
  static constexpr std::string_view kSummary =
      "error-state KF: attitude, velocity, gyro bias; bounded-motion pseudo-measurement, rest detection";

  using Params = typename est::ErrorStateKf<Scalar>::Params;
  static constexpr auto kParams = est::ErrorStateKf<Scalar>::kParams;

  struct State {
    Quaternion<Scalar> q_earth_sensor = Quaternion<Scalar>::identity();
    Vec3<Scalar> vel_mps = Vec3<Scalar>::Zero();
    Vec3<Scalar> bias_radps = Vec3<Scalar>::Zero();
    Vec3<Scalar> gyr_scale = Vec3<Scalar>::Ones();
    MatN p = MatN::Identity();
    Vec3<Scalar> gyr_lp = Vec3<Scalar>::Zero();
    Vec3<Scalar> acc_lp = Vec3<Scalar>::Zero();
    Vec3<Scalar> acc_rest0 = Vec3<Scalar>::Zero();  // m/s², acc_lp when the still period began
    Vec3<Scalar> rate_radps = Vec3<Scalar>::Zero();
    Scalar rest_s = Scalar(0);
    bool started = false;
    bool lp_started = false;
  };

  DenseEskf() : DenseEskf(Params{}) {}
  explicit DenseEskf(const Params& p) : params_(p) { reset(); }

  UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) {
    ++diag_.samples;
    const UpdateStatus in = check_input(s, dt, params_.limits);
    if (in != UpdateStatus::Ok) {
      count(diag_, in);
      return in;
    }
    const est::detail::AccUse<Scalar> acc = est::detail::check_acc(s.acc_sensor_mps2, params_.acc_sat_mps2);
    diag_.acc_norm_rel_error = acc.rel_error;
    if (!st_.started && acc.usable) {
      st_.started = true;
      st_.q_earth_sensor = est::detail::tilt_from_acc(acc.dir);
      st_.p = initial_covariance();
    }
    if (!st_.lp_started && acc.usable) {
      st_.lp_started = true;
      st_.gyr_lp = s.gyr_sensor_radps;
      st_.acc_lp = s.acc_sensor_mps2;
    }
    const bool rest = detect_rest(s, dt, acc.usable);
    const Vec3<Scalar> u = s.gyr_sensor_radps - st_.bias_radps;
    const Scalar th = params_.gyr_scale_rate;
    const Vec3<Scalar> excited = (u.array().square() > th * th).template cast<Scalar>();
    predict(s, dt, acc.usable);
    const Scalar sv = rest ? params_.rest_vel : params_.motion_vel;
    correct_velocity(sv * sv, excited);
    if (rest) correct_bias(s.gyr_sensor_radps, params_.rest_gyr * params_.rest_gyr, Vec3<Scalar>::Zero());
    cap_yaw();
    diag_.rest = rest;
    diag_.gyr_bias_radps = st_.bias_radps;
    diag_.innovation = -st_.vel_mps;
    const UpdateStatus out = acc.usable ? UpdateStatus::Ok : UpdateStatus::AccRejected;
    count(diag_, out);
    return out;
  }

  // The estimate, extrapolated by Params::latency_s with the last bias-corrected rate.
  Quaternion<Scalar> orientation() const {
    if (!(params_.latency_s > Scalar(0))) return st_.q_earth_sensor;
    return est::detail::integrate_body_rate(st_.q_earth_sensor, st_.rate_radps, params_.latency_s);
  }
  // The filter's own estimate at the time of the last sample (no extrapolation).
  const Quaternion<Scalar>& filtered_orientation() const { return st_.q_earth_sensor; }
  // 3×3 covariance of the attitude error δθ (earth frame, rad²).
  Mat3<Scalar> attitude_covariance() const { return st_.p.template topLeftCorner<3, 3>(); }
  const Vec3<Scalar>& bias() const { return st_.bias_radps; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) { params_ = p; }  // state kept: no jump; new noise from the next step
  const State& state() const { return st_; }
  void set_state(const State& s) {
    st_ = s;
    st_.q_earth_sensor = est::detail::unit_or_identity(s.q_earth_sensor);
  }
  void reset() {
    st_ = State{};
    st_.p = initial_covariance();
    diag_ = {};
  }
  void reset(const Quaternion<Scalar>& q) {
    reset();
    st_.q_earth_sensor = est::detail::unit_or_identity(q);
    st_.started = true;
  }
  // The covariance a start from the accelerometer tilt (or reset(q)) begins with; read from the
  // parameters at the first sample, so parameters set after construction count.
  MatN initial_covariance() const {
    MatN p = MatN::Zero();
    const Scalar v0 = Scalar(0.01);  // (m/s)², (m)²: the sensor starts nearly still
    p.diagonal() << params_.p0_tilt, params_.p0_tilt, params_.p0_tilt, v0, v0, v0, params_.p0_bias,
        params_.p0_bias, params_.p0_bias, params_.gyr_scale_p0, params_.gyr_scale_p0, params_.gyr_scale_p0;
    return p;
  }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

 private:
  static Mat3<Scalar> skew(const Vec3<Scalar>& v) {
    Mat3<Scalar> m;
    m << Scalar(0), -v.z(), v.y(),  //
        v.z(), Scalar(0), -v.x(),   //
        -v.y(), v.x(), Scalar(0);
    return m;
  }

  bool detect_rest(const ImuSample<Scalar>& s, Scalar dt, bool acc_usable) {
    const Scalar k = Scalar(1) - std::exp(-dt / params_.rest_tau_s);
    st_.gyr_lp += k * (s.gyr_sensor_radps - st_.gyr_lp);
    st_.acc_lp += k * (s.acc_sensor_mps2 - st_.acc_lp);
    const Scalar tg2 = params_.rest_th_gyr * params_.rest_th_gyr;
    const Scalar ta2 = params_.rest_th_acc * params_.rest_th_acc;
    // Steady, gravity not turning since the still period began, the bias-corrected rate about the
    // vertical within th_gyr widened by 3σ of the bias about it.
    const Scalar an = st_.acc_lp.norm();
    bool still = acc_usable && an > Scalar(0) && (s.gyr_sensor_radps - st_.gyr_lp).squaredNorm() < tg2 &&
                 (s.acc_sensor_mps2 - st_.acc_lp).squaredNorm() < ta2;
    if (still) {
      if (st_.rest_s == Scalar(0)) st_.acc_rest0 = st_.acc_lp;
      const Scalar turned = params_.rest_th_gyr * an * std::max(st_.rest_s, params_.rest_tau_s);
      const Vec3<Scalar> up = st_.acc_lp / an;
      const Scalar vert = (st_.gyr_lp - st_.bias_radps).dot(up);
      const Mat3<Scalar> pb = st_.p.template block<3, 3>(6, 6);
      still = (st_.acc_lp - st_.acc_rest0).norm() < turned && vert * vert < tg2 + Scalar(9) * up.dot(pb * up);
    }
    st_.rest_s = still ? st_.rest_s + dt : Scalar(0);
    return st_.rest_s >= params_.rest_min_s;
  }

  void predict(const ImuSample<Scalar>& s, Scalar dt, bool acc_usable) {
    const Vec3<Scalar> u = s.gyr_sensor_radps - st_.bias_radps;
    const Vec3<Scalar> w = st_.gyr_scale.cwiseProduct(u);
    st_.rate_radps = w;
    st_.q_earth_sensor = est::detail::integrate_body_rate(st_.q_earth_sensor, w, dt);
    const Mat3<Scalar> r = to_rotation_matrix(st_.q_earth_sensor);
    MatN phi = MatN::Identity();
    phi.template block<3, 3>(0, 6) = -r * dt;
    phi.template block<3, 3>(0, 9) = r * u.asDiagonal() * dt;
    Scalar qv = params_.acc_noise * params_.acc_noise * dt;
    if (acc_usable) {
      const Vec3<Scalar> f = r * s.acc_sensor_mps2;
      st_.vel_mps += (f - Vec3<Scalar>(Scalar(0), Scalar(0), params_.gravity_mps2)) * dt;
      Mat3<Scalar> fx = -skew(f);
      if (!(st_.p(2, 2) < Scalar(0.1))) fx.col(2).setZero();  // the heading column only while small
      phi.template block<3, 3>(3, 0) = fx * dt;
    } else {
      const Scalar gd = params_.gravity_mps2 * dt;
      qv += gd * gd;
    }
    MatN p = phi * st_.p * phi.transpose();
    const Scalar sg = params_.gyr_noise + params_.gyr_rate_noise * w.norm();
    const Scalar qg = sg * sg * dt;
    const Scalar qb = params_.bias_walk * params_.bias_walk * dt;
    const Scalar qk = params_.gyr_scale_walk * params_.gyr_scale_walk * dt;
    p.diagonal() += (VecN() << qg, qg, qg, qv, qv, qv, qb, qb, qb, qk, qk, qk).finished();
    st_.p = Scalar(0.5) * (p + p.transpose());
  }

  // z = 0 for v (H = [0 I 0]); r = variance per axis.
  void correct_velocity(Scalar r, const Vec3<Scalar>& excited) {
    const Vec3<Scalar> nu = -st_.vel_mps;
    Mat3<Scalar> sm = st_.p.template block<3, 3>(3, 3);
    sm.diagonal().array() += r;
    apply<3>(nu, sm, st_.p.template middleCols<3>(3), r, excited);
  }
  // z = ω_m for b (H = [0 0 I]) at rest.
  void correct_bias(const Vec3<Scalar>& gyr, Scalar r, const Vec3<Scalar>& excited) {
    const Vec3<Scalar> nu = gyr - st_.bias_radps;
    Mat3<Scalar> sm = st_.p.template block<3, 3>(6, 6);
    sm.diagonal().array() += r;
    apply<6>(nu, sm, st_.p.template middleCols<3>(6), r, excited);
  }
  // The update for a measurement whose H selects the 3 states from `first`: PHᵀ = P.middleCols.
  // The scale rows of K are zeroed where the axis is not `excited` (consider states); the Joseph form
  // holds for any gain.
  template <int First, typename Cols>
  void apply(const Vec3<Scalar>& nu, const Mat3<Scalar>& sm, const Cols& pht_in, Scalar r,
             const Vec3<Scalar>& excited) {
    const Eigen::Matrix<Scalar, kN, 3> pht = pht_in;
    const Eigen::LDLT<Mat3<Scalar>> ldlt(sm);
    if (ldlt.info() != Eigen::Success) return;
    Eigen::Matrix<Scalar, kN, 3> k;
    for (int i = 0; i < kN; ++i) k.row(i) = ldlt.solve(Vec3<Scalar>(pht.row(i).transpose())).transpose();
    for (int i = 0; i < 3; ++i) k.row(9 + i) *= excited(i);
    const VecN dx = k * nu;
    if (!dx.allFinite()) return;
    MatN ikh = MatN::Identity();
    ikh.template middleCols<3>(First) -= k;
    MatN p = ikh * st_.p * ikh.transpose() + r * k * k.transpose();
    st_.p = Scalar(0.5) * (p + p.transpose());
    const QuatResult<Scalar> qn =
        normalise(multiply(exp_map(Vec3<Scalar>(dx.template head<3>())), st_.q_earth_sensor));
    if (qn.ok()) st_.q_earth_sensor = qn.q;
    st_.vel_mps += dx.template segment<3>(3);
    st_.bias_radps += dx.template segment<3>(6);
    st_.gyr_scale = (st_.gyr_scale + dx.template tail<3>()).cwiseMax(Scalar(0.9)).cwiseMin(Scalar(1.1));
  }

  // Caps the variance of the heading error (δθ_z, earth frame) by scaling its row and column.
  void cap_yaw() {
    const Scalar v = st_.p(2, 2);
    if (!(v > params_.yaw_var_max)) return;
    const Scalar c = std::sqrt(params_.yaw_var_max / v);
    st_.p.row(2) *= c;
    st_.p.col(2) *= c;
  }

  Params params_;
  State st_;
  Diagnostics<Scalar> diag_;
};

static_assert(OrientationEstimator<DenseEskf<double>>);
static_assert(OrientationEstimator<DenseEskf<float>>);

}  // namespace imulab::test
