// The magnetometer's hard and soft iron from readings taken while the board turns about all its axes:
// an ellipsoid-specific least-squares fit (Li and Griffiths, "Least squares ellipsoid specific
// fitting", GMP 2004), its quality figures as MotionCal reports them (gaps, variance, wobble, fit error)
// and refusals with a reason when the readings cannot support the fit (too few, planar, too little of
// the sphere covered, not one ellipsoid). docs/calibration.md describes every step and figure.
#pragma once

#include <array>
#include <cstddef>
#include <span>
#include <string>

#include "imulab/calib/calibration.hpp"
#include "imulab/core/calibration.hpp"
#include "imulab/core/imu_sample.hpp"

namespace imulab::host {

struct MagFitParams {
  std::size_t min_readings = 200;      // readings, fewest the fit accepts (9 unknowns, noise ~1 % each)
  double min_spread_uT = 3.0;          // µT, least largest principal spread (a board that turned)
  double min_planarity = 0.2;          // 1, smallest over largest principal spread of the raw readings
  double min_coverage_percent = 50.0;  // %, of the 100 equal-area bins the calibrated directions hit
  double max_fit_error_percent = 5.0;  // %, of the field: above it the readings are not one ellipsoid
};

// The equal-area bins of the unit sphere (Archimedes: a zone's area is proportional to its height):
// 10 bands of equal height in z times 10 sectors of equal azimuth, 100 bins of 4π/100 sr each.
inline constexpr int kSphereBins = 100;
int sphere_bin(const Vec3d& direction);  // 0..99 for any non-zero vector
Vec3d sphere_bin_centre(int bin);        // unit vector at the bin's middle height and azimuth

// MotionCal's figures of a set of calibrated readings (lower is better, all in %).
struct MagQuality {
  std::size_t readings = 0;
  int bins_hit = 0;               // of kSphereBins
  double coverage_percent = 0.0;  // %, bins hit
  double gaps_percent = 100.0;    // %, 100 − coverage (MotionCal's "gaps")
  double variance_percent = 0.0;  // %, std of |m| over mean |m| (MotionCal's "variance")
  double wobble_percent = 0.0;    // %, |Σ (bin mean − field·bin centre)| / bins hit / field
  double fit_error_percent = 0.0;  // %, rms of (|m|² − F²)/(2F²) ≈ rms (|m| − F)/F (Freescale's fit error)
  double field_uT = 0.0;           // µT, the field strength F the figures refer to
  double mean_field_uT = 0.0;  // µT, mean |m|
};
MagQuality mag_quality(std::span<const Vec3d> calibrated_uT, double field_uT);

struct MagFitResult {
  MagCalibration<double> cal;  // m = soft_iron · (y − hard_iron_uT)
  // µT, the corrected field's strength: the geometric mean of the ellipsoid's semi-axes (the sphere of
  // the ellipsoid's volume, det soft_iron = 1, as MATLAB's magcal): the field's norm as measured, not
  // scaled to a reference.
  double field_uT = 0.0;
  double planarity = 0.0;  // 1, smallest over largest principal spread of the raw readings
  MagQuality quality;      // of the calibrated readings
  MagQuality raw_quality;  // of the raw readings about their mean (what the fit started from)
  // The calibration as JSON: the file's section parameters, the quality figures and both published
  // forms (Fusion's S·(u − h) and MATLAB magcal's (m − b)·A: host::mag_models_json).
  std::string report_json() const;
};

// The fit from every sample that carries a reading (ImuSample::has_mag()). Throws CalibrationError with
// the reason when the readings cannot support it.
MagFitResult fit_magnetometer(std::span<const ImuSampled> samples, const MagFitParams& params = {});

}  // namespace imulab::host
