#include "imulab/estimators/sensor_range.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "imulab/core/conventions.hpp"
#include "imulab/core/earth.hpp"

namespace imulab::host {

namespace {

// A full scale from the metadata; nullopt (and why, in `why`) unless a positive finite number.
std::optional<double> full_scale(const Metadata& meta, std::string_view key, std::string& why) {
  const auto text = meta.get(key);
  if (!text) return std::nullopt;
  const auto v = meta.get_number(key);
  if (v && std::isfinite(*v) && *v > 0.0) return v;
  why += fmt::format("{}{} = '{}' ignored: not a positive range", why.empty() ? "" : ", ", key, *text);
  return std::nullopt;
}

}  // namespace

SensorRange sensor_range(const Metadata& meta) {
  SensorRange r;
  std::string why;
  const auto acc_g = full_scale(meta, "accel_range_g", why);
  const auto gyr_dps = full_scale(meta, "gyro_range_dps", why);
  std::string known;
  if (acc_g) {
    r.acc_full_scale_mps2 = *acc_g * earth::kStandardGravity_mps2;
    known = fmt::format("accel ±{:g} g", *acc_g);
  }
  if (gyr_dps) {
    r.gyr_full_scale_radps = deg_to_rad(*gyr_dps);
    known += fmt::format("{}gyro ±{:g} °/s", known.empty() ? "" : ", ", *gyr_dps);
  }
  r.source = known.empty() ? why : why.empty() ? known : known + "; " + why;
  return r;
}

est::InputLimits<double> input_limits_for(const SensorRange& range) {
  est::InputLimits<double> l;
  if (range.gyr_full_scale_radps) l.max_gyr_radps = *range.gyr_full_scale_radps * kRangeMargin;
  if (range.acc_full_scale_mps2) l.max_acc_mps2 = *range.acc_full_scale_mps2 * kRangeMargin;
  return l;
}

bool follows_acc_range(std::string_view estimator, std::span<const ParamValue> params) {
  const auto& info = estimator_info(estimator);
  const bool off_by_default = std::any_of(info.params.begin(), info.params.end(), [](const ParamDesc& d) {
    return d.name == "acc_sat_mps2" && d.default_value == 0.0;
  });
  const bool set =
      std::any_of(params.begin(), params.end(), [](const ParamValue& p) { return p.name == "acc_sat_mps2"; });
  return off_by_default && !set;
}

std::string apply_sensor_range(AnyEstimator& estimator, const SensorRange& range, bool follow_acc_sat) {
  const est::InputLimits<double> limits = input_limits_for(range);
  estimator.set_input_limits(limits);
  double sat = 0.0;  // the default of every estimator that follows the range
  if (range.acc_full_scale_mps2) sat = *range.acc_full_scale_mps2 * kAccSatFraction;
  if (follow_acc_sat)
    for (const auto& p : estimator.params())
      if (p.name == "acc_sat_mps2" && p.value != sat) estimator.set_param("acc_sat_mps2", sat);
  if (range.source.empty()) return "";
  std::string note = fmt::format("sensor range {}: samples beyond", range.source);
  if (range.gyr_full_scale_radps) note += fmt::format(" {:g} rad/s", limits.max_gyr_radps);
  if (range.gyr_full_scale_radps && range.acc_full_scale_mps2) note += " or";
  if (range.acc_full_scale_mps2) note += fmt::format(" {:g} m/s^2", limits.max_acc_mps2);
  note += fmt::format(" ({:g} x full scale) are skipped", kRangeMargin);
  if (!range.gyr_full_scale_radps && !range.acc_full_scale_mps2) note = "sensor range: " + range.source;
  if (follow_acc_sat && range.acc_full_scale_mps2)
    note += fmt::format("; acc_sat_mps2 = {:g} (--param acc_sat_mps2=0 turns it off)", sat);
  return note;
}

}  // namespace imulab::host
