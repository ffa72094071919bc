// MPU6050 driver of the imulab firmware, written against the abstract I²C bus of i2c_bus.h so that the
// same lines run on the Arduino's Wire library and, in the host tests, against a register-level fake of
// the chip (tests/firmware/). C++11 without the standard library, because avr-gcc 5.4 with avr-libc has
// none.
// Register map: InvenSense MPU-6000/6050 Register Map and Descriptions rev 4.2 (the full map with
// sensitivities is core/include/imulab/core/mpu6050.hpp, which is C++20 and so not usable here).
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "i2c_bus.h"

namespace imulab {
namespace fw {

static const uint8_t kRegSmplrtDiv = 0x19;    // 4.2: sample rate = gyro output rate / (1 + SMPLRT_DIV)
static const uint8_t kRegConfig = 0x1A;       // 4.3: EXT_SYNC_SET[5:3], DLPF_CFG[2:0]
static const uint8_t kRegGyroConfig = 0x1B;   // 4.4: FS_SEL[4:3]
static const uint8_t kRegAccelConfig = 0x1C;  // 4.5: AFS_SEL[4:3]
static const uint8_t kRegAccelXoutH = 0x3B;   // 4.17-4.19: first of the 14 data bytes 0x3B..0x48
static const uint8_t kRegPwrMgmt1 = 0x6B;     // 4.28: DEVICE_RESET[7], SLEEP[6], CLKSEL[2:0]
static const uint8_t kRegWhoAmI = 0x75;       // 4.32: 0x68 on genuine parts
static const uint8_t kWhoAmIGenuine = 0x68;
static const uint8_t kPwrMgmt1WakePll =
    0x01;  // SLEEP = 0, CLKSEL = 1: PLL on the X gyro (4.28 recommends it)
static const uint8_t kDataBytes = 14;
static const uint8_t kMaxDlpfCfg = 6;  // 7 is reserved

// What the chip answered to WHO_AM_I. Clones (MPU6500-family dies and copies sold as MPU6050) answer
// 0x70, 0x72 or 0x98 and stream the same registers, so the firmware warns (device-info flag 0x04,
// WHO_AM_I in the info frame) and goes on instead of refusing them.
enum IdKind { kIdGenuine = 0, kIdKnownClone = 1, kIdUnknown = 2, kIdNoDevice = 3 };

inline IdKind classify_who_am_i(uint8_t id) {
  if (id == kWhoAmIGenuine) return kIdGenuine;
  if (id == 0x70 || id == 0x72 || id == 0x98) return kIdKnownClone;
  if (id == 0x00 || id == 0xFF) return kIdNoDevice;  // floating or shorted SDA reads as all 0 or all 1
  return kIdUnknown;
}

struct Mpu6050Config {
  uint8_t address;   // 0x68 with AD0 low, 0x69 with AD0 high
  uint8_t accel_fs;  // AFS_SEL 0..3: ±2/4/8/16 g
  uint8_t gyro_fs;   // FS_SEL 0..3: ±250/500/1000/2000 °/s
  uint8_t dlpf_cfg;  // DLPF_CFG 0..6 (3: 44 Hz accel / 42 Hz gyro bandwidth)
  uint16_t rate_hz;  // Hz, the wanted output data rate; the chip gets the nearest gyro_rate/(1+div)
};

inline Mpu6050Config default_config() {
  Mpu6050Config c;
  c.address = 0x68, c.accel_fs = 0, c.gyro_fs = 0, c.dlpf_cfg = 3, c.rate_hz = 200;
  return c;
}

// Gyroscope output rate that SMPLRT_DIV divides, Hz: 8 kHz with the DLPF off (DLPF_CFG 0), else 1 kHz.
inline uint16_t gyro_output_rate_hz(uint8_t dlpf_cfg) { return dlpf_cfg == 0 ? 8000 : 1000; }

// SMPLRT_DIV for a wanted rate: rate = base / (1 + div), rounded to the nearest divider, 0..255.
inline uint8_t smplrt_div_for(uint16_t rate_hz, uint8_t dlpf_cfg) {
  const uint32_t base = gyro_output_rate_hz(dlpf_cfg);
  if (rate_hz == 0) return 255;
  uint32_t div = (base + rate_hz / 2U) / rate_hz;  // = 1 + SMPLRT_DIV
  if (div < 1) div = 1;
  if (div > 256) div = 256;
  return static_cast<uint8_t>(div - 1U);
}

// The output rate the chip gives for a divider, mHz (the unit of the device-info frame).
inline uint32_t rate_mhz_for(uint8_t div, uint8_t dlpf_cfg) {
  return static_cast<uint32_t>(static_cast<uint32_t>(gyro_output_rate_hz(dlpf_cfg)) * 1000UL / (1UL + div));
}

// One big-endian register word of the burst read (ACCEL_XOUT_H first).
inline int16_t data_word(const uint8_t* bytes, uint8_t i) {
  return static_cast<int16_t>(
      static_cast<uint16_t>((static_cast<uint16_t>(bytes[2 * i]) << 8) | bytes[2 * i + 1]));
}

template <typename Bus>
class Mpu6050Driver {
 public:
  explicit Mpu6050Driver(Bus& bus)
      : bus_(bus), config_(default_config()), who_am_i_(0), div_(0), errors_(0) {}

  // Reads WHO_AM_I, wakes the chip on the PLL clock and writes DLPF, divider and ranges. Returns how
  // the chip identified itself; only kIdNoDevice (no ACK, or 0x00/0xFF) or a failed write means the
  // chip is not configured (configured() tells).
  IdKind begin(const Mpu6050Config& config) {
    config_ = config;
    configured_ = false;
    uint8_t id = 0;
    if (!read(kRegWhoAmI, &id, 1)) return kIdNoDevice;
    return begin_with_id(config, id);
  }
  // begin() for a caller that has read WHO_AM_I (`id`) itself: the rest of begin(), the same writes.
  IdKind begin_with_id(const Mpu6050Config& config, uint8_t id) {
    config_ = config;
    configured_ = false;
    who_am_i_ = id;
    const IdKind kind = classify_who_am_i(id);
    if (kind == kIdNoDevice) return kind;
    if (!write(kRegPwrMgmt1, kPwrMgmt1WakePll)) return kind;
    configured_ = apply();
    return kind;
  }

  // Setters: each validates, writes the registers it affects and changes config() only when the
  // writes succeeded, so config() always says what the chip was last told. False on a bad argument
  // (nothing written) or a bus error (counted in i2c_errors()).
  bool set_rate(uint16_t rate_hz) {
    if (rate_hz == 0 || rate_hz > gyro_output_rate_hz(config_.dlpf_cfg)) return false;
    const uint8_t div = smplrt_div_for(rate_hz, config_.dlpf_cfg);
    if (!write(kRegSmplrtDiv, div)) return false;
    config_.rate_hz = rate_hz, div_ = div;
    return true;
  }
  bool set_ranges(uint8_t accel_fs, uint8_t gyro_fs) {
    if (accel_fs > 3 || gyro_fs > 3) return false;
    if (!write(kRegAccelConfig, static_cast<uint8_t>(accel_fs << 3)) ||
        !write(kRegGyroConfig, static_cast<uint8_t>(gyro_fs << 3)))
      return false;
    config_.accel_fs = accel_fs, config_.gyro_fs = gyro_fs;
    return true;
  }
  // The DLPF also sets the rate the divider divides (8 kHz off, 1 kHz on), so the divider is
  // re-derived to keep the output rate as close to rate_hz as the new base allows.
  bool set_dlpf(uint8_t dlpf_cfg) {
    if (dlpf_cfg > kMaxDlpfCfg) return false;
    uint16_t rate = config_.rate_hz;
    if (rate > gyro_output_rate_hz(dlpf_cfg)) rate = gyro_output_rate_hz(dlpf_cfg);
    const uint8_t div = smplrt_div_for(rate, dlpf_cfg);
    if (!write(kRegConfig, dlpf_cfg) || !write(kRegSmplrtDiv, div)) return false;
    config_.dlpf_cfg = dlpf_cfg, config_.rate_hz = rate, div_ = div;
    return true;
  }

  // Burst-reads the 14 data bytes 0x3B..0x48 (accel, temperature, gyro; big-endian words) in one
  // transfer, so the seven words come from the same sample (Register Map 4.17: the chip latches them).
  bool read_sample(uint8_t* out14) { return read(kRegAccelXoutH, out14, kDataBytes); }

  const Mpu6050Config& config() const { return config_; }
  bool configured() const { return configured_; }
  uint8_t who_am_i() const { return who_am_i_; }
  uint8_t smplrt_div() const { return div_; }
  uint32_t rate_mhz() const { return rate_mhz_for(div_, config_.dlpf_cfg); }
  uint32_t i2c_errors() const { return errors_; }  // failed transfers since power-up

 private:
  bool apply() {
    div_ = smplrt_div_for(config_.rate_hz, config_.dlpf_cfg);
    return write(kRegConfig, static_cast<uint8_t>(config_.dlpf_cfg & 0x07)) && write(kRegSmplrtDiv, div_) &&
           write(kRegGyroConfig, static_cast<uint8_t>((config_.gyro_fs & 0x03) << 3)) &&
           write(kRegAccelConfig, static_cast<uint8_t>((config_.accel_fs & 0x03) << 3));
  }
  bool write(uint8_t reg, uint8_t v) { return counted_write(bus_, config_.address, reg, v, errors_); }
  bool read(uint8_t reg, uint8_t* out, uint8_t n) {
    return counted_read(bus_, config_.address, reg, out, n, errors_);
  }

  Bus& bus_;
  Mpu6050Config config_;
  uint8_t who_am_i_;
  uint8_t div_;
  uint32_t errors_;
  bool configured_ = false;
};

}  // namespace fw
}  // namespace imulab
