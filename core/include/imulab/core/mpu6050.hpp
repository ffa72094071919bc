// InvenSense MPU-6000/6050: full-scale ranges, sensitivities, LSB <-> SI, temperature formula and the
// register map. Sources: MPU-6000/MPU-6050 Product Specification rev 3.4 (tables 6.1, 6.2) and
// Register Map and Descriptions rev 4.2 (sections 4.3-4.6, 4.17-4.19, 4.28, 4.32).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <span>

#include "imulab/core/earth.hpp"
#include "imulab/core/imu_sample.hpp"

namespace imulab::mpu6050 {

inline constexpr std::uint8_t kI2cAddressAd0Low = 0x68;
inline constexpr std::uint8_t kI2cAddressAd0High = 0x69;
inline constexpr std::uint8_t kWhoAmIValue = 0x68;  // genuine parts; clones answer 0x70, 0x72, 0x98

// Register addresses (Register Map rev 4.2).
namespace reg {
inline constexpr std::uint8_t kSelfTestX = 0x0D;
inline constexpr std::uint8_t kSelfTestY = 0x0E;
inline constexpr std::uint8_t kSelfTestZ = 0x0F;
inline constexpr std::uint8_t kSelfTestA = 0x10;
inline constexpr std::uint8_t kSmplrtDiv = 0x19;
inline constexpr std::uint8_t kConfig = 0x1A;       // EXT_SYNC_SET[5:3], DLPF_CFG[2:0]
inline constexpr std::uint8_t kGyroConfig = 0x1B;   // XG_ST..ZG_ST[7:5], FS_SEL[4:3]
inline constexpr std::uint8_t kAccelConfig = 0x1C;  // XA_ST..ZA_ST[7:5], AFS_SEL[4:3]
inline constexpr std::uint8_t kFifoEn = 0x23;
inline constexpr std::uint8_t kI2cMstCtrl = 0x24;
inline constexpr std::uint8_t kIntPinCfg = 0x37;
inline constexpr std::uint8_t kIntEnable = 0x38;
inline constexpr std::uint8_t kIntStatus = 0x3A;
inline constexpr std::uint8_t kAccelXoutH = 0x3B;  // first of the 14 data bytes 0x3B..0x48
inline constexpr std::uint8_t kAccelXoutL = 0x3C;
inline constexpr std::uint8_t kAccelYoutH = 0x3D;
inline constexpr std::uint8_t kAccelYoutL = 0x3E;
inline constexpr std::uint8_t kAccelZoutH = 0x3F;
inline constexpr std::uint8_t kAccelZoutL = 0x40;
inline constexpr std::uint8_t kTempOutH = 0x41;
inline constexpr std::uint8_t kTempOutL = 0x42;
inline constexpr std::uint8_t kGyroXoutH = 0x43;
inline constexpr std::uint8_t kGyroXoutL = 0x44;
inline constexpr std::uint8_t kGyroYoutH = 0x45;
inline constexpr std::uint8_t kGyroYoutL = 0x46;
inline constexpr std::uint8_t kGyroZoutH = 0x47;
inline constexpr std::uint8_t kGyroZoutL = 0x48;
inline constexpr std::uint8_t kSignalPathReset = 0x68;
inline constexpr std::uint8_t kUserCtrl = 0x6A;
inline constexpr std::uint8_t kPwrMgmt1 = 0x6B;  // DEVICE_RESET[7], SLEEP[6], CLKSEL[2:0]
inline constexpr std::uint8_t kPwrMgmt2 = 0x6C;
inline constexpr std::uint8_t kFifoCountH = 0x72;
inline constexpr std::uint8_t kFifoCountL = 0x73;
inline constexpr std::uint8_t kFifoRW = 0x74;
inline constexpr std::uint8_t kWhoAmI = 0x75;
}  // namespace reg

inline constexpr std::uint8_t kPwrMgmt1ClockPllGyroX = 0x01;  // CLKSEL = 1: PLL with X gyro reference
inline constexpr std::size_t kDataBytes = 14;                 // 0x3B..0x48: 7 big-endian int16 words

// Gyroscope full-scale range, FS_SEL in GYRO_CONFIG[4:3].
enum class GyroRange : std::uint8_t { Dps250 = 0, Dps500 = 1, Dps1000 = 2, Dps2000 = 3 };
// Accelerometer full-scale range, AFS_SEL in ACCEL_CONFIG[4:3].
enum class AccelRange : std::uint8_t { G2 = 0, G4 = 1, G8 = 2, G16 = 3 };

inline constexpr std::array<GyroRange, 4> kGyroRanges{GyroRange::Dps250, GyroRange::Dps500,
                                                      GyroRange::Dps1000, GyroRange::Dps2000};
inline constexpr std::array<AccelRange, 4> kAccelRanges{AccelRange::G2, AccelRange::G4, AccelRange::G8,
                                                        AccelRange::G16};

// Full scale in °/s (250, 500, 1000, 2000).
constexpr double full_scale_dps(GyroRange r) { return 250.0 * double(1U << unsigned(r)); }
// Full scale in g (2, 4, 8, 16).
constexpr double full_scale_g(AccelRange r) { return 2.0 * double(1U << unsigned(r)); }

// Sensitivity in LSB/(°/s) as the datasheet tables it: 131, 65.5, 32.8, 16.4. The datasheet rounds
// 32768/1000 = 32.768 and 32768/2000 = 16.384 to one decimal; the silicon follows the printed figure.
constexpr double gyro_sensitivity_lsb_per_dps(GyroRange r) {
  constexpr std::array<double, 4> table{131.0, 65.5, 32.8, 16.4};
  return table[std::size_t(r)];
}
// Sensitivity in LSB/g: 16384, 8192, 4096, 2048.
constexpr double accel_sensitivity_lsb_per_g(AccelRange r) { return 16384.0 / double(1U << unsigned(r)); }

// Register value for GYRO_CONFIG / ACCEL_CONFIG selecting a range (self-test bits cleared).
constexpr std::uint8_t gyro_config_value(GyroRange r) { return std::uint8_t(unsigned(r) << 3U); }
constexpr std::uint8_t accel_config_value(AccelRange r) { return std::uint8_t(unsigned(r) << 3U); }

constexpr double gyro_lsb_to_radps(double lsb, GyroRange r) {
  return lsb / gyro_sensitivity_lsb_per_dps(r) * (std::numbers::pi / 180.0);
}
constexpr double accel_lsb_to_mps2(double lsb, AccelRange r) {
  return lsb / accel_sensitivity_lsb_per_g(r) * earth::kStandardGravity_mps2;
}

// Die temperature, Product Specification table 6.2 / Register Map 4.18: TEMP_OUT/340 + 36.53 °C.
constexpr double temperature_lsb_to_c(double lsb) { return lsb / 340.0 + 36.53; }

// Nearest raw word for an SI value, saturating at the int16 limits as the ADC does.
constexpr std::int16_t saturate_to_int16(double lsb) {
  const double r = lsb < 0.0 ? lsb - 0.5 : lsb + 0.5;  // round half away from zero
  if (!(r > -32768.0)) return lsb != lsb ? std::int16_t{0} : std::int16_t{-32768};  // NaN maps to 0
  if (r >= 32767.0) return std::int16_t{32767};
  return std::int16_t(r);
}
constexpr std::int16_t gyro_radps_to_lsb(double radps, GyroRange r) {
  return saturate_to_int16(radps * (180.0 / std::numbers::pi) * gyro_sensitivity_lsb_per_dps(r));
}
constexpr std::int16_t accel_mps2_to_lsb(double mps2, AccelRange r) {
  return saturate_to_int16(mps2 / earth::kStandardGravity_mps2 * accel_sensitivity_lsb_per_g(r));
}
constexpr std::int16_t temperature_c_to_lsb(double c) { return saturate_to_int16((c - 36.53) * 340.0); }

// The 7 words of registers 0x3B..0x48, in register order.
struct RawWords {
  std::array<std::int16_t, 3> acc{};
  std::int16_t temp{0};
  std::array<std::int16_t, 3> gyr{};
};

// Decodes the 14 big-endian data bytes read from ACCEL_XOUT_H onwards.
constexpr RawWords decode_data_bytes(std::span<const std::uint8_t, kDataBytes> b) {
  auto word = [&](std::size_t i) { return std::int16_t(std::uint16_t((unsigned(b[i]) << 8U) | b[i + 1])); };
  return RawWords{{word(0), word(2), word(4)}, word(6), {word(8), word(10), word(12)}};
}

// True when a raw word sits at either end of the ADC range (the reading may be clipped).
constexpr bool at_full_scale(std::int16_t w) { return w == 32767 || w == -32768; }

// Raw words to an SI sample (time, sequence and device time are the caller's).
template <typename Scalar>
constexpr ImuSample<Scalar> to_si(const RawWords& raw, AccelRange ar, GyroRange gr) {
  ImuSample<Scalar> s{};
  for (int i = 0; i < 3; ++i) {
    s.acc_sensor_mps2[i] = Scalar(accel_lsb_to_mps2(raw.acc[std::size_t(i)], ar));
    s.gyr_sensor_radps[i] = Scalar(gyro_lsb_to_radps(raw.gyr[std::size_t(i)], gr));
  }
  s.temperature_c = Scalar(temperature_lsb_to_c(raw.temp));
  return s;
}

// Digital low-pass filter, DLPF_CFG in CONFIG[2:0] (Register Map 4.3).
struct DlpfSetting {
  double accel_bandwidth_hz;
  double accel_delay_ms;
  double gyro_bandwidth_hz;
  double gyro_delay_ms;
  double gyro_output_rate_hz;  // the rate SMPLRT_DIV divides
};
inline constexpr std::array<DlpfSetting, 7> kDlpf{{{260, 0.0, 256, 0.98, 8000},
                                                   {184, 2.0, 188, 1.9, 1000},
                                                   {94, 3.0, 98, 2.8, 1000},
                                                   {44, 4.9, 42, 4.8, 1000},
                                                   {21, 8.5, 20, 8.3, 1000},
                                                   {10, 13.8, 10, 13.4, 1000},
                                                   {5, 19.0, 5, 18.6, 1000}}};

// Sample rate = gyroscope output rate / (1 + SMPLRT_DIV) (Register Map 4.2).
constexpr double sample_rate_hz(std::uint8_t dlpf_cfg, std::uint8_t smplrt_div) {
  const double base = dlpf_cfg < kDlpf.size() ? kDlpf[dlpf_cfg].gyro_output_rate_hz : 8000.0;
  return base / (1.0 + double(smplrt_div));
}

}  // namespace imulab::mpu6050
