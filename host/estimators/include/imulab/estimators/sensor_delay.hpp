// The delay of a sensor's own filtering, read from a recording's metadata, and its use as the
// estimators' `latency` (the output turned on by the last rate over that time).
//
// The MPU6050's digital low-pass filter delays both sensors by the group delay its register map
// states per DLPF_CFG (MPU-6000/MPU-6050 Register Map rev. 4.2, section 4.3, register 26; `mpu6050::
// kDlpf`): 0.98 ms at DLPF_CFG 0 up to 18.6 ms at 6 for the gyroscope. Every causal estimator then
// lags the motion by that much, an inclination error of about |ω|·delay while it turns, which no
// filter tuning removes but the known delay does. A recording says what the chip was set to:
//   - the imulab firmware's device info (`dlpf_cfg`, written by `record` and `serve`): the chip's
//     delay; a simulated board's log (`device_simulated: yes`) only when the simulator applied the
//     filter (its bandwidth below the Nyquist rate, as `imulab simulate` does it);
//   - `imulab simulate`'s own log (`dlpf`, `dlpf_applied: yes …` or `no …`).
// A real chip's log with its rate gets the delay less half a sample step: its sample is the rate at
// one instant, which the estimators' step applies over the step ending there (host/reference_delay.hpp).
// Other recordings (BROAD, other CSVs) say nothing: no delay is assumed.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

struct SensorDelay {
  double seconds = 0.0;  // s, the latency to apply: the gyroscope's group delay (less half a step, see above)
  std::string source;    // what it was read from, e.g. "DLPF_CFG 3 (gyro 42 Hz, 4.8 ms)"
};

// nullopt when the metadata does not tell, or the filter was not applied.
std::optional<SensorDelay> sensor_delay(const Metadata& meta);

// Whether `estimator` takes the sensor's delay as its latency: it has a `latency` parameter and
// `params` (what the user gave) does not set it. `filter` and the live pipeline both ask this.
bool follows_sensor_delay(std::string_view estimator, std::span<const ParamValue> params);

// `params` with latency = the sensor's delay appended, when the estimator has a `latency` parameter,
// `params` does not set it and the metadata gives a delay; `note` (if given) then says so for stderr.
std::vector<ParamValue> with_sensor_delay(std::string_view estimator, std::vector<ParamValue> params,
                                          const Metadata& meta, std::string* note = nullptr);

// The magnetic declination (rad, east positive) of the field a recording states it was made in:
// `imulab simulate` writes the earth's field it simulated (`mag_field_enu_uT`, ENU, µT, against true
// north), so a 9-D filter of its log heads to true north as its reference does. nullopt otherwise
// (BROAD's reference frame is aligned to magnetic north: 0 is right there).
std::optional<double> stated_declination(const Metadata& meta);

// Whether `estimator` takes the stated declination: it has `mag_declination` and `params` does not set it.
bool follows_declination(std::string_view estimator, std::span<const ParamValue> params);

// `params` with mag_declination from the metadata appended, when the estimator has that parameter,
// `params` does not set it and the metadata states a field; `note` (if given) then says so.
std::vector<ParamValue> with_stated_declination(std::string_view estimator, std::vector<ParamValue> params,
                                                const Metadata& meta, std::string* note = nullptr);

}  // namespace imulab::host
