// The earth as every part of imulab models it: standard gravity, and the WGS84 ellipsoid's rotation
// rate, shape and normal gravity (NIMA TR8350.2, 3rd edition: tables 3.1 and 3.3, eq. 4-1 and 4-3).
// The simulator makes its truth with these, navigation removes the same, and the estimators compare
// |a| with the same g. Latitudes in degrees (geodetic, north positive), SI otherwise.
// Header only, no heap, no exceptions.
#pragma once

#include <cmath>
#include <numbers>

#include "imulab/core/types.hpp"

namespace imulab::earth {

inline constexpr double kStandardGravity_mps2 = 9.80665;  // m/s², one g (CGPM 1901)
inline constexpr double kRate_radps = 7.292115e-5;        // ω_E, WGS84 (table 3.1)
inline constexpr double kSemiMajorAxis_m = 6378137.0;     // a (table 3.1)
inline constexpr double kFlattening = 1.0 / 298.257223563;

// Normal gravity (m/s², magnitude; it points down in ENU) at a geodetic latitude and a height above
// the ellipsoid: Somigliana's closed formula (eq. 4-1) times the second-order height correction
// 1 − 2/a·(1 + f + m − 2f·sin²φ)·h + 3/a²·h² (eq. 4-3). Meant for |φ| ≤ 90° and heights near the
// surface; callers that take them from users check them.
inline double normal_gravity_mps2(double latitude_deg, double height_m = 0.0) {
  // γ_e, k and e² of eq. 4-1; m = ω²a²b/GM (table 3.3).
  constexpr double ge = 9.7803253359, k = 0.00193185265241, e2 = 0.00669437999013, m = 0.00344978650684;
  const double s = std::sin(latitude_deg * (std::numbers::pi / 180.0));
  const double s2 = s * s;
  const double g0 = ge * (1.0 + k * s2) / std::sqrt(1.0 - e2 * s2);
  constexpr double a = kSemiMajorAxis_m, f = kFlattening;
  return g0 * (1.0 - 2.0 / a * (1.0 + f + m - 2.0 * f * s2) * height_m + 3.0 / (a * a) * height_m * height_m);
}

// The earth's rotation in ENU at a latitude: ω_E·(0, cos φ, sin φ), rad/s (north and up components).
inline Vec3<double> rate_enu_radps(double latitude_deg) {
  const double phi = latitude_deg * (std::numbers::pi / 180.0);
  return kRate_radps * Vec3<double>(0.0, std::cos(phi), std::sin(phi));
}

}  // namespace imulab::earth
