// OfflineSmoother ("offline"): the orientation of a recorded log from all of it, past and future.
//
// Two ErrorStateKf passes, one forward in time and one backward, fused sample by sample by their
// attitude covariances (the two-filter smoother: D. C. Fraser, J. E. Potter, "The optimum linear
// smoother as a combination of two optimum linear filters", IEEE TAC 14(4), 1969):
//
//   forward   the real-time filter over samples 0 … N−1; q_f(k), P_f(k) kept per sample
//   backward  the same filter over N−1 … 0, the step j+1 → j turning by −ω[j+1] and then seeing a[j]
//             (time runs backwards: the rotation reverses; the specific force does not, and the velocity it
//             integrates to changes sign, which the bounded-motion model does not mind). It starts from the
//             forward pass' last orientation, so both share one heading, with the usual initial tilt
//             variance.
//   fuse      δ = Log(q_b ⊗ q_f*) (earth frame), W = P_f (P_f + P_b)⁻¹, q_s = Exp(W·δ) ⊗ q_f
//
// update() alone is the forward (causal) filter, for the live paths; smooth() is the offline result.
// The caller provides the forward pass' storage (`scratch`, one Pass per sample): no heap here.
// Header only, Scalar = float or double, no exceptions.
#pragma once

#include <Eigen/Cholesky>
#include <array>
#include <cstddef>
#include <span>
#include <string_view>

#include "imulab/core/estimators/error_state_kf.hpp"

namespace imulab::est {

template <typename Scalar>
class OfflineSmoother {
 public:
  using ScalarType = Scalar;
  using Filter = ErrorStateKf<Scalar>;
  using Params = typename Filter::Params;
  using State = typename Filter::State;
  static constexpr std::string_view kName = "offline";
  static constexpr std::string_view kSummary =
      "offline: forward + backward eskf over the whole log, fused by their covariances";
  static constexpr auto kParams = Filter::kParams;

  // What the forward pass leaves per sample for the fusion. The covariance (symmetric: its upper
  // triangle xx, xy, xz, yy, yz, zz) and the rate are kept in float: they only weight and extrapolate
  // (on BROAD the mean inclination moved by 1.5e-11° against double storage). 72 bytes a sample in
  // double instead of 128 (the storage of a long log is what the
  // smoother costs most: 1.2 M samples of BROAD fill 86 MB).
  struct Pass {
    Quaternion<Scalar> q = Quaternion<Scalar>::identity();  // filtered q_earth_sensor (no latency)
    std::array<float, 6> p{1, 0, 0, 1, 0, 1};               // rad², attitude error covariance (earth)
    std::array<float, 3> rate_radps{};                      // bias-corrected rate (for latency)
  };
  static std::array<float, 6> upper(const Mat3<Scalar>& m) {
    return {float(m(0, 0)), float(m(0, 1)), float(m(0, 2)), float(m(1, 1)), float(m(1, 2)), float(m(2, 2))};
  }
  static Mat3<Scalar> full(const std::array<float, 6>& u) {
    Mat3<Scalar> m;
    m << Scalar(u[0]), Scalar(u[1]), Scalar(u[2]), Scalar(u[1]), Scalar(u[3]), Scalar(u[4]), Scalar(u[2]),
        Scalar(u[4]), Scalar(u[5]);
    return m;
  }
  static std::array<float, 3> to_float(const Vec3<Scalar>& v) {
    return {float(v.x()), float(v.y()), float(v.z())};
  }
  static Vec3<Scalar> rate(const Pass& f) {
    return {Scalar(f.rate_radps[0]), Scalar(f.rate_radps[1]), Scalar(f.rate_radps[2])};
  }

  OfflineSmoother() = default;
  explicit OfflineSmoother(const Params& p) : forward_(p) {}

  // The whole log: q_out[i] = smoothed orientation at sample i. All spans have one entry per sample.
  // Returns false (q_out untouched) when the sizes differ. The causal filter is then the forward pass'
  // at its end: its diagnostics count the log's skipped samples.
  bool smooth(std::span<const ImuSample<Scalar>> samples, std::span<const Scalar> dt_s,
              std::span<Quaternion<Scalar>> q_out, std::span<Pass> scratch) {
    const std::size_t n = samples.size();
    if (dt_s.size() != n || q_out.size() != n || scratch.size() != n) return false;
    if (n == 0) return true;
    const Params p = forward_.params();  // a copy: forward_ is overwritten at the end
    Filter fwd(p);
    for (std::size_t i = 0; i < n; ++i) {
      fwd.update(samples[i], dt_s[i]);
      scratch[i] = {fwd.filtered_orientation(), upper(fwd.attitude_covariance()),
                    to_float(fwd.state().rate_radps)};
    }
    Filter bwd(p);
    bwd.reset(scratch[n - 1].q);
    for (std::size_t j = n; j-- > 0;) {
      // The backward step from j+1 to j turns by −ω[j+1] over dt[j+1] and ends where the specific
      // force is a[j]. The last sample has no step after it: a still step of its own dt.
      ImuSample<Scalar> s = samples[j];
      s.gyr_sensor_radps = j + 1 < n ? Vec3<Scalar>(-samples[j + 1].gyr_sensor_radps) : Vec3<Scalar>::Zero();
      bwd.update(s, j + 1 < n ? dt_s[j + 1] : dt_s[j]);
      q_out[j] = fuse(scratch[j], bwd.filtered_orientation(), bwd.attitude_covariance(), p.latency_s);
    }
    forward_ = fwd;
    return true;
  }

  // The forward filter, per sample (the causal part of the smoother, for live use).
  UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) { return forward_.update(s, dt); }
  Quaternion<Scalar> orientation() const { return forward_.orientation(); }
  const Params& params() const { return forward_.params(); }
  void set_params(const Params& p) { forward_.set_params(p); }
  const State& state() const { return forward_.state(); }
  void set_state(const State& s) { forward_.set_state(s); }
  void reset() { forward_.reset(); }
  void reset(const Quaternion<Scalar>& q) { forward_.reset(q); }
  const Diagnostics<Scalar>& diagnostics() const { return forward_.diagnostics(); }

  // The fusion of one sample: δ = Log(q_b ⊗ q_f*), q_s = Exp(P_f (P_f + P_b)⁻¹ δ) ⊗ q_f, then the
  // latency extrapolation. fuse_reference() is the obvious form (Eigen's pivoting LDLT, the general
  // log and exp maps); fuse() the one smooth() uses: the two passes agree to a fraction of a degree,
  // so δ and the step are small-angle series, and P_f + P_b, symmetric positive definite, is solved by
  // LDLᵀ written out for 3×3 (no pivoting needed). A test holds the two to 1e-12.
  static Quaternion<Scalar> fuse_reference(const Pass& f, const Quaternion<Scalar>& qb,
                                           const Mat3<Scalar>& pb, Scalar latency_s) {
    const Mat3<Scalar> pf = full(f.p);
    const Vec3<Scalar> delta = log_map(multiply(qb, conjugate(f.q)));
    const Eigen::LDLT<Mat3<Scalar>> ldlt(Mat3<Scalar>(pf + pb));
    Quaternion<Scalar> q = f.q;
    if (ldlt.info() == Eigen::Success && ldlt.isPositive() && ldlt.vectorD().minCoeff() > Scalar(0)) {
      // W·δ = P_f (P_f + P_b)⁻¹ δ (one right-hand side: no blocked solver, no heap).
      const Vec3<Scalar> step = pf * ldlt.solve(delta);
      if (step.allFinite()) {
        const QuatResult<Scalar> r = normalise(multiply(exp_map(step), f.q));
        if (r.ok()) q = r.q;
      }
    }
    if (!(latency_s > Scalar(0))) return q;
    return detail::integrate_body_rate(q, rate(f), latency_s);
  }

  static Quaternion<Scalar> fuse(const Pass& f, const Quaternion<Scalar>& qb, const Mat3<Scalar>& pb,
                                 Scalar latency_s) {
    const std::array<Scalar, 6> pf{Scalar(f.p[0]), Scalar(f.p[1]), Scalar(f.p[2]),
                                   Scalar(f.p[3]), Scalar(f.p[4]), Scalar(f.p[5])};
    Vec3<Scalar> x;
    Quaternion<Scalar> q = f.q;
    if (solve_sum(pf, pb, small_log(multiply(qb, conjugate(f.q))), x)) {
      const Vec3<Scalar> step(pf[0] * x.x() + pf[1] * x.y() + pf[2] * x.z(),
                              pf[1] * x.x() + pf[3] * x.y() + pf[4] * x.z(),
                              pf[2] * x.x() + pf[4] * x.y() + pf[5] * x.z());  // P_f·x
      if (is_finite(step)) q = detail::renormalised_or(multiply(detail::exp_step(step), f.q), f.q);
    }
    if (!(latency_s > Scalar(0))) return q;
    return detail::integrate_body_rate(q, rate(f), latency_s);
  }

  // x = (P_f + P_b)⁻¹·δ by S = L·D·Lᵀ (L unit lower triangular) written out for 3×3; false when S is
  // not positive definite (NaN fails every test too).
  static bool solve_sum(const std::array<Scalar, 6>& pf, const Mat3<Scalar>& pb, const Vec3<Scalar>& d,
                        Vec3<Scalar>& x) {
    const Scalar s00 = pf[0] + pb(0, 0), s01 = pf[1] + pb(0, 1), s02 = pf[2] + pb(0, 2);
    const Scalar s11 = pf[3] + pb(1, 1), s12 = pf[4] + pb(1, 2), s22 = pf[5] + pb(2, 2);
    const Scalar d0 = s00;
    if (!(d0 > Scalar(0))) return false;
    const Scalar i0 = Scalar(1) / d0;
    const Scalar l10 = s01 * i0, l20 = s02 * i0;
    const Scalar d1 = s11 - l10 * s01;
    if (!(d1 > Scalar(0))) return false;
    const Scalar i1 = Scalar(1) / d1;
    const Scalar l21 = (s12 - l20 * s01) * i1;
    const Scalar d2 = s22 - l20 * s02 - l21 * l21 * d1;
    if (!(d2 > Scalar(0))) return false;
    const Scalar y1 = d.y() - l10 * d.x();
    const Scalar y2 = d.z() - l20 * d.x() - l21 * y1;
    const Scalar x2 = y2 / d2;
    const Scalar x1 = y1 * i1 - l21 * x2;
    x = {d.x() * i0 - l10 * x1 - l20 * x2, x1, x2};
    return true;
  }

  // log_map for the small difference of the two passes: below 0.1 rad, θ/|u| = 2/w·(1 − r²/3 + r⁴/5 −
  // …), r = |u|/w = tan(θ/2) < 0.05, to r¹²/13 (the first omitted term, r¹⁴/15, is below 1e-19): no
  // square root and no atan2. Larger angles (and NaN) take log_map.
  static Vec3<Scalar> small_log(const Quaternion<Scalar>& e) {
    const Quaternion<Scalar> p = e.w < Scalar(0) ? negate(e) : e;
    const Scalar u2 = p.x * p.x + p.y * p.y + p.z * p.z;
    if (!(u2 < Scalar(0.0025) * p.w * p.w)) return log_map(e);  // r ≥ 0.05 (θ ≳ 0.1 rad), or NaN
    const Scalar iw = Scalar(1) / p.w;
    const Scalar r2 = u2 * iw * iw;
    constexpr Scalar c3 = Scalar(1.0 / 3), c5 = Scalar(1.0 / 5), c7 = Scalar(1.0 / 7), c9 = Scalar(1.0 / 9);
    constexpr Scalar c11 = Scalar(1.0 / 11), c13 = Scalar(1.0 / 13);
    const Scalar k =
        Scalar(2) * iw * (Scalar(1) - r2 * (c3 - r2 * (c5 - r2 * (c7 - r2 * (c9 - r2 * (c11 - r2 * c13))))));
    return {k * p.x, k * p.y, k * p.z};
  }

 private:
  Filter forward_{};
};

static_assert(OrientationEstimator<OfflineSmoother<double>>);
static_assert(OrientationEstimator<OfflineSmoother<float>>);

}  // namespace imulab::est
