// The ICM-20948's own accelerometer and gyroscope (firmware/arduino/imulab/src/icm20948_driver.h,
// chosen by imu_driver.h) inside the firmware loop, against the register-level fake of
// icm20948_fake.hpp on one bus with the MPU6050 fake and the magnetometer fakes: detection by WHO_AM_I
// at 0x68 then 0x69 (the ICM alone, the MPU6050 alone and its writes as before, none), the registers
// the datasheet asks for, rates from the divider, readings decoded by the host's protocol::Decoder
// against the physical state, range/DLPF/rate commands, and the ICM with its AK09916 streaming 9-D.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <tuple>
#include <vector>

#include "buffer_port.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/core/protocol.hpp"
#include "imulab_firmware.h"
#include "mag_fakes.hpp"

namespace imulab::fw {
namespace {

using test::BufferPort;
using test::FakeAkm;
using test::FakeBus;
using test::FakeIcm20948;
using test::FakeMpu6050;

struct IcmBoard : test::HostLink {
  IcmBoard() : fw(bus, port, est, "icm-board") {}
  void begin(const Mpu6050Config& c = default_config(), bool stream = true) {
    bus.advance(now_us);
    fw.begin(c, now_us, stream);
    drain();
  }
  void run(std::uint32_t us, std::uint32_t step_us = 50) {
    run_loop(fw, us, step_us, [&](std::uint32_t now) { bus.advance(now); });
  }
  void command(const protocol::Command& c) { send(fw, c); }

  FakeBus bus;
  NoEstimator est;
  Firmware<FakeBus, BufferPort> fw;
};

Mpu6050Config config(std::uint8_t afs, std::uint8_t fs, std::uint8_t dlpf, std::uint16_t rate) {
  Mpu6050Config c = default_config();
  c.accel_fs = afs, c.gyro_fs = fs, c.dlpf_cfg = dlpf, c.rate_hz = rate;
  return c;
}

// The 1.125 kHz / (1 + div) nearest a wanted rate, by trying all 256 dividers.
double nearest_icm_rate(double rate_hz) {
  double best = 1125.0;
  for (int d = 1; d < 256; ++d)
    if (std::abs(1125.0 / (1 + d) - rate_hz) < std::abs(best - rate_hz)) best = 1125.0 / (1 + d);
  return best;
}

TEST(IcmDetect, AloneAt0x68Or0x69IsWokenAndConfiguredAsTheDatasheetSays) {
  for (const int address : {0x68, 0x69}) {
    IcmBoard b;
    FakeIcm20948 icm{std::uint8_t(address)};
    b.bus.icm = &icm;
    icm.select_bank(2);  // left in another bank by an earlier run of the board
    ASSERT_TRUE(icm.asleep());
    b.begin(config(2, 1, 3, 200));
    EXPECT_EQ(b.fw.driver().chip(), kImuIcm20948) << address;
    EXPECT_EQ(b.fw.id_kind(), kIdGenuine);
    EXPECT_TRUE(b.fw.driver().configured());
    EXPECT_EQ(b.fw.driver().config().address, address);
    EXPECT_FALSE(icm.asleep());
    EXPECT_EQ(icm.reg(0, 0x06), 0x01);  // PWR_MGMT_1: awake, CLKSEL 1 (auto-selected clock)
    EXPECT_EQ(icm.reg(0, 0x07), 0x00);  // PWR_MGMT_2: accelerometer and gyroscope on
    EXPECT_EQ(icm.bank(), 0U);          // left in bank 0, where the data are
    EXPECT_EQ(icm.accel_fs(), 2U);      // ±8 g
    EXPECT_EQ(icm.gyro_fs(), 1U);       // ±500 °/s
    EXPECT_TRUE(icm.gyro_dlpf_on());
    EXPECT_TRUE(icm.accel_dlpf_on());
    EXPECT_EQ(icm.reg(2, 0x09), 0x01);  // ODR_ALIGN_EN
    // 200 Hz wanted: 1125/6 = 187.5 Hz is nearer than 1125/5 = 225 Hz; both sensors at it.
    EXPECT_DOUBLE_EQ(icm.gyro_rate_hz(), 187.5);
    EXPECT_DOUBLE_EQ(icm.accel_rate_hz(), 187.5);
    // DLPF_CFG 3 (the MPU6050's 42 Hz gyro / 44 Hz accel): the ICM's DLPFCFG 3, 51.2 / 50.4 Hz.
    EXPECT_DOUBLE_EQ(icm.gyro_bandwidth_hz(), 51.2);
    EXPECT_DOUBLE_EQ(icm.accel_bandwidth_hz(), 50.4);
    const auto info = b.of(protocol::MsgType::DeviceInfo);
    ASSERT_EQ(info.size(), 1U);
    EXPECT_EQ(info[0].info.who_am_i, 0xEA);
    EXPECT_EQ(info[0].info.flags & protocol::kInfoWhoAmIUnknown, 0);  // a genuine ICM-20948, no warning
    EXPECT_EQ(info[0].info.smplrt_div, 5);
    EXPECT_EQ(info[0].info.rate_mhz, 187500U);
    EXPECT_EQ(info[0].info.accel_range, mpu6050::AccelRange::G8);
    EXPECT_EQ(info[0].info.gyro_range, mpu6050::GyroRange::Dps500);
    b.run(1000000);
    EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size()), 187.5, 1.0);
    EXPECT_EQ(b.fw.driver().i2c_errors(), 0U);
  }
}

TEST(IcmDetect, TheMpu6050PathWritesWhatItWroteBefore) {
  // The register writes of the MPU6050 firmware before the ICM driver (Register Map order: wake on
  // the PLL, CONFIG, SMPLRT_DIV, GYRO_CONFIG, ACCEL_CONFIG; then the bypass for a magnetometer), and
  // its single WHO_AM_I read: nothing of the ICM's probe reaches an MPU6050.
  IcmBoard b;
  FakeMpu6050 mpu;
  b.bus.mpu = &mpu;
  b.begin(config(1, 2, 3, 200));
  EXPECT_EQ(b.fw.driver().chip(), kImuMpu6050);
  const std::vector<std::pair<std::uint8_t, std::uint8_t>> expected{
      {0x6B, 0x01}, {0x1A, 3}, {0x19, 4}, {0x1B, 2U << 3U}, {0x1C, 1U << 3U}, {0x37, 0x02}};
  EXPECT_EQ(mpu.writes, expected);
  EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).at(0).info.who_am_i, 0x68);
  // An MPU6050 with AD0 high (0x69) is found at the second address.
  IcmBoard h;
  FakeMpu6050 mpu69(0x68, 0x69);
  h.bus.mpu = &mpu69;
  h.begin();
  EXPECT_EQ(h.fw.driver().chip(), kImuMpu6050);
  EXPECT_EQ(h.fw.driver().config().address, 0x69);
  EXPECT_FALSE(mpu69.asleep());
  // Both on the bus: the first address wins (an MPU6050 at 0x68, an ICM at 0x69).
  IcmBoard both;
  FakeMpu6050 m68;
  FakeIcm20948 i69(0x69);
  both.bus.mpu = &m68, both.bus.icm = &i69;
  both.begin();
  EXPECT_EQ(both.fw.driver().chip(), kImuMpu6050);
  EXPECT_TRUE(i69.writes.empty());
}

TEST(IcmDetect, NoneIsReportedAndAnIcmPluggedInLaterIsFound) {
  IcmBoard b;
  FakeIcm20948 icm;
  icm.present = false;
  b.bus.icm = &icm;
  b.begin();
  EXPECT_EQ(b.fw.id_kind(), kIdNoDevice);
  EXPECT_EQ(b.fw.driver().chip(), kImuNone);
  EXPECT_FALSE(b.fw.driver().configured());
  b.run(500000);
  EXPECT_TRUE(b.of(protocol::MsgType::RawSample).empty());
  const auto status = b.of(protocol::MsgType::Status);
  ASSERT_FALSE(status.empty());
  EXPECT_NE(status[0].status.flags & protocol::kStatusI2cError, 0);
  // One failed look per attempt counts, as before: the configured address's WHO_AM_I.
  EXPECT_EQ(status[0].status.i2c_errors, 1U);
  icm.present = true;
  b.run(1000000);  // the retry, once a second
  EXPECT_EQ(b.fw.driver().chip(), kImuIcm20948);
  EXPECT_TRUE(b.fw.driver().configured());
  EXPECT_GT(b.of(protocol::MsgType::RawSample).size(), 50U);
  EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).back().info.who_am_i, 0xEA);
}

TEST(IcmSetup, TheDividerGivesTheNearestRateTheChipCanDo) {
  for (const int rate_i : {1, 4, 5, 10, 50, 100, 200, 333, 400, 500, 562, 563, 1000, 1125}) {
    const auto rate = std::uint16_t(rate_i);
    IcmBoard b;
    FakeIcm20948 icm;
    b.bus.icm = &icm;
    b.begin(config(0, 0, 3, rate));
    const double want = nearest_icm_rate(rate);
    EXPECT_NEAR(icm.gyro_rate_hz(), want, 1e-9) << rate;
    EXPECT_NEAR(icm.accel_rate_hz(), want, 1e-9) << rate;
    EXPECT_NEAR(b.fw.driver().rate_mhz() * 1e-3, want, 1e-3) << rate;
  }
}

TEST(IcmSetup, EachDlpfCodeGetsTheIcmBandwidthNearestTheMpu6050s) {
  // The MPU6050's gyro bandwidths per DLPF_CFG 0..6 (Register Map 4.3), Hz, and the ICM's eight.
  constexpr std::array<double, 7> kMpuGyroHz{256, 188, 98, 42, 20, 10, 5};
  constexpr std::array<double, 8> kIcmGyroHz{196.6, 151.8, 119.5, 51.2, 23.9, 11.6, 5.7, 361.4};
  for (std::uint8_t code = 0; code <= 6; ++code) {
    IcmBoard b;
    FakeIcm20948 icm;
    b.bus.icm = &icm;
    b.begin(config(0, 0, code, 100));
    double best = kIcmGyroHz[0];
    for (const double hz : kIcmGyroHz)
      if (std::abs(hz - kMpuGyroHz[code]) < std::abs(best - kMpuGyroHz[code])) best = hz;
    EXPECT_DOUBLE_EQ(icm.gyro_bandwidth_hz(), best) << int(code);
    EXPECT_TRUE(icm.accel_dlpf_on());
    EXPECT_EQ(icm.reg(2, 0x14) >> 3U, icm.reg(2, 0x01) >> 3U);  // the accelerometer's the same DLPFCFG
    EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).at(0).info.dlpf_cfg, code);  // the protocol's code
  }
}

// What the host decodes (mpu6050::to_si of the raw words with the device info's ranges) against the
// physical state, at every range: one LSB of quantisation (the ICM's sensitivities, tables 1 and 2,
// are the ones core decodes with), the temperature within the ICM's and the MPU6050's LSBs.
void expect_decodes_to(const IcmBoard& b, const std::array<double, 3>& acc_g,
                       const std::array<double, 3>& gyr_dps, double temp_c, std::size_t from = 0) {
  const auto samples = b.of(protocol::MsgType::RawSample);
  const auto info = b.of(protocol::MsgType::DeviceInfo).back().info;
  const double acc_lsb_g = double(1U << unsigned(info.accel_range)) / 16384.0;
  ASSERT_GT(samples.size(), from);
  for (std::size_t k = from; k < samples.size(); ++k) {
    const auto si = mpu6050::to_si<double>(samples[k].raw.words(), info.accel_range, info.gyro_range);
    const double gyr_lsb_dps = 1.0 / mpu6050::gyro_sensitivity_lsb_per_dps(info.gyro_range);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(si.acc_sensor_mps2[i], acc_g[std::size_t(i)] * 9.80665, 0.5 * acc_lsb_g * 9.80665 + 1e-12);
      EXPECT_NEAR(si.gyr_sensor_radps[i] * 180.0 / M_PI, gyr_dps[std::size_t(i)], 0.5 * gyr_lsb_dps + 1e-9);
    }
    EXPECT_NEAR(si.temperature_c, temp_c, 0.5 / 333.87 + 0.5 / 340.0 + 1e-9);
  }
}

TEST(IcmStream, ReadingsDecodeToWhatTheChipMeasured) {
  IcmBoard b;
  FakeIcm20948 icm;
  b.bus.icm = &icm;
  const std::array<double, 3> acc_g{0.25, -0.5, 0.968};
  const std::array<double, 3> gyr_dps{12.5, -300.0, 0.75};
  icm.set_physical(acc_g, gyr_dps, 31.7);
  b.begin(config(1, 2, 3, 500));  // ±4 g, ±1000 °/s, 500 Hz wanted: 1125/2 = 562.5 Hz
  b.run(1000000);
  const auto samples = b.of(protocol::MsgType::RawSample);
  EXPECT_NEAR(double(samples.size()), 562.5, 1.0);
  expect_decodes_to(b, acc_g, gyr_dps, 31.7);
  for (std::size_t k = 1; k < samples.size(); ++k) {
    EXPECT_EQ(samples[k].header.sequence, k);
    EXPECT_NEAR(double(samples[k].header.device_time_us - samples[k - 1].header.device_time_us), 1e6 / 562.5,
                50.0);
  }
  EXPECT_EQ(b.decoder.counters().samples_lost, 0U);
  // The temperature across the ICM's range (−40..85 °C), each decoded by the MPU6050's formula; the
  // default ranges (±2 g, ±250 °/s).
  const std::array<double, 3> gyr_small_dps{12.5, -200.0, 0.75};
  for (const double t : {-40.0, 0.0, 21.0, 85.0}) {
    IcmBoard c;
    FakeIcm20948 chip;
    c.bus.icm = &chip;
    chip.set_physical(acc_g, gyr_small_dps, t);
    c.begin();
    c.run(20000);
    expect_decodes_to(c, acc_g, gyr_small_dps, t);
  }
}

TEST(IcmCommands, RangesRateAndDlpfChangeTheChipAndTheReadingsFollow) {
  IcmBoard b;
  FakeIcm20948 icm;
  b.bus.icm = &icm;
  const std::array<double, 3> acc_g{3.1, -7.5, 1.0};  // beyond ±2 g: saturates until the range is raised
  const std::array<double, 3> gyr_dps{900.0, -1500.0, 20.0};
  icm.set_physical(acc_g, gyr_dps, 25.0);
  b.begin();
  protocol::Command c;
  c.opcode = protocol::Opcode::SetRanges, c.accel_range = mpu6050::AccelRange::G16;
  c.gyro_range = mpu6050::GyroRange::Dps2000;
  b.command(c);
  EXPECT_EQ(icm.accel_fs(), 3U);
  EXPECT_EQ(icm.gyro_fs(), 3U);
  EXPECT_DOUBLE_EQ(icm.gyro_bandwidth_hz(), 51.2);  // the DLPF kept
  c.opcode = protocol::Opcode::SetDlpf, c.dlpf_cfg = 6;
  b.command(c);
  EXPECT_DOUBLE_EQ(icm.gyro_bandwidth_hz(), 5.7);
  EXPECT_DOUBLE_EQ(icm.accel_bandwidth_hz(), 5.7);
  EXPECT_EQ(icm.accel_fs(), 3U);                // the ranges kept
  EXPECT_DOUBLE_EQ(icm.gyro_rate_hz(), 187.5);  // the base stays 1.125 kHz: the divider too
  c.opcode = protocol::Opcode::SetRate, c.rate_hz = 1000;
  b.command(c);
  EXPECT_DOUBLE_EQ(icm.gyro_rate_hz(), 1125.0);
  EXPECT_DOUBLE_EQ(icm.accel_rate_hz(), 1125.0);
  c.rate_hz = 1126;  // above what the chip can do: refused, nothing changed
  b.command(c);
  c.opcode = protocol::Opcode::SetRanges, c.accel_range = mpu6050::AccelRange(4);
  b.command(c);
  EXPECT_EQ(icm.bank(), 0U);
  const auto acks = b.of(protocol::MsgType::Ack);
  ASSERT_EQ(acks.size(), 5U);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(acks[k].ack.result, protocol::kAckOk) << k;
  EXPECT_EQ(acks[3].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(acks[4].ack.result, protocol::kAckBadArgument);
  EXPECT_DOUBLE_EQ(icm.gyro_rate_hz(), 1125.0);
  const auto info = b.of(protocol::MsgType::DeviceInfo).back().info;
  EXPECT_EQ(info.rate_mhz, 1125000U);
  EXPECT_EQ(info.dlpf_cfg, 6);
  EXPECT_EQ(info.accel_range, mpu6050::AccelRange::G16);
  const std::size_t before = b.of(protocol::MsgType::RawSample).size();
  b.run(100000);
  EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size() - before), 112.5, 1.0);
  expect_decodes_to(b, acc_g, gyr_dps, 25.0, before);
}

TEST(IcmStream, WithItsAk09916ItStreamsNineAxes) {
  IcmBoard b;
  FakeIcm20948 icm;
  FakeAkm ak(true);
  ak.behind_bypass = true;
  b.bus.icm = &icm;
  b.bus.chips.push_back(&ak);
  const std::array<double, 3> acc_g{0.0, 0.0, 1.0}, gyr_dps{1.0, -2.0, 3.0};
  icm.set_physical(acc_g, gyr_dps, 25.0);
  const std::array<double, 3> field_uT{21.3, -34.7, 41.9};  // the AK09916's axes
  ak.set_field_uT(field_uT);
  b.begin();
  b.run(1000000);
  EXPECT_EQ(b.fw.driver().chip(), kImuIcm20948);
  EXPECT_EQ(b.fw.mag().chip(), wire::kMagAk09916);
  EXPECT_TRUE(icm.bypass_open());
  EXPECT_EQ(icm.bank(), 0U);
  const auto info = b.of(protocol::MsgType::DeviceInfo).at(0).info;
  EXPECT_EQ(info.who_am_i, 0xEA);
  EXPECT_EQ(info.magnetometer, wire::kMagAk09916);
  expect_decodes_to(b, acc_g, gyr_dps, 25.0);
  // The AK09916's x along the accelerometer's x, its y and z opposite (DS-000189 11.1); 0.15 µT/LSB.
  const std::array<double, 3> in_accel{field_uT[0], -field_uT[1], -field_uT[2]};
  const auto mags = b.of(protocol::MsgType::Magnetometer);
  // Every reading the chip made, once: at 187.5 Hz the IMU's samples do not fall on the 100 Hz
  // grid, which the ¾-period poll rule alone did not survive (93 of 100).
  EXPECT_NEAR(double(mags.size()), 100.0, 1.0);
  EXPECT_NEAR(double(b.fw.counters().mag_readings), double(ak.measurements), 1.0);
  for (const auto& m : mags)
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(m.mag.field_uT()[i], in_accel[std::size_t(i)], 0.075 + 1e-6);
  EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size()), 187.5, 1.0);
  EXPECT_EQ(b.decoder.counters().samples_lost, 0U);
}

TEST(IcmStatus, FailedReadsAreCountedAndSeenAsLostSamples) {
  IcmBoard b;
  FakeIcm20948 icm;
  b.bus.icm = &icm;
  b.begin();
  b.run(200000);
  icm.fail_reads = 2;
  b.run(1000000);
  EXPECT_EQ(b.fw.driver().i2c_errors(), 2U);
  EXPECT_EQ(b.decoder.counters().samples_lost, 2U);
  EXPECT_EQ(b.of(protocol::MsgType::Status).back().status.i2c_errors, 2U);
}

}  // namespace
}  // namespace imulab::fw
