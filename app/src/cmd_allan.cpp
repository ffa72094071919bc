// imulab allan — Allan deviation of every axis of a still recording, the noise terms, imu.yaml, a plot.
#include <fstream>
#include <memory>
#include <numbers>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/calib/allan.hpp"
#include "imulab/io/output_file.hpp"

namespace imulab::app {
namespace {

struct AllanArgs {
  std::string in, plot, kalibr;
  bool json = false;
  int points_per_decade = 10;
  InputOptions input;
};

nlohmann::json term_json(const host::NoiseTerm& t) {
  return {{"value", t.value},
          {"tau_min_s", t.tau_min_s},
          {"tau_max_s", t.tau_max_s},
          {"points", t.points},
          {"upper_bound", t.bound}};
}

nlohmann::json axes_json(const std::array<host::AxisNoise, 3>& axes) {
  nlohmann::json j = nlohmann::json::object();
  const char* names[] = {"x", "y", "z"};
  for (std::size_t k = 0; k < 3; ++k) {
    const auto& a = axes[k];
    j[names[k]] = {{"noise_density", term_json(a.white)},
                   {"arw_sigma_1s", a.arw},
                   {"adev_minimum", a.floor},
                   {"bias_instability", term_json(a.bias_instability)},
                   {"random_walk", term_json(a.random_walk)},
                   {"tau_s", a.curve.tau_s},
                   {"adev", a.curve.adev},
                   {"adev_error", a.curve.error}};
  }
  return j;
}

}  // namespace

void add_allan_command(CLI::App& app) {
  auto args = std::make_shared<AllanArgs>();
  auto* cmd = app.add_subcommand(
      "allan",
      "Allan deviation of each axis of a long still recording: noise density, bias instability, random walk");
  cmd->add_option("--in", args->in, "Recording (imulab CSV, other CSV, BROAD HDF5), the board still")
      ->required();
  cmd->add_option("--plot", args->plot, "Write the Allan curves with the fitted lines as SVG");
  cmd->add_option("--kalibr", args->kalibr, "Write Kalibr's imu.yaml (noise densities and random walks)");
  cmd->add_flag("--json", args->json, "Print the terms and the curves as JSON");
  cmd->add_option("--points-per-decade", args->points_per_decade, "τ values per decade (10)")
      ->check(CLI::Range(2, 100));
  args->input.add_to(*cmd);
  cmd->callback([args] {
    host::check_output_path(args->plot, {args->in});
    host::check_output_path(args->kalibr, {args->in});
    const auto rec = args->input.load(args->in);
    const auto r = host::allan_analysis(rec.samples, args->points_per_decade);
    const auto& still = r.stillness;
    if (!still.still())
      fmt::print(stderr,
                 "imulab: warning: {} is not a still recording: {}; the noise terms include the motion\n",
                 args->in, still.summary());
    if (!args->plot.empty()) host::write_allan_plot(args->plot, r);
    if (!args->kalibr.empty()) {
      host::write_file(args->kalibr, host::kalibr_imu_yaml(r));
    }
    if (args->json) {
      nlohmann::json j;
      j["file"] = args->in;
      j["rate_hz"] = r.rate_hz;
      j["duration_s"] = r.duration_s;
      j["units"] = {{"gyroscope", "rad/s based (density rad/s/sqrt(Hz), random walk rad/s/sqrt(s))"},
                    {"accelerometer", "m/s^2 based"}};
      const auto seconds = [](double t) { return t >= 0.0 ? nlohmann::json(t) : nlohmann::json(nullptr); };
      j["stillness"] = {{"still", still.still()},
                        {"windows", still.windows},
                        {"window_s", host::kStillWindowS},
                        {"steps", still.steps},
                        {"first_step_s", seconds(still.first_step_s)},
                        {"max_tilt_deg", still.max_tilt_deg},
                        {"max_tilt_s", seconds(still.max_tilt_s)},
                        {"summary", still.summary()}};
      j["gyroscope"] = axes_json(r.gyr);
      j["accelerometer"] = axes_json(r.acc);
      fmt::print("{}\n", j.dump(2));
      return;
    }
    constexpr double dps = 180.0 / std::numbers::pi;
    constexpr double ug = 1e6 / 9.80665;
    fmt::print("Allan deviation of {} ({:.0f} s at {:.1f} Hz)\n", args->in, r.duration_s, r.rate_hz);
    fmt::print("  axis   noise density          bias instability              random walk\n");
    const char* ax[] = {"x", "y", "z"};
    auto rw = [](const host::NoiseTerm& t, double unit, const char* u) {
      return fmt::format("{}{:.3g} {}", t.bound ? "≤ " : "", t.value * unit, u);
    };
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& g = r.gyr[k];
      fmt::print(
          "  gyr {}  {:.3g} °/s/√Hz [{:.3g}–{:.3g} s]  {:.3g} °/s ({:.0f} °/h) [{:.3g}–{:.3g} s]  {}\n",
          ax[k], g.white.value * dps, g.white.tau_min_s, g.white.tau_max_s, g.bias_instability.value * dps,
          g.bias_instability.value * dps * 3600.0, g.bias_instability.tau_min_s, g.bias_instability.tau_max_s,
          rw(g.random_walk, dps, "°/s/√s"));
    }
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& a = r.acc[k];
      fmt::print("  acc {}  {:.3g} µg/√Hz [{:.3g}–{:.3g} s]  {:.3g} µg [{:.3g}–{:.3g} s]  {}\n", ax[k],
                 a.white.value * ug, a.white.tau_min_s, a.white.tau_max_s, a.bias_instability.value * ug,
                 a.bias_instability.tau_min_s, a.bias_instability.tau_max_s,
                 rw(a.random_walk, 1.0, "m/s²/√s"));
    }
    fmt::print(
        "noise density: one-sided PSD as in the datasheet (= √2·σ(1 s)); bias instability B = √C/0.664,\n"
        "C the floor of the weighted least-squares fit σ² = N²/τ + C + K²τ/3 over the range shown\n");
    if (!args->kalibr.empty()) fmt::print("wrote {}\n", args->kalibr);
    if (!args->plot.empty()) fmt::print("wrote {}\n", args->plot);
  });
}

}  // namespace imulab::app
