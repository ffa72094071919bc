// The magnetometer drivers (firmware/arduino/imulab/src/mag_driver.h) inside the firmware loop, against
// the register-level fakes of mag_fakes.hpp on one I²C bus with the MPU6050 fake: detection at start
// (each chip alone, behind the IMU's bypass where the board puts it; none; wrong IDs; the order when
// several answer), the registers each datasheet asks for, readings decoded by the host's
// protocol::Decoder as the physical field in the accelerometer's axes and attached to the raw sample
// they were taken with, the magnetometer's own rate, and overflowed readings dropped and counted.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "buffer_port.hpp"
#include "imulab/core/protocol.hpp"
#include "imulab_firmware.h"
#include "mag_fakes.hpp"

namespace imulab::fw {
namespace {

using test::BufferPort;
using test::FakeAkm;
using test::FakeBus;
using test::FakeHmc5883l;
using test::FakeIcm20948;
using test::FakeMagChip;
using test::FakeMpu6050;
using test::FakeQmc5883l;

struct MagBoard : test::HostLink {
  explicit MagBoard(std::uint8_t who_am_i = 0x68) : mpu(who_am_i), fw(bus, port, est, "mag-board") {
    bus.mpu = &mpu;
  }
  void add(FakeMagChip& c, bool behind_bypass) {
    c.behind_bypass = behind_bypass;
    bus.chips.push_back(&c);
  }
  void begin() {
    bus.advance(now_us);
    fw.begin(default_config(), now_us, true);  // 200 Hz
  }
  void run(std::uint32_t us, std::uint32_t step_us = 50) {
    run_loop(fw, us, step_us, [&](std::uint32_t now) { bus.advance(now); });
  }
  // Each magnetometer reading with the raw sample the host attaches it to: the frame right after it.
  std::vector<std::pair<protocol::Magnetometer, protocol::Message>> readings() const {
    std::vector<std::pair<protocol::Magnetometer, protocol::Message>> r;
    for (std::size_t i = 0; i + 1 < got.size(); ++i)
      if (got[i].header.type == protocol::MsgType::Magnetometer) r.emplace_back(got[i].mag, got[i + 1]);
    return r;
  }

  FakeMpu6050 mpu;
  FakeBus bus;
  NoEstimator est;
  Firmware<FakeBus, BufferPort> fw;
};

// The chips' axes in the accelerometer's frame, as the datasheets draw them (mag_driver.h cites the
// figures): MPU-9250's AK8963 x = accel y, y = accel x, z = −accel z; the HMC5883L and QMC5883L
// modules here sit aligned with the IMU.
std::array<double, 3> ak8963_in_accel(const std::array<double, 3>& b) { return {b[1], b[0], -b[2]}; }
std::array<double, 3> ak09916_in_accel(const std::array<double, 3>& b) { return {b[0], -b[1], -b[2]}; }

constexpr std::array<double, 3> kField{21.3, -34.7, 41.9};  // µT in the chip's axes, Earth-like (59 µT)

TEST(MagDetect, EachChipAloneIsFoundAndSetUpAsItsDatasheetSays) {
  {  // MPU-9250 (WHO_AM_I 0x71) with its AK8963 behind the bypass
    MagBoard b(0x71);
    FakeAkm ak(false);
    b.add(ak, true);
    b.begin();
    b.run(1000);
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagAk8963);
    EXPECT_TRUE(b.bus.bypass_open());
    EXPECT_EQ(ak.mode(), 0x06);  // continuous measurement mode 2: 100 Hz
    EXPECT_EQ(ak.mode_errors, 0) << "a mode entered other than from power-down, or too soon after it";
    const auto info = b.of(protocol::MsgType::DeviceInfo).at(0);
    EXPECT_EQ(info.header.version, 2);
    EXPECT_EQ(info.info.magnetometer, wire::kMagAk8963);
    EXPECT_EQ(info.info.mag_rate_mhz, 100000U);
  }
  {  // GY-87: an HMC5883L on the MPU6050's auxiliary bus
    MagBoard b;
    FakeHmc5883l hmc;
    b.add(hmc, true);
    b.begin();
    b.run(1000);
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagHmc5883l);
    EXPECT_EQ((hmc.reg(0) >> 2U) & 7U, 6U);  // DO = 6: 75 Hz
    EXPECT_EQ(hmc.reg(1) >> 5U, 1U);         // GN = 1: 1090 LSB/Ga
    EXPECT_EQ(hmc.reg(2) & 3U, 0U);          // continuous measurement
    EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).at(0).info.mag_rate_mhz, 75000U);
  }
  {  // a QMC5883L module on the main bus
    MagBoard b;
    FakeQmc5883l qmc;
    b.add(qmc, false);
    b.begin();
    b.run(1000);
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagQmc5883l);
    EXPECT_EQ(qmc.reg(0x09) & 3U, 1U);          // continuous
    EXPECT_EQ((qmc.reg(0x09) >> 2U) & 3U, 2U);  // 100 Hz
    EXPECT_EQ((qmc.reg(0x09) >> 4U) & 3U, 1U);  // ±8 G
    EXPECT_EQ(qmc.reg(0x0B), 0x01);             // SET/RESET period, as the datasheet recommends
    EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).at(0).info.magnetometer, wire::kMagQmc5883l);
  }
  {  // ICM-20948 with its AK09916 behind the bypass, left in another register bank and asleep
    FakeBus bus;
    FakeIcm20948 icm;
    FakeAkm ak(true);
    ak.behind_bypass = true;
    bus.icm = &icm;
    bus.chips.push_back(&ak);
    icm.select_bank(2);
    MagDriver<FakeBus> d(bus);
    EXPECT_EQ(d.begin(0x68, 0x00), wire::kMagAk09916);  // 0x00: the MPU6050 driver found no MPU there
    EXPECT_TRUE(icm.bypass_open());
    EXPECT_FALSE(icm.asleep());
    EXPECT_EQ(ak.mode(), 0x08);  // continuous measurement mode 4: 100 Hz
    EXPECT_EQ(ak.mode_errors, 0);
    EXPECT_EQ(d.rate_mhz(), 100000U);
  }
}

TEST(MagDetect, NoneWrongIdsAndTheFirstPresentWins) {
  {  // a GY-521: 6-D, streaming as before
    MagBoard b;
    b.begin();
    b.run(1000000);
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagNone);
    const auto info = b.of(protocol::MsgType::DeviceInfo).at(0).info;
    EXPECT_EQ(info.magnetometer, wire::kMagNone);
    EXPECT_EQ(info.mag_rate_mhz, 0U);
    EXPECT_TRUE(b.of(protocol::MsgType::Magnetometer).empty());
    EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size()), 200.0, 1.0);
    EXPECT_EQ(b.of(protocol::MsgType::Status).back().status.i2c_errors, 0U);  // probing is no error
  }
  {  // chips at the right addresses whose IDs are not the ones expected
    MagBoard b;
    FakeAkm ak(false, 0x00);
    FakeHmc5883l hmc({'H', '4', '4'});
    FakeQmc5883l qmc(0x00);
    b.add(ak, false), b.add(hmc, false), b.add(qmc, false);
    b.begin();
    b.run(20000);
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagNone);
    EXPECT_EQ(ak.mode(), 0x00);  // and nothing was written to them
    EXPECT_EQ(hmc.reg(2), 0x01);
    EXPECT_EQ(qmc.reg(0x09), 0x00);
  }
  {
    MagBoard b(0x71);
    FakeAkm ak(false);
    FakeHmc5883l hmc;
    FakeQmc5883l qmc;
    b.add(ak, true), b.add(hmc, false), b.add(qmc, false);
    b.begin();
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagAk8963);
  }
  {
    MagBoard b;
    FakeHmc5883l hmc;
    FakeQmc5883l qmc;
    b.add(hmc, false), b.add(qmc, false);
    b.begin();
    EXPECT_EQ(b.fw.mag().chip(), wire::kMagHmc5883l);
  }
}

struct StreamCase {
  const char* name;
  std::uint8_t chip;
  double uT_per_count;    // the datasheet's sensitivity at the range the driver sets
  double readings_per_s;  // the chip's rate as a 200 Hz loop can take it
  double tol_uT;          // quantisation: half a count, and for the AK8963 its fuse-ROM rounding
};

TEST(MagStream, ReadingsAreTheFieldInTheAccelerometersAxesWithTheirSample) {
  // AK8963: 0.15 µT/LSB (16-bit); the register holds H, the field is H (ASA+128)/256 with the
  // fuse-ROM values below, so half a count of the chip (×1.2) and half of the adjusted value.
  // HMC5883L: 1090 LSB/Ga; polled a whole 13.3 ms period after each reading, a 5 ms loop takes one
  // every 15 ms. QMC5883L: 3000 LSB/G at ±8 G, 100 Hz.
  const std::array<StreamCase, 3> cases{{
      {"AK8963", wire::kMagAk8963, 0.15, 100.0, 0.15 * (0.5 * (178.0 + 128.0) / 256.0 + 0.5) + 1e-6},
      {"HMC5883L", wire::kMagHmc5883l, 100.0 / 1090.0, 1000.0 / 15.0, 0.5 * 100.0 / 1090.0 + 1e-4},
      {"QMC5883L", wire::kMagQmc5883l, 100.0 / 3000.0, 100.0, 0.5 * 100.0 / 3000.0 + 1e-4},
  }};
  for (const StreamCase& c : cases) {
    MagBoard b(c.chip == wire::kMagAk8963 ? 0x71 : 0x68);
    FakeAkm ak(false, 0x48, {176, 178, 165});
    FakeHmc5883l hmc;
    FakeQmc5883l qmc;
    FakeMagChip& chip = c.chip == wire::kMagAk8963     ? static_cast<FakeMagChip&>(ak)
                        : c.chip == wire::kMagHmc5883l ? static_cast<FakeMagChip&>(hmc)
                                                       : static_cast<FakeMagChip&>(qmc);
    b.add(chip, c.chip != wire::kMagQmc5883l);
    chip.set_field_uT(kField);
    b.begin();
    b.run(1000000);
    const auto expected = c.chip == wire::kMagAk8963 ? ak8963_in_accel(kField) : kField;
    const auto r = b.readings();
    EXPECT_NEAR(double(r.size()), c.readings_per_s, 2.0) << c.name;
    EXPECT_LE(int(r.size()), chip.measurements) << c.name << ": a reading taken twice";
    EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size()), 200.0, 1.0) << c.name;
    for (const auto& [m, next] : r) {
      ASSERT_EQ(next.header.type, protocol::MsgType::RawSample) << c.name;
      EXPECT_EQ(next.header.sequence, m.sample_sequence) << c.name;
      EXPECT_NEAR(double(m.uT_per_count), c.uT_per_count, 1e-7) << c.name;
      const auto f = m.field_uT();
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(f[i], expected[std::size_t(i)], c.tol_uT) << c.name << " axis " << i;
    }
    EXPECT_EQ(b.decoder.counters().resyncs, 0U);
    EXPECT_EQ(b.fw.counters().mag_readings, r.size());
  }
}

TEST(MagStream, OverflowedReadingsAreDroppedAndCountedThenReadingsResume) {
  // AK8963: HOFL once |X|+|Y|+|Z| ≥ 4912 µT, though each register is far from saturation (20000
  // counts); HMC5883L: 2 Ga beyond the ±2048 counts of 1090 LSB/Ga → −4096; QMC5883L: 12 G beyond
  // the ±32768 counts of 3000 LSB/G → OVL.
  for (const std::uint8_t id : {wire::kMagAk8963, wire::kMagHmc5883l, wire::kMagQmc5883l}) {
    MagBoard b(id == wire::kMagAk8963 ? 0x71 : 0x68);
    FakeAkm ak(false);
    FakeHmc5883l hmc;
    FakeQmc5883l qmc;
    FakeMagChip& chip = id == wire::kMagAk8963     ? static_cast<FakeMagChip&>(ak)
                        : id == wire::kMagHmc5883l ? static_cast<FakeMagChip&>(hmc)
                                                   : static_cast<FakeMagChip&>(qmc);
    b.add(chip, id != wire::kMagQmc5883l);
    chip.set_field_uT(id == wire::kMagAk8963     ? std::array<double, 3>{3000.0, 1912.0, 0.0}
                      : id == wire::kMagHmc5883l ? std::array<double, 3>{200.0, 0.0, 0.0}
                                                 : std::array<double, 3>{0.0, 0.0, -1200.0});
    b.begin();
    b.run(1000000);
    EXPECT_TRUE(b.of(protocol::MsgType::Magnetometer).empty()) << int(id);
    const std::uint32_t dropped = b.fw.mag().overflows();
    EXPECT_GT(dropped, 60U) << int(id);
    EXPECT_LE(int(dropped), chip.measurements);
    b.run(1000000);  // the status frame carries the count
    EXPECT_GE(b.of(protocol::MsgType::Status).back().status.mag_overflows, dropped) << int(id);
    chip.set_field_uT(kField);
    const std::size_t before = b.readings().size();
    b.run(500000);
    EXPECT_GT(b.readings().size(), before + 30U) << int(id);
  }
}

TEST(MagStream, FailedMagnetometerReadsAreCountedAndTheImuGoesOn) {
  MagBoard b;
  FakeQmc5883l qmc;
  b.add(qmc, false);
  qmc.set_field_uT(kField);
  b.begin();
  b.run(100000);
  b.bus.fail_mag_reads = 4;
  b.run(1100000);
  const auto status = b.of(protocol::MsgType::Status);
  ASSERT_FALSE(status.empty());
  EXPECT_EQ(status.back().status.i2c_errors, 4U);
  bool flagged = false;
  for (const auto& s : status) flagged = flagged || (s.status.flags & protocol::kStatusI2cError) != 0;
  EXPECT_TRUE(flagged);
  EXPECT_EQ(b.decoder.counters().samples_lost, 0U);  // the IMU's samples all went out
  EXPECT_NEAR(double(b.readings().size()), 120.0, 3.0);
}

TEST(MagDriver, Ak09916ReadingsInTheAccelerometersAxesAndOverflow) {
  FakeBus bus;
  FakeIcm20948 icm;
  FakeAkm ak(true);
  ak.behind_bypass = true;
  bus.icm = &icm;
  bus.chips.push_back(&ak);
  MagDriver<FakeBus> d(bus);
  ASSERT_EQ(d.begin(0x68, 0x00), wire::kMagAk09916);
  ak.set_field_uT(kField);
  const auto expected = ak09916_in_accel(kField);
  int readings = 0;
  std::int16_t v[3];
  for (std::uint32_t t = 0; t < 1000000; t += 1000) {  // polled every millisecond: each reading once
    bus.advance(t);
    const MagResult r = d.read_field(v);
    ASSERT_NE(r, kMagBusError);
    if (r != kMagReading) continue;
    ++readings;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(v[i] * 0.15, expected[std::size_t(i)], 0.5 * 0.15 + 1e-9);
  }
  EXPECT_EQ(readings, ak.measurements);
  EXPECT_NEAR(readings, 100, 1);
  ak.set_field_uT({-2500.0, 2500.0, 0.0});  // 5000 µT ≥ 4912: HOFL
  for (std::uint32_t t = 1000000; t < 1100000; t += 1000) {
    bus.advance(t);
    EXPECT_NE(d.read_field(v), kMagReading);
  }
  EXPECT_NEAR(double(d.overflows()), 10.0, 1.0);
}

}  // namespace
}  // namespace imulab::fw
