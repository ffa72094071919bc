// Shared helpers of the core tests: random orientations with a fixed seed and reference metrics
// computed in long double (returned as double), so that a metric's own rounding does not eat the tolerance it
// checks.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "imulab/core/quaternion.hpp"
#include "imulab/core/types.hpp"

namespace imulab::test {

using Scalars = ::testing::Types<float, double>;

template <typename S>
constexpr S kEps = std::numeric_limits<S>::epsilon();

inline constexpr int kCases = 20000;          // random cases per property (the brief asks for ≥ 10⁴)
inline constexpr unsigned kSeed = 20160120U;  // fixed: the thesis' submission date

// Uniform on SO(3): a 4-D standard normal, normalised (Marsaglia 1972), computed in double, then
// rounded to S (so in float |q| = 1 within one rounding per component).
template <typename S>
Quaternion<S> random_quat(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  double w = n(rng), x = n(rng), y = n(rng), z = n(rng);
  const double m = std::sqrt(w * w + x * x + y * y + z * z);
  return {S(w / m), S(x / m), S(y / m), S(z / m)};
}

template <typename S>
Vec3<S> random_vec(std::mt19937& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  return Vec3<S>(S(n(rng)), S(n(rng)), S(n(rng)));
}

template <typename S>
S uniform(std::mt19937& rng, double lo, double hi) {
  return S(std::uniform_real_distribution<double>(lo, hi)(rng));
}

// Rotation angle between the orientations of a and b (rad), computed in long double, sign-independent.
template <typename S>
double orientation_distance(const Quaternion<S>& a, const Quaternion<S>& b) {
  using L = long double;
  const L na = std::sqrt(L(a.w) * a.w + L(a.x) * a.x + L(a.y) * a.y + L(a.z) * a.z);
  const L nb = std::sqrt(L(b.w) * b.w + L(b.x) * b.x + L(b.y) * b.y + L(b.z) * b.z);
  // With signs aligned, atan2(|a − b|, |a + b|) is a quarter of the rotation angle, accurate near 0.
  const L s = (L(a.w) * b.w + L(a.x) * b.x + L(a.y) * b.y + L(a.z) * b.z) < 0 ? -1 : 1;
  const L dw = a.w / na - s * b.w / nb, dx = a.x / na - s * b.x / nb, dy = a.y / na - s * b.y / nb,
          dz = a.z / na - s * b.z / nb;
  const L pw = a.w / na + s * b.w / nb, px = a.x / na + s * b.x / nb, py = a.y / na + s * b.y / nb,
          pz = a.z / na + s * b.z / nb;
  return static_cast<double>(4 * std::atan2(std::sqrt(dw * dw + dx * dx + dy * dy + dz * dz),
                                            std::sqrt(pw * pw + px * px + py * py + pz * pz)));
}

// min(|a − b|, |a + b|): distance of the 4-vectors up to the sign ambiguity, in long double.
template <typename S>
double quat_distance_up_to_sign(const Quaternion<S>& a, const Quaternion<S>& b) {
  using L = long double;
  auto d = [&](L s) {
    const L dw = L(a.w) - s * b.w, dx = L(a.x) - s * b.x, dy = L(a.y) - s * b.y, dz = L(a.z) - s * b.z;
    return std::sqrt(dw * dw + dx * dx + dy * dy + dz * dz);
  };
  return static_cast<double>(std::fmin(d(1), d(-1)));
}

template <typename S>
double norm_ld(const Quaternion<S>& q) {
  using L = long double;
  return static_cast<double>(std::sqrt(L(q.w) * q.w + L(q.x) * q.x + L(q.y) * q.y + L(q.z) * q.z));
}

}  // namespace imulab::test
