// The firmware's logic (firmware/arduino/imulab/src/) on the host, against the register-level
// MPU6050 fake: the set-up writes the registers the datasheet asks for, clone IDs warn instead of
// refusing, the data words reach the host decoder (core's protocol::Decoder) as the chip gave them,
// commands (framed by core's encoder) change the chip's configuration, and every failure is counted.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "buffer_port.hpp"
#include "core_estimator.h"
#include "imulab/core/mpu6050.hpp"
#include "imulab/core/protocol.hpp"
#include "imulab_firmware.h"
#include "mpu6050_fake.hpp"

namespace imulab::fw {
namespace {

using test::BufferPort;
using test::FakeMpu6050;

// A board: the fake chip, the port, the firmware, and the host's decoder of what it sent.
template <typename Est = NoEstimator>
struct BoardT : test::HostLink {
  explicit BoardT(std::uint8_t who_am_i = 0x68) : chip(who_am_i), fw(chip, port, est, "test-board") {}

  void begin(const Mpu6050Config& c = default_config(), bool stream = true) { fw.begin(c, now_us, stream); }
  // Runs the loop for `us` microseconds, polling every `step_us`, the UART draining as it goes.
  void run(std::uint32_t us, std::uint32_t step_us = 50) {
    run_loop(fw, us, step_us, [](std::uint32_t) {});
  }
  // Sends a command frame as the host does (core's encoder).
  void command(const protocol::Command& c) { send(fw, c); }

  FakeMpu6050 chip;
  Est est;
  Firmware<FakeMpu6050, BufferPort, Est> fw;
};
using Board = BoardT<>;

Mpu6050Config config(std::uint8_t afs, std::uint8_t fs, std::uint8_t dlpf, std::uint16_t rate) {
  Mpu6050Config c = default_config();
  c.accel_fs = afs, c.gyro_fs = fs, c.dlpf_cfg = dlpf, c.rate_hz = rate;
  return c;
}

TEST(FirmwareSetup, WritesWakePllDlpfDividerAndRanges) {
  Board b;
  ASSERT_TRUE(b.chip.asleep());  // power-up state of the chip (Register Map 4.28)
  b.begin(config(2, 1, 3, 200));
  EXPECT_EQ(b.fw.id_kind(), kIdGenuine);
  EXPECT_FALSE(b.chip.asleep());
  EXPECT_EQ(b.chip.reg(0x6B), 0x01);      // SLEEP 0, CLKSEL 1 (PLL on the X gyro)
  EXPECT_EQ(b.chip.reg(0x1A), 3);         // DLPF_CFG 3
  EXPECT_EQ(b.chip.reg(0x19), 4);         // 1 kHz / (1 + 4) = 200 Hz
  EXPECT_EQ(b.chip.reg(0x1B), 1U << 3U);  // FS_SEL 1: ±500 °/s
  EXPECT_EQ(b.chip.reg(0x1C), 2U << 3U);  // AFS_SEL 2: ±8 g
  EXPECT_DOUBLE_EQ(b.chip.sample_rate_hz(), 200.0);
  // Waking comes before the configuration: writes to a sleeping chip's config registers are kept, but
  // the datasheet's order (4.28 first) is what every reference driver does.
  ASSERT_FALSE(b.chip.writes.empty());
  EXPECT_EQ(b.chip.writes.front().first, 0x6B);
  // The device info tells the host what the chip was set to.
  b.drain();
  const auto info = b.of(protocol::MsgType::DeviceInfo);
  ASSERT_EQ(info.size(), 1U);
  const auto& i = info[0].info;
  EXPECT_EQ(i.who_am_i, 0x68);
  EXPECT_EQ(i.accel_range, mpu6050::AccelRange::G8);
  EXPECT_EQ(i.gyro_range, mpu6050::GyroRange::Dps500);
  EXPECT_EQ(i.dlpf_cfg, 3);
  EXPECT_EQ(i.smplrt_div, 4);
  EXPECT_EQ(i.rate_mhz, 200000U);
  EXPECT_EQ(i.flags & protocol::kInfoWhoAmIUnknown, 0);
  EXPECT_NE(i.flags & protocol::kInfoStreaming, 0);
  EXPECT_EQ(std::string(i.board.data(), i.board_len), "test-board");
}

TEST(FirmwareSetup, DividerIsTheNearestTheChipCanDo) {
  // Reference: try all 256 dividers with the datasheet's formula and keep the closest rate.
  for (const int dlpf_i : {0, 1, 3, 6}) {
    for (const int rate_i : {4, 10, 50, 100, 200, 333, 400, 500, 1000, 2000, 8000}) {
      const auto dlpf = std::uint8_t(dlpf_i);
      const auto rate = std::uint16_t(rate_i);
      const double base = dlpf == 0 ? 8000.0 : 1000.0;
      if (rate > base) continue;
      double best = 1e9;
      for (int d = 0; d < 256; ++d) best = std::min(best, std::abs(base / (1 + d) - rate));
      Board b;
      b.begin(config(0, 0, dlpf, rate));
      EXPECT_NEAR(std::abs(b.chip.sample_rate_hz() - rate), best, 1e-9)
          << "dlpf " << int(dlpf) << " rate " << rate;
      EXPECT_NEAR(b.fw.driver().rate_mhz() * 1e-3, b.chip.sample_rate_hz(), 1e-3);
    }
  }
}

TEST(FirmwareSetup, CloneIdsWarnAndStillStream) {
  for (const int id_i : {0x70, 0x72, 0x98, 0x69}) {
    const auto id = std::uint8_t(id_i);
    Board b(id);
    b.begin();
    EXPECT_EQ(b.fw.id_kind(), id == 0x69 ? kIdUnknown : kIdKnownClone);
    EXPECT_TRUE(b.fw.driver().configured());
    EXPECT_FALSE(b.chip.asleep());
    b.run(100000);  // 0.1 s at 200 Hz
    const auto info = b.of(protocol::MsgType::DeviceInfo);
    ASSERT_FALSE(info.empty());
    EXPECT_EQ(info[0].info.who_am_i, id);
    EXPECT_NE(info[0].info.flags & protocol::kInfoWhoAmIUnknown, 0) << "id " << int(id);
    EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size()), 20.0, 1.0);
  }
}

TEST(FirmwareSetup, NoChipIsReportedAndRetried) {
  Board b;
  b.chip.present = false;
  b.begin();
  EXPECT_EQ(b.fw.id_kind(), kIdNoDevice);
  b.run(500000);
  EXPECT_TRUE(b.of(protocol::MsgType::RawSample).empty());
  auto status = b.of(protocol::MsgType::Status);
  ASSERT_FALSE(status.empty());
  EXPECT_NE(status[0].status.flags & protocol::kStatusI2cError, 0);
  EXPECT_GE(status[0].status.i2c_errors, 1U);
  // A chip that answers all-ones (SDA stuck high) is not a device either.
  Board ff(0xFF);
  ff.begin();
  EXPECT_EQ(ff.fw.id_kind(), kIdNoDevice);
  EXPECT_TRUE(ff.chip.asleep());
  // Plugged in later: found at the next retry (once a second), then streaming.
  b.chip.present = true;
  b.run(1000000);
  EXPECT_TRUE(b.fw.driver().configured());
  EXPECT_GT(b.of(protocol::MsgType::RawSample).size(), 50U);
}

TEST(FirmwareStream, DataWordsDecodeToWhatTheChipMeasured) {
  Board b;
  b.begin(config(1, 2, 3, 500));  // ±4 g, ±1000 °/s, 500 Hz
  const std::array<double, 3> acc_g{0.25, -0.5, 0.968};
  const std::array<double, 3> gyr_dps{12.5, -300.0, 0.75};
  b.chip.set_physical(acc_g, gyr_dps, 27.0);
  b.run(1000000);
  const auto samples = b.of(protocol::MsgType::RawSample);
  EXPECT_NEAR(double(samples.size()), 500.0, 1.0);
  const auto info = b.of(protocol::MsgType::DeviceInfo).at(0).info;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const auto& s = samples[k];
    ASSERT_EQ(s.header.sequence, k);  // continuous
    const auto si = mpu6050::to_si<double>(s.raw.words(), info.accel_range, info.gyro_range);
    for (int i = 0; i < 3; ++i) {
      // One LSB of quantisation: 1/8192 g and 1/32.8 °/s at these ranges.
      EXPECT_NEAR(si.acc_sensor_mps2[i], acc_g[std::size_t(i)] * 9.80665, 9.80665 / 8192.0);
      // The gyro: the fake scales by 131/4 = 32.75 LSB/(°/s), core by the datasheet's 32.8, which
      // differ by 0.15 % (mpu6050.hpp explains the datasheet's rounding): 0.5 °/s at 300 °/s.
      EXPECT_NEAR(si.gyr_sensor_radps[i] * 180.0 / M_PI, gyr_dps[std::size_t(i)],
                  std::abs(gyr_dps[std::size_t(i)]) * 0.0016 + 1.0 / 32.8);
    }
    EXPECT_NEAR(si.temperature_c, 27.0, 1.0 / 340.0);
  }
  // Device time: the firmware's clock when it read each sample, 2000 µs apart to within the loop's
  // polling step (50 µs here).
  for (std::size_t k = 1; k < samples.size(); ++k)
    EXPECT_NEAR(double(samples[k].header.device_time_us - samples[k - 1].header.device_time_us), 2000.0,
                50.0);
  EXPECT_EQ(b.decoder.counters().samples_lost, 0U);
  EXPECT_EQ(b.decoder.counters().resyncs, 0U);
}

TEST(FirmwareStream, FramesAreByteForByteCoresEncoding) {
  Board b;
  b.chip.set_words({1, -2, 0x1234, -32768, 32767, 0, 0x00FF});
  b.begin();
  const std::size_t before = b.port.bytes.size();
  b.run(50, 50);  // exactly one sample, the first being due at once
  ASSERT_EQ(b.of(protocol::MsgType::RawSample).size(), 1U);
  protocol::Message m;
  m.header.type = protocol::MsgType::RawSample;
  m.header.sequence = 0;
  m.header.device_time_us = b.now_us;
  m.raw = protocol::raw_sample_from_words({{1, -2, 0x1234}, -32768, {32767, 0, 0x00FF}});
  protocol::FrameBuffer f{};
  const std::size_t n = protocol::encode(m, f);
  ASSERT_GE(b.port.bytes.size() - before, n);
  EXPECT_TRUE(std::equal(f.begin(), f.begin() + long(n), b.port.bytes.begin() + long(before)));
  EXPECT_EQ(n, protocol::kRawSampleFrameBytes);
}

TEST(FirmwareCommands, ChangeTheChipsConfiguration) {
  Board b;
  b.begin(default_config(), false);
  b.run(100000);
  EXPECT_TRUE(b.of(protocol::MsgType::RawSample).empty());  // not streaming yet

  protocol::Command c;
  c.opcode = protocol::Opcode::SetRate, c.rate_hz = 1000;
  b.command(c);
  EXPECT_EQ(b.chip.reg(0x19), 0);
  c.opcode = protocol::Opcode::SetRanges, c.accel_range = mpu6050::AccelRange::G16;
  c.gyro_range = mpu6050::GyroRange::Dps2000;
  b.command(c);
  EXPECT_EQ(b.chip.accel_fs(), 3U);
  EXPECT_EQ(b.chip.gyro_fs(), 3U);
  c.opcode = protocol::Opcode::SetDlpf, c.dlpf_cfg = 0;  // DLPF off: base 8 kHz, divider re-derived
  b.command(c);
  EXPECT_EQ(b.chip.dlpf_cfg(), 0U);
  EXPECT_DOUBLE_EQ(b.chip.sample_rate_hz(), 1000.0);
  c.opcode = protocol::Opcode::SetDlpf, c.dlpf_cfg = 6;
  b.command(c);
  EXPECT_DOUBLE_EQ(b.chip.sample_rate_hz(), 1000.0);
  c.opcode = protocol::Opcode::Start;
  b.command(c);
  b.run(200000);
  EXPECT_NEAR(double(b.of(protocol::MsgType::RawSample).size()), 200.0, 1.0);

  // Every command is acknowledged with its sequence and opcode; settings changes re-send device info.
  const auto acks = b.of(protocol::MsgType::Ack);
  ASSERT_EQ(acks.size(), 5U);
  for (std::size_t k = 0; k < acks.size(); ++k) {
    EXPECT_EQ(acks[k].ack.command_sequence, k);
    EXPECT_EQ(acks[k].ack.result, protocol::kAckOk);
  }
  const auto info = b.of(protocol::MsgType::DeviceInfo);
  ASSERT_EQ(info.size(), 5U);  // start-up + four settings
  EXPECT_EQ(info.back().info.accel_range, mpu6050::AccelRange::G16);
  EXPECT_EQ(info.back().info.dlpf_cfg, 6);
  EXPECT_EQ(info.back().info.rate_mhz, 1000000U);

  c.opcode = protocol::Opcode::Stop;
  b.command(c);
  const std::size_t n = b.of(protocol::MsgType::RawSample).size();
  b.run(100000);
  EXPECT_EQ(b.of(protocol::MsgType::RawSample).size(), n);
  c.opcode = protocol::Opcode::GetInfo;
  b.command(c);
  EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).size(), 6U);
  EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).back().info.flags & protocol::kInfoStreaming, 0);
}

TEST(FirmwareCommands, BadArgumentsAndUnknownOpcodesAreRefusedUnchanged) {
  Board b;
  b.begin();
  const std::uint8_t div = b.chip.reg(0x19);
  protocol::Command c;
  c.opcode = protocol::Opcode::SetRate, c.rate_hz = 0;
  b.command(c);
  c.rate_hz = 2000;  // above the 1 kHz the DLPF-on base allows
  b.command(c);
  EXPECT_EQ(b.chip.reg(0x19), div);
  c.opcode = protocol::Opcode::SetEstimatorParam, c.index = 0, c.value = 0.1F;
  b.command(c);  // no estimator on this board
  c.opcode = protocol::Opcode::SetEstimator, c.index = 1;
  b.command(c);
  c.opcode = protocol::Opcode(0x0C);
  b.command(c);
  const auto acks = b.of(protocol::MsgType::Ack);
  ASSERT_EQ(acks.size(), 5U);
  EXPECT_EQ(acks[0].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(acks[1].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(acks[2].ack.result, protocol::kAckUnknown);
  EXPECT_EQ(acks[3].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(acks[4].ack.result, protocol::kAckUnknown);
  EXPECT_EQ(int(acks[4].ack.opcode), 0x0C);
  // A damaged command is dropped, counted, and not answered.
  protocol::Message m;
  m.header.type = protocol::MsgType::Command;
  m.command.opcode = protocol::Opcode::Stop;
  protocol::FrameBuffer f{};
  const std::size_t n = protocol::encode(m, f);
  f[3] ^= 0x10U;
  for (std::size_t i = 0; i < n; ++i) b.fw.on_byte(f[i], b.now_us);
  EXPECT_EQ(b.fw.counters().bad_frames, 1U);
  EXPECT_TRUE(b.fw.streaming());
}

TEST(FirmwareStatus, FailedReadsAreCountedAndSeenAsLostSamples) {
  Board b;
  b.begin();  // 200 Hz
  b.run(1000000);
  b.chip.fail_reads = 3;
  b.run(1000000);
  const auto status = b.of(protocol::MsgType::Status);
  ASSERT_FALSE(status.empty());
  bool flagged = false;
  for (const auto& s : status) flagged = flagged || (s.status.flags & protocol::kStatusI2cError) != 0;
  EXPECT_TRUE(flagged);
  EXPECT_EQ(status.back().status.i2c_errors, 3U);
  EXPECT_EQ(b.fw.driver().i2c_errors(), 3U);
  // The three samples the bus lost are a gap of three in the sequence the host counts.
  EXPECT_EQ(b.decoder.counters().samples_lost, 3U);
  EXPECT_EQ(b.decoder.counters().sample_gaps, 1U);
  // A status a second besides; the flagged one (at most 100 ms after the flag) restarts that second.
  EXPECT_GE(status.size(), 2U);
  EXPECT_LE(status.size(), 3U);
}

TEST(FirmwareStatus, FullLinkAndLateLoopAreCounted) {
  Board b;
  b.begin(config(0, 0, 3, 1000));
  b.run(10000);
  // The serial buffer full: samples are not sent, are counted, and leave a gap the host sees.
  b.port.capacity = 10;  // less than one frame
  b.port.pending = 0;
  for (int k = 0; k < 5; ++k) b.fw.poll(b.now_us += 1000);
  b.port.capacity = 1U << 20U;
  b.run(10000);
  EXPECT_EQ(b.fw.counters().tx_dropped, 5U);
  EXPECT_EQ(b.decoder.counters().samples_lost, 5U);
  // The loop held up for 4 ms at 1 kHz: the sample due next was between 0 and 1 ms away, so the
  // chip made three samples in the meantime that the loop never read; one overrun.
  b.now_us += 4000;
  b.run(200000);
  EXPECT_EQ(b.fw.counters().timer_overruns, 1U);
  EXPECT_EQ(b.fw.counters().samples_skipped, 3U);
  EXPECT_EQ(b.decoder.counters().samples_lost, 8U);
  const auto status = b.of(protocol::MsgType::Status);
  ASSERT_FALSE(status.empty());
  EXPECT_EQ(status.back().status.tx_dropped, 5U);
  EXPECT_EQ(status.back().status.fifo_overflows, 1U);
  std::uint8_t flags = 0;
  for (const auto& s : status) flags = std::uint8_t(flags | s.status.flags);
  EXPECT_EQ(flags & (protocol::kStatusTxOverflow | protocol::kStatusFifoOverflow),
            protocol::kStatusTxOverflow | protocol::kStatusFifoOverflow);
}

// ZYX roll of q_earth_sensor, degrees.
double roll_deg(const std::array<float, 4>& q) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return std::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)) * 180.0 / M_PI;
}

TEST(FirmwareEstimator, OnBoardEstimatorsSendTheTiltOfAStaticChip) {
  // A chip at rest rolled 30° about x: the specific force in the sensor frame is g (0, sin 30°,
  // cos 30°); every estimator's roll must come to atan2(a_y, a_z) = 30° (1 LSB at ±2 g: 0.004°).
  for (const std::uint8_t id : {kEstimatorEskf, kEstimatorMadgwick}) {
    BoardT<CoreEstimator> b;
    b.chip.set_physical({0.0, 0.5, std::sqrt(3.0) / 2.0}, {0.0, 0.0, 0.0}, 25.0);
    b.begin();
    protocol::Command c;
    c.opcode = protocol::Opcode::SetEstimator, c.index = id;
    b.command(c);
    // Madgwick's step is the normalised gradient times beta: the quaternion moves by beta·dt per
    // sample, the angle by twice that, so it closes 30° at 2·beta rad/s and then chatters within
    // ±2·beta·dt of the tilt. beta = 0.2 rad/s (index 0 of its table): 1.3 s, ±0.11°.
    double tol_deg = 0.05;  // eskf starts from the accelerometer's tilt and holds it
    if (id == kEstimatorMadgwick) {
      c.opcode = protocol::Opcode::SetEstimatorParam, c.index = 0, c.value = 0.2F;
      b.command(c);
      tol_deg = 2.0 * 0.2 * 0.005 * 180.0 / M_PI + 0.01;
    }
    b.run(3000000);  // 3 s at 200 Hz
    const auto q = b.of(protocol::MsgType::Orientation);
    ASSERT_GT(q.size(), 590U) << int(id);
    EXPECT_EQ(q.back().orientation.estimator, id);
    EXPECT_NEAR(roll_deg(q.back().orientation.q), 30.0, tol_deg) << int(id);
    EXPECT_EQ(b.of(protocol::MsgType::DeviceInfo).back().info.estimator, id);
    for (const auto& a : b.of(protocol::MsgType::Ack)) EXPECT_EQ(a.ack.result, protocol::kAckOk);
  }
}

TEST(FirmwareEstimator, ParametersAreValidatedAgainstTheTable) {
  BoardT<CoreEstimator> b;
  b.begin();
  protocol::Command c;
  c.opcode = protocol::Opcode::SetEstimator, c.index = kEstimatorMadgwick;
  b.command(c);
  c.opcode = protocol::Opcode::SetEstimatorParam;
  c.index = 0, c.value = 20.0F;  // beta above its maximum of 10 rad/s
  b.command(c);
  c.index = 99, c.value = 0.1F;  // no such parameter
  b.command(c);
  c.index = 0, c.value = 0.05F;
  b.command(c);
  c.opcode = protocol::Opcode::SetEstimator, c.index = 9;  // no such estimator
  b.command(c);
  const auto acks = b.of(protocol::MsgType::Ack);
  ASSERT_EQ(acks.size(), 5U);
  EXPECT_EQ(acks[0].ack.result, protocol::kAckOk);
  EXPECT_EQ(acks[1].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(acks[2].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(acks[3].ack.result, protocol::kAckOk);
  EXPECT_EQ(acks[4].ack.result, protocol::kAckBadArgument);
  EXPECT_EQ(b.est.id(), kEstimatorMadgwick);
}

}  // namespace
}  // namespace imulab::fw
