// Estimators by name for the host side (command line, evaluation, dashboard): a type-erased
// AnyEstimator built from a name and `KEY=VALUE` parameters checked against the estimator's kParams
// table, in double or float. Registering an estimator is one line in estimator_registry.cpp.
#pragma once

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"

namespace imulab::host {

// The estimator the command line and the page use when none is named: the best real-time one on the
// BROAD benchmark (docs/estimators.md).
inline constexpr std::string_view kDefaultEstimator = "eskf";

enum class Precision { Double, Float };

// One tunable, as listed by `imulab estimators` (from the estimator's kParams).
struct ParamDesc {
  std::string name;
  std::string unit;
  std::string meaning;
  double default_value = 0.0;
  double min = 0.0;  // valid range, inclusive
  double max = 0.0;
  bool flag = false;  // 0 (off) or 1 (on), nothing between (the unit "0/1")
};

struct ParamValue {
  std::string name;
  double value = 0.0;
};

// A running estimator of any type. update() takes double samples; a float estimator converts them.
class AnyEstimator {
 public:
  virtual ~AnyEstimator() = default;
  virtual std::string_view name() const = 0;
  virtual Precision precision() const = 0;
  virtual est::UpdateStatus update(const ImuSampled& sample, double dt_s) = 0;
  virtual Quatd orientation() const = 0;  // q_earth_sensor, ENU
  virtual est::Diagnostics<double> diagnostics() const = 0;
  virtual void reset() = 0;
  virtual void reset(const Quatd& q_earth_sensor) = 0;
  // Sets one parameter through the estimator's setter (state kept, no jump); throws
  // std::invalid_argument naming estimator, key, value and valid range.
  virtual void set_param(std::string_view key, double value) = 0;
  virtual std::vector<ParamValue> params() const = 0;  // current values, in kParams order
  // The input limits (core estimator.hpp): the dt bound and the physical ranges a sample must stay
  // within. Not parameters: the host sets them from the recording's ranges (sensor_range.hpp). The
  // setter keeps the state; a limit that is not > 0 (or NaN) throws std::invalid_argument.
  virtual est::InputLimits<double> input_limits() const = 0;
  virtual void set_input_limits(const est::InputLimits<double>& limits) = 0;
  virtual std::unique_ptr<AnyEstimator> clone() const = 0;
  // A smoother (offline) gives its result from the whole stream at once through run(); update()
  // alone is its causal forward filter.
  virtual bool smoother() const { return false; }
  // The batch path: update() over samples[i] with dt_s[i], q_out[i] = orientation after sample i,
  // in one devirtualised loop (bit for bit what update() per sample gives); a smoother's result over
  // the whole of `samples`. Sizes must match.
  virtual void run(std::span<const ImuSampled> samples, std::span<const double> dt_s,
                   std::span<Quatd> q_out) = 0;
};

struct EstimatorInfo {
  std::string name;
  std::string summary;
  std::vector<ParamDesc> params;
};

// Every registered estimator, in registration order.
const std::vector<EstimatorInfo>& list_estimators();
const EstimatorInfo& estimator_info(std::string_view name);  // throws std::invalid_argument if unknown

// Builds `name` with its defaults, then applies `params` in order. Throws std::invalid_argument for
// an unknown estimator (listing the known ones), an unknown key (listing the valid ones) or a value
// outside the valid range (stating it).
std::unique_ptr<AnyEstimator> make_estimator(std::string_view name, std::span<const ParamValue> params = {},
                                             Precision precision = Precision::Double);

// "KEY=VALUE" → ParamValue; throws std::invalid_argument saying what is malformed.
ParamValue parse_param_assignment(std::string_view text);
std::vector<ParamValue> parse_param_assignments(std::span<const std::string> texts);

}  // namespace imulab::host
