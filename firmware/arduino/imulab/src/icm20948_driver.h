// ICM-20948 driver of the imulab firmware (its own accelerometer and gyroscope; its AK09916 is in
// mag_driver.h), against the same abstract I²C bus as mpu6050_driver.h. It takes the protocol's
// MPU6050 codes (AFS_SEL, FS_SEL, DLPF_CFG, a rate in Hz) and gives the 14 data bytes in the MPU6050's
// layout, so the wire and the host stay as they are. C++11 without the standard library (avr-gcc 5.4,
// avr-libc).
//
// Register map: TDK InvenSense ICM-20948 datasheet DS-000189 rev 1.3, the register descriptions of
// user banks 0 and 2; sensitivities its tables 1 and 2; temperature the TEMP_OUT description.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "i2c_bus.h"

#include "mpu6050_driver.h"

namespace imulab {
namespace fw {
namespace icm {

static const uint8_t kRegBankSel = 0x7F;  // every bank: USER_BANK[5:4]
// User bank 0.
static const uint8_t kRegWhoAmI = 0x00;      // 0xEA
static const uint8_t kRegUserCtrl = 0x03;    // I2C_MST_EN bit 5
static const uint8_t kRegPwrMgmt1 = 0x06;    // DEVICE_RESET[7], SLEEP[6], LP_EN[5], TEMP_DIS[3], CLKSEL[2:0]
static const uint8_t kRegPwrMgmt2 = 0x07;    // DISABLE_ACCEL[5:3], DISABLE_GYRO[2:0]: 0 = all on
static const uint8_t kRegIntPinCfg = 0x0F;   // BYPASS_EN bit 1
static const uint8_t kRegAccelXoutH = 0x2D;  // 0x2D..0x3A: accel X/Y/Z, gyro X/Y/Z, temperature, big-endian
static const uint8_t kWhoAmIValue = 0xEA;
static const uint8_t kPwrMgmt1WakeAuto = 0x01;  // SLEEP = 0, CLKSEL = 1: the best clock available (PLL)
// User bank 2.
static const uint8_t kRegGyroSmplrtDiv = 0x00;    // gyro ODR = 1.125 kHz / (1 + div), 8 bits
static const uint8_t kRegGyroConfig1 = 0x01;      // GYRO_DLPFCFG[5:3], GYRO_FS_SEL[2:1], GYRO_FCHOICE[0]
static const uint8_t kRegOdrAlignEn = 0x09;       // 1: the ODRs restart aligned when a divider is written
static const uint8_t kRegAccelSmplrtDiv1 = 0x10;  // accel divider bits [11:8]
static const uint8_t kRegAccelSmplrtDiv2 = 0x11;  // accel divider bits [7:0]; ODR = 1.125 kHz / (1 + div)
static const uint8_t kRegAccelConfig = 0x14;      // ACCEL_DLPFCFG[5:3], ACCEL_FS_SEL[2:1], ACCEL_FCHOICE[0]
static const uint8_t kBank0 = 0x00, kBank2 = 0x20;
static const uint16_t kBaseRateHz = 1125;  // with FCHOICE = 1 (the DLPF on), which the driver always sets

}  // namespace icm

// The ICM-20948's DLPFCFG for the protocol's DLPF_CFG (the MPU6050's code, Register Map 4.3): the
// setting whose gyro 3-dB bandwidth is nearest the MPU6050's (MPU 256/188/98/42/20/10/5 Hz; ICM
// DLPFCFG 0..6 196.6/151.8/119.5/51.2/23.9/11.6/5.7 Hz, the accelerometer's 246/246/111.4/50.4/23.9/
// 11.5/5.7 Hz): 0 and 1 → 0, the others the same number. The DLPF stays on (FCHOICE = 1) so that
// the dividers work.
inline uint8_t icm_dlpfcfg_for(uint8_t dlpf_cfg) { return dlpf_cfg <= 1 ? 0 : dlpf_cfg; }

// The divider whose rate 1125 Hz / (1 + div) is nearest `rate_hz` (1..1125), 0..255.
inline uint8_t icm_div_for(uint16_t rate_hz) {
  if (rate_hz == 0) return 255;
  uint32_t d = icm::kBaseRateHz / rate_hz;  // base/d ≥ rate > base/(d + 1)
  if (d == 0) d = 1;
  // Below the midpoint of base/d and base/(d+1), base/(d+1) is nearer: 2 r d (d+1) < base (2d+1).
  if (2UL * rate_hz * d * (d + 1U) < static_cast<uint32_t>(icm::kBaseRateHz) * (2U * d + 1U)) ++d;
  if (d > 256) d = 256;
  return static_cast<uint8_t>(d - 1U);
}

// The ICM's TEMP_OUT as the MPU6050's count for the same temperature, so that the host's one
// decoding (TEMP/340 + 36.53 °C) holds: ICM T = TEMP_OUT/333.87 + 21 °C (RoomTemp_Offset 0), so
// MPU = (T − 36.53) · 340 = (34000 · TEMP_OUT − 15.53 · 340 · 33387) / 33387, rounded. The 0.4 dropped
// from the constant is 10⁻⁵ count. Below −59.9 °C the MPU6050's count saturates (the ICM works from
// −40 °C).
inline int16_t icm_temp_as_mpu6050(int16_t raw) {
  const int32_t num = static_cast<int32_t>(34000L), den = static_cast<int32_t>(33387L);
  const int32_t n = num * static_cast<int32_t>(raw) - static_cast<int32_t>(176290037L);
  const int32_t m = n >= 0 ? (n + den / 2) / den : (n - den / 2) / den;
  return static_cast<int16_t>(m > 32767 ? 32767 : m < -32768 ? -32768 : m);
}

template <typename Bus>
class Icm20948Driver {
 public:
  explicit Icm20948Driver(Bus& bus) : bus_(bus), config_(default_config()), div_(0), errors_(0) {}

  // Probes `config.address` (REG_BANK_SEL = 0, then WHO_AM_I): false when no ICM-20948 answers, with
  // nothing else written and no error counted. Found, it wakes the chip on the auto-selected clock,
  // turns all sensors on and writes dividers, DLPF and ranges (configured() tells whether that
  // worked). Between calls the chip is left in bank 0, where the data and the bypass registers are.
  bool begin(const Mpu6050Config& config) {
    config_ = config;
    configured_ = false;
    uint8_t id = 0;
    if (!bus_.write_reg(config_.address, icm::kRegBankSel, icm::kBank0) ||
        !bus_.read_regs(config_.address, icm::kRegWhoAmI, &id, 1) || id != icm::kWhoAmIValue)
      return false;
    configured_ =
        write(icm::kRegPwrMgmt1, icm::kPwrMgmt1WakeAuto) && write(icm::kRegPwrMgmt2, 0x00) && apply();
    return true;
  }

  // As Mpu6050Driver's: validate, write, then change config(). The rate goes up to 1125 Hz whatever
  // the DLPF, which therefore leaves the divider alone.
  bool set_rate(uint16_t rate_hz) {
    if (rate_hz == 0 || rate_hz > icm::kBaseRateHz) return false;
    const uint8_t div = icm_div_for(rate_hz);
    if (!in_bank2(icm::kRegGyroSmplrtDiv, div, icm::kRegAccelSmplrtDiv2, div)) return false;
    config_.rate_hz = rate_hz, div_ = div;
    return true;
  }
  bool set_ranges(uint8_t accel_fs, uint8_t gyro_fs) {
    if (accel_fs > 3 || gyro_fs > 3) return false;
    const uint8_t dlpf = icm_dlpfcfg_for(config_.dlpf_cfg);
    if (!in_bank2(icm::kRegGyroConfig1, sensor_config(dlpf, gyro_fs), icm::kRegAccelConfig,
                  sensor_config(dlpf, accel_fs)))
      return false;
    config_.accel_fs = accel_fs, config_.gyro_fs = gyro_fs;
    return true;
  }
  bool set_dlpf(uint8_t dlpf_cfg) {
    if (dlpf_cfg > kMaxDlpfCfg) return false;
    const uint8_t dlpf = icm_dlpfcfg_for(dlpf_cfg);
    if (!in_bank2(icm::kRegGyroConfig1, sensor_config(dlpf, config_.gyro_fs), icm::kRegAccelConfig,
                  sensor_config(dlpf, config_.accel_fs)))
      return false;
    config_.dlpf_cfg = dlpf_cfg;
    return true;
  }

  // The 14 data bytes 0x2D..0x3A in one burst (the chip latches them for the transfer), reordered
  // into the MPU6050's layout: accel (6), temperature (2, as the MPU6050's count), gyro (6). The axes
  // are the datasheet's (11.1, "Orientation of axes of sensitivity"): the accelerometer's and
  // the gyroscope's are the same right-handed frame, as on the MPU6050.
  bool read_sample(uint8_t* out14) {
    uint8_t d[kDataBytes];
    if (!read(icm::kRegAccelXoutH, d, kDataBytes)) return false;
    for (uint8_t i = 0; i < 6; ++i) out14[i] = d[i], out14[8 + i] = d[6 + i];
    const uint16_t t = static_cast<uint16_t>(icm_temp_as_mpu6050(data_word(d, 6)));
    out14[6] = static_cast<uint8_t>(t >> 8), out14[7] = static_cast<uint8_t>(t & 0xFFU);
    return true;
  }

  const Mpu6050Config& config() const { return config_; }
  bool configured() const { return configured_; }
  uint8_t who_am_i() const { return icm::kWhoAmIValue; }
  uint8_t smplrt_div() const { return div_; }
  uint32_t rate_mhz() const {
    return static_cast<uint32_t>(static_cast<uint32_t>(icm::kBaseRateHz) * 1000UL / (1UL + div_));
  }
  uint32_t i2c_errors() const { return errors_; }

 private:
  static uint8_t sensor_config(uint8_t dlpfcfg, uint8_t fs) {
    return static_cast<uint8_t>(((dlpfcfg & 0x07) << 3) | ((fs & 0x03) << 1) | 0x01);  // FCHOICE = 1
  }
  // Two writes in bank 2, then back to bank 0 even when one failed.
  bool in_bank2(uint8_t r1, uint8_t v1, uint8_t r2, uint8_t v2) {
    const bool ok = write(icm::kRegBankSel, icm::kBank2) && write(r1, v1) && write(r2, v2);
    return write(icm::kRegBankSel, icm::kBank0) && ok;
  }
  bool apply() {
    if (config_.rate_hz > icm::kBaseRateHz) config_.rate_hz = icm::kBaseRateHz;
    div_ = icm_div_for(config_.rate_hz);
    const uint8_t dlpf = icm_dlpfcfg_for(config_.dlpf_cfg > kMaxDlpfCfg ? 0 : config_.dlpf_cfg);
    // ODR_ALIGN_EN before the dividers: writing a divider then restarts both ODRs together.
    const bool ok = write(icm::kRegBankSel, icm::kBank2) && write(icm::kRegOdrAlignEn, 0x01) &&
                    write(icm::kRegGyroSmplrtDiv, div_) && write(icm::kRegAccelSmplrtDiv1, 0x00) &&
                    write(icm::kRegAccelSmplrtDiv2, div_) &&
                    write(icm::kRegGyroConfig1, sensor_config(dlpf, config_.gyro_fs)) &&
                    write(icm::kRegAccelConfig, sensor_config(dlpf, config_.accel_fs));
    return write(icm::kRegBankSel, icm::kBank0) && ok;
  }
  bool write(uint8_t reg, uint8_t v) { return counted_write(bus_, config_.address, reg, v, errors_); }
  bool read(uint8_t reg, uint8_t* out, uint8_t n) {
    return counted_read(bus_, config_.address, reg, out, n, errors_);
  }

  Bus& bus_;
  Mpu6050Config config_;
  uint8_t div_;
  uint32_t errors_;
  bool configured_ = false;
};

}  // namespace fw
}  // namespace imulab
