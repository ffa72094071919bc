#include "imulab/estimators/sensor_delay.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <numbers>

#include <fmt/format.h>

#include "imulab/core/mpu6050.hpp"

namespace imulab::host {

namespace {

// DLPF_CFG from a metadata number; nullopt unless it is one of 0..6.
std::optional<std::size_t> dlpf_index(std::optional<double> v) {
  if (!v || !(*v >= 0.0) || *v >= double(mpu6050::kDlpf.size()) || *v != std::floor(*v)) return std::nullopt;
  return std::size_t(*v);
}

SensorDelay delay_of(std::size_t cfg) {
  const auto& d = mpu6050::kDlpf[cfg];
  return {d.gyro_delay_ms * 1e-3,
          fmt::format("DLPF_CFG {} (gyro {:g} Hz, {:g} ms)", cfg, d.gyro_bandwidth_hz, d.gyro_delay_ms)};
}

}  // namespace

std::optional<SensorDelay> sensor_delay(const Metadata& meta) {
  if (const auto applied = meta.get("dlpf_applied")) {  // imulab simulate's log
    const auto cfg = dlpf_index(meta.get_number("dlpf"));
    if (!cfg || applied->rfind("yes", 0) != 0) return std::nullopt;
    return delay_of(*cfg);
  }
  const auto cfg = dlpf_index(meta.get_number("dlpf_cfg"));  // a device's log (record, serve)
  if (!cfg) return std::nullopt;
  const auto rate = meta.get_number("sample_rate_hz");
  if (meta.get("device_simulated").value_or("no") == "yes") {
    // The simulated board filters as `imulab simulate` does: only below the Nyquist rate.
    const auto& d = mpu6050::kDlpf[*cfg];
    if (!rate || !(d.gyro_bandwidth_hz < *rate / 2.0 && d.accel_bandwidth_hz < *rate / 2.0))
      return std::nullopt;
    return delay_of(*cfg);
  }
  // A chip's sample is the filtered rate at one instant, and the estimators' step applies it over the
  // step that ends there, half a step ahead of it (host/reference_delay.hpp; on BROAD's real IMU the
  // latency sweep's optimum is its measured gyro delay less half a step). The simulator's gyroscope is
  // the mean rate over that step, so its delay is the filter's alone.
  SensorDelay d = delay_of(*cfg);
  if (rate && *rate > 0.0) {
    const double half_step = 0.5 / *rate;
    d.seconds = std::max(0.0, d.seconds - half_step);
    d.source += fmt::format(", less half the {:g} ms sample step", 2e3 * half_step);
  }
  return d;
}

namespace {
// The estimator has parameter `name` and the user's `params` do not set it: a recording's value may.
bool has_unset(std::string_view estimator, std::span<const ParamValue> params, std::string_view name) {
  const auto& info = estimator_info(estimator);
  const bool has =
      std::any_of(info.params.begin(), info.params.end(), [&](const ParamDesc& d) { return d.name == name; });
  const bool set =
      std::any_of(params.begin(), params.end(), [&](const ParamValue& p) { return p.name == name; });
  return has && !set;
}
}  // namespace

bool follows_sensor_delay(std::string_view estimator, std::span<const ParamValue> params) {
  return has_unset(estimator, params, "latency");
}

std::vector<ParamValue> with_sensor_delay(std::string_view estimator, std::vector<ParamValue> params,
                                          const Metadata& meta, std::string* note) {
  if (!follows_sensor_delay(estimator, params)) return params;
  const auto d = sensor_delay(meta);
  if (!d) return params;
  params.push_back({"latency", d->seconds});
  if (note)
    *note = fmt::format("latency = {:g} s, the sensor's delay from its {} (--param latency=0 turns it off)",
                        d->seconds, d->source);
  return params;
}

std::optional<double> stated_declination(const Metadata& meta) {
  const auto field = meta.get("mag_field_enu_uT");
  if (!field) return std::nullopt;
  double e = 0.0, n = 0.0, u = 0.0;
  if (std::sscanf(field->c_str(), " [%lf , %lf , %lf ]", &e, &n, &u) != 3) return std::nullopt;
  if (!std::isfinite(e) || !std::isfinite(n) || !(std::hypot(e, n) > 0.0)) return std::nullopt;
  return std::atan2(e, n);
}

bool follows_declination(std::string_view estimator, std::span<const ParamValue> params) {
  return has_unset(estimator, params, "mag_declination");
}

std::vector<ParamValue> with_stated_declination(std::string_view estimator, std::vector<ParamValue> params,
                                                const Metadata& meta, std::string* note) {
  if (!follows_declination(estimator, params)) return params;
  const auto d = stated_declination(meta);
  if (!d) return params;
  params.push_back({"mag_declination", *d});
  if (note)
    *note = fmt::format(
        "mag_declination = {:.6g} rad ({:.2f}°), from the field the recording states (mag_field_enu_uT; "
        "--param mag_declination=0 heads to magnetic north)",
        *d, *d * 180.0 / std::numbers::pi);
  return params;
}

}  // namespace imulab::host
