// Motion scenarios for the simulator: a sequence of segments (hold, rotate_to, rotate, translate,
// free_fall, random), a temperature profile and the earth model, from a JSON file or one of the ready
// scenarios of the thesis' experiments. docs/simulator.md describes every field.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "imulab/core/rotation.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host::sim {

enum class SegmentType { Hold, RotateTo, Rotate, Translate, FreeFall, Random, Stride };
enum class RotateFrame { Sensor, Earth };
enum class TranslateProfile { Shake, Slide, Move };

// One piece of motion. Which fields count depends on `type`; the rest keep their defaults. Every
// segment starts from the pose and position where the previous one ended, at rest.
struct Segment {
  SegmentType type = SegmentType::Hold;
  double duration_s = 0.0;  // s; free_fall: fall time (from height_m if given), the impact comes on top
  // hold: initial pose (first segment only); rotate_to: target pose. Degrees, ZYX.
  std::optional<EulerZyxDeg<double>> pose_deg;
  // rotate: constant rate about `axis` (any length), in the sensor or the earth frame
  Vec3d axis{0.0, 0.0, 1.0};
  double rate_dps = 0.0;  // °/s
  RotateFrame frame = RotateFrame::Sensor;
  // translate (direction in the earth frame, any length)
  TranslateProfile profile = TranslateProfile::Shake;
  Vec3d direction{1.0, 0.0, 0.0};
  double amplitude_m = 0.0;   // shake: p = A·(1 − cos 2πft), so the board moves between 0 and 2A
  double frequency_hz = 0.0;  // shake: Hz; duration is a whole number of cycles
  double distance_m = 0.0;    // slide: out (minimum jerk) over duration/2, back over duration/2;
                              // move: one way (minimum jerk) over the whole duration
  // move: the vertical bob of a hand-carried walk, z += A/2·(1 − cos 2πft)² (earth up, 0..2A, smooth
  // at both ends); duration·f whole
  double bob_amplitude_m = 0.0;   // m, 0 = none
  double bob_frequency_hz = 2.0;  // Hz, the step frequency
  // free_fall
  std::optional<double> height_m;  // m; sets the fall time √(2h/g)
  double impact_s = 0.02;          // s, half-sine deceleration pulse that brings the board to rest
  // random (band-limited; docs/simulator.md)
  double gyro_rms_dps = 0.0;          // °/s, RMS of each axis' rate (sum of sinusoids)
  double acc_rms_mps2 = 0.0;          // m/s², RMS of each earth axis' acceleration
  double bandwidth_hz = 2.0;          // Hz, highest frequency of a sinusoid
  double min_frequency_hz = 0.05;     // Hz, lowest rotation frequency
  double acc_min_frequency_hz = 0.5;  // Hz, lowest translation frequency (keeps the excursion ~0.1 m)
  double blend_s = 1.0;               // s, minimum-jerk fade in and out (rate, velocity 0 at the ends)
  int sinusoids = 8;                  // per axis
  // stride: one step of a foot-mounted sensor, from heel-off to foot-flat (docs/simulator.md, "Foot
  // strides"): push-off about the toe, swing, heel strike, heel rocker. It starts and ends flat and
  // still; the stance between strides is a hold.
  double stride_m = 1.4;  // m, horizontal displacement of the foot (the gait's stride length)
  double turn_deg = 0.0;  // °, heading change during the swing (positive left, about ENU up)
  std::string where;      // "segments[3]", for messages
};

enum class TemperatureKind { Constant, Ramp, Cooling };

// Die temperature over the scenario. Cooling is the thesis' experiment (chapter 6): heated with a
// hot-air gun to ~57 °C, then left to cool: T = T_amb + (T_peak − T_amb)·exp(−t/τ), so with τ = 10 min
// it is at 23.1 °C after 40 min, as the thesis' plots end.
struct TemperatureProfile {
  TemperatureKind kind = TemperatureKind::Constant;
  double constant_c = 25.0;  // °C (constant)
  double start_c = 25.0;     // °C (ramp, at t = 0)
  double end_c = 25.0;       // °C (ramp, at the end of the scenario)
  double peak_c = 57.0;      // °C (cooling)
  double ambient_c = 22.5;   // °C (cooling)
  double tau_s = 600.0;      // s (cooling time constant)
  double heating_s = 0.0;    // s (cooling: linear heating from ambient to peak before the cooling)
  double at(double t_s, double total_s) const;
};

// Gravity and earth rotation (imulab/core/earth.hpp): without a latitude standard gravity; with one,
// WGS84 normal gravity.
struct EarthModel {
  bool earth_rate = false;             // add the earth rate (WGS84) to the gyro truth
  std::optional<double> latitude_deg;  // °, north positive; required for earth_rate
};

// What disturbs a magnetometer (docs/simulator.md, "Magnetometer"), active over [start_s, end_s).
enum class MagDisturbanceKind { Magnet, Table };
struct MagDisturbance {
  MagDisturbanceKind kind = MagDisturbanceKind::Magnet;
  double start_s = 0.0;  // s
  double end_s = 0.0;    // s
  // magnet: a point dipole of moment moment_Am2 (A·m², ENU; a 10 mm N42 cube ≈ 1 A·m²) moving on a
  // straight line from from_m to to_m (m, ENU, in the frame of the truth position: from the start
  // point) over [start_s, end_s); its field μ0/(4π)·(3·r̂(r̂·m) − m)/r³ at the board (r ≥ 1 cm).
  Vec3d moment_Am2{0.0, 0.0, 1.0};
  Vec3d from_m{1.0, 0.0, 0.0};
  Vec3d to_m{0.1, 0.0, 0.0};
  // table: a ferrous table under the board distorts the local field, fixed in the earth frame:
  // B_local = (I + soft_iron)·B_earth + hard_iron_uT (the table's induced and remanent magnetisation).
  Vec3d hard_iron_uT = Vec3d::Zero();             // µT, ENU
  Mat3<double> soft_iron = Mat3<double>::Zero();  // 1, ENU, added to the identity
  std::string where;                              // "magnetic.disturbances[1]", for messages
};

// The earth's field at the scenario's place (imulab/core/geomagnetic.hpp: WMM2025's dipole, 2025.0) and
// what disturbs it. Used only by a model with a magnetometer.
struct MagneticModel {
  // °, geocentric, north positive; unset: the earth model's latitude, else 50° N (central Europe)
  std::optional<double> latitude_deg;
  std::optional<double> longitude_deg;  // °, east positive; unset: 10° E
  std::vector<MagDisturbance> disturbances;
};

struct Scenario {
  std::string name;  // built-in name or file path
  std::vector<Segment> segments;
  // Start pose (deg, ZYX). Unset: the first segment's pose if it is a hold with one, else level.
  std::optional<EulerZyxDeg<double>> initial_pose_deg;
  TemperatureProfile temperature;
  EarthModel earth;
  MagneticModel magnetic;
  // µT, ENU: the undisturbed field at the scenario's place
  Vec3d mag_field_enu_uT() const;
  double duration_s(double gravity_mps2) const;  // sum of the segments (free falls depend on g)
  // The full-scale ranges the motion needs (a foot's swing and heel strikes exceed the MPU6050's
  // default ±250 °/s and ±2 g); unset: the thesis' ±2 g, ±250 °/s. apply_ranges() puts them into a
  // SimConfig; `imulab simulate` uses them unless --accel-range / --gyro-range are given.
  std::optional<int> accel_range_g;
  std::optional<int> gyro_range_dps;
};

// Parses a scenario file's text; `file` names it in errors. Throws InputError naming the file, the
// JSON path (e.g. "segments[3].duration") and the value.
Scenario parse_scenario_json(std::string_view text, const std::string& file);
Scenario load_scenario_file(const std::string& path);

// Checks a scenario built in code the same way a file is checked (throws InputError).
void validate(const Scenario& scenario, const std::string& file = "scenario");

// Options of the ready scenarios; unset = the scenario's default. An option a scenario does not use
// is an error (so a typo in a script does not go unnoticed).
struct ScenarioOptions {
  std::optional<double> roll_deg{};    // °
  std::optional<double> pitch_deg{};   // °
  std::optional<double> yaw_deg{};     // °
  std::optional<double> duration_s{};  // s
  std::optional<double> height_m{};    // m (drop)
};

// The ready scenarios (docs/simulator.md): static-tilt, constant-rate, cooling, six-position,
// multi-position, cube-26, drop, random-motion, walk, foot-walk, mounting, and for the magnetometer
// mag-tumble (the sphere covered), mag-planar (a turn about one axis) and mag-disturbed (a tumble with a
// magnet passing and a ferrous table). Throws std::invalid_argument for
// an unknown name or option.
Scenario builtin_scenario(std::string_view name, const ScenarioOptions& options = {});
const std::vector<std::string>& builtin_scenario_names();

// Gravity magnitude (m/s²): WGS84 normal gravity (Somigliana) at a latitude, else standard gravity.
double gravity_mps2(const EarthModel& earth);

}  // namespace imulab::host::sim
