// imulab navigate — strapdown navigation of a recording (position and velocity in ENU from the start
// point), the thesis' error-growth table (figure 2 and the tilt coupling) and the drop test
// (docs/navigation.md).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/analysis/navigation.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/hdf5/log_io.hpp"
#include "imulab/io/output_file.hpp"
#include "imulab/io/progress.hpp"
#include "imulab/io/trajectory.hpp"

namespace imulab::app {
namespace {

struct NavigateArgs {
  std::string in;
  std::string out;
  std::string estimator{host::kDefaultEstimator};
  std::vector<std::string> params;
  bool truth_orientation = false;
  bool zupt = false;
  bool no_rest_level = false;
  bool no_zupt_drift = false;
  bool earth_rate = false;
  std::optional<double> latitude;
  double height_m = 0.0;
  double align_s = 1.0;
  bool no_align_gyro = false;
  double yaw_deg = 0.0;
  double rest_acc = host::nav::RestParams{}.acc_rms_mps2;
  double rest_gyr = host::nav::RestParams{}.gyr_rms_radps;
  double rest_window = host::nav::RestParams{}.window_s;
  std::string mount;  // empty: the log's metadata, else body
  std::string stance_detector = host::nav::stance_detector_name(host::nav::StanceParams{}.detector);
  int stance_window = host::nav::StanceParams{}.window;
  double stance_sigma_acc = host::nav::StanceParams{}.sigma_acc_mps2;
  double stance_sigma_gyr = host::nav::StanceParams{}.sigma_gyr_radps;
  double stance_gamma = host::nav::StanceParams{}.gamma;
  bool error_growth = false;
  double bias = 0.1, tilt_deg = 1.0, duration_s = 10.0, step_s = 1.0;
  bool drop = false;
  bool json = false;
  std::string trajectory_format = "csv";
  InputOptions input;
};

// The estimator for navigation. An estimator with a bounded-motion prior (eskf's `motion_vel`:
// velocity ~ N(0, 2 m/s), for a board turned in the hand or on a rig) reads travel as tilt: on the
// 60 s walk it leans up to 3.4° and hides the rests from the ZUPT detector (docs/navigation.md). A
// board that navigates travels, so here that prior is wide unless the user sets it.
constexpr double kNavigationMotionVel_mps = 1000.0;

std::unique_ptr<host::AnyEstimator> navigation_estimator(const NavigateArgs& a) {
  auto params = host::parse_param_assignments(a.params);
  const auto& info = host::estimator_info(a.estimator);
  const bool has_prior = std::any_of(info.params.begin(), info.params.end(),
                                     [](const auto& d) { return d.name == "motion_vel"; });
  const bool user_set =
      std::any_of(params.begin(), params.end(), [](const auto& v) { return v.name == "motion_vel"; });
  if (has_prior && !user_set) {
    params.insert(params.begin(), {"motion_vel", kNavigationMotionVel_mps});
    std::fprintf(stderr,
                 "navigate: %s's bounded-motion prior widened (motion_vel = %g m/s: the board travels); "
                 "--param motion_vel=V sets it\n",
                 a.estimator.c_str(), kNavigationMotionVel_mps);
  }
  auto est = host::make_estimator(a.estimator, params);
  // Navigation integrates the orientation of each sample as it goes; a smoother's per-sample output
  // is only its forward filter, which would pass for smoothed navigation without a word.
  if (est->smoother())
    throw std::invalid_argument(fmt::format(
        "navigate: '{}' smooths over the whole log, which navigation's passes cannot use (its "
        "per-sample output is its forward filter's); use --estimator eskf, or --truth-orientation",
        a.estimator));
  return est;
}

// What navigate may keep of a log to parse it once (bytes, as approx_bytes counts them).
constexpr std::size_t kPassCacheBytes = 32U << 20U;

// The memory a chunk's samples and columns take.
std::size_t approx_bytes(const host::Recording& r) {
  std::size_t b = r.samples.size() * sizeof(ImuSampled) + r.truth_q_earth_sensor.size() * sizeof(Quatd) +
                  r.truth_pos_m.size() * sizeof(host::Vec3d) + r.movement.size();
  for (const auto& e : r.extra) b += e.values.size() * sizeof(double);
  return b;
}

void print_error_growth(const NavigateArgs& a) {
  host::nav::ErrorGrowthParams p;
  p.bias_mps2 = a.bias;
  p.tilt_deg = a.tilt_deg;
  p.duration_s = a.duration_s;
  p.step_s = a.step_s;
  const auto rows = host::nav::error_growth(p);
  if (a.json) {
    nlohmann::json j;
    j["bias_mps2"] = a.bias;
    j["tilt_deg"] = a.tilt_deg;
    for (const auto& r : rows)
      j["rows"].push_back({{"t_s", r.t_s},
                           {"bias_error_m", r.bias_error_m},
                           {"bias_analytic_m", r.bias_analytic_m},
                           {"tilt_error_m", r.tilt_error_m},
                           {"tilt_analytic_m", r.tilt_analytic_m},
                           {"noisy_error_m", r.noisy_error_m},
                           {"noise_sigma_m", r.noise_sigma_m}});
    fmt::print("{}\n", j.dump(2));
    return;
  }
  fmt::print(
      "Position error of an ideal sensor lying still (thesis figure 2; strapdown, trapezoidal rule)\n");
  fmt::print("  bias: accelerometer bias {} m/s² on x, true orientation      -> ½·b·t²\n", a.bias);
  fmt::print("  tilt: no bias, orientation tilted {}° about x (uncorrected)  -> ½·g·sin θ·t² (horizontal)\n",
             a.tilt_deg);
  fmt::print(
      "  noisy: the bias plus the MPU6050's accelerometer noise (400 µg/√Hz), 1σ per axis N·√(t³/3)\n");
  fmt::print("{:>8} {:>14} {:>14} {:>9} {:>14} {:>14} {:>9} {:>13} {:>10}\n", "t_s", "bias_err_m", "½·b·t²_m",
             "ratio", "tilt_err_m", "½·g·sinθ·t²_m", "ratio", "noisy_err_m", "1σ_m");
  for (const auto& r : rows) {
    const auto ratio = [](double x, double y) {
      return y > 0.0 ? fmt::format("{:.5f}", x / y) : std::string("-");
    };
    fmt::print("{:>8.3f} {:>14.6f} {:>14.6f} {:>9} {:>14.6f} {:>14.6f} {:>9} {:>13.4f} {:>10.4f}\n", r.t_s,
               r.bias_error_m, r.bias_analytic_m, ratio(r.bias_error_m, r.bias_analytic_m), r.tilt_error_m,
               r.tilt_analytic_m, ratio(r.tilt_error_m, r.tilt_analytic_m), r.noisy_error_m, r.noise_sigma_m);
  }
}

void print_drop(const NavigateArgs& a, const host::Recording& rec) {
  host::nav::DropParams p;
  p.latitude_deg = a.latitude;
  p.height_m = a.height_m;
  const auto d = host::nav::analyse_drop(rec, p);
  if (a.json) {
    const nlohmann::json j{{"start_s", d.start_s},
                           {"fall_time_s", d.fall_time_s},
                           {"height_m", d.height_m},
                           {"impact_speed_mps", d.impact_speed_mps},
                           {"gravity_mps2", d.gravity_mps2},
                           {"strapdown_drop_m", d.strapdown_drop_m},
                           {"samples", d.samples}};
    fmt::print("{}\n", j.dump(2));
    return;
  }
  fmt::print("free fall from t = {:.4f} s: {} samples\n", d.start_s, d.samples);
  fmt::print("  fall time      {:.4f} s\n", d.fall_time_s);
  fmt::print("  height ½·g·T²  {:.4f} m (g = {:.6f} m/s²)\n", d.height_m, d.gravity_mps2);
  fmt::print("  strapdown      {:.4f} m (specific force integrated twice over the fall)\n",
             d.strapdown_drop_m);
  fmt::print("  impact speed   {:.3f} m/s\n", d.impact_speed_mps);
}

void run(const NavigateArgs& a) {
  if (a.error_growth) {
    print_error_growth(a);
    return;
  }
  if (a.in.empty()) throw std::invalid_argument("--in LOG is required (or --error-growth)");
  if (a.earth_rate && !a.latitude) throw std::invalid_argument("--earth-rate needs --latitude DEG");
  host::nav::NavParams p;
  p.latitude_deg = a.latitude;
  p.height_m = a.height_m;
  p.earth_rate = a.earth_rate;
  p.zupt = a.zupt;
  p.rest_level = !a.no_rest_level;
  p.zupt_drift = !a.no_zupt_drift;
  p.align_s = a.align_s;
  p.align_gyro_bias = !a.no_align_gyro;
  p.initial_yaw_deg = a.yaw_deg;
  p.rest.acc_rms_mps2 = a.rest_acc;
  p.rest.gyr_rms_radps = a.rest_gyr;
  p.rest.window_s = a.rest_window;
  if (!a.mount.empty()) p.mount = host::nav::parse_mount(a.mount);
  p.stance.detector = host::nav::parse_stance_detector(a.stance_detector);
  p.stance.window = a.stance_window;
  p.stance.sigma_acc_mps2 = a.stance_sigma_acc;
  p.stance.sigma_gyr_radps = a.stance_sigma_gyr;
  p.stance.gamma = a.stance_gamma;
  std::unique_ptr<host::AnyEstimator> est;
  if (!a.truth_orientation && !a.drop) est = navigation_estimator(a);
  if (a.out.empty() && !a.drop) throw std::invalid_argument("--out NAV.csv is required");
  const auto format = host::parse_trajectory_format(a.trajectory_format);
  host::check_output_path(a.out, {a.in, a.input.calibration});
  if (a.drop) {
    host::Progress progress("reading " + a.in);
    const auto rec = a.input.load(a.in);  // a drop is short: the analysis looks at the whole
    progress.finish();
    print_drop(a, rec);
    if (a.out.empty()) return;
    if (!est && !a.truth_orientation) est = navigation_estimator(a);
  }
  // The log streamed in chunks, calibrated, read again for each pass the navigation needs. The
  // chunks of a whole pass are kept while they fit in kPassCacheBytes: a log that fits is parsed once.
  host::ApplyReport applied;
  std::optional<host::Vec3d> truth_start, truth_end;  // m, the reference position's first and last
  std::vector<host::Recording> cache;
  bool cached = false, tried = false;
  const auto read = [&](const std::function<bool(host::Recording&)>& fn) {
    truth_start.reset();
    a.input.read_chunks(
        a.in,
        [&](host::Recording& chunk) {
          if (!chunk.truth_pos_m.empty()) {
            if (!truth_start) truth_start = chunk.truth_pos_m.front();
            truth_end = chunk.truth_pos_m.back();
          }
          return fn(chunk);
        },
        &applied);
  };
  const host::nav::RecordingPasses passes = [&](const std::function<bool(const host::Recording&)>& fn) {
    if (!tried) {  // the first pass tries to keep the whole log
      tried = true;
      std::size_t bytes = 0;
      read([&](host::Recording& chunk) {
        bytes += approx_bytes(chunk);
        if (bytes > kPassCacheBytes) return false;
        cache.push_back(std::move(chunk));
        return true;
      });
      cached = bytes <= kPassCacheBytes;
      if (!cached) cache = {};
    }
    if (!cached) {
      read([&](host::Recording& chunk) { return fn(chunk); });
      return;
    }
    for (const auto& chunk : cache)
      if (!fn(chunk)) return;
  };
  const host::nav::GivenOrientation truth = [&](std::size_t, const host::Recording& chunk, std::size_t j) {
    if (chunk.truth_q_earth_sensor.empty())
      throw std::invalid_argument(
          fmt::format("{}: --truth-orientation, but the recording has no truth", a.in));
    return chunk.truth_q_earth_sensor[j];
  };
  host::nav::NavCsvWriter writer(a.out, format);
  host::nav::NavState last;
  host::Progress progress("navigating " + a.in);
  const host::nav::NavReport rep =
      host::nav::navigate(passes, est.get(), a.truth_orientation ? truth : host::nav::GivenOrientation{}, p,
                          [&](const host::nav::NavState& s) {
                            writer.add(s);
                            last = s;
                            progress.update(writer.rows());
                          });
  writer.commit();
  progress.finish();
  warn_correction(a.input.calibration, applied);
  std::fprintf(stderr, "imulab navigate: %zu samples, g = %.6f m/s², %s", writer.rows(), rep.gravity_mps2,
               rep.aligned ? "aligned" : rep.alignment_note.c_str());
  if (rep.aligned)
    std::fprintf(stderr, " (gyro bias %.4g %.4g %.4g rad/s)", rep.gyr_bias_radps.x(), rep.gyr_bias_radps.y(),
                 rep.gyr_bias_radps.z());
  std::fprintf(stderr, ", %s mount, %zu %s (%zu samples)",
               rep.mount == host::nav::Mount::Foot ? "foot" : "body", rep.rests,
               rep.mount == host::nav::Mount::Foot ? "stances" : "rests", rep.rest_samples);
  if (a.zupt)
    std::fprintf(stderr, ", %zu zero-velocity updates, %zu rests levelled, %zu motions de-drifted",
                 rep.zupt_updates, rep.levellings, rep.drift_corrections);
  if (rep.gaps + rep.skipped > 0) std::fprintf(stderr, ", %zu gaps, %zu skipped", rep.gaps, rep.skipped);
  std::fprintf(stderr, "\n");
  // With a truth position, the error at the end (what the tests and docs quote).
  if (truth_start && truth_end && writer.rows() > 0) {
    const host::Vec3d e = last.pos_m - (*truth_end - *truth_start);
    if (std::isfinite(e.norm()))
      fmt::print("final position error {:.4f} m (east {:.4f}, north {:.4f}, up {:.4f}) against the truth\n",
                 e.norm(), e.x(), e.y(), e.z());
  }
}

}  // namespace

void add_navigate_command(CLI::App& app) {
  auto a = std::make_shared<NavigateArgs>();
  auto* cmd = app.add_subcommand(
      "navigate",
      "Strapdown navigation of a recording: position, velocity (ENU from the start) and orientation; "
      "--error-growth prints the thesis' figure-2 table; --drop analyses a free fall (docs/navigation.md)");
  cmd->add_option("--in", a->in, "Recording (imulab CSV, other CSV, BROAD HDF5)");
  cmd->add_option("--out", a->out,
                  "CSV to write: time_s,pos_x_m,pos_y_m,pos_z_m,vel_x_mps,vel_y_mps,vel_z_mps,qw,qx,qy,qz");
  cmd->add_option(
      "--estimator", a->estimator,
      fmt::format("Orientation estimator (see `imulab estimators`; default {})", host::kDefaultEstimator));
  cmd->add_option("--param", a->params, "Estimator parameter KEY=VALUE (repeatable)");
  cmd->add_flag("--truth-orientation", a->truth_orientation,
                "Use the recording's reference orientation instead of an estimator");
  cmd->add_flag("--zupt", a->zupt, "Zero-velocity updates: reset the velocity at detected rest");
  cmd->add_flag("--no-rest-level", a->no_rest_level,
                "With --zupt: do not level the orientation and re-estimate the gyro bias at each rest");
  cmd->add_flag("--no-zupt-drift", a->no_zupt_drift,
                "With --zupt: keep the velocity left at the end of each motion (no linear de-drift)");
  cmd->add_flag("--earth-rate", a->earth_rate,
                "Remove the earth rate from the gyro, add Coriolis (needs --latitude)");
  cmd->add_option("--latitude", a->latitude,
                  "Latitude, deg: WGS84 normal gravity (default: standard gravity)")
      ->check(CLI::Range(-90.0, 90.0));
  cmd->add_option("--height", a->height_m, "Height above the ellipsoid, m (normal gravity's height term)")
      ->capture_default_str();
  cmd->add_option("--align", a->align_s, "Stationary alignment over the first S seconds (0 = off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 3600.0));
  cmd->add_flag("--no-align-gyro", a->no_align_gyro, "Alignment: do not estimate the gyro bias");
  cmd->add_option("--yaw", a->yaw_deg, "Initial heading, deg (ENU yaw; unobservable without a magnetometer)")
      ->capture_default_str();
  cmd->add_option("--rest-acc", a->rest_acc,
                  "Rest detector: RMS limit of the gravity-free acceleration, m/s²")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--rest-gyro", a->rest_gyr, "Rest detector: RMS limit of the rate, rad/s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--rest-window", a->rest_window, "Rest detector: centred window, s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--mount", a->mount,
                  "Where the IMU is worn: body (rests of seconds) or foot (stances of 0.1–0.3 s every step, "
                  "found by --stance-detector); default: the log's `mount` metadata, else body")
      ->check(CLI::IsMember({"body", "foot"}));
  cmd->add_option("--stance-detector", a->stance_detector,
                  "--mount foot: shoe, are, mv or mag (Skog et al. 2010; SHOE is the generalised "
                  "likelihood ratio test on accelerometer and gyro)")
      ->capture_default_str()
      ->check(CLI::IsMember({"shoe", "are", "mv", "mag"}));
  cmd->add_option("--stance-window", a->stance_window, "--mount foot: detector window W, samples")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--stance-sigma-acc", a->stance_sigma_acc, "--mount foot: detector σ_a, m/s²")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--stance-sigma-gyro", a->stance_sigma_gyr, "--mount foot: detector σ_ω, rad/s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--stance-gamma", a->stance_gamma, "--mount foot: detector threshold γ on T")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_flag(
      "--error-growth", a->error_growth,
      "Print the error-growth table (accelerometer bias and tilt coupling against ½·b·t², ½·g·sin θ·t²)");
  cmd->add_option("--bias", a->bias, "--error-growth: accelerometer bias, m/s²")->capture_default_str();
  cmd->add_option("--tilt", a->tilt_deg, "--error-growth: tilt error, deg")->capture_default_str();
  cmd->add_option("--duration", a->duration_s, "--error-growth: duration, s")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 3600.0));
  cmd->add_option("--step", a->step_s, "--error-growth: table step, s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--drop", a->drop, "Drop test: find the free fall, print its time and height");
  cmd->add_flag("--json", a->json, "--error-growth / --drop: JSON output");
  add_trajectory_format_option(*cmd, a->trajectory_format, "EuRoC's biases: those navigation removed");
  a->input.add_to(*cmd);
  cmd->callback([a] { run(*a); });
}

}  // namespace imulab::app
