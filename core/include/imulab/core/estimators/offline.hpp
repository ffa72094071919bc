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

  // What the forward pass leaves per sample for the fusion.
  struct Pass {
    Quaternion<Scalar> q = Quaternion<Scalar>::identity();  // filtered q_earth_sensor (no latency)
    Mat3<Scalar> p = Mat3<Scalar>::Identity();              // rad², attitude error covariance (earth)
    Vec3<Scalar> rate_radps = Vec3<Scalar>::Zero();         // bias-corrected rate (for latency)
  };

  OfflineSmoother() = default;
  explicit OfflineSmoother(const Params& p) : forward_(p) {}

  // The whole log: q_out[i] = smoothed orientation at sample i. All spans have one entry per sample.
  // Returns false (q_out untouched) when the sizes differ.
  bool smooth(std::span<const ImuSample<Scalar>> samples, std::span<const Scalar> dt_s,
              std::span<Quaternion<Scalar>> q_out, std::span<Pass> scratch) const {
    const std::size_t n = samples.size();
    if (dt_s.size() != n || q_out.size() != n || scratch.size() != n) return false;
    if (n == 0) return true;
    const Params& p = forward_.params();
    Filter fwd(p);
    for (std::size_t i = 0; i < n; ++i) {
      fwd.update(samples[i], dt_s[i]);
      scratch[i] = {fwd.filtered_orientation(), fwd.attitude_covariance(), fwd.state().rate_radps};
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

 private:
  static Quaternion<Scalar> fuse(const Pass& f, const Quaternion<Scalar>& qb, const Mat3<Scalar>& pb,
                                 Scalar latency_s) {
    const Vec3<Scalar> delta = log_map(multiply(qb, conjugate(f.q)));
    const Eigen::LDLT<Mat3<Scalar>> ldlt(Mat3<Scalar>(f.p + pb));
    Quaternion<Scalar> q = f.q;
    if (ldlt.info() == Eigen::Success) {
      // W·δ = P_f (P_f + P_b)⁻¹ δ (one right-hand side: no blocked solver, no heap).
      const Vec3<Scalar> step = f.p * ldlt.solve(delta);
      if (step.allFinite()) {
        const QuatResult<Scalar> r = normalise(multiply(exp_map(step), f.q));
        if (r.ok()) q = r.q;
      }
    }
    if (!(latency_s > Scalar(0))) return q;
    return detail::integrate_body_rate(q, f.rate_radps, latency_s);
  }

  Filter forward_{};
};

static_assert(OrientationEstimator<OfflineSmoother<double>>);
static_assert(OrientationEstimator<OfflineSmoother<float>>);

}  // namespace imulab::est
