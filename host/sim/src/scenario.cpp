// Scenario files (JSON) and the ready scenarios of the thesis' experiments.
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "imulab/core/earth.hpp"
#include "imulab/core/geomagnetic.hpp"
#include "imulab/sim/scenario.hpp"

namespace imulab::host::sim {

double TemperatureProfile::at(double t_s, double total_s) const {
  switch (kind) {
    case TemperatureKind::Constant:
      return constant_c;
    case TemperatureKind::Ramp: {
      const double u = total_s > 0.0 ? std::clamp(t_s / total_s, 0.0, 1.0) : 0.0;
      return start_c + (end_c - start_c) * u;
    }
    case TemperatureKind::Cooling:
      if (t_s < heating_s) return ambient_c + (peak_c - ambient_c) * (t_s / heating_s);
      return ambient_c + (peak_c - ambient_c) * std::exp(-(t_s - heating_s) / tau_s);
  }
  return constant_c;
}

double gravity_mps2(const EarthModel& model) {
  return model.latitude_deg ? earth::normal_gravity_mps2(*model.latitude_deg) : earth::kStandardGravity_mps2;
}

Vec3d Scenario::mag_field_enu_uT() const {
  const double lat = magnetic.latitude_deg.value_or(earth.latitude_deg.value_or(50.0));
  return geomagnetic::dipole_field_enu_uT(lat, magnetic.longitude_deg.value_or(10.0));
}

double Scenario::duration_s(double g) const {
  double total = 0.0;
  for (const auto& s : segments) {
    double d = s.duration_s;
    if (s.type == SegmentType::FreeFall) {
      if (s.height_m) d = std::sqrt(2.0 * *s.height_m / g);
      d += s.impact_s;
    }
    total += d;
  }
  return total;
}

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& file, const std::string& path, const std::string& value,
                       const std::string& message) {
  throw InputError({file, 0, 0, path, value}, message);
}

std::string shown(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

// Reads the members of one JSON object, refusing unknown keys so that a typo is not silently ignored.
class ObjectReader {
 public:
  ObjectReader(const json& j, std::string file, std::string path, std::initializer_list<const char*> keys)
      : j_(j), file_(std::move(file)), path_(std::move(path)) {
    if (!j.is_object()) fail(file_, path_, shown(j), "expected an object {...}");
    for (const auto& item : j.items()) {
      // Named copies: clang 14 (clang-tidy) cannot capture structured bindings in a lambda.
      const std::string& k = item.key();
      const json& v = item.value();
      if (std::find_if(keys.begin(), keys.end(), [&](const char* key) { return k == key; }) == keys.end()) {
        std::string list;
        for (const char* key : keys) list += (list.empty() ? "" : ", ") + std::string(key);
        fail(file_, sub(k), shown(v), fmt::format("unknown key '{}' (keys here: {})", k, list));
      }
    }
  }
  std::string sub(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  bool has(const char* key) const { return j_.contains(key); }
  const json& at(const char* key) const { return j_.at(key); }

  std::optional<double> number(const char* key) const {
    if (!has(key)) return std::nullopt;
    const json& v = j_.at(key);
    if (!v.is_number()) fail(file_, sub(key), shown(v), "expected a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(file_, sub(key), shown(v), "expected a finite number");
    return d;
  }
  double number_or(const char* key, double fallback) const { return number(key).value_or(fallback); }
  double required_number(const char* key, const char* what) const {
    const auto v = number(key);
    if (!v) fail(file_, sub(key), "", fmt::format("missing (needed: {})", what));
    return *v;
  }
  std::optional<std::string> string(const char* key) const {
    if (!has(key)) return std::nullopt;
    const json& v = j_.at(key);
    if (!v.is_string()) fail(file_, sub(key), shown(v), "expected a string");
    return v.get<std::string>();
  }
  std::optional<bool> boolean(const char* key) const {
    if (!has(key)) return std::nullopt;
    const json& v = j_.at(key);
    if (!v.is_boolean()) fail(file_, sub(key), shown(v), "expected true or false");
    return v.get<bool>();
  }
  std::optional<Vec3d> vec3(const char* key) const {
    if (!has(key)) return std::nullopt;
    const json& v = j_.at(key);
    if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number())
      fail(file_, sub(key), shown(v), "expected three numbers [x, y, z]");
    return Vec3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
  }
  std::optional<Mat3<double>> mat3(const char* key) const {
    if (!has(key)) return std::nullopt;
    const json& v = j_.at(key);
    Mat3<double> m;
    bool ok = v.is_array() && v.size() == 3;
    for (std::size_t r = 0; ok && r < 3; ++r) {
      ok = v[r].is_array() && v[r].size() == 3;
      for (std::size_t c = 0; ok && c < 3; ++c) {
        ok = v[r][c].is_number() && std::isfinite(v[r][c].get<double>());
        if (ok) m(Eigen::Index(r), Eigen::Index(c)) = v[r][c].get<double>();
      }
    }
    if (!ok) fail(file_, sub(key), shown(v), "expected a 3×3 array of numbers (3 rows)");
    return m;
  }
  const std::string& file() const { return file_; }

 private:
  const json& j_;
  std::string file_;
  std::string path_;
};

std::optional<EulerZyxDeg<double>> read_pose(const ObjectReader& r) {
  if (!r.has("roll") && !r.has("pitch") && !r.has("yaw")) return std::nullopt;
  return EulerZyxDeg<double>{r.number_or("roll", 0.0), r.number_or("pitch", 0.0), r.number_or("yaw", 0.0)};
}

MagneticModel read_magnetic(const json& j, const std::string& file) {
  const ObjectReader r(j, file, "magnetic", {"latitude_deg", "longitude_deg", "disturbances"});
  MagneticModel m;
  m.latitude_deg = r.number("latitude_deg");
  m.longitude_deg = r.number("longitude_deg");
  if (!r.has("disturbances")) return m;
  const json& list = r.at("disturbances");
  if (!list.is_array()) fail(file, "magnetic.disturbances", shown(list), "expected an array");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string path = fmt::format("magnetic.disturbances[{}]", i);
    const json& d = list[i];
    if (!d.is_object() || !d.contains("type") || !d.at("type").is_string())
      fail(file, path + ".type", shown(d), "expected an object with \"type\": \"magnet\" or \"table\"");
    const std::string type = d.at("type").get<std::string>();
    MagDisturbance x;
    x.where = path;
    if (type == "magnet") {
      const ObjectReader o(d, file, path, {"type", "start_s", "end_s", "moment_Am2", "from_m", "to_m"});
      x.kind = MagDisturbanceKind::Magnet;
      x.start_s = o.required_number("start_s", "when the magnet appears, s");
      x.end_s = o.required_number("end_s", "when it is gone, s");
      x.moment_Am2 = o.vec3("moment_Am2").value_or(x.moment_Am2);
      x.from_m = o.vec3("from_m").value_or(x.from_m);
      x.to_m = o.vec3("to_m").value_or(x.to_m);
    } else if (type == "table") {
      const ObjectReader o(d, file, path, {"type", "start_s", "end_s", "hard_iron_uT", "soft_iron"});
      x.kind = MagDisturbanceKind::Table;
      x.start_s = o.required_number("start_s", "when the board is put on the table, s");
      x.end_s = o.required_number("end_s", "when it is lifted off, s");
      x.hard_iron_uT = o.vec3("hard_iron_uT").value_or(x.hard_iron_uT);
      x.soft_iron = o.mat3("soft_iron").value_or(x.soft_iron);
    } else {
      fail(file, path + ".type", type, "expected \"magnet\" or \"table\"");
    }
    m.disturbances.push_back(x);
  }
  return m;
}

Segment read_segment(const json& j, const std::string& file, const std::string& path) {
  if (!j.is_object()) fail(file, path, shown(j), "a segment is an object {\"type\": ..., ...}");
  if (!j.contains("type") || !j.at("type").is_string())
    fail(file, path + ".type", j.contains("type") ? shown(j.at("type")) : "",
         "missing or not a string (hold, rotate_to, rotate, translate, free_fall, random, stride)");
  const std::string type = j.at("type").get<std::string>();
  Segment s;
  s.where = path;
  if (type == "hold") {
    const ObjectReader r(j, file, path, {"type", "duration", "roll", "pitch", "yaw"});
    s.type = SegmentType::Hold;
    s.duration_s = r.required_number("duration", "s");
    s.pose_deg = read_pose(r);
  } else if (type == "rotate_to") {
    const ObjectReader r(j, file, path, {"type", "duration", "roll", "pitch", "yaw"});
    s.type = SegmentType::RotateTo;
    s.duration_s = r.required_number("duration", "s");
    s.pose_deg = read_pose(r);
    if (!s.pose_deg) fail(file, path, "", "rotate_to needs a target: roll, pitch and/or yaw (deg)");
  } else if (type == "rotate") {
    const ObjectReader r(j, file, path, {"type", "duration", "axis", "rate_dps", "frame"});
    s.type = SegmentType::Rotate;
    s.duration_s = r.required_number("duration", "s");
    s.rate_dps = r.required_number("rate_dps", "°/s");
    s.axis = r.vec3("axis").value_or(Vec3d(0.0, 0.0, 1.0));
    const std::string frame = r.string("frame").value_or("sensor");
    if (frame == "sensor") {
      s.frame = RotateFrame::Sensor;
    } else if (frame == "earth") {
      s.frame = RotateFrame::Earth;
    } else {
      fail(file, r.sub("frame"), frame, "expected \"sensor\" or \"earth\"");
    }
  } else if (type == "translate") {
    const ObjectReader r(j, file, path,
                         {"type", "profile", "axis", "amplitude_m", "frequency_hz", "cycles", "duration",
                          "distance_m", "bob_amplitude_m", "bob_frequency_hz"});
    s.type = SegmentType::Translate;
    s.direction = r.vec3("axis").value_or(Vec3d(1.0, 0.0, 0.0));
    const std::string profile = r.string("profile").value_or("");
    if (profile == "shake") {
      s.profile = TranslateProfile::Shake;
      s.amplitude_m = r.required_number("amplitude_m", "m");
      s.frequency_hz = r.required_number("frequency_hz", "Hz");
      if (!(s.frequency_hz > 0.0))
        fail(file, r.sub("frequency_hz"), fmt::format("{}", s.frequency_hz), "must be > 0");
      if (r.has("cycles") == r.has("duration"))
        fail(file, path, "", "shake takes either cycles or duration (s), not both or neither");
      double cycles = 0.0;
      if (r.has("cycles")) {
        cycles = *r.number("cycles");
        if (!(cycles >= 1.0) || cycles != std::floor(cycles))
          fail(file, r.sub("cycles"), fmt::format("{}", cycles), "must be a whole number ≥ 1");
      } else {
        const double d = *r.number("duration");
        cycles = std::round(d * s.frequency_hz);  // whole cycles, so that the board ends at rest
        if (!(cycles >= 1.0))
          fail(file, r.sub("duration"), fmt::format("{}", d), "shorter than one cycle of frequency_hz");
      }
      s.duration_s = cycles / s.frequency_hz;
    } else if (profile == "slide") {
      s.profile = TranslateProfile::Slide;
      s.distance_m = r.required_number("distance_m", "m");
      s.duration_s = r.required_number("duration", "s");
    } else if (profile == "move") {
      s.profile = TranslateProfile::Move;
      s.distance_m = r.required_number("distance_m", "m");
      s.duration_s = r.required_number("duration", "s");
      s.bob_amplitude_m = r.number_or("bob_amplitude_m", 0.0);
      s.bob_frequency_hz = r.number_or("bob_frequency_hz", 2.0);
    } else {
      fail(file, r.sub("profile"), profile, "expected \"shake\", \"slide\" or \"move\"");
    }
  } else if (type == "free_fall") {
    const ObjectReader r(j, file, path, {"type", "duration", "height_m", "impact_s"});
    s.type = SegmentType::FreeFall;
    if (r.has("duration") == r.has("height_m"))
      fail(file, path, "", "free_fall takes either duration (s) or height_m (m), not both or neither");
    s.duration_s = r.number_or("duration", 0.0);
    s.height_m = r.number("height_m");
    s.impact_s = r.number_or("impact_s", s.impact_s);
  } else if (type == "stride") {
    const ObjectReader r(j, file, path, {"type", "duration", "stride_m", "turn_deg"});
    s.type = SegmentType::Stride;
    s.duration_s = r.required_number("duration", "s, heel-off to foot-flat");
    s.stride_m = r.number_or("stride_m", s.stride_m);
    s.turn_deg = r.number_or("turn_deg", s.turn_deg);
  } else if (type == "random") {
    const ObjectReader r(j, file, path,
                         {"type", "duration", "gyro_rms_dps", "acc_rms_mps2", "bandwidth_hz",
                          "min_frequency_hz", "acc_min_frequency_hz", "blend_s", "sinusoids"});
    s.type = SegmentType::Random;
    s.duration_s = r.required_number("duration", "s");
    s.gyro_rms_dps = r.number_or("gyro_rms_dps", 0.0);
    s.acc_rms_mps2 = r.number_or("acc_rms_mps2", 0.0);
    s.bandwidth_hz = r.number_or("bandwidth_hz", s.bandwidth_hz);
    s.min_frequency_hz = r.number_or("min_frequency_hz", s.min_frequency_hz);
    s.acc_min_frequency_hz = r.number_or("acc_min_frequency_hz", s.acc_min_frequency_hz);
    s.blend_s = r.number_or("blend_s", s.blend_s);
    const double n = r.number_or("sinusoids", s.sinusoids);
    if (!(n >= 1.0 && n <= 64.0) || n != std::floor(n))
      fail(file, r.sub("sinusoids"), fmt::format("{}", n), "must be a whole number in 1..64");
    s.sinusoids = static_cast<int>(n);
  } else {
    fail(file, path + ".type", type,
         "unknown segment type (hold, rotate_to, rotate, translate, free_fall, random, stride)");
  }
  return s;
}

TemperatureProfile read_temperature(const json& j, const std::string& file) {
  if (!j.is_object() || !j.contains("profile") || !j.at("profile").is_string())
    fail(file, "temperature.profile", j.is_object() && j.contains("profile") ? shown(j.at("profile")) : "",
         "missing (constant, ramp or cooling)");
  const std::string p = j.at("profile").get<std::string>();
  TemperatureProfile t;
  if (p == "constant") {
    const ObjectReader r(j, file, "temperature", {"profile", "c"});
    t.kind = TemperatureKind::Constant;
    t.constant_c = r.required_number("c", "°C");
  } else if (p == "ramp") {
    const ObjectReader r(j, file, "temperature", {"profile", "start_c", "end_c"});
    t.kind = TemperatureKind::Ramp;
    t.start_c = r.required_number("start_c", "°C");
    t.end_c = r.required_number("end_c", "°C");
  } else if (p == "cooling") {
    const ObjectReader r(j, file, "temperature", {"profile", "peak_c", "ambient_c", "tau_s", "heating_s"});
    t.kind = TemperatureKind::Cooling;
    t.peak_c = r.number_or("peak_c", t.peak_c);
    t.ambient_c = r.number_or("ambient_c", t.ambient_c);
    t.tau_s = r.number_or("tau_s", t.tau_s);
    t.heating_s = r.number_or("heating_s", t.heating_s);
  } else {
    fail(file, "temperature.profile", p, "expected \"constant\", \"ramp\" or \"cooling\"");
  }
  return t;
}

void check_range(const std::string& file, const std::string& path, double v, double lo, double hi,
                 const char* rule) {
  if (!(v >= lo && v <= hi)) fail(file, path, fmt::format("{}", v), rule);
}
void check_positive(const std::string& file, const std::string& path, double v) {
  if (!(v > 0.0) || !std::isfinite(v)) fail(file, path, fmt::format("{}", v), "must be > 0");
}

Segment hold(double d, std::optional<EulerZyxDeg<double>> pose = std::nullopt) {
  Segment s;
  s.type = SegmentType::Hold;
  s.duration_s = d;
  s.pose_deg = pose;
  return s;
}
Segment rotate_to(double d, EulerZyxDeg<double> pose) {
  Segment s;
  s.type = SegmentType::RotateTo;
  s.duration_s = d;
  s.pose_deg = pose;
  return s;
}

// The pose whose sensor-frame "up" is the unit vector u (yaw free): acc at rest = g·u, hence
// roll = atan2(u_y, u_z), pitch = atan2(−u_x, √(u_y² + u_z²)) (rotation.hpp, tilt_from_accel).
EulerZyxDeg<double> pose_with_up(const Vec3d& u, double yaw_deg) {
  const Vec3d n = u.normalized();
  constexpr double r2d = 180.0 / std::numbers::pi;
  return {std::atan2(n.y(), n.z()) * r2d, std::atan2(-n.x(), std::hypot(n.y(), n.z())) * r2d, yaw_deg};
}

// A board turned by hand through every orientation for a magnetometer calibration: the random
// segment's band-limited rotation, fast and slow enough that the field's direction in the sensor frame
// sweeps the sphere (89–99 % of its 100 bins in 60 s over seeds 1–8; docs/calibration.md), with
// little translation.
Segment tumble(double duration_s) {
  Segment r;
  r.type = SegmentType::Random;
  r.duration_s = duration_s;
  r.gyro_rms_dps = 90.0;
  r.acc_rms_mps2 = 0.3;
  r.bandwidth_hz = 1.0;
  r.min_frequency_hz = 0.02;
  return r;
}

// Stance and stride times that vary from step to step without a seed (the scenario is the same for
// every seed): the fractional parts of k·φ (golden ratio) spread evenly over [0, 1).
double spread(int k, double offset) {
  const double x = static_cast<double>(k) * 0.6180339887498949 + offset;
  return x - std::floor(x);
}

// Two laps of four sides, the first turning left, the second right: each side 4 strides of 1.4 m
// straight on, then 2 strides of 1.1 m turning 45° each. Each lap is the same side turned by 0°, 90°,
// 180°, 270°, so it closes exactly: 62.4 m walked, 48 strides, back at the start with the start's
// heading (turns both ways, as the hand-carried walk's, so a gyro scale error does not add up over
// 360°). Strides of 0.74–0.82 s and foot-flat stances of 0.12–0.30 s: a gait cycle of 0.9–1.1 s, ~2
// steps a second (Perry and Burnfield, Gait Analysis, 2nd ed., 2010).
// A foot's peaks (≈ 450 °/s, ≈ 5 g at heel strike) need the ±2000 °/s, ±16 g of a foot-mounted unit.
Scenario foot_walk() {
  Scenario sc;
  sc.name = "foot-walk";
  sc.accel_range_g = 16;
  sc.gyro_range_dps = 2000;
  sc.segments = {hold(3.0, EulerZyxDeg<double>{0.0, 0.0, 0.0})};
  int k = 0;
  auto stride = [&](double length_m, double turn_deg) {
    Segment s;
    s.type = SegmentType::Stride;
    s.duration_s = 0.74 + 0.08 * spread(k, 0.31);
    s.stride_m = length_m;
    s.turn_deg = turn_deg;
    sc.segments.push_back(s);
    sc.segments.push_back(hold(0.12 + 0.18 * spread(k, 0.0)));
    ++k;
  };
  for (const double side : {45.0, -45.0})
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 4; ++j) stride(1.4, 0.0);
      stride(1.1, side);
      stride(1.1, side);
    }
  sc.segments.back().duration_s = 3.0;  // standing still at the end
  return sc;
}

}  // namespace

void validate(const Scenario& sc, const std::string& file) {
  if (sc.segments.empty()) fail(file, "segments", "[]", "a scenario needs at least one segment");
  for (std::size_t i = 0; i < sc.segments.size(); ++i) {
    const Segment& s = sc.segments[i];
    const std::string p = s.where.empty() ? fmt::format("segments[{}]", i) : s.where;
    if (s.type == SegmentType::Hold && s.pose_deg && i != 0)
      fail(file, p + ".roll", "", "only the first segment may set a pose (use rotate_to to move to one)");
    if (s.type == SegmentType::FreeFall) {
      if (s.height_m) {
        check_positive(file, p + ".height_m", *s.height_m);
      } else {
        check_positive(file, p + ".duration", s.duration_s);
      }
      check_positive(file, p + ".impact_s", s.impact_s);
    } else {
      check_positive(file, p + ".duration", s.duration_s);
      check_range(file, p + ".duration", s.duration_s, 0.0, 1e7, "must be ≤ 1e7 s");
    }
    if (s.pose_deg) {
      check_range(file, p + ".roll", s.pose_deg->roll_deg, -360.0, 360.0, "must be within ±360°");
      check_range(file, p + ".pitch", s.pose_deg->pitch_deg, -90.0, 90.0, "must be within ±90° (ZYX)");
      check_range(file, p + ".yaw", s.pose_deg->yaw_deg, -360.0, 360.0, "must be within ±360°");
    }
    if (s.type == SegmentType::Rotate) {
      if (!(s.axis.norm() > 0.0) || !std::isfinite(s.axis.norm()))
        fail(file, p + ".axis", fmt::format("[{}, {}, {}]", s.axis.x(), s.axis.y(), s.axis.z()),
             "must be a non-zero vector");
      check_range(file, p + ".rate_dps", s.rate_dps, -1e5, 1e5, "must be within ±1e5 °/s");
    }
    if (s.type == SegmentType::Translate) {
      if (!(s.direction.norm() > 0.0) || !std::isfinite(s.direction.norm()))
        fail(file, p + ".axis",
             fmt::format("[{}, {}, {}]", s.direction.x(), s.direction.y(), s.direction.z()),
             "must be a non-zero vector");
      if (s.profile == TranslateProfile::Shake) {
        check_positive(file, p + ".frequency_hz", s.frequency_hz);
        check_range(file, p + ".amplitude_m", s.amplitude_m, -1e3, 1e3, "must be within ±1000 m");
      } else {
        check_range(file, p + ".distance_m", s.distance_m, -1e4, 1e4, "must be within ±1e4 m");
      }
      if (s.profile == TranslateProfile::Move && s.bob_amplitude_m != 0.0) {
        check_range(file, p + ".bob_amplitude_m", s.bob_amplitude_m, -10.0, 10.0, "must be within ±10 m");
        check_positive(file, p + ".bob_frequency_hz", s.bob_frequency_hz);
        const double cycles = s.duration_s * s.bob_frequency_hz;
        if (std::fabs(cycles - std::round(cycles)) > 1e-9 || cycles < 1.0)
          fail(file, p + ".bob_frequency_hz", fmt::format("{}", s.bob_frequency_hz),
               "duration × bob_frequency_hz must be a whole number of steps (so the walk ends at rest)");
      }
    }
    if (s.type == SegmentType::Stride) {
      // Below 0.3 s the swing's accelerations exceed a chip's ±16 g; 3 m is beyond a running stride.
      check_range(file, p + ".duration", s.duration_s, 0.3, 5.0, "must be in [0.3, 5] s (a stride)");
      check_range(file, p + ".stride_m", s.stride_m, 0.0, 3.0, "must be in [0, 3] m");
      check_range(file, p + ".turn_deg", s.turn_deg, -180.0, 180.0, "must be within ±180°");
    }
    if (s.type == SegmentType::Random) {
      check_range(file, p + ".gyro_rms_dps", s.gyro_rms_dps, 0.0, 1e4, "must be in [0, 1e4] °/s");
      check_range(file, p + ".acc_rms_mps2", s.acc_rms_mps2, 0.0, 1e3, "must be in [0, 1000] m/s²");
      check_positive(file, p + ".min_frequency_hz", s.min_frequency_hz);
      check_positive(file, p + ".acc_min_frequency_hz", s.acc_min_frequency_hz);
      if (!(s.bandwidth_hz > s.min_frequency_hz && s.bandwidth_hz > s.acc_min_frequency_hz))
        fail(file, p + ".bandwidth_hz", fmt::format("{}", s.bandwidth_hz),
             "must exceed min_frequency_hz and acc_min_frequency_hz");
      check_range(file, p + ".blend_s", s.blend_s, 0.0, s.duration_s / 2.0, "must be in [0, duration/2] s");
      if (s.sinusoids < 1 || s.sinusoids > 64)
        fail(file, p + ".sinusoids", fmt::format("{}", s.sinusoids), "must be in 1..64");
    }
  }
  const TemperatureProfile& t = sc.temperature;
  for (const auto& [name, v] :
       {std::pair{"temperature.c", t.constant_c}, std::pair{"temperature.start_c", t.start_c},
        std::pair{"temperature.end_c", t.end_c}, std::pair{"temperature.peak_c", t.peak_c},
        std::pair{"temperature.ambient_c", t.ambient_c}})
    check_range(file, name, v, -40.0, 125.0, "must be within −40..125 °C (the chip's operating range)");
  check_positive(file, "temperature.tau_s", t.tau_s);
  check_range(file, "temperature.heating_s", t.heating_s, 0.0, 1e7, "must be ≥ 0 s");
  if (sc.earth.latitude_deg)
    check_range(file, "earth_rate.latitude_deg", *sc.earth.latitude_deg, -90.0, 90.0, "must be within ±90°");
  if (sc.earth.earth_rate && !sc.earth.latitude_deg)
    fail(file, "earth_rate.latitude_deg", "", "earth rate needs the latitude (deg)");
  if (sc.accel_range_g && !(*sc.accel_range_g == 2 || *sc.accel_range_g == 4 || *sc.accel_range_g == 8 ||
                            *sc.accel_range_g == 16))
    fail(file, "accel_range_g", fmt::format("{}", *sc.accel_range_g), "must be 2, 4, 8 or 16 (g)");
  const MagneticModel& m = sc.magnetic;
  if (m.latitude_deg)
    check_range(file, "magnetic.latitude_deg", *m.latitude_deg, -90.0, 90.0, "must be within ±90°");
  if (m.longitude_deg)
    check_range(file, "magnetic.longitude_deg", *m.longitude_deg, -360.0, 360.0, "must be within ±360°");
  for (std::size_t i = 0; i < m.disturbances.size(); ++i) {
    const MagDisturbance& d = m.disturbances[i];
    const std::string p = d.where.empty() ? fmt::format("magnetic.disturbances[{}]", i) : d.where;
    check_range(file, p + ".start_s", d.start_s, 0.0, 1e7, "must be in [0, 1e7] s");
    if (!(d.end_s > d.start_s && d.end_s <= 1e7))
      fail(file, p + ".end_s", fmt::format("{}", d.end_s), "must exceed start_s (and be ≤ 1e7 s)");
    const auto finite_within = [&](const Vec3d& v, double limit, const std::string& key, const char* unit) {
      if (!(v.allFinite() && v.cwiseAbs().maxCoeff() <= limit))
        fail(file, fmt::format("{}.{}", p, key), fmt::format("[{}, {}, {}]", v.x(), v.y(), v.z()),
             fmt::format("each component must be finite and within ±{} {}", limit, unit));
    };
    if (d.kind == MagDisturbanceKind::Magnet) {
      finite_within(d.moment_Am2, 1e3, "moment_Am2", "A·m²");
      finite_within(d.from_m, 1e3, "from_m", "m");
      finite_within(d.to_m, 1e3, "to_m", "m");
    } else {
      finite_within(d.hard_iron_uT, 1e3, "hard_iron_uT", "µT");
      // A table bends the field, it does not invert or erase it: I + soft_iron stays well conditioned.
      const double det = (Mat3<double>::Identity() + d.soft_iron).determinant();
      if (!(d.soft_iron.allFinite() && d.soft_iron.cwiseAbs().maxCoeff() <= 1.0 && det > 0.1))
        fail(file, p + ".soft_iron", fmt::format("det(I + soft_iron) = {:.3g}", det),
             "each element must lie within ±1 and det(I + soft_iron) above 0.1");
    }
  }
  if (sc.gyro_range_dps && !(*sc.gyro_range_dps == 250 || *sc.gyro_range_dps == 500 ||
                             *sc.gyro_range_dps == 1000 || *sc.gyro_range_dps == 2000))
    fail(file, "gyro_range_dps", fmt::format("{}", *sc.gyro_range_dps),
         "must be 250, 500, 1000 or 2000 (°/s)");
}

Scenario parse_scenario_json(std::string_view text, const std::string& file) {
  json j;
  try {
    j = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw json_syntax_error(text, e.byte, file, e.what());
  } catch (const json::out_of_range& e) {  // a number beyond a double's range (1e999)
    throw InputError({file, 0, 0, "", ""}, fmt::format("a number out of range ({})", e.what()));
  }
  const ObjectReader top(
      j, file, "",
      {"name", "segments", "temperature", "earth_rate", "accel_range_g", "gyro_range_dps", "magnetic"});
  Scenario sc;
  sc.name = top.string("name").value_or(file);
  if (!top.has("segments") || !top.at("segments").is_array())
    fail(file, "segments", top.has("segments") ? shown(top.at("segments")) : "",
         "missing or not an array of segments");
  const json& segs = top.at("segments");
  for (std::size_t i = 0; i < segs.size(); ++i)
    sc.segments.push_back(read_segment(segs[i], file, fmt::format("segments[{}]", i)));
  if (top.has("temperature")) sc.temperature = read_temperature(top.at("temperature"), file);
  for (auto [key, field] :
       {std::pair{"accel_range_g", &sc.accel_range_g}, std::pair{"gyro_range_dps", &sc.gyro_range_dps}})
    if (const auto v = top.number(key)) {
      if (*v != std::floor(*v) || std::fabs(*v) > 1e4)
        fail(file, key, fmt::format("{}", *v), "expected a whole number");
      *field = static_cast<int>(*v);
    }
  if (top.has("earth_rate")) {
    const ObjectReader r(top.at("earth_rate"), file, "earth_rate", {"enabled", "latitude_deg"});
    sc.earth.earth_rate = r.boolean("enabled").value_or(true);
    sc.earth.latitude_deg = r.number("latitude_deg");
  }
  if (top.has("magnetic")) sc.magnetic = read_magnetic(top.at("magnetic"), file);
  validate(sc, file);
  return sc;
}

Scenario load_scenario_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0, "", ""}, "cannot open the scenario file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_scenario_json(ss.str(), path);
}

const std::vector<std::string>& builtin_scenario_names() {
  static const std::vector<std::string> names{"static-tilt",    "constant-rate", "cooling",  "six-position",
                                              "multi-position", "cube-26",       "drop",     "random-motion",
                                              "walk",           "foot-walk",     "mounting", "mag-tumble",
                                              "mag-planar",     "mag-disturbed"};
  return names;
}

Scenario builtin_scenario(std::string_view name, const ScenarioOptions& o) {
  auto refuse = [&](bool given, const char* option) {
    if (given) throw std::invalid_argument(fmt::format("--{} does not apply to scenario '{}'", option, name));
  };
  const bool pose_given = o.roll_deg || o.pitch_deg || o.yaw_deg;
  const EulerZyxDeg<double> pose{o.roll_deg.value_or(0.0), o.pitch_deg.value_or(0.0),
                                 o.yaw_deg.value_or(0.0)};
  Scenario sc;
  sc.name = std::string(name);
  if (name == "static-tilt") {  // the Lego gimbal trials (thesis ch. 6: roll 30° and 45°)
    refuse(o.height_m.has_value(), "height");
    sc.segments = {hold(o.duration_s.value_or(10.0), pose)};
  } else if (name == "constant-rate") {  // the 1-D Kalman demo: 1 °/s for 45 s (thesis ch. 4)
    refuse(o.height_m.has_value(), "height");
    if (pose_given) sc.initial_pose_deg = pose;
    Segment r;
    r.type = SegmentType::Rotate;
    r.duration_s = o.duration_s.value_or(45.0);
    r.rate_dps = 1.0;
    r.axis = Vec3d(0.0, 0.0, 1.0);
    sc.segments.push_back(r);
  } else if (name == "cooling") {  // offset vs temperature (thesis ch. 6): 40 min, flat and still
    refuse(o.height_m.has_value(), "height");
    sc.segments = {hold(o.duration_s.value_or(2400.0), pose)};
    sc.temperature.kind = TemperatureKind::Cooling;
  } else if (name == "six-position" || name == "multi-position" || name == "cube-26") {
    refuse(o.height_m.has_value(), "height");
    refuse(pose_given, "roll/--pitch/--yaw");
    std::vector<Vec3d> ups{{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}};
    if (name == "cube-26") {  // and the twelve edges: enough poses to fit the nonlinearity too
      for (int a = 0; a < 3; ++a)
        for (double u : {-1.0, 1.0})
          for (double v : {-1.0, 1.0}) {
            Vec3d e = Vec3d::Zero();
            e[(a + 1) % 3] = u;
            e[(a + 2) % 3] = v;
            ups.push_back(e);
          }
    }
    if (name == "multi-position" || name == "cube-26") {  // the six faces and the eight corners: 14 poses
      for (double x : {-1.0, 1.0})
        for (double y : {-1.0, 1.0})
          for (double z : {-1.0, 1.0}) ups.emplace_back(x, y, z);
    }
    const double dwell = o.duration_s.value_or(name == "six-position" ? 5.0 : name == "cube-26" ? 4.0 : 3.0);
    for (std::size_t i = 0; i < ups.size(); ++i) {
      // Varied yaw so that a calibration cannot lean on one heading; it does not change gravity.
      const EulerZyxDeg<double> p = pose_with_up(ups[i], 30.0 * static_cast<double>(i % 4));
      if (i == 0) {
        sc.segments.push_back(hold(dwell, p));
      } else {
        sc.segments.push_back(rotate_to(2.0, p));
        sc.segments.push_back(hold(dwell));
      }
    }
  } else if (name == "mounting") {  // calibrate mounting's reference poses: flat, then turned about x (or y)
    refuse(o.height_m.has_value(), "height");
    refuse(o.roll_deg.has_value() && o.pitch_deg.has_value(), "roll with --pitch (one axis: x or y)");
    const double dwell = o.duration_s.value_or(10.0);
    const EulerZyxDeg<double> flat{0.0, 0.0, o.yaw_deg.value_or(0.0)};
    EulerZyxDeg<double> turned = flat;
    if (o.pitch_deg) {
      turned.pitch_deg = *o.pitch_deg;
    } else {
      turned.roll_deg = o.roll_deg.value_or(90.0);  // onto its edge, against a square
    }
    sc.segments = {hold(dwell, flat), rotate_to(3.0, turned), hold(dwell)};
  } else if (name == "drop") {  // the thesis' outlook: free fall, impact, rest
    refuse(o.duration_s.has_value(), "duration");
    Segment f;
    f.type = SegmentType::FreeFall;
    f.height_m = o.height_m.value_or(1.0);
    sc.segments = {hold(1.0, pose), f, hold(1.0)};
  } else if (name == "random-motion") {  // estimator evaluation: rest, 60 s of motion, rest
    refuse(o.height_m.has_value(), "height");
    Segment r;
    r.type = SegmentType::Random;
    r.duration_s = o.duration_s.value_or(60.0);
    r.gyro_rms_dps = 60.0;
    r.acc_rms_mps2 = 1.0;
    r.bandwidth_hz = 2.0;
    sc.segments = {hold(2.0, pose), r, hold(2.0)};
  } else if (name == "walk") {  // hand-carried back and forth (navigation, ZUPT): 4 × 5 m with rests, 60 s
    refuse(o.height_m.has_value(), "height");
    refuse(o.duration_s.has_value(), "duration");
    refuse(pose_given, "roll/--pitch/--yaw");
    // Each leg: 5 m in 8 s by minimum jerk (peak 1.17 m/s, a walking pace) with the steps' vertical
    // bob (without it constant speed is indistinguishable from rest), a 2 s rest, a 2 s turn
    // on the spot (yaw 180° or back to 0°), a 2 s rest; the walk ends where it started.
    auto leg = [](double distance_m) {
      Segment m;
      m.type = SegmentType::Translate;
      m.profile = TranslateProfile::Move;
      m.direction = Vec3d(1.0, 0.0, 0.0);
      m.distance_m = distance_m;
      m.duration_s = 8.0;
      m.bob_amplitude_m = 0.01;  // 0..2 cm at 2 steps/s: up to 1.8 m/s² vertical, the steps a hand feels
      m.bob_frequency_hz = 2.0;
      return m;
    };
    sc.segments = {hold(3.0, EulerZyxDeg<double>{0.0, 0.0, 0.0})};
    for (int i = 0; i < 4; ++i) {
      sc.segments.push_back(leg(i % 2 == 0 ? 5.0 : -5.0));
      if (i == 3) break;
      sc.segments.push_back(hold(2.0));
      sc.segments.push_back(rotate_to(2.0, EulerZyxDeg<double>{0.0, 0.0, i % 2 == 0 ? 180.0 : 0.0}));
      sc.segments.push_back(hold(2.0));
    }
    sc.segments.push_back(hold(7.0));
  } else if (name == "mag-tumble" || name == "mag-disturbed") {  // magnetometer calibration: all faces
    refuse(o.height_m.has_value(), "height");
    sc.segments = {hold(2.0, pose), tumble(o.duration_s.value_or(60.0)), hold(2.0)};
    // The tumble's 90 °/s rms per axis passes ±250 °/s (2.8σ) on 0.5 % of the samples, whose clipping
    // left a 6-D eskf 6–26° off; ±1000 °/s is 11σ.
    sc.gyro_range_dps = 1000;
    if (name == "mag-disturbed") {
      // A magnet (a 10 mm N42 cube, ≈ 1 A·m²) brought from 1 m to 8 cm and taken away again (≈ 390 µT
      // on its axis at the closest, 0.2 µT at 1 m), then 10 s on a steel table (a field bent by ~20 %,
      // 15 µT of remanence): both during the tumble, so a calibration sees them.
      MagDisturbance in, out, table;
      in.start_s = 20.0;
      in.end_s = 25.0;
      in.moment_Am2 = Vec3d(1.0, 0.0, 0.0);
      in.from_m = Vec3d(1.0, 0.0, 0.0);
      in.to_m = Vec3d(0.08, 0.0, 0.0);
      out = in;
      out.start_s = 25.0;
      out.end_s = 30.0;
      std::swap(out.from_m, out.to_m);
      table.kind = MagDisturbanceKind::Table;
      table.start_s = 40.0;
      table.end_s = 50.0;
      table.hard_iron_uT = Vec3d(5.0, -8.0, 12.0);
      table.soft_iron = Vec3d(0.15, 0.15, 0.25).asDiagonal();
      table.soft_iron(0, 2) = table.soft_iron(2, 0) = 0.05;
      sc.magnetic.disturbances = {in, out, table};
      for (std::size_t i = 0; i < 3; ++i)
        sc.magnetic.disturbances[i].where = fmt::format("magnetic.disturbances[{}]", i);
    }
  } else if (name == "mag-planar") {  // a turn about the vertical only: a magnetometer fit must refuse it
    refuse(o.height_m.has_value(), "height");
    if (pose_given) sc.initial_pose_deg = pose;
    Segment r;
    r.type = SegmentType::Rotate;
    r.duration_s = o.duration_s.value_or(24.0);  // two turns at 30 °/s
    r.rate_dps = 30.0;
    r.axis = Vec3d(0.0, 0.0, 1.0);
    r.frame = RotateFrame::Earth;
    sc.segments = {hold(2.0), r, hold(2.0)};
  } else if (name == "foot-walk") {  // a foot-mounted sensor walking two closed laps (docs/simulator.md)
    refuse(o.height_m.has_value(), "height");
    refuse(o.duration_s.has_value(), "duration");
    refuse(pose_given, "roll/--pitch/--yaw");
    sc = foot_walk();
  } else {
    std::string list;
    for (const auto& n : builtin_scenario_names()) list += (list.empty() ? "" : ", ") + n;
    throw std::invalid_argument(
        fmt::format("unknown scenario '{}' (ready ones: {}; or a FILE.json)", name, list));
  }
  for (std::size_t i = 0; i < sc.segments.size(); ++i) sc.segments[i].where = fmt::format("segments[{}]", i);
  if (o.duration_s && !(*o.duration_s > 0.0))
    throw std::invalid_argument(fmt::format("--duration must be > 0 s (got {})", *o.duration_s));
  if (o.height_m && !(*o.height_m > 0.0))
    throw std::invalid_argument(fmt::format("--height must be > 0 m (got {})", *o.height_m));
  validate(sc, std::string(name));
  return sc;
}

}  // namespace imulab::host::sim
