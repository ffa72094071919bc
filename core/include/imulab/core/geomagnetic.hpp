// The earth's magnetic field as the simulator makes it: the World Magnetic Model's degree-1 main field
// (the tilted dipole) of WMM2025 at its epoch 2025.0, on the reference sphere. The dipole carries about
// 90 % of the main field's energy at the surface; the rest (degrees 2..12) moves the field's strength by
// up to ~±10 µT and its dip and declination by up to ~10° and more against the full WMM (the South
// Atlantic anomaly, Siberia). Good enough for a simulated compass with a plausible field; not a
// replacement for the WMM where a true declination matters.
// Header only, no heap, no exceptions. Latitudes and longitudes in degrees, the field in µT, ENU.
#pragma once

#include <cmath>
#include <numbers>

#include "imulab/core/types.hpp"

namespace imulab::geomagnetic {

// Gauss coefficients of degree 1, nT, WMM2025 at 2025.0 (NOAA NCEI / BGS, "The US/UK World Magnetic
// Model for 2025–2030", table of coefficients: g(1,0), g(1,1), h(1,1)); Schmidt semi-normalised, so
// for degree 1 the associated Legendre functions are cos θ and sin θ.
inline constexpr double kWmm2025G10_nT = -29351.8;
inline constexpr double kWmm2025G11_nT = -1410.8;
inline constexpr double kWmm2025H11_nT = 4545.4;

inline constexpr double kWmmReferenceRadius_m = 6371200.0;  // a

// The dipole field at a latitude, longitude and height above the reference sphere (r = a + h; the
// WMM's reference radius a = 6371.2 km), µT, ENU (x east, y north, z up). From V = a·(a/r)²·(g10·cos θ +
// (g11·cos λ + h11·sin λ)· sin θ) with θ the colatitude: north X = (1/r)·∂V/∂θ, east Y = −(1/(r·sin
// θ))·∂V/∂λ, down Z = ∂V/∂r (the WMM report's field components, for n = 1 only). The latitude is taken as
// geocentric (the geodetic–geocentric difference, ≤ 0.19°, is far below the degree-1 truncation's error).
inline Vec3<double> dipole_field_enu_uT(double latitude_deg, double longitude_deg, double height_m = 0.0) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  const double theta = (90.0 - latitude_deg) * kDeg;
  const double lambda = longitude_deg * kDeg;
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cl = std::cos(lambda), sl = std::sin(lambda);
  const double g1 = kWmm2025G11_nT * cl + kWmm2025H11_nT * sl;  // the equatorial dipole along the meridian
  const double north_nT = -kWmm2025G10_nT * st + g1 * ct;
  const double east_nT = kWmm2025G11_nT * sl - kWmm2025H11_nT * cl;
  const double down_nT = -2.0 * (kWmm2025G10_nT * ct + g1 * st);
  const double ar = kWmmReferenceRadius_m / (kWmmReferenceRadius_m + height_m);
  return Vec3<double>(east_nT, north_nT, -down_nT) * (1e-3 * ar * ar * ar);  // (a/r)³ for degree 1
}

// The geomagnetic north pole (where the dipole's field points straight down), degrees: colatitude
// acos(−g10/B0) and longitude atan2(−h11, −g11), with B0 = √(g10² + g11² + h11²) the field's strength
// on the dipole's equator.
struct DipolePole {
  double latitude_deg = 0.0, longitude_deg = 0.0;
  double equator_field_uT = 0.0;  // B0, µT (2·B0 at the poles)
};
inline DipolePole dipole_north_pole() {
  const double b0 = std::sqrt(kWmm2025G10_nT * kWmm2025G10_nT + kWmm2025G11_nT * kWmm2025G11_nT +
                              kWmm2025H11_nT * kWmm2025H11_nT);
  constexpr double kRad = 180.0 / std::numbers::pi;
  return {90.0 - std::acos(-kWmm2025G10_nT / b0) * kRad, std::atan2(-kWmm2025H11_nT, -kWmm2025G11_nT) * kRad,
          b0 * 1e-3};
}

// Dip (inclination), degrees, positive when the field points down (northern hemisphere).
inline double dip_deg(const Vec3<double>& field_enu) {
  const double horizontal = std::hypot(field_enu.x(), field_enu.y());
  return std::atan2(-field_enu.z(), horizontal) * (180.0 / std::numbers::pi);
}

// Declination, degrees east of true north.
inline double declination_deg(const Vec3<double>& field_enu) {
  return std::atan2(field_enu.x(), field_enu.y()) * (180.0 / std::numbers::pi);
}

}  // namespace imulab::geomagnetic
