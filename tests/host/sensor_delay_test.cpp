// The sensor delay read from a recording's metadata (host/sensor_delay.hpp): the DLPF group delays of
// the MPU-6050 register map (section 4.3, register 26) for the logs that state the setting, nothing
// for the ones that do not, and the estimators' `latency` set from it only when the user did not.
#include <gtest/gtest.h>

#include <numbers>
#include <string>
#include <vector>

#include "imulab/estimators/sensor_delay.hpp"

namespace imulab::host {
namespace {

Metadata meta(std::initializer_list<std::pair<const char*, const char*>> kv) {
  Metadata m;
  for (const auto& [k, v] : kv) m.set(k, v);
  return m;
}

TEST(SensorDelay, TheRegisterMapsGyroDelayForADevicesDlpfSetting) {
  // Register map rev. 4.2, table of register 26: gyroscope delay per DLPF_CFG.
  const double expected_ms[] = {0.98, 1.9, 2.8, 4.8, 8.3, 13.4, 18.6};
  for (int cfg = 0; cfg <= 6; ++cfg) {
    const auto d =
        sensor_delay(meta({{"dlpf_cfg", std::to_string(cfg).c_str()}, {"device_simulated", "no"}}));
    ASSERT_TRUE(d.has_value()) << cfg;
    EXPECT_DOUBLE_EQ(d->seconds, expected_ms[cfg] * 1e-3) << cfg;
    EXPECT_NE(d->source.find("DLPF_CFG " + std::to_string(cfg)), std::string::npos) << d->source;
  }
}

// A chip samples the filtered rate at an instant, and the estimators' step applies it over the step
// ending there, half a step ahead: with the rate known, the latency is the delay less half a step,
// and never below 0 (a lead is not a latency).
TEST(SensorDelay, ARealChipsDelayLessHalfASampleStep) {
  const auto at200 =
      sensor_delay(meta({{"dlpf_cfg", "3"}, {"device_simulated", "no"}, {"sample_rate_hz", "200"}}));
  ASSERT_TRUE(at200);
  EXPECT_NEAR(at200->seconds, 0.0048 - 0.0025, 1e-15);
  EXPECT_NE(at200->source.find("less half the 5 ms sample step"), std::string::npos) << at200->source;
  const auto at1k = sensor_delay(meta({{"dlpf_cfg", "0"}, {"sample_rate_hz", "1000"}}));
  ASSERT_TRUE(at1k);
  EXPECT_NEAR(at1k->seconds, 0.00098 - 0.0005, 1e-15);
  const auto at100 = sensor_delay(meta({{"dlpf_cfg", "0"}, {"sample_rate_hz", "100"}}));
  ASSERT_TRUE(at100);
  EXPECT_EQ(at100->seconds, 0.0);  // 0.98 ms less 5 ms
}

TEST(SensorDelay, ASimulatedLogOnlyWhenTheFilterWasApplied) {
  EXPECT_DOUBLE_EQ(
      sensor_delay(meta({{"dlpf", "3"}, {"dlpf_applied", "yes (accel 44 Hz, gyro 42 Hz)"}}))->seconds,
      0.0048);
  EXPECT_FALSE(sensor_delay(meta({{"dlpf", "0"}, {"dlpf_applied", "no (256 Hz is above Nyquist)"}})));
  // The simulated board: DLPF_CFG 0 (256 Hz) at 200 Hz is not filtered, DLPF_CFG 3 (42 Hz) is.
  EXPECT_FALSE(
      sensor_delay(meta({{"dlpf_cfg", "0"}, {"device_simulated", "yes"}, {"sample_rate_hz", "200"}})));
  EXPECT_DOUBLE_EQ(
      sensor_delay(meta({{"dlpf_cfg", "3"}, {"device_simulated", "yes"}, {"sample_rate_hz", "200"}}))
          ->seconds,
      0.0048);
  EXPECT_FALSE(sensor_delay(meta({{"dlpf_cfg", "3"}, {"device_simulated", "yes"}})));  // rate unknown
}

TEST(SensorDelay, NothingWhenTheLogDoesNotSayOrSaysNonsense) {
  EXPECT_FALSE(sensor_delay(meta({})));                   // BROAD, another program's CSV
  EXPECT_FALSE(sensor_delay(meta({{"dlpf_cfg", "7"}})));  // not a setting
  EXPECT_FALSE(sensor_delay(meta({{"dlpf_cfg", "2.5"}})));
  EXPECT_FALSE(sensor_delay(meta({{"dlpf_cfg", "-1"}})));
  EXPECT_FALSE(sensor_delay(meta({{"dlpf_cfg", "three"}})));
  EXPECT_FALSE(sensor_delay(meta({{"dlpf", "x"}, {"dlpf_applied", "yes"}})));
}

TEST(SensorDelay, LatencySetOnlyForEstimatorsThatHaveItAndOnlyWhenNotGiven) {
  const Metadata m = meta({{"dlpf_cfg", "4"}});
  std::string note;
  const auto p = with_sensor_delay("eskf", {{"gyr_noise", 0.002}}, m, &note);
  ASSERT_EQ(p.size(), 2U);
  EXPECT_EQ(p[1].name, "latency");
  EXPECT_DOUBLE_EQ(p[1].value, 0.0083);
  EXPECT_NE(note.find("DLPF_CFG 4"), std::string::npos) << note;
  EXPECT_EQ(with_sensor_delay("offline", {}, m).size(), 1U);

  note.clear();
  const auto given = with_sensor_delay("eskf", {{"latency", 0.0}}, m, &note);
  ASSERT_EQ(given.size(), 1U);
  EXPECT_DOUBLE_EQ(given[0].value, 0.0);
  EXPECT_TRUE(note.empty());
  EXPECT_TRUE(with_sensor_delay("madgwick", {}, m, &note).empty());  // no latency parameter
  EXPECT_TRUE(note.empty());
  EXPECT_THROW((void)with_sensor_delay("no-such-filter", {}, m), std::invalid_argument);
}

// The field `imulab simulate` states (ENU, against true north) gives its declination to the
// estimators that take one, unless the user set it; a log without one (BROAD) gives nothing.
TEST(SensorDelay, TheStatedFieldGivesTheDeclination) {
  const Metadata m =
      meta({{"mag_field_enu_uT", "[-4.7213280095941954, 18.407295868171438, -45.740997002138904]"}});
  ASSERT_TRUE(stated_declination(m).has_value());
  EXPECT_NEAR(*stated_declination(m) * 180.0 / std::numbers::pi, -14.386, 0.001);  // atan2(E, N)
  std::string note;
  const auto p = with_stated_declination("eskf", {}, m, &note);
  ASSERT_EQ(p.size(), 1U);
  EXPECT_EQ(p[0].name, "mag_declination");
  EXPECT_NE(note.find("-14.39°"), std::string::npos) << note;
  EXPECT_EQ(with_stated_declination("offline", {}, m).size(), 1U);
  EXPECT_DOUBLE_EQ(with_stated_declination("eskf", {{"mag_declination", 0.0}}, m)[0].value, 0.0);
  EXPECT_TRUE(with_stated_declination("madgwick", {}, m).empty());  // no such parameter
  EXPECT_FALSE(stated_declination(meta({})).has_value());
  EXPECT_FALSE(stated_declination(meta({{"mag_field_enu_uT", "[0, 0, -45]"}})).has_value());  // no horizontal
  EXPECT_FALSE(stated_declination(meta({{"mag_field_enu_uT", "north"}})).has_value());
}

}  // namespace
}  // namespace imulab::host
