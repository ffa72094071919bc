// The calibration file: JSON in, JSON out, and applying it to a recording.
#include "imulab/io/calibration_file.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string_view>

#include <fmt/format.h>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "imulab/core/conventions.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/io/output_file.hpp"

namespace imulab::host {
namespace {

using json = nlohmann::json;

[[noreturn]] void fail(const std::string& file, const std::string& path, const std::string& value,
                       const std::string& message) {
  throw InputError({file, 0, 0, path, value}, message);
}

std::string shown(const json& j) {
  std::string s = j.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

// Reads the keys of one JSON object, refusing unknown ones (a typo must not pass silently).
class Reader {
 public:
  Reader(const json& j, const std::string& file, std::string path, std::initializer_list<const char*> keys)
      : j_(j), file_(file), path_(std::move(path)) {
    if (!j.is_object()) fail(file_, path_, shown(j), "expected a JSON object");
    for (const auto& item : j.items()) {
      const std::string& k = item.key();
      if (std::none_of(keys.begin(), keys.end(), [&k](const char* x) { return k == x; })) {
        fail(file_, at(k), shown(item.value()), "unknown key");
      }
    }
  }
  std::string at(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  bool has(const char* key) const { return j_.contains(key) && !j_.at(key).is_null(); }
  const json& get(const char* key) const { return j_.at(key); }

  std::string string_or(const char* key, std::string def) const {
    if (!has(key)) return def;
    const auto& v = j_.at(key);
    if (!v.is_string()) fail(file_, at(key), shown(v), "expected a string");
    return v.get<std::string>();
  }
  double number(const char* key) const {
    if (!has(key)) fail(file_, at(key), "", "missing");
    return number_of(j_.at(key), at(key));
  }
  double number_or(const char* key, double def) const { return has(key) ? number(key) : def; }
  double number_of(const json& v, const std::string& path) const {
    if (!v.is_number()) fail(file_, path, shown(v), "expected a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(file_, path, shown(v), "not a finite number");
    return x;
  }
  Vec3d vec3_or(const char* key, const Vec3d& def) const {
    if (!has(key)) return def;
    const auto& v = j_.at(key);
    if (!v.is_array() || v.size() != 3) fail(file_, at(key), shown(v), "expected an array of 3 numbers");
    Vec3d out;
    for (std::size_t i = 0; i < 3; ++i)
      out[Eigen::Index(i)] = number_of(v[i], fmt::format("{}[{}]", at(key), i));
    return out;
  }
  Mat3<double> mat3_or(const char* key, const Mat3<double>& def) const {
    if (!has(key)) return def;
    const auto& v = j_.at(key);
    if (!v.is_array() || v.size() != 3) fail(file_, at(key), shown(v), "expected a 3×3 array (3 rows)");
    Mat3<double> m;
    for (std::size_t r = 0; r < 3; ++r) {
      const auto& row = v[r];
      if (!row.is_array() || row.size() != 3)
        fail(file_, fmt::format("{}[{}]", at(key), r), shown(row), "expected a row of 3 numbers");
      for (std::size_t c = 0; c < 3; ++c)
        m(Eigen::Index(r), Eigen::Index(c)) = number_of(row[c], fmt::format("{}[{}][{}]", at(key), r, c));
    }
    return m;
  }

 private:
  const json& j_;
  const std::string& file_;
  std::string path_;
};

json vec_json(const Vec3d& v) { return json::array({v[0], v[1], v[2]}); }
json mat_json(const Mat3<double>& m) {
  json a = json::array();
  for (Eigen::Index r = 0; r < 3; ++r) a.push_back(json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return a;
}

// A triad's keys carry the unit: "mps2" for the accelerometer, "radps" for the gyroscope.
json triad_json(const TriadCalibration<double>& c, const char* unit, const std::string& method) {
  json j;
  j["method"] = method;
  j[fmt::format("bias_{}", unit)] = vec_json(c.bias);
  j["correction"] = mat_json(c.correction);
  j["negative_scale"] = vec_json(c.negative_scale);
  j[fmt::format("cubic_per_{}2", unit)] = vec_json(c.cubic);
  j[fmt::format("bias_tc_{}_per_k", unit)] = vec_json(c.bias_tc);
  j[fmt::format("bias_tc_above_knee_{}_per_k", unit)] = vec_json(c.bias_tc_above_knee);
  j["knee_c"] = vec_json(c.knee_c);
  j["reference_c"] = c.reference_c;
  return j;
}

void read_triad(const json& j, const std::string& file, const std::string& path, const char* unit,
                TriadCalibration<double>& c, std::string& method) {
  const std::string bias = fmt::format("bias_{}", unit), cubic = fmt::format("cubic_per_{}2", unit),
                    tc = fmt::format("bias_tc_{}_per_k", unit),
                    tck = fmt::format("bias_tc_above_knee_{}_per_k", unit);
  const Reader r(j, file, path,
                 {"method", bias.c_str(), "correction", "negative_scale", cubic.c_str(), tc.c_str(),
                  tck.c_str(), "knee_c", "reference_c"});
  method = r.string_or("method", "unspecified");
  c.bias = r.vec3_or(bias.c_str(), Vec3d::Zero());
  c.correction = r.mat3_or("correction", Mat3<double>::Identity());
  c.negative_scale = r.vec3_or("negative_scale", Vec3d::Ones());
  c.cubic = r.vec3_or(cubic.c_str(), Vec3d::Zero());
  c.bias_tc = r.vec3_or(tc.c_str(), Vec3d::Zero());
  c.bias_tc_above_knee = r.vec3_or(tck.c_str(), Vec3d::Zero());
  c.knee_c = r.vec3_or("knee_c", Vec3d::Constant(1000.0));
  c.reference_c = r.number_or("reference_c", 25.0);
  // A bias beyond the chip's widest full scale (±16 g, ±2000 °/s) could never have been measured.
  const double max_bias = std::string_view(unit) == "mps2"
                              ? mpu6050::full_scale_g(mpu6050::AccelRange::G16) * earth::kStandardGravity_mps2
                              : deg_to_rad(mpu6050::full_scale_dps(mpu6050::GyroRange::Dps2000));
  for (Eigen::Index i = 0; i < 3; ++i) {
    if (!(std::fabs(c.bias[i]) <= max_bias))
      fail(file, fmt::format("{}[{}]", r.at(bias), i), fmt::format("{}", c.bias[i]),
           fmt::format("beyond the widest full scale (±{:.4g} {})", max_bias, unit));
  }
  // A correction that flips or collapses an axis is never a calibration of a working sensor.
  const double det = c.correction.determinant();
  if (!(det > 1e-3) || det > 1e3)
    fail(file, r.at("correction"), fmt::format("{}", det), "determinant must lie in (0.001, 1000)");
  for (Eigen::Index i = 0; i < 3; ++i) {
    if (!(c.negative_scale[i] > 0.5 && c.negative_scale[i] < 2.0))
      fail(file, fmt::format("{}[{}]", r.at("negative_scale"), i), fmt::format("{}", c.negative_scale[i]),
           "must lie in (0.5, 2)");
  }
}

// The mounting: a proper rotation (orthonormal to 1e-6, determinant +1), or the file is refused: a
// reflection or a scaled matrix would change what the triads measured.
void read_mounting(const json& j, const std::string& file, CalibrationFile& c) {
  const Reader r(j, file, "mounting", {"method", "board_from_sensor"});
  c.mounting_method = r.string_or("method", "unspecified");
  if (!r.has("board_from_sensor")) fail(file, r.at("board_from_sensor"), "", "missing");
  const Mat3<double> m = r.mat3_or("board_from_sensor", Mat3<double>::Identity());
  const double off = (m * m.transpose() - Mat3<double>::Identity()).cwiseAbs().maxCoeff();
  if (!(off <= 1e-6) || !(m.determinant() > 0.0))
    fail(file, r.at("board_from_sensor"), fmt::format("|R·Rᵀ − I| {:.3g}, det {:.6g}", off, m.determinant()),
         "not a rotation (orthonormal to 1e-6, determinant +1)");
  c.cal.board_from_sensor = m;
}

// The magnetometer: finite, a hard iron the AK8963's range could measure, a soft iron symmetric
// positive definite and near identity in scale (no axis stretched or squeezed more than 5 ×): anything
// else is not a fit of a working board. "models" is derived (rewritten on save), not read.
void read_magnetometer(const json& j, const std::string& file, CalibrationFile& c) {
  const Reader r(j, file, "magnetometer", {"method", "hard_iron_uT", "soft_iron", "field_uT", "models"});
  c.mag_method = r.string_or("method", "unspecified");
  if (!r.has("hard_iron_uT")) fail(file, r.at("hard_iron_uT"), "", "missing");
  if (!r.has("soft_iron")) fail(file, r.at("soft_iron"), "", "missing");
  c.cal.mag.hard_iron_uT = r.vec3_or("hard_iron_uT", Vec3d::Zero());
  for (Eigen::Index i = 0; i < 3; ++i)
    if (!(std::fabs(c.cal.mag.hard_iron_uT[i]) <= 4912.0))
      fail(file, fmt::format("{}[{}]", r.at("hard_iron_uT"), i), fmt::format("{}", c.cal.mag.hard_iron_uT[i]),
           "beyond a magnetometer's range (±4912 µT)");
  const Mat3<double> s = r.mat3_or("soft_iron", Mat3<double>::Identity());
  const double asym = (s - s.transpose()).cwiseAbs().maxCoeff();
  if (!(asym <= 1e-6 * std::max(1.0, s.cwiseAbs().maxCoeff())))
    fail(file, r.at("soft_iron"), fmt::format("|S − Sᵀ| {:.3g}", asym), "not symmetric (to 1e-6)");
  const Eigen::SelfAdjointEigenSolver<Mat3<double>> es(s);
  const double lo = es.eigenvalues().minCoeff(), hi = es.eigenvalues().maxCoeff();
  if (!(lo > 0.2 && hi < 5.0))
    fail(file, r.at("soft_iron"), fmt::format("eigenvalues {:.4g} … {:.4g}", lo, hi),
         "not positive definite near identity (eigenvalues must lie in (0.2, 5))");
  c.cal.mag.soft_iron = s;
  c.mag_field_uT = r.number_or("field_uT", 0.0);
  if (!(c.mag_field_uT >= 0.0 && c.mag_field_uT <= 4912.0))
    fail(file, r.at("field_uT"), fmt::format("{}", c.mag_field_uT), "must lie in [0, 4912] µT");
}

}  // namespace

std::string mag_models_json(const MagCalibration<double>& cal, double field_uT) {
  json j;
  j["fusion"] = {{"formula", "calibrated = softIronMatrix · (uncalibrated − hardIronOffset)"},
                 {"softIronMatrix", mat_json(cal.soft_iron)},
                 {"hardIronOffset_uT", vec_json(cal.hard_iron_uT)}};
  j["matlab_magcal"] = {{"formula", "C = (D − b) · A (readings as row vectors)"},
                        {"A", mat_json(cal.soft_iron.transpose())},
                        {"b_uT", vec_json(cal.hard_iron_uT)},
                        {"expmfs_uT", field_uT}};
  return j.dump();
}

CalibrationFile parse_calibration_json(std::string_view text, const std::string& file) {
  json j;
  try {
    j = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw json_syntax_error(text, e.byte, file, e.what());
  } catch (const json::out_of_range& e) {
    // A number beyond a double's range (1e999) is valid JSON, but no parameter.
    throw InputError({file, 0, 0, "", ""}, fmt::format("a number out of range ({})", e.what()));
  }
  const Reader r(j, file, "",
                 {"format", "version", "sensor", "sensor_id", "created_utc", "source", "temperature_range_c",
                  "accelerometer", "gyroscope", "mounting", "magnetometer", "report"});
  if (r.string_or("format", "") != "imulab-calibration")
    fail(file, "format", r.has("format") ? shown(j.at("format")) : "", "expected \"imulab-calibration\"");
  const double version = r.number("version");
  if (version != kCalibrationFormatVersion)
    fail(file, "version", shown(j.at("version")),
         fmt::format("unsupported version (this imulab reads {})", kCalibrationFormatVersion));
  CalibrationFile c;
  c.sensor = r.string_or("sensor", c.sensor);
  c.sensor_id = r.string_or("sensor_id", "");
  c.created_utc = r.string_or("created_utc", "");
  c.source = r.string_or("source", "");
  if (r.has("temperature_range_c")) {
    const auto& t = j.at("temperature_range_c");
    if (!t.is_array() || t.size() != 2)
      fail(file, "temperature_range_c", shown(t), "expected [min, max] in °C");
    c.cal.temperature.has_model = true;
    c.cal.temperature.min_c = r.number_of(t[0], "temperature_range_c[0]");
    c.cal.temperature.max_c = r.number_of(t[1], "temperature_range_c[1]");
    if (!(c.cal.temperature.min_c <= c.cal.temperature.max_c))
      fail(file, "temperature_range_c", shown(t), "min must not exceed max");
  }
  c.cal.apply_acc = r.has("accelerometer");
  if (c.cal.apply_acc)
    read_triad(j.at("accelerometer"), file, "accelerometer", "mps2", c.cal.acc, c.acc_method);
  c.cal.apply_gyr = r.has("gyroscope");
  if (c.cal.apply_gyr) read_triad(j.at("gyroscope"), file, "gyroscope", "radps", c.cal.gyr, c.gyr_method);
  c.cal.apply_mounting = r.has("mounting");
  if (c.cal.apply_mounting) read_mounting(j.at("mounting"), file, c);
  c.cal.apply_mag = r.has("magnetometer");
  if (c.cal.apply_mag) read_magnetometer(j.at("magnetometer"), file, c);
  if (!c.cal.apply_acc && !c.cal.apply_gyr && !c.cal.apply_mounting && !c.cal.apply_mag)
    fail(file, "accelerometer", "",
         "no accelerometer, gyroscope, mounting or magnetometer section: nothing to apply");
  if (r.has("report")) {
    if (!j.at("report").is_object()) fail(file, "report", shown(j.at("report")), "expected a JSON object");
    c.report_json = j.at("report").dump();
  }
  return c;
}

CalibrationFile load_calibration(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0, "", ""}, "cannot open calibration file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_calibration_json(ss.str(), path);
}

std::string calibration_to_json(const CalibrationFile& c) {
  json j;
  j["format"] = "imulab-calibration";
  j["version"] = kCalibrationFormatVersion;
  j["sensor"] = c.sensor;
  j["sensor_id"] = c.sensor_id;
  j["created_utc"] = c.created_utc;
  j["source"] = c.source;
  j["temperature_range_c"] = c.cal.temperature.has_model
                                 ? json::array({c.cal.temperature.min_c, c.cal.temperature.max_c})
                                 : json(nullptr);
  j["accelerometer"] = c.cal.apply_acc ? triad_json(c.cal.acc, "mps2", c.acc_method) : json(nullptr);
  j["gyroscope"] = c.cal.apply_gyr ? triad_json(c.cal.gyr, "radps", c.gyr_method) : json(nullptr);
  j["mounting"] = c.cal.apply_mounting ? json{{"method", c.mounting_method},
                                              {"board_from_sensor", mat_json(c.cal.board_from_sensor)}}
                                       : json(nullptr);
  j["magnetometer"] = c.cal.apply_mag
                          ? json{{"method", c.mag_method},
                                 {"hard_iron_uT", vec_json(c.cal.mag.hard_iron_uT)},
                                 {"soft_iron", mat_json(c.cal.mag.soft_iron)},
                                 {"field_uT", c.mag_field_uT},
                                 {"models", json::parse(mag_models_json(c.cal.mag, c.mag_field_uT))}}
                          : json(nullptr);
  j["report"] = json::parse(c.report_json.empty() ? std::string("{}") : c.report_json);
  return j.dump(2) + "\n";
}

void put_report(CalibrationFile& f, const std::string& key, const std::string& section_json) {
  auto j = nlohmann::json::parse(f.report_json.empty() ? std::string("{}") : f.report_json);
  j[key] = nlohmann::json::parse(section_json);
  f.report_json = j.dump();
}

void save_calibration(const std::string& path, const CalibrationFile& cal) {
  const std::string text = calibration_to_json(cal);
  write_file(path, text);  // beside, then renamed: never half a calibration, never through a link
}

std::string utc_now_iso8601() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string ApplyReport::warning() const {
  std::string w;
  if (out_of_range > 0)
    w += fmt::format(
        "{} of {} samples lie outside the temperature model's range ({:.1f} … {:.1f} °C seen): the model "
        "is extrapolated there",
        out_of_range, samples, min_temperature_c, max_temperature_c);
  if (unknown_temperature > 0) {
    if (!w.empty()) w += "; ";
    w += fmt::format("{} of {} samples carry no temperature: calibrated at the reference temperature",
                     unknown_temperature, samples);
  }
  return w;
}

void ApplyReport::add(CalibrationStatus status, double temperature_c) {
  ++samples;
  if (status == CalibrationStatus::TemperatureOutOfRange) {
    ++out_of_range;
    min_temperature_c = std::min(min_temperature_c, temperature_c);
    max_temperature_c = std::max(max_temperature_c, temperature_c);
  } else if (status == CalibrationStatus::TemperatureUnknown) {
    ++unknown_temperature;
  }
}

CalibrationCorrection::CalibrationCorrection(CalibrationFile file, std::string name)
    : file_(std::move(file)), name_(std::move(name)) {}

std::string CalibrationCorrection::applied() const {
  std::string a;
  if (file_.cal.apply_acc) a = "accelerometer";
  if (file_.cal.apply_gyr) a += a.empty() ? "gyroscope" : ",gyroscope";
  if (file_.cal.apply_mag) a += a.empty() ? "magnetometer" : ",magnetometer";
  if (file_.cal.apply_mounting) a += a.empty() ? "mounting" : ",mounting";
  return a.empty() ? "no" : a;
}

void annotate_correction(Metadata& meta, const SampleCorrection* correction, const std::string& source_name) {
  if (!correction) return;
  if (auto prev = meta.get("calibration"); prev && !prev->empty() && *prev != "none") {
    throw InputError({source_name, 0, 0, "calibration", *prev},
                     "the recording is calibrated already; applying a calibration twice is refused");
  }
  meta.set("calibration", correction->describe());
  meta.set("calibration_applied", correction->applied());
}

ApplyReport apply_calibration(Recording& rec, const CalibrationFile& cal, const std::string& name) {
  const CalibrationCorrection correction(cal, name);
  annotate_correction(rec.meta, &correction, rec.source);
  ApplyReport rep;
  for (auto& s : rec.samples) {
    if (!rec.has_temperature) s.temperature_c = std::numeric_limits<double>::quiet_NaN();
    rep.add(correction.apply(s), s.temperature_c);
  }
  return rep;
}

}  // namespace imulab::host
