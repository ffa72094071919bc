// Quaternion algebra on imulab::Quaternion (Hamilton, [w x y z], q_earth_sensor; see conventions.hpp).
// Header only, Scalar = float or double, no heap, no exceptions, no I/O.
//
// Degenerate input is handled where it arises. Functions whose input can be degenerate return a
// QuatResult with a status:
//   Ok         the result is a unit quaternion;
//   Degenerate the input has no direction (norm below ε, zero vector, singular/reflecting matrix):
//              the result is the identity, never NaN, so a caller that ignores the flag stays finite;
//   NonFinite  the input holds NaN or ±inf: the result is all-NaN, so that it cannot pass for a
//              normal-looking orientation downstream even if the flag is ignored.
// Functions returning a plain value propagate NaN from their inputs (never mask it).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <type_traits>  // std::type_identity_t: vector arguments may be Eigen expressions

#include "imulab/core/conventions.hpp"
#include "imulab/core/types.hpp"

namespace imulab {

enum class MathStatus : unsigned char { Ok, Degenerate, NonFinite };

template <typename Scalar>
struct QuatResult {
  Quaternion<Scalar> q{};
  MathStatus status{MathStatus::Ok};
  constexpr bool ok() const { return status == MathStatus::Ok; }
};

namespace detail {

// Powers of the machine epsilon used as branch thresholds; ε^(1/k) cannot be constexpr-computed with
// <cmath> before C++26, so they are tabled (tests check them against std::sqrt / std::cbrt).
template <typename Scalar>
struct Eps;
template <>
struct Eps<float> {
  static constexpr float eps = 1.1920929e-7F;        // 2^-23
  static constexpr float sqrt_eps = 3.4526698e-4F;   // ε^(1/2)
  static constexpr float cbrt_eps = 4.9215667e-3F;   // ε^(1/3)
  static constexpr float root4_eps = 1.8581361e-2F;  // ε^(1/4)
};
template <>
struct Eps<double> {
  static constexpr double eps = 2.220446049250313e-16;  // 2^-52
  static constexpr double sqrt_eps = 1.4901161193847656e-8;
  static constexpr double cbrt_eps = 6.0554544523933395e-6;
  static constexpr double root4_eps = 1.220703125e-4;
};

template <typename Scalar>
constexpr Quaternion<Scalar> nan_quaternion() {
  constexpr Scalar n = std::numeric_limits<Scalar>::quiet_NaN();
  return {n, n, n, n};
}

}  // namespace detail

template <typename Scalar>
bool is_finite(const Quaternion<Scalar>& q) {
  return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}
template <typename Scalar>
bool is_finite(const Vec3<Scalar>& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

// Hamilton product p ⊗ q (the thesis' appendix "Multiplikation", which is correct).
template <typename Scalar>
constexpr Quaternion<Scalar> multiply(const Quaternion<Scalar>& p, const Quaternion<Scalar>& q) {
  return {p.w * q.w - p.x * q.x - p.y * q.y - p.z * q.z, p.w * q.x + p.x * q.w + p.y * q.z - p.z * q.y,
          p.w * q.y - p.x * q.z + p.y * q.w + p.z * q.x, p.w * q.z + p.x * q.y - p.y * q.x + p.z * q.w};
}
template <typename Scalar>
constexpr Quaternion<Scalar> operator*(const Quaternion<Scalar>& p, const Quaternion<Scalar>& q) {
  return multiply(p, q);
}

template <typename Scalar>
constexpr Quaternion<Scalar> conjugate(const Quaternion<Scalar>& q) {
  return {q.w, -q.x, -q.y, -q.z};
}
template <typename Scalar>
constexpr Quaternion<Scalar> negate(const Quaternion<Scalar>& q) {
  return {-q.w, -q.x, -q.y, -q.z};
}
template <typename Scalar>
constexpr Scalar dot(const Quaternion<Scalar>& p, const Quaternion<Scalar>& q) {
  return p.w * q.w + p.x * q.x + p.y * q.y + p.z * q.z;
}
template <typename Scalar>
constexpr Scalar squared_norm(const Quaternion<Scalar>& q) {
  return dot(q, q);
}

// |q|, without overflow or underflow of the squares (rescaled by the largest component if needed).
template <typename Scalar>
Scalar norm(const Quaternion<Scalar>& q) {
  const Scalar n2 = squared_norm(q);
  if (n2 >= std::numeric_limits<Scalar>::min() && n2 <= std::numeric_limits<Scalar>::max())
    return std::sqrt(n2);
  if (std::isnan(n2)) return n2;  // a NaN component (squares of ±inf give +inf, not NaN)
  const Scalar m =
      std::fmax(std::fmax(std::fabs(q.w), std::fabs(q.x)), std::fmax(std::fabs(q.y), std::fabs(q.z)));
  if (m == Scalar(0) || std::isinf(m)) return m;
  const Quaternion<Scalar> s{q.w / m, q.x / m, q.y / m, q.z / m};
  return m * std::sqrt(squared_norm(s));
}

// q / |q|. A norm below ε gives the identity with status Degenerate: such a quaternion has lost its
// direction to rounding, and an orientation filter is better served by a flagged reset than by NaN.
template <typename Scalar>
QuatResult<Scalar> normalise(const Quaternion<Scalar>& q) {
  if (!is_finite(q)) return {detail::nan_quaternion<Scalar>(), MathStatus::NonFinite};
  const Scalar n = norm(q);
  if (!(n >= detail::Eps<Scalar>::eps)) return {Quaternion<Scalar>::identity(), MathStatus::Degenerate};
  return {{q.w / n, q.x / n, q.y / n, q.z / n}, MathStatus::Ok};
}

// q⁻¹ = q* / |q|²; Degenerate (identity) when |q| < ε, as in normalise.
template <typename Scalar>
QuatResult<Scalar> inverse(const Quaternion<Scalar>& q) {
  if (!is_finite(q)) return {detail::nan_quaternion<Scalar>(), MathStatus::NonFinite};
  const Scalar n = norm(q);
  if (!(n >= detail::Eps<Scalar>::eps)) return {Quaternion<Scalar>::identity(), MathStatus::Degenerate};
  const Quaternion<Scalar> c = conjugate(q);
  // Two divisions by n rather than one by n², which underflows for n near ε in float.
  return {{c.w / n / n, c.x / n / n, c.y / n / n, c.z / n / n}, MathStatus::Ok};
}

// The representative of ±q whose first non-zero component (in w, x, y, z order) is positive, so that
// q and −q compare equal after canonical(); in particular w ≥ 0. NaN passes through unchanged.
template <typename Scalar>
constexpr Quaternion<Scalar> canonical(const Quaternion<Scalar>& q) {
  const Scalar first = q.w != Scalar(0) ? q.w : q.x != Scalar(0) ? q.x : q.y != Scalar(0) ? q.y : q.z;
  return first < Scalar(0) ? negate(q) : q;
}

// v_E = q ⊗ v_S ⊗ q* for unit q, as v + w·t + u × t with t = 2 u × v (same as R(q)·v, fewer flops).
template <typename Scalar>
Vec3<Scalar> rotate(const Quaternion<Scalar>& q, const std::type_identity_t<Vec3<Scalar>>& v) {
  const Vec3<Scalar> u = q.vec();
  const Vec3<Scalar> t = Scalar(2) * u.cross(v);
  return v + q.w * t + u.cross(t);
}
// v_S = q* ⊗ v_E ⊗ q for unit q: the inverse rotation, R(q)ᵀ·v.
template <typename Scalar>
Vec3<Scalar> rotate_inverse(const Quaternion<Scalar>& q, const std::type_identity_t<Vec3<Scalar>>& v) {
  return rotate(conjugate(q), v);
}

// Exp map from a rotation vector (axis × angle, rad) to the unit quaternion of that rotation:
// [cos(θ/2), sin(θ/2)/θ · v], θ = |v| (the SO(3) Exp of Solà et al., "A micro Lie theory", eq. 101).
// Below θ = ε^(1/4) the Taylor series to θ⁴ is used, whose truncation (θ⁶ terms) is below ε^(3/2), so
// the result is smooth and exact at θ = 0 where sin(θ/2)/θ is 0/0.
template <typename Scalar>
Quaternion<Scalar> exp_map(const Vec3<Scalar>& rotvec_rad) {
  const Scalar theta2 = rotvec_rad.squaredNorm();
  const Scalar theta = std::sqrt(theta2);
  Scalar w;
  Scalar k;  // sin(θ/2)/θ
  if (theta < detail::Eps<Scalar>::root4_eps) {
    const Scalar theta4 = theta2 * theta2;
    w = Scalar(1) - theta2 / Scalar(8) + theta4 / Scalar(384);
    k = Scalar(0.5) - theta2 / Scalar(48) + theta4 / Scalar(3840);
  } else {
    w = std::cos(theta / Scalar(2));
    k = std::sin(theta / Scalar(2)) / theta;
  }
  return {w, k * rotvec_rad.x(), k * rotvec_rad.y(), k * rotvec_rad.z()};
}

// Accepts any Eigen 3-vector expression (e.g. Vec3::UnitX(), w * dt).
template <typename Derived>
Quaternion<typename Derived::Scalar> exp_map(const Eigen::MatrixBase<Derived>& rotvec_rad) {
  return exp_map(Vec3<typename Derived::Scalar>(rotvec_rad));
}

// Log map: the rotation vector (rad) of q/|q|, choosing the shorter of the two rotations q and −q
// represent, so the angle is in [0, π]. θ = 2·atan2(|u|, |w|) is accurate at every angle (unlike
// 2·acos(w)); for |u| < ε^(1/4)·w the ratio θ/|u| comes from its Taylor series 2/w·(1 − r²/3 + r⁴/5),
// r = |u|/w, exact at the identity where it is 0/0. Zero or non-finite q gives NaN.
template <typename Scalar>
Vec3<Scalar> log_map(const Quaternion<Scalar>& q) {
  const Quaternion<Scalar> p = q.w < Scalar(0) ? negate(q) : q;
  const Vec3<Scalar> u = p.vec();
  const Scalar s = u.norm();
  Scalar k;  // θ / |u|
  if (s < detail::Eps<Scalar>::root4_eps * p.w) {
    const Scalar r = s / p.w;
    const Scalar r2 = r * r;
    k = Scalar(2) / p.w * (Scalar(1) - r2 / Scalar(3) + r2 * r2 / Scalar(5));
  } else {
    k = Scalar(2) * std::atan2(s, p.w) / s;  // 0/0 = NaN for the zero quaternion, as documented
  }
  return k * u;
}

// Unit quaternion of a rotation by angle_rad about axis (any length). A zero-length axis gives the
// identity flagged Degenerate.
template <typename Scalar>
QuatResult<Scalar> from_axis_angle(const std::type_identity_t<Vec3<Scalar>>& axis, Scalar angle_rad) {
  if (!is_finite(axis) || !std::isfinite(angle_rad))
    return {detail::nan_quaternion<Scalar>(), MathStatus::NonFinite};
  const Scalar m = axis.cwiseAbs().maxCoeff();
  if (!(m >= std::numeric_limits<Scalar>::min()))
    return {Quaternion<Scalar>::identity(), MathStatus::Degenerate};
  const Vec3<Scalar> n = (axis / m).normalized();
  const Scalar s = std::sin(angle_rad / Scalar(2));
  return {{std::cos(angle_rad / Scalar(2)), s * n.x(), s * n.y(), s * n.z()}, MathStatus::Ok};
}

// The shortest rotation taking the direction of a to the direction of b (q with R(q)·â = b̂, w ≥ 0).
// - Same half-space (â·b̂ ≥ 0): q ∝ [1 + â·b̂, â × b̂], which equals 2cos(φ/2)·[cos(φ/2), sin(φ/2)·n]
//   and has no cancellation there.
// - Opposite half-space: the axis â × b̂ is re-projected perpendicular to â (its rounding error along
//   â would otherwise tilt the image of â by ε/|â × b̂|) and φ = atan2(|â × b̂|, â·b̂). When |â × b̂|
//   is at rounding level (exactly or nearly 180°) every axis perpendicular to â is a shortest
//   rotation: the one from â × e_k, e_k the basis axis least aligned with â, is taken. (The same
//   degenerate case as Fusion's "NaN when sensor and reference are exactly opposite".)
// Zero-length (or subnormal) a or b gives the identity flagged Degenerate.
template <typename Scalar>
QuatResult<Scalar> from_two_vectors(const Vec3<Scalar>& a, const Vec3<Scalar>& b) {
  if (!is_finite(a) || !is_finite(b)) return {detail::nan_quaternion<Scalar>(), MathStatus::NonFinite};
  const Scalar ma = a.cwiseAbs().maxCoeff();
  const Scalar mb = b.cwiseAbs().maxCoeff();
  constexpr Scalar tiny = std::numeric_limits<Scalar>::min();
  if (!(ma >= tiny) || !(mb >= tiny)) return {Quaternion<Scalar>::identity(), MathStatus::Degenerate};
  const Vec3<Scalar> ua = (a / ma).normalized();  // pre-scaled so the squares neither overflow nor underflow
  const Vec3<Scalar> ub = (b / mb).normalized();
  const Scalar d = ua.dot(ub);
  const Vec3<Scalar> c = ua.cross(ub);
  if (d >= Scalar(0)) {
    const QuatResult<Scalar> r = normalise(Quaternion<Scalar>{Scalar(1) + d, c.x(), c.y(), c.z()});
    return {r.q, MathStatus::Ok};
  }
  const Scalar s = c.norm();
  Vec3<Scalar> axis = c - c.dot(ua) * ua;
  const Scalar axis_norm = axis.norm();
  if (axis_norm > detail::Eps<Scalar>::eps) {
    axis /= axis_norm;
  } else {
    int k = 0;
    ua.cwiseAbs().minCoeff(&k);
    axis = ua.cross(Vec3<Scalar>::Unit(k)).normalized();
  }
  const Scalar half = std::atan2(s, d) / Scalar(2);
  const Scalar sh = std::sin(half);
  return {{std::cos(half), sh * axis.x(), sh * axis.y(), sh * axis.z()}, MathStatus::Ok};
}

template <typename DerivedA, typename DerivedB>
QuatResult<typename DerivedA::Scalar> from_two_vectors(const Eigen::MatrixBase<DerivedA>& a,
                                                       const Eigen::MatrixBase<DerivedB>& b) {
  using S = typename DerivedA::Scalar;
  return from_two_vectors(Vec3<S>(a), Vec3<S>(b));
}

// Normalised linear interpolation along the shorter arc (q1 is negated if q0·q1 < 0). Unit inputs.
template <typename Scalar>
Quaternion<Scalar> nlerp(const Quaternion<Scalar>& q0, const Quaternion<Scalar>& q1, Scalar t) {
  const Quaternion<Scalar> p = dot(q0, q1) < Scalar(0) ? negate(q1) : q1;
  return normalise(Quaternion<Scalar>{q0.w + t * (p.w - q0.w), q0.x + t * (p.x - q0.x),
                                      q0.y + t * (p.y - q0.y), q0.z + t * (p.z - q0.z)})
      .q;
}

// Spherical linear interpolation along the shorter arc, t in [0, 1] (extrapolates outside). Unit inputs.
// The angle Ω between q0 and q1 on S³ is taken as 2·atan2(|q0 − q1|, |q0 + q1|), accurate at all
// angles. Below Ω = ε^(1/3), nlerp is used: it differs from slerp by O(Ω³) < ε there, and slerp's
// sin(tΩ)/sin(Ω) is 0/0 at Ω = 0 (q with itself, or with −q).
template <typename Scalar>
Quaternion<Scalar> slerp(const Quaternion<Scalar>& q0, const Quaternion<Scalar>& q1, Scalar t) {
  const Quaternion<Scalar> p = dot(q0, q1) < Scalar(0) ? negate(q1) : q1;
  const Quaternion<Scalar> diff{q0.w - p.w, q0.x - p.x, q0.y - p.y, q0.z - p.z};
  const Quaternion<Scalar> sum{q0.w + p.w, q0.x + p.x, q0.y + p.y, q0.z + p.z};
  const Scalar omega = Scalar(2) * std::atan2(std::sqrt(squared_norm(diff)), std::sqrt(squared_norm(sum)));
  if (!(omega >= detail::Eps<Scalar>::cbrt_eps)) {
    if (omega != omega) return detail::nan_quaternion<Scalar>();
    return nlerp(q0, p, t);
  }
  const Scalar s = std::sin(omega);
  const Scalar a = std::sin((Scalar(1) - t) * omega) / s;
  const Scalar b = std::sin(t * omega) / s;
  // Renormalised so that slightly non-unit inputs do not pass their drift on.
  return normalise(Quaternion<Scalar>{a * q0.w + b * p.w, a * q0.x + b * p.x, a * q0.y + b * p.y,
                                      a * q0.z + b * p.z})
      .q;
}

// Rotation angle (rad, in [0, π]) of the relative orientation q0* ⊗ q1, i.e. the distance between two
// orientations regardless of the sign of either quaternion. atan2 form for accuracy near 0 and π.
template <typename Scalar>
Scalar angle_between(const Quaternion<Scalar>& q0, const Quaternion<Scalar>& q1) {
  const Quaternion<Scalar> r = multiply(conjugate(q0), q1);
  return Scalar(2) * std::atan2(r.vec().norm(), std::fabs(r.w));
}

// Conversions to and from Eigen's quaternion, which stores [x y z w] and uses the same Hamilton
// product and the same active-rotation matrix.
template <typename Scalar>
Eigen::Quaternion<Scalar> to_eigen(const Quaternion<Scalar>& q) {
  return Eigen::Quaternion<Scalar>(q.w, q.x, q.y, q.z);  // this constructor takes w first
}
template <typename Scalar>
Quaternion<Scalar> from_eigen(const Eigen::Quaternion<Scalar>& q) {
  return {q.w(), q.x(), q.y(), q.z()};
}

}  // namespace imulab
