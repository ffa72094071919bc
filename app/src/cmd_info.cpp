// imulab info FILE — what is in a recording: timing, gaps, per-axis statistics, saturation, truth.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <optional>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/analysis/log_stats.hpp"
#include "imulab/analysis/reference_delay.hpp"
#include "imulab/hdf5/log_io.hpp"
#include "imulab/io/progress.hpp"

namespace imulab::app {
namespace {

// How many samples with a reference the reference delay is measured on: about 30 min at 286 Hz, 9 min
// at 1 kHz, at most ~75 MB.
constexpr std::size_t kDelayProbeSamples = std::size_t{1} << 19U;

// Appends the chunk's samples and references to `probe` while it holds fewer than kDelayProbeSamples.
void keep_probe(host::Recording& probe, const host::Recording& chunk) {
  const std::size_t n =
      std::min(chunk.size(), kDelayProbeSamples - std::min(kDelayProbeSamples, probe.size()));
  if (n == 0) return;
  const auto take = [n](auto& to, const auto& from) {
    if (from.size() >= n) to.insert(to.end(), from.begin(), from.begin() + std::ptrdiff_t(n));
  };
  take(probe.samples, chunk.samples);
  take(probe.truth_q_earth_sensor, chunk.truth_q_earth_sensor);
  take(probe.truth_pos_m, chunk.truth_pos_m);
}

struct InfoArgs {
  std::string file;
  bool json = false;
  std::size_t max_gaps = 20;
  InputOptions input;
};

// NaN/Inf are not JSON; a statistic that does not exist is null.
nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json axes_json(const std::array<host::AxisStats, 3>& a) {
  nlohmann::json j;
  const char* names[] = {"x", "y", "z"};
  for (std::size_t k = 0; k < 3; ++k) {
    j[names[k]] = {{"min", number(a[k].min)},
                   {"mean", number(a[k].mean)},
                   {"max", number(a[k].max)},
                   {"std", number(a[k].std)}};
  }
  return j;
}

nlohmann::json optional_number(const std::optional<double>& v) {
  return v ? number(*v) : nlohmann::json(nullptr);
}

nlohmann::json delay_json(const std::optional<host::ReferenceDelay>& d) {
  if (!d) return nullptr;
  return {{"gyr_delay_s", optional_number(d->gyr_delay_s)},
          {"gyr_residual_radps", number(d->gyr_residual_radps)},
          {"acc_delay_s", optional_number(d->acc_delay_s)},
          {"acc_residual_mps2", number(d->acc_residual_mps2)},
          {"lever_arm_m", d->acc_delay_s
                              ? nlohmann::json({d->lever_arm_m.x(), d->lever_arm_m.y(), d->lever_arm_m.z()})
                              : nlohmann::json(nullptr)},
          {"estimator_latency_s", optional_number(d->latency_s())}};
}

std::string delay_text(const std::optional<host::ReferenceDelay>& d) {
  if (!d) return "none (no reference orientation)";
  auto ms = [](const std::optional<double>& v, const char* what) {
    return v ? fmt::format("{} {:.2f} ms", what, *v * 1e3) : fmt::format("{} not measurable", what);
  };
  std::string out =
      ms(d->gyr_delay_s, "gyroscope") + ", " +
      (d->acc_delay_s ? ms(d->acc_delay_s, "accelerometer") +
                            fmt::format(" (lever arm {:.1f}, {:.1f}, {:.1f} mm)", d->lever_arm_m.x() * 1e3,
                                        d->lever_arm_m.y() * 1e3, d->lever_arm_m.z() * 1e3)
                      : std::string("accelerometer not measurable (no reference positions, or no rotation)"));
  if (const auto l = d->latency_s())
    out += fmt::format("\n                 estimators' latency {:.2f} ms (--param latency={:.5f})", *l * 1e3,
                       std::max(0.0, *l));
  return out;
}

nlohmann::json to_json(const std::string& file, host::LogFormat format, const host::Dialect* dialect,
                       const host::Metadata& metadata, const host::LogStats& st, std::size_t max_gaps,
                       const std::optional<host::ReferenceDelay>& delay) {
  nlohmann::json j;
  j["file"] = file;
  j["format"] = host::format_name(format);
  j["dialect"] = dialect ? nlohmann::json(std::string(dialect->name)) : nlohmann::json(nullptr);
  j["samples"] = st.samples;
  j["duration_s"] = number(st.duration_s);
  j["rate_hz"] = number(st.rate_hz);
  j["nominal_rate_hz"] = st.nominal_rate_hz ? number(*st.nominal_rate_hz) : nlohmann::json(nullptr);
  j["dt_s"] = {{"mean", number(st.dt_mean_s)},
               {"std", number(st.dt_std_s)},
               {"min", number(st.dt_min_s)},
               {"max", number(st.dt_max_s)}};
  j["jitter_s"] = number(st.dt_std_s);
  j["gaps"] = st.gap_count;
  j["missing_samples"] = st.missing_samples;
  j["sequence_restarts"] = st.sequence_restarts;
  j["time_backwards"] = st.time_backwards;
  j["time_repeated"] = st.time_repeated;
  auto& list = j["gap_list"] = nlohmann::json::array();
  for (std::size_t i = 0; i < st.gaps.size() && i < max_gaps; ++i) {
    const auto& g = st.gaps[i];
    list.push_back({{"index", g.index},
                    {"time_s", number(g.time_s)},
                    {"length_s", number(g.length_s)},
                    {"missing", g.missing},
                    {"by", g.from_sequence ? "sequence" : "time"}});
  }
  j["acc_mps2"] = axes_json(st.acc_mps2);
  j["gyr_radps"] = axes_json(st.gyr_radps);
  if (st.temperature_c) {
    const auto& t = *st.temperature_c;
    j["temperature_c"] = {
        {"min", number(t.min)}, {"mean", number(t.mean)}, {"max", number(t.max)}, {"std", number(t.std)}};
  } else {
    j["temperature_c"] = nullptr;
  }
  j["mag_uT"] = st.mag_uT ? axes_json(*st.mag_uT) : nlohmann::json(nullptr);
  auto sat = [](const auto& o) { return o ? nlohmann::json(*o) : nlohmann::json(nullptr); };
  j["saturated"] = {{"acc", sat(st.acc_saturated)}, {"gyr", sat(st.gyr_saturated)}};
  j["ground_truth"] = {{"present", st.has_truth}, {"valid_samples", st.truth_valid}};
  j["reference_delay"] = delay_json(delay);
  j["movement_samples"] = st.has_movement ? nlohmann::json(st.movement_samples) : nlohmann::json(nullptr);
  auto& meta = j["metadata"] = nlohmann::json::object();
  for (const auto& [k, v] : metadata.entries()) meta[k] = v;
  return j;
}

void print_text(const std::string& file, host::LogFormat format, const host::Dialect* dialect,
                const host::LogStats& st, std::size_t max_gaps,
                const std::optional<host::ReferenceDelay>& delay) {
  constexpr const char* kTitles[] = {"CSV", "BROAD HDF5", "MCAP", "ROS 2 bag, sqlite3"};  // LogFormat's order
  fmt::print("{} ({})\n", file, kTitles[static_cast<int>(format)]);
  if (dialect) fmt::print("  dialect        {}: {}\n", dialect->name, dialect->description);
  fmt::print("  samples        {}\n", st.samples);
  fmt::print("  duration       {:.3f} s\n", st.duration_s);
  fmt::print("  rate           {:.3f} Hz (mean){}\n", st.rate_hz,
             st.nominal_rate_hz ? fmt::format(", nominal {:.3f} Hz", *st.nominal_rate_hz) : std::string{});
  fmt::print("  step           mean {:.6f} s, jitter (std) {:.3g} s, min {:.6f} s, max {:.6f} s\n",
             st.dt_mean_s, st.dt_std_s, st.dt_min_s, st.dt_max_s);
  fmt::print("  gaps           {} ({} samples missing){}{}{}\n", st.gap_count, st.missing_samples,
             st.time_backwards > 0 ? fmt::format(", time went backwards {} times", st.time_backwards)
                                   : std::string{},
             st.time_repeated > 0 ? fmt::format(", a time stamp repeated {} times", st.time_repeated)
                                  : std::string{},
             st.sequence_restarts > 0 ? fmt::format(", the sequence restarted {} times", st.sequence_restarts)
                                      : std::string{});
  for (std::size_t i = 0; i < st.gaps.size() && i < max_gaps; ++i) {
    const auto& g = st.gaps[i];
    fmt::print("                 at sample {} (t = {:.3f} s): {:.4f} s, {} missing (by {})\n", g.index,
               g.time_s, g.length_s, g.missing, g.from_sequence ? "sequence" : "time");
  }
  if (st.gap_count > max_gaps) fmt::print("                 … and {} more\n", st.gap_count - max_gaps);
  const char axis[] = {'x', 'y', 'z'};
  fmt::print("  {:<14} {:>12} {:>12} {:>12} {:>12}\n", "axis", "min", "mean", "max", "std");
  for (std::size_t k = 0; k < 3; ++k) {
    const auto& a = st.acc_mps2[k];
    fmt::print("  acc_{}_mps2     {:12.5f} {:12.5f} {:12.5f} {:12.5f}\n", axis[k], a.min, a.mean, a.max,
               a.std);
  }
  constexpr double dps = 180.0 / std::numbers::pi;
  for (std::size_t k = 0; k < 3; ++k) {
    const auto& a = st.gyr_radps[k];
    fmt::print("  gyr_{}_dps      {:12.5f} {:12.5f} {:12.5f} {:12.5f}\n", axis[k], a.min * dps, a.mean * dps,
               a.max * dps, a.std * dps);
  }
  if (st.temperature_c) {
    const auto& t = *st.temperature_c;
    fmt::print("  temp_c         {:12.3f} {:12.3f} {:12.3f} {:12.3f}\n", t.min, t.mean, t.max, t.std);
  }
  if (st.mag_uT) {
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& a = (*st.mag_uT)[k];
      fmt::print("  mag_{}_uT       {:12.3f} {:12.3f} {:12.3f} {:12.3f}\n", axis[k], a.min, a.mean, a.max,
                 a.std);
    }
  }
  auto sat = [](const auto& o) {
    return o ? fmt::format("x {}, y {}, z {}", (*o)[0], (*o)[1], (*o)[2])
             : std::string("unknown (no range in the metadata)");
  };
  fmt::print("  at full scale  acc: {}; gyr: {}\n", sat(st.acc_saturated), sat(st.gyr_saturated));
  fmt::print("  ground truth   {}\n",
             st.has_truth ? fmt::format("orientation, {} of {} samples valid", st.truth_valid, st.samples)
                          : std::string("none"));
  if (st.has_truth) fmt::print("  IMU behind it  {}\n", delay_text(delay));
  if (st.has_movement) fmt::print("  movement phase {} samples\n", st.movement_samples);
}

}  // namespace

void add_info_command(CLI::App& app) {
  auto args = std::make_shared<InfoArgs>();
  auto* cmd = app.add_subcommand(
      "info",
      "Show what a recording holds: samples, rate and jitter, gaps, per-axis statistics, saturation, "
      "ground truth and how far the IMU lags it (imulab CSV, other CSVs, BROAD HDF5, ROS 2 bags: MCAP, "
      ".db3)");
  cmd->add_option("file", args->file, "Recording (CSV, BROAD HDF5, MCAP or .db3)")->required();
  cmd->add_flag("--json", args->json, "Print the report as JSON");
  cmd->add_option("--max-gaps", args->max_gaps, "How many gaps to list (all are counted)");
  args->input.add_to(*cmd);
  cmd->callback([args] {
    const auto format = host::detect_format(args->file);
    host::Progress progress("reading " + args->file);
    // One pass over the file in chunks: the statistics in constant memory, and the first
    // kDelayProbeSamples with a reference kept for the reference delay.
    std::optional<host::LogStatsAccumulator> stats;
    host::Recording probe;
    const auto meta = args->input.read_chunks(args->file, [&](host::Recording& chunk) {
      if (!stats) {
        stats.emplace(chunk);
        probe.meta = chunk.meta;
      }
      stats->add(chunk);
      if (chunk.has_truth()) keep_probe(probe, chunk);
      return true;
    });
    const host::Dialect* dialect =
        format == host::LogFormat::Csv ? &host::csv_dialect_of(args->file, args->input.csv()) : nullptr;
    progress.finish();
    const auto st = stats ? stats->result() : host::LogStats{};
    const auto delay = host::reference_delay(probe);
    if (args->json) {
      fmt::print("{}\n", to_json(args->file, format, dialect, meta, st, args->max_gaps, delay).dump(2));
    } else {
      print_text(args->file, format, dialect, st, args->max_gaps, delay);
    }
  });
}

}  // namespace imulab::app
