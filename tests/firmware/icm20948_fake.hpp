// A register-level fake of the ICM-20948 for the firmware's host tests (TDK InvenSense DS-000189 rev
// 1.3): four user banks of 128 registers behind REG_BANK_SEL (0x7F in every bank), the reset values
// of the registers the firmware uses, read-only WHO_AM_I and data registers, DEVICE_RESET, the
// sleep bit, an I²C address that NACKs when wrong, burst reads with auto-increment, injectable
// transfer failures. The data registers (bank 0, 0x2D..0x3A: accel, gyro, temperature) come at each
// read from a physical state through the sensitivities of the ranges the bank-2 registers select,
// and the output rates and DLPF bandwidths follow GYRO_CONFIG_1/ACCEL_CONFIG and the dividers as the
// datasheet tabulates them. Bank 0 also holds the bypass registers the magnetometer driver opens.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <tuple>
#include <vector>

namespace imulab::fw::test {

class FakeIcm20948 {
 public:
  explicit FakeIcm20948(std::uint8_t address = 0x68) : address_(address) { power_on_reset(); }

  bool write_reg(std::uint8_t address, std::uint8_t reg, std::uint8_t v) {
    if (!present || address != address_ || reg > 0x7F) return false;
    if (fail_writes > 0) return --fail_writes, false;
    writes.emplace_back(bank_, reg, v);
    if (reg == 0x7F) {
      bank_ = (v >> 4U) & 3U;
      return true;
    }
    if (bank_ == 0 && (reg == 0x00 || (reg >= kDataFirst && reg < kDataFirst + 14)))
      return true;                                        // read-only
    if (bank_ == 0 && reg == 0x06 && (v & 0x80U) != 0) {  // DEVICE_RESET: the registers to their reset values
      power_on_reset();
      return true;
    }
    banks_[bank_][reg] = v;
    return true;
  }
  bool read_regs(std::uint8_t address, std::uint8_t first, std::uint8_t* out, std::uint8_t n) {
    if (!present || address != address_) return false;
    if (fail_reads > 0) return --fail_reads, false;
    ++reads;
    const std::array<std::int16_t, 7> w = words();  // latched for the whole burst
    for (std::uint8_t i = 0; i < n; ++i) {
      const auto r = std::uint8_t((first + i) & 0x7FU);
      if (r == 0x7F) {
        out[i] = std::uint8_t(bank_ << 4U);
      } else if (bank_ == 0 && r >= kDataFirst && r < kDataFirst + 14) {
        const auto u = std::uint16_t(w[(r - kDataFirst) / 2U]);
        out[i] = (r - kDataFirst) % 2U == 0 ? std::uint8_t(u >> 8U) : std::uint8_t(u & 0xFFU);
      } else {
        out[i] = banks_[bank_][r];
      }
    }
    return true;
  }

  // The state the sensors measure: accelerometer in g, gyroscope in °/s along the chip's axes,
  // temperature in °C.
  void set_physical(const std::array<double, 3>& acc_g, const std::array<double, 3>& gyr_dps, double temp_c) {
    acc_g_ = acc_g, gyr_dps_ = gyr_dps, temp_c_ = temp_c;
  }

  bool asleep() const { return (banks_[0][0x06] & 0x40U) != 0; }
  bool bypass_open() const { return (banks_[0][0x0F] & 0x02U) != 0 && (banks_[0][0x03] & 0x20U) == 0; }
  void select_bank(unsigned b) { bank_ = b & 3U; }
  unsigned bank() const { return bank_; }
  std::uint8_t reg(unsigned bank, std::uint8_t r) const { return banks_.at(bank).at(r); }
  unsigned gyro_fs() const { return (banks_[2][0x01] >> 1U) & 3U; }
  unsigned accel_fs() const { return (banks_[2][0x14] >> 1U) & 3U; }
  bool gyro_dlpf_on() const { return (banks_[2][0x01] & 1U) != 0; }  // GYRO_FCHOICE
  bool accel_dlpf_on() const { return (banks_[2][0x14] & 1U) != 0; }
  // GYRO_SMPLRT_DIV: ODR = 1.125 kHz / (1 + div) with the DLPF on; 9 kHz with it bypassed.
  double gyro_rate_hz() const { return gyro_dlpf_on() ? 1125.0 / (1.0 + banks_[2][0x00]) : 9000.0; }
  // ACCEL_SMPLRT_DIV_1[3:0] and _2: a 12-bit divider of 1.125 kHz with the DLPF on; 4.5 kHz bypassed.
  double accel_rate_hz() const {
    const unsigned div = ((banks_[2][0x10] & 0x0FU) << 8U) | banks_[2][0x11];
    return accel_dlpf_on() ? 1125.0 / (1.0 + div) : 4500.0;
  }
  // 3-dB bandwidths, Hz, of GYRO_DLPFCFG / ACCEL_DLPFCFG 0..7 with the DLPF on (the datasheet's
  // GYRO_CONFIG_1 and ACCEL_CONFIG tables); bypassed 12106 Hz and 1209 Hz.
  double gyro_bandwidth_hz() const {
    static constexpr std::array<double, 8> kHz{196.6, 151.8, 119.5, 51.2, 23.9, 11.6, 5.7, 361.4};
    return gyro_dlpf_on() ? kHz[(banks_[2][0x01] >> 3U) & 7U] : 12106.0;
  }
  double accel_bandwidth_hz() const {
    static constexpr std::array<double, 8> kHz{246.0, 246.0, 111.4, 50.4, 23.9, 11.5, 5.7, 473.0};
    return accel_dlpf_on() ? kHz[(banks_[2][0x14] >> 3U) & 7U] : 1209.0;
  }

  bool present = true;
  int fail_reads = 0;   // the next n reads are not ACKed
  int fail_writes = 0;  // the next n writes are not ACKed
  int reads = 0;
  std::vector<std::tuple<unsigned, std::uint8_t, std::uint8_t>> writes;  // (bank, register, value) in order

 private:
  static constexpr std::uint8_t kDataFirst = 0x2D;

  void power_on_reset() {
    for (auto& b : banks_) b.fill(0);
    banks_[0][0x00] = 0xEA;  // WHO_AM_I
    banks_[0][0x05] = 0x40;  // LP_CONFIG: I2C_MST_CYCLE
    banks_[0][0x06] = 0x41;  // PWR_MGMT_1: asleep, CLKSEL 1
    banks_[2][0x01] = 0x01;  // GYRO_CONFIG_1: ±250 °/s, DLPF on, DLPFCFG 0
    banks_[2][0x14] = 0x01;  // ACCEL_CONFIG: ±2 g, DLPF on, DLPFCFG 0
    bank_ = 0;
  }
  // Tables 1 and 2: 131/65.5/32.8/16.4 LSB/(°/s), 16384/8192/4096/2048 LSB/g; TEMP_OUT description:
  // T = (TEMP_OUT − RoomTemp_Offset)/333.87 + 21 °C, RoomTemp_Offset 0. Asleep, or a sensor
  // disabled in PWR_MGMT_2, the registers keep their reset value 0.
  std::array<std::int16_t, 7> words() const {
    static constexpr std::array<double, 4> kGyroLsb{131.0, 65.5, 32.8, 16.4};
    std::array<std::int16_t, 7> w{};
    if (asleep()) return w;
    const std::uint8_t pm2 = banks_[0][0x07];
    for (std::size_t i = 0; i < 3; ++i) {
      if ((pm2 & 0x38U) == 0) w[i] = lsb(acc_g_[i] * 16384.0 / double(1U << accel_fs()));
      if ((pm2 & 0x07U) == 0) w[3 + i] = lsb(gyr_dps_[i] * kGyroLsb[gyro_fs()]);
    }
    w[6] = lsb((temp_c_ - 21.0) * 333.87);
    return w;
  }
  static std::int16_t lsb(double v) {
    const double r = std::round(v);
    return std::int16_t(r > 32767.0 ? 32767.0 : r < -32768.0 ? -32768.0 : r);
  }

  std::uint8_t address_;
  unsigned bank_ = 0;
  std::array<std::array<std::uint8_t, 128>, 4> banks_{};
  std::array<double, 3> acc_g_{}, gyr_dps_{};
  double temp_c_ = 25.0;
};

}  // namespace imulab::fw::test
