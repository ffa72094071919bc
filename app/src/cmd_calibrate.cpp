// imulab calibrate gyro|accel|mounting|temperature|mag — fit a calibration from a recording and write the
// JSON file.
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/calib/calibration.hpp"
#include "imulab/calib/calibration_plots.hpp"
#include "imulab/calib/mag_calibration.hpp"
#include "imulab/io/calibration_file.hpp"
#include "imulab/io/output_file.hpp"

namespace imulab::app {
namespace {

constexpr double kDps = 180.0 / std::numbers::pi;
constexpr double kMg = 1e3 / earth::kStandardGravity_mps2;  // m/s² → mg

struct CalArgs {
  std::string in, out, plot, sensor_id, method = "multi-position";
  std::vector<std::string> ins;  // --in, repeatable for `temperature` (several coolings of one chip)
  bool merge = false, json = false, level = false;
  char axis = 'x';                  // mounting: the board axis of the turn
  std::optional<double> angle_deg;  // mounting: the turn, when known
  double gravity = earth::kStandardGravity_mps2;
  double init_s = 2.0;
  std::size_t min_poses = 9;
  host::MagFitParams mag;
  InputOptions input;
};

host::Recording load_raw(const CalArgs& a) {
  if (!a.input.calibration.empty())
    throw std::invalid_argument("calibrate fits raw readings: --calibration does not apply here");
  host::check_output_path(a.out, {a.in});
  if (!a.plot.empty()) host::check_output_path(a.plot, {a.in, a.out});
  return a.input.load(a.in);
}

// The file to write: the existing one when merging (its other sections are kept), else a new one.
host::CalibrationFile start_file(const CalArgs& a, const host::Recording& rec) {
  host::CalibrationFile f;
  if (a.merge && std::filesystem::exists(a.out)) {
    f = host::load_calibration(a.out);
  } else {
    f.cal.apply_acc = f.cal.apply_gyr = false;
  }
  f.sensor = rec.meta.get("sensor").value_or(f.sensor);
  if (!a.sensor_id.empty()) {
    f.sensor_id = a.sensor_id;
  } else if (f.sensor_id.empty()) {
    const auto src = rec.meta.get("source"), seed = rec.meta.get("seed"), model = rec.meta.get("model");
    if (src && *src == "simulator")
      f.sensor_id = fmt::format("simulator {} seed {}", model.value_or("?"), seed.value_or("?"));
  }
  f.created_utc = host::utc_now_iso8601();
  f.source = f.source.empty() || !a.merge ? a.in : f.source + "," + a.in;
  return f;
}

void add_common(CLI::App& cmd, CalArgs& a) {
  cmd.add_option("--in", a.ins, "Recording (imulab CSV, other CSV, BROAD HDF5)")->required();
  cmd.add_option("--out", a.out, "Calibration file to write (JSON)")->required();
  cmd.add_flag("--merge", a.merge,
               "Keep the other sections of an existing --out file (e.g. gyro, then accel)");
  cmd.add_option("--sensor-id", a.sensor_id, "Sensor identity to record (serial number, board name)");
  cmd.add_flag("--json", a.json, "Print the result as JSON");
  a.input.add_to(cmd);
}

void run_gyro(const CalArgs& a) {
  const auto rec = load_raw(a);
  const auto r = host::fit_gyro_bias(rec.samples);
  auto f = start_file(a, rec);
  f.cal.apply_gyr = true;
  f.gyr_method = "rest";
  f.cal.gyr = {};
  f.cal.gyr.bias = r.bias_radps;
  if (std::isfinite(r.temperature_c)) f.cal.gyr.reference_c = r.temperature_c;
  nlohmann::json rep = {
      {"rest_s", r.rest_s},
      {"samples", r.samples},
      {"intervals", r.intervals.size()},
      {"bias_radps", {r.bias_radps[0], r.bias_radps[1], r.bias_radps[2]}},
      {"uncertainty_radps", {r.uncertainty_radps[0], r.uncertainty_radps[1], r.uncertainty_radps[2]}},
      {"std_radps", {r.std_radps[0], r.std_radps[1], r.std_radps[2]}},
      {"temperature_c", std::isfinite(r.temperature_c) ? nlohmann::json(r.temperature_c) : nullptr}};
  host::put_report(f, "gyroscope", rep.dump());
  host::save_calibration(a.out, f);
  if (a.json) {
    fmt::print("{}\n", rep.dump(2));
    return;
  }
  fmt::print("gyro bias from {:.1f} s of rest in {} interval(s) ({} samples){}\n", r.rest_s,
             r.intervals.size(), r.samples,
             std::isfinite(r.temperature_c) ? fmt::format(", {:.1f} °C", r.temperature_c) : "");
  const char ax[] = {'x', 'y', 'z'};
  for (int i = 0; i < 3; ++i)
    fmt::print("  {}  {:+9.4f} °/s  ± {:.4f} °/s (1σ)   noise std {:.4f} °/s\n", ax[i],
               r.bias_radps[i] * kDps, r.uncertainty_radps[i] * kDps, r.std_radps[i] * kDps);
  fmt::print("wrote {}\n", a.out);
}

void print_accel(const host::AccelCalibrationResult& r) {
  fmt::print("{}: {} poses ({} distinct), threshold {}× the initial variance{}\n", r.method, r.poses.size(),
             r.distinct_poses, r.threshold_factor, r.nonlinearity_fitted ? ", nonlinearity fitted" : "");
  const char ax[] = {'x', 'y', 'z'};
  fmt::print("  axis  bias mg    scale err %   {}\n",
             r.method == "multi-position" ? "misalignment °" : "−half scale");
  for (int i = 0; i < 3; ++i) {
    const double extra =
        r.method == "multi-position" ? r.misalignment_rad[i] * kDps : r.cal.negative_scale[i];
    fmt::print("  {}    {:+8.3f}   {:+8.4f}      {:+.4f}\n", ax[i], r.cal.bias[i] * kMg,
               (1.0 / r.cal.correction(i, i) - 1.0) * 100.0, extra);
  }
  fmt::print("  |a| − g residual rms: {:.3f} mg calibrated, {:.3f} mg raw\n", r.residual_rms_mps2 * kMg,
             r.raw_residual_rms_mps2 * kMg);
  for (const auto& c : r.checks)
    if (!c.ok && !c.message.empty()) fmt::print("  check: {}\n", c.message);
}

void run_accel(const CalArgs& a) {
  const auto rec = load_raw(a);
  host::MultiPositionParams p;
  p.gravity_mps2 = a.gravity;
  p.init_s = a.init_s;
  p.min_poses = a.min_poses;
  p.level_first_pose = a.level;
  const bool three = a.method == "three-point";
  const auto r = three ? host::calibrate_accel_three_point(rec.samples, p)
                       : host::calibrate_accel_multi_position(rec.samples, p);
  // The other method beside it, when the poses allow.
  std::optional<host::AccelCalibrationResult> other;
  try {
    other = three ? host::calibrate_accel_multi_position(rec.samples, p)
                  : host::calibrate_accel_three_point(rec.samples, p);
  } catch (const host::CalibrationError&) {
  }
  auto f = start_file(a, rec);
  f.cal.apply_acc = true;
  f.acc_method = r.method;
  f.cal.acc = r.cal;
  host::put_report(f, "accelerometer", r.report_json());
  host::save_calibration(a.out, f);
  if (!a.plot.empty()) host::write_pose_residual_plot(a.plot, r);
  if (a.json) {
    nlohmann::json j;
    j["result"] = nlohmann::json::parse(r.report_json());
    j["bias_mps2"] = {r.cal.bias[0], r.cal.bias[1], r.cal.bias[2]};
    j["beside"] = other ? nlohmann::json::parse(other->report_json()) : nlohmann::json(nullptr);
    if (other) j["beside_bias_mps2"] = {other->cal.bias[0], other->cal.bias[1], other->cal.bias[2]};
    fmt::print("{}\n", j.dump(2));
    return;
  }
  print_accel(r);
  if (other) {
    fmt::print("beside it, ");
    print_accel(*other);
  }
  fmt::print("wrote {}{}\n", a.out, a.plot.empty() ? "" : ", " + a.plot);
}

// The board's axes against the sensor's from two reference poses. The poses are read through the
// accelerometer's calibration of the file being merged into (its triads; not its old mounting), since
// the triad's scale and misalignment would bend gravity's direction.
void run_mounting(const CalArgs& a) {
  auto rec = load_raw(a);
  auto f = start_file(a, rec);
  std::string basis = "raw readings (no accelerometer calibration in " + a.out + ")";
  if (f.cal.apply_acc) {
    host::CalibrationFile triads = f;
    triads.cal.apply_gyr = triads.cal.apply_mounting = false;
    host::apply_calibration(rec, triads, a.out);  // refuses a recording that says it is calibrated
    basis = "the accelerometer calibration of " + a.out;
  }
  host::MountingParams p;
  p.axis = a.axis;
  p.angle_deg = a.angle_deg;
  const auto r = host::fit_mounting(rec.samples, p);
  f.cal.apply_mounting = true;
  f.mounting_method = "reference-poses";
  f.cal.board_from_sensor = r.board_from_sensor;
  auto rep = nlohmann::json::parse(r.report_json());
  rep["axis"] = std::string(1, a.axis);
  rep["readings"] = basis;
  host::put_report(f, "mounting", rep.dump());
  host::save_calibration(a.out, f);
  if (a.json) {
    fmt::print("{}\n", rep.dump(2));
    return;
  }
  fmt::print("mounting from {}: flat {:.1f}–{:.1f} s, turned about {} by {:+.2f}° ({:.1f}–{:.1f} s)\n", basis,
             r.flat.t_begin_s, r.flat.t_end_s, a.axis, r.turn_deg, r.turned.t_begin_s, r.turned.t_end_s);
  fmt::print("  board from sensor: {:.3f}° (roll {:+.3f}°, pitch {:+.3f}°, yaw {:+.3f}°)\n", r.rotation_deg,
             r.roll_deg, r.pitch_deg, r.yaw_deg);
  if (!f.cal.apply_acc)
    fmt::print(
        "  note: without an accelerometer calibration its scale and misalignment errors enter the "
        "rotation; calibrate accel first and merge\n");
  fmt::print("wrote {}\n", a.out);
}

// Hard and soft iron from a recording turned through every orientation (host::fit_magnetometer).
void run_mag(const CalArgs& a) {
  const auto rec = load_raw(a);
  if (!rec.has_mag) throw host::CalibrationError(a.in + ": the recording has no magnetometer columns");
  const auto r = host::fit_magnetometer(rec.samples, a.mag);
  auto f = start_file(a, rec);
  f.cal.apply_mag = true;
  f.mag_method = "ellipsoid";
  f.cal.mag = r.cal;
  f.mag_field_uT = r.field_uT;
  host::put_report(f, "magnetometer", r.report_json());
  host::save_calibration(a.out, f);
  if (a.json) {
    fmt::print("{}\n", nlohmann::json::parse(r.report_json()).dump(2));
    return;
  }
  const auto& q = r.quality;
  fmt::print("magnetometer: ellipsoid fit of {} readings, field {:.2f} µT (volume-preserving: as measured)\n",
             q.readings, r.field_uT);
  fmt::print(
      "  coverage {:.0f} % ({} of 100 bins; gaps {:.0f} %), variance {:.2f} %, wobble {:.2f} %, fit error "
      "{:.2f} %\n",
      q.coverage_percent, q.bins_hit, q.gaps_percent, q.variance_percent, q.wobble_percent,
      q.fit_error_percent);
  fmt::print("  raw: variance {:.2f} % about their mean (the fit took it to {:.2f} %)\n",
             r.raw_quality.variance_percent, q.variance_percent);
  const Vec3<double>& h = r.cal.hard_iron_uT;
  const Mat3<double>& m = r.cal.soft_iron;
  fmt::print("  Fusion (calibrated = softIronMatrix · (uncalibrated − hardIronOffset)):\n");
  fmt::print("    hardIronOffset = [{:.3f}, {:.3f}, {:.3f}] µT\n", h[0], h[1], h[2]);
  for (int i = 0; i < 3; ++i)
    fmt::print("    softIronMatrix {} [{:+.6f}, {:+.6f}, {:+.6f}]\n", i == 0 ? "=" : " ", m(i, 0), m(i, 1),
               m(i, 2));
  fmt::print("  MATLAB magcal (C = (D − b) · A, readings as rows):\n");
  fmt::print("    b = [{:.3f}, {:.3f}, {:.3f}] µT, expmfs = {:.3f} µT\n", h[0], h[1], h[2], r.field_uT);
  for (int i = 0; i < 3; ++i)
    fmt::print("    A {} [{:+.6f}, {:+.6f}, {:+.6f}]\n", i == 0 ? "=" : " ", m(0, i), m(1, i), m(2, i));
  fmt::print("wrote {}\n", a.out);
}

// The one --in of gyro, accel, mounting and mag.
void one_input(CalArgs& a, const char* what) {
  if (a.ins.size() != 1)
    throw std::invalid_argument(fmt::format("calibrate {} takes one --in (got {})", what, a.ins.size()));
  a.in = a.ins.front();
}

// One recording, or several coolings of the same chip (--in A --in B …): the bins they all cover,
// averaged, give one model (host::fit_temperature).
void run_temperature(CalArgs a) {
  std::vector<host::Recording> recs;
  recs.reserve(a.ins.size());
  for (const auto& path : a.ins) {
    a.in = path;
    recs.push_back(load_raw(a));
  }
  a.in = fmt::format("{}", fmt::join(a.ins, ","));
  std::vector<std::span<const ImuSampled>> spans;
  spans.reserve(recs.size());
  for (const auto& rec : recs) spans.emplace_back(rec.samples);
  host::TemperatureFitResult r;
  try {
    r = host::fit_temperature(std::span<const std::span<const ImuSampled>>(spans));
  } catch (const host::CalibrationError& e) {
    // Name the file: the fit counts the recordings from 1 in the order given.
    if (a.ins.size() == 1) throw;
    throw host::CalibrationError(fmt::format("{} (--in: {})", e.what(), a.in));
  }
  const auto& rec = recs.front();
  auto f = start_file(a, rec);
  if (!f.cal.apply_acc) f.cal.acc = {};
  f.cal.apply_acc = f.cal.apply_gyr = true;
  if (f.acc_method == "none") f.acc_method = "temperature";
  f.gyr_method = "temperature";
  host::apply_temperature_fit(r, f.cal);
  host::put_report(f, "temperature", r.report_json());
  host::save_calibration(a.out, f);
  if (!a.plot.empty()) host::write_temperature_plot(a.plot, r);
  if (a.json) {
    fmt::print("{}\n", nlohmann::json::parse(r.report_json()).dump(2));
    return;
  }
  fmt::print("temperature model from {} still samples{} over {:.2f} … {:.2f} °C (reference {:.1f} °C)\n",
             r.samples, r.recordings > 1 ? fmt::format(" of {} recordings", r.recordings) : "", r.min_c,
             r.max_c, r.reference_c);
  const char ax[] = {'x', 'y', 'z'};
  for (int i = 0; i < 3; ++i) {
    const auto& g = r.gyr[std::size_t(i)];
    fmt::print("  gyr {}  offset {:+8.4f} °/s  slope {:+.5f} °/s/K{}   rms {:.4f} °/s\n", ax[i],
               g.offset * kDps, g.slope * kDps,
               g.has_knee ? fmt::format(", above {:.2f} °C {:+.5f} °/s/K", g.knee_c,
                                        (g.slope + g.slope_above) * kDps)
                          : "",
               g.residual_rms * kDps);
  }
  for (int i = 0; i < 3; ++i) {
    const auto& c = r.acc[std::size_t(i)];
    fmt::print("  acc {}  slope {:+.4f} mg/K{}   rms {:.4f} mg\n", ax[i], c.slope * kMg,
               c.has_knee
                   ? fmt::format(", above {:.2f} °C {:+.4f} mg/K", c.knee_c, (c.slope + c.slope_above) * kMg)
                   : "",
               c.residual_rms * kMg);
  }
  fmt::print("valid over {:.2f} … {:.2f} °C (applying it outside warns); wrote {}\n", r.min_c, r.max_c,
             a.out);
}

}  // namespace

void add_calibrate_command(CLI::App& app) {
  auto* cal = app.add_subcommand("calibrate", "Fit a calibration from a recording and write it as JSON");
  cal->require_subcommand(1);

  auto ga = std::make_shared<CalArgs>();
  auto* gyro =
      cal->add_subcommand("gyro", "Gyroscope bias from a still recording (rest detected, not assumed)");
  add_common(*gyro, *ga);
  gyro->callback([ga] {
    one_input(*ga, "gyro");
    run_gyro(*ga);
  });

  auto aa = std::make_shared<CalArgs>();
  auto* accel = cal->add_subcommand(
      "accel",
      "Accelerometer bias, scale, misalignment from a recording of many still poses (imu_tk method)");
  add_common(*accel, *aa);
  accel
      ->add_option("--method", aa->method,
                   "multi-position (default) or three-point (the thesis' ±1 g, 0 method)")
      ->check(CLI::IsMember({"multi-position", "three-point"}));
  accel->add_option("--gravity", aa->gravity, "Local gravity in m/s² (default 9.80665)")
      ->check(CLI::Range(9.7, 9.9));
  accel->add_option("--init", aa->init_s, "Initial still period in s the detector's threshold comes from (2)")
      ->check(CLI::PositiveNumber);
  accel->add_option("--min-poses", aa->min_poses, "Distinct poses required (9)")->check(CLI::Range(6, 1000));
  accel->add_flag("--level-first-pose", aa->level,
                  "The first pose lay level: rotate the calibrated frame so it reads gravity on +z only");
  accel->add_option("--plot", aa->plot, "Write the residual of every pose as an SVG plot");
  accel->callback([aa] {
    one_input(*aa, "accel");
    run_accel(*aa);
  });

  auto ma = std::make_shared<CalArgs>();
  auto* mount = cal->add_subcommand(
      "mounting",
      "The board's axes against the sensor's, from the board flat and then turned about its x (or y) axis");
  add_common(*mount, *ma);
  mount->add_option("--axis", ma->axis, "The board axis the second pose turned about: x (default) or y")
      ->check(CLI::IsMember({'x', 'y'}));
  mount
      ->add_option("--angle", ma->angle_deg,
                   "The turn in degrees (right hand about the axis), when known: checked within 2°, and "
                   "its sign decides the axis' direction")
      ->check(CLI::Range(-180.0, 180.0));
  mount->callback([ma] {
    one_input(*ma, "mounting");
    run_mounting(*ma);
  });

  auto ta = std::make_shared<CalArgs>();
  auto* temp = cal->add_subcommand(
      "temperature",
      "Offsets against temperature (linear, a second piece above a knee) from a still recording");
  add_common(*temp, *ta);
  temp->add_option("--plot", ta->plot, "Write offset against temperature with the model as an SVG plot");
  temp->callback([ta] { run_temperature(*ta); });

  auto mg = std::make_shared<CalArgs>();
  auto* mag = cal->add_subcommand(
      "mag",
      "Magnetometer hard and soft iron (ellipsoid fit) from a recording turned through every orientation");
  add_common(*mag, *mg);
  mag->add_option("--min-coverage", mg->mag.min_coverage_percent,
                  "Least share of the sphere (100 equal-area bins) the readings must cover, %")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  mag->add_option("--max-fit-error", mg->mag.max_fit_error_percent,
                  "Largest fit error accepted, % of the field (a disturbance shows above it)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  mag->callback([mg] {
    one_input(*mg, "mag");
    run_mag(*mg);
  });
}

}  // namespace imulab::app
