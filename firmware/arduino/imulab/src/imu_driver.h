// The IMU the board has, found at start by WHO_AM_I: an MPU6050 (or an MPU-family clone) through
// mpu6050_driver.h, or an ICM-20948 through icm20948_driver.h, at the configured address (0x68) and
// then at the other of 0x68/0x69. Both speak the protocol's MPU6050 codes and give the 14 data bytes
// in the MPU6050's layout, so the rest of the firmware does not know which it drives. C++11 without
// the standard library (avr-gcc 5.4, avr-libc).
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "icm20948_driver.h"
#include "mpu6050_driver.h"

namespace imulab {
namespace fw {

enum ImuChip { kImuNone = 0, kImuMpu6050 = 1, kImuIcm20948 = 2 };

// WHO_AM_I answers of the MPU family at 0x75 (MPU-6050 0x68; MPU-6500 0x70, MPU-9250 0x71, 0x72 and
// 0x98 sold as MPU6050s, MPU-9255 0x73): such a chip is driven as before, without a look for an ICM.
inline bool mpu_family_id(uint8_t id) {
  return id == kWhoAmIGenuine || (id >= 0x70 && id <= 0x73) || id == 0x98;
}

template <typename Bus>
class ImuDriver {
 public:
  explicit ImuDriver(Bus& bus) : bus_(bus), mpu_(bus), icm_(bus) {}

  // At each address: WHO_AM_I at 0x75; an MPU-family answer is an MPU, driven exactly as
  // Mpu6050Driver::begin does (this read is its read). Otherwise an ICM-20948 is looked for (bank 0,
  // WHO_AM_I 0xEA at 0x00: its 0x75 is reserved); failing that, another answer than 0x00/0xFF is an
  // unknown MPU clone, streamed with a warning as before. Nothing at either address: the
  // configured one's answer, as Mpu6050Driver::begin gives it (a NACK counted as an I²C error).
  IdKind begin(const Mpu6050Config& config) {
    chip_ = kImuNone;
    for (uint8_t k = 0; k < 2; ++k) {
      Mpu6050Config c = config;
      if (k == 1) {
        if (config.address != 0x68 && config.address != 0x69) break;
        c.address = static_cast<uint8_t>(config.address ^ 0x01);
      }
      uint8_t id = 0;
      const bool answered = bus_.read_regs(c.address, kRegWhoAmI, &id, 1);
      if (answered && mpu_family_id(id)) return mpu(c, id);
      if (icm_.begin(c)) {
        chip_ = kImuIcm20948;
        return kIdGenuine;
      }
      if (answered && classify_who_am_i(id) == kIdUnknown) return mpu(c, id);
    }
    return mpu_.begin(config);
  }

  bool set_rate(uint16_t rate_hz) { return icm() ? icm_.set_rate(rate_hz) : mpu_.set_rate(rate_hz); }
  bool set_ranges(uint8_t accel_fs, uint8_t gyro_fs) {
    return icm() ? icm_.set_ranges(accel_fs, gyro_fs) : mpu_.set_ranges(accel_fs, gyro_fs);
  }
  bool set_dlpf(uint8_t dlpf_cfg) { return icm() ? icm_.set_dlpf(dlpf_cfg) : mpu_.set_dlpf(dlpf_cfg); }
  // The 14 data bytes in the MPU6050's layout (accel, temperature, gyro; big-endian words).
  bool read_sample(uint8_t* out14) { return icm() ? icm_.read_sample(out14) : mpu_.read_sample(out14); }

  ImuChip chip() const { return chip_; }
  // The protocol's codes the chip was last told, with the address it was found at.
  const Mpu6050Config& config() const { return icm() ? icm_.config() : mpu_.config(); }
  bool configured() const { return icm() ? icm_.configured() : mpu_.configured(); }
  uint8_t who_am_i() const { return icm() ? icm_.who_am_i() : mpu_.who_am_i(); }
  // What an MPU-family chip answered at 0x75 (0x00 for the ICM), the magnetometer driver's cue for
  // which bypass to open (mag_driver.h).
  uint8_t mpu_who_am_i() const { return icm() ? 0x00 : mpu_.who_am_i(); }
  uint8_t smplrt_div() const { return icm() ? icm_.smplrt_div() : mpu_.smplrt_div(); }
  uint32_t rate_mhz() const { return icm() ? icm_.rate_mhz() : mpu_.rate_mhz(); }
  uint32_t i2c_errors() const { return mpu_.i2c_errors() + icm_.i2c_errors(); }

 private:
  bool icm() const { return chip_ == kImuIcm20948; }
  IdKind mpu(const Mpu6050Config& c, uint8_t id) {
    chip_ = kImuMpu6050;
    return mpu_.begin_with_id(c, id);
  }

  Bus& bus_;
  Mpu6050Driver<Bus> mpu_;
  Icm20948Driver<Bus> icm_;
  ImuChip chip_ = kImuNone;
};

}  // namespace fw
}  // namespace imulab
