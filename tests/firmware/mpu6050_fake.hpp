// A register-level fake of the MPU6050 for the firmware's host tests: a 128-byte register file with
// the reset values and the behaviour of the registers the firmware uses (Register Map rev 4.2), an I²C
// address that NACKs when wrong, burst reads with auto-increment, and injectable transfer failures.
// It interprets CONFIG, SMPLRT_DIV, GYRO_CONFIG and ACCEL_CONFIG the way the datasheet does, so a test
// can give it a physical reading and compare what the firmware sends with it.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace imulab::fw::test {

class FakeMpu6050 {
 public:
  explicit FakeMpu6050(std::uint8_t who_am_i = 0x68, std::uint8_t address = 0x68)
      : who_am_i_(who_am_i), address_(address) {
    power_on_reset();
  }

  // The Bus interface of mpu6050_driver.h.
  bool write_reg(std::uint8_t address, std::uint8_t reg, std::uint8_t value) {
    if (!present || address != address_) return false;  // no ACK
    if (fail_writes > 0) return --fail_writes, false;
    writes.emplace_back(reg, value);
    if (reg >= regs_.size()) return true;  // the chip ACKs and ignores writes past its map
    if (reg == kWhoAmI || (reg >= kDataFirst && reg < kDataFirst + 14)) return true;  // read-only
    if (reg == kPwrMgmt1 && (value & 0x80U) != 0) {                                   // DEVICE_RESET
      power_on_reset();
      return true;
    }
    regs_[reg] = value;
    return true;
  }
  bool read_regs(std::uint8_t address, std::uint8_t first, std::uint8_t* out, std::uint8_t n) {
    if (!present || address != address_) return false;
    if (fail_reads > 0) return --fail_reads, false;
    ++reads;
    for (std::uint8_t i = 0; i < n; ++i) {
      const std::size_t r = (first + i) & 0x7FU;  // the register pointer auto-increments
      out[i] = r < regs_.size() ? read_one(std::uint8_t(r)) : 0;
    }
    return true;
  }

  // The reading the next burst returns: accelerometer in g, gyroscope in °/s, temperature in °C,
  // converted with the sensitivities of the ranges the registers select (Product Specification
  // tables 6.1 and 6.2: 16384/2^AFS_SEL LSB/g, 131/2^FS_SEL LSB/(°/s), TEMP/340 + 36.53 °C).
  void set_physical(const std::array<double, 3>& acc_g, const std::array<double, 3>& gyr_dps, double temp_c) {
    for (std::size_t i = 0; i < 3; ++i) {
      data_[i] = to_lsb(acc_g[i] * 16384.0 / double(1U << accel_fs()));
      data_[4 + i] = to_lsb(gyr_dps[i] * 131.0 / double(1U << gyro_fs()));
    }
    data_[3] = to_lsb((temp_c - 36.53) * 340.0);
  }
  void set_words(const std::array<std::int16_t, 7>& w) { data_ = w; }

  std::uint8_t reg(std::uint8_t r) const { return regs_.at(r); }
  bool asleep() const { return (regs_[kPwrMgmt1] & 0x40U) != 0; }
  unsigned accel_fs() const { return (regs_[0x1C] >> 3U) & 3U; }
  unsigned gyro_fs() const { return (regs_[0x1B] >> 3U) & 3U; }
  unsigned dlpf_cfg() const { return regs_[0x1A] & 7U; }
  // Register Map 4.2: sample rate = gyroscope output rate / (1 + SMPLRT_DIV), the gyroscope output
  // rate being 8 kHz with the DLPF disabled (DLPF_CFG 0 or 7) and 1 kHz otherwise.
  double sample_rate_hz() const {
    const double base = (dlpf_cfg() == 0 || dlpf_cfg() == 7) ? 8000.0 : 1000.0;
    return base / (1.0 + regs_[0x19]);
  }

  bool present = true;
  int fail_reads = 0;   // the next n reads are not ACKed
  int fail_writes = 0;  // the next n writes are not ACKed
  int reads = 0;
  std::vector<std::pair<std::uint8_t, std::uint8_t>> writes;  // (register, value) in order

 private:
  static constexpr std::uint8_t kDataFirst = 0x3B, kPwrMgmt1 = 0x6B, kWhoAmI = 0x75;

  void power_on_reset() {
    regs_.fill(0);
    regs_[kPwrMgmt1] = 0x40;  // 4.28: the chip powers up asleep
    regs_[kWhoAmI] = who_am_i_;
  }
  std::uint8_t read_one(std::uint8_t r) const {
    if (r >= kDataFirst && r < kDataFirst + 14) {
      if (asleep()) return 0;  // asleep, the sensor registers are not updated (reset value 0)
      const auto w = std::uint16_t(data_[(r - kDataFirst) / 2U]);
      return (r - kDataFirst) % 2U == 0 ? std::uint8_t(w >> 8U) : std::uint8_t(w & 0xFFU);
    }
    return regs_[r];
  }
  static std::int16_t to_lsb(double v) {
    const double r = std::round(v);
    return std::int16_t(r > 32767.0 ? 32767.0 : r < -32768.0 ? -32768.0 : r);
  }

  std::array<std::uint8_t, 0x76> regs_{};
  std::array<std::int16_t, 7> data_{};
  std::uint8_t who_am_i_;
  std::uint8_t address_;
};

}  // namespace imulab::fw::test
