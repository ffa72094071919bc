// The calibration file (JSON): sensor identity, when, from what, temperature range, the parameters of
// core's Calibration and the fit's residuals. docs/calibration.md describes every field. Also applying a
// calibration to a whole recording, which is what every command given --calibration does.
#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <string_view>

#include "imulab/core/calibration.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

inline constexpr int kCalibrationFormatVersion = 1;

struct CalibrationFile {
  std::string sensor = "MPU6050";   // sensor model
  std::string sensor_id;            // free text: serial number, board name, simulator seed
  std::string created_utc;          // ISO 8601, e.g. 2026-12-14T05:00:00Z
  std::string source;               // recording(s) the fit came from
  std::string acc_method = "none";  // "none", "multi-position", "three-point"
  std::string gyr_method = "none";  // "none", "rest"
  std::string mounting_method;      // "reference-poses" when cal.apply_mounting
  std::string mag_method;           // "ellipsoid" when cal.apply_mag
  double mag_field_uT = 0.0;        // µT, the calibrated field's strength (the fit's; 0 = unknown)
  Calibrationd cal;                 // the parameters (SI units); apply_acc/apply_gyr follow the methods
  std::string report_json = "{}";   // one JSON object: residuals, uncertainties, per-pose details
};

// Parses a calibration file's text; `file` names it in errors. Throws InputError naming the file, the
// JSON path (e.g. "accelerometer.bias_mps2[2]") and the value; broken JSON gives line and column.
CalibrationFile parse_calibration_json(std::string_view text, const std::string& file);
CalibrationFile load_calibration(const std::string& path);
std::string calibration_to_json(const CalibrationFile& cal);  // pretty, SI units in the key names
void save_calibration(const std::string& path, const CalibrationFile& cal);
// The fit's report (a JSON object) as the section `key` of the file's report ("accelerometer",
// "magnetometer", …): the other sections' reports are kept.
void put_report(CalibrationFile& f, const std::string& key, const std::string& section_json);

// The two published forms of a magnetometer calibration (one JSON object, written into the file's
// magnetometer section and printed by calibrate mag): Fusion's FusionCalibrationMagnetic,
// softIronMatrix · (uncalibrated − hardIronOffset) with column vectors, and MATLAB's magcal,
// C = (D − b)·A with readings as row vectors, so A = soft_ironᵀ.
std::string mag_models_json(const MagCalibration<double>& cal, double field_uT);

// Current UTC time as ISO 8601 (seconds).
std::string utc_now_iso8601();

// What applying a calibration to a recording did.
struct ApplyReport {
  std::size_t samples = 0;
  std::size_t out_of_range = 0;         // samples outside the temperature model's range
  std::size_t unknown_temperature = 0;  // samples without a temperature while a model exists
  double min_temperature_c = std::numeric_limits<double>::infinity();  // °C, of the samples outside the range
  double max_temperature_c = -std::numeric_limits<double>::infinity();
  void add(CalibrationStatus status, double temperature_c);  // one sample's outcome
  std::string warning() const;  // empty when nothing to say, else one line for stderr
};

// Applied to every sample between source and estimators. apply() runs on the pipeline thread;
// implementations must be immutable once shared.
class SampleCorrection {
 public:
  virtual ~SampleCorrection() = default;
  virtual CalibrationStatus apply(ImuSampled& sample) const = 0;
  virtual std::string describe() const = 0;
  // Which sensors it corrects, as a log's `calibration_applied` states it ("accelerometer,gyroscope").
  virtual std::string applied() const = 0;
};

// A calibration file as the correction stage: core's apply() on every sample.
class CalibrationCorrection final : public SampleCorrection {
 public:
  CalibrationCorrection(CalibrationFile file, std::string name);
  CalibrationStatus apply(ImuSampled& sample) const override { return imulab::apply(file_.cal, sample); }
  std::string describe() const override { return name_; }
  std::string applied() const override;
  const CalibrationFile& file() const { return file_; }

 private:
  CalibrationFile file_;
  std::string name_;
};

// Writes what a correction does into a log's metadata (`calibration`, `calibration_applied`);
// throws InputError when the metadata says its samples are calibrated already (twice is a mistake).
void annotate_correction(Metadata& meta, const SampleCorrection* correction, const std::string& source_name);

// Calibrates every sample in place (CalibrationCorrection) and records it in the metadata (`calibration:
// NAME`, and `calibration_applied: accelerometer,gyroscope`). Throws InputError if the recording says it is
// calibrated already (applying twice is always a mistake).
ApplyReport apply_calibration(Recording& rec, const CalibrationFile& cal, const std::string& name);

}  // namespace imulab::host
