// MPU6050 scales, conversions and register map against the datasheet (Product Specification rev 3.4,
// Register Map rev 4.2) and the thesis' own resolution figures (docs/thesis.md).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

#include "imulab/core/mpu6050.hpp"

namespace imulab::mpu6050 {
namespace {

TEST(Mpu6050, SensitivitiesMatchDatasheetTables) {
  // Product Specification table 6.1 (gyro FS_SEL 0..3) and 6.2 (accel AFS_SEL 0..3).
  const std::array<double, 4> gyro{131.0, 65.5, 32.8, 16.4};           // LSB/(°/s)
  const std::array<double, 4> accel{16384.0, 8192.0, 4096.0, 2048.0};  // LSB/g
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(gyro_sensitivity_lsb_per_dps(kGyroRanges[i]), gyro[i]);
    EXPECT_DOUBLE_EQ(accel_sensitivity_lsb_per_g(kAccelRanges[i]), accel[i]);
  }
  EXPECT_DOUBLE_EQ(full_scale_dps(GyroRange::Dps2000), 2000.0);
  EXPECT_DOUBLE_EQ(full_scale_g(AccelRange::G16), 16.0);
  EXPECT_EQ(gyro_config_value(GyroRange::Dps1000), 0x10);  // FS_SEL in bits 4:3
  EXPECT_EQ(accel_config_value(AccelRange::G16), 0x18);
}

TEST(Mpu6050, ThesisResolutionFigures) {
  // The thesis divides the full range by 2¹⁵ with g = 9.81: accel 2·9.81/2¹⁵ = 598.755 µ(m/s²)/LSB,
  // printed as 598.75 (truncated to 5 digits, so within 0.01 of it); gyro 250/2¹⁵ = 7.629 m(°/s)/LSB.
  const double accel_res_umps2 = 2.0 * 9.81 / 32768.0 * 1e6;
  EXPECT_NEAR(accel_res_umps2, 598.75, 0.01);
  const double gyro_res_mdps = 250.0 / 32768.0 * 1e3;
  EXPECT_NEAR(gyro_res_mdps, 7.629, 0.0005);
  // The library uses the datasheet's sensitivity (16384 LSB/g exactly, same as 2¹⁵/2) and standard
  // gravity 9.80665: one LSB is 9.80665/16384 = 598.55 µ(m/s²), the thesis' figure × 9.80665/9.81.
  EXPECT_NEAR(accel_lsb_to_mps2(1.0, AccelRange::G2) * 1e6, accel_res_umps2 * 9.80665 / 9.81, 1e-9);
  // For the gyro the datasheet's 131 LSB/(°/s) is 32768/250 = 131.072 rounded: one LSB is 1/131 °/s
  // = 7.634 m°/s, 0.055 % coarser than the thesis' 250/2¹⁵.
  EXPECT_NEAR(gyro_lsb_to_radps(1.0, GyroRange::Dps250) * 180.0 / std::numbers::pi * 1e3, 1e3 / 131.0, 1e-12);
  // Earth rate 7.292115·10⁻⁵ rad/s = 4.178 m°/s is below one gyro LSB (docs/thesis.md).
  EXPECT_LT(7.292115e-5, gyro_lsb_to_radps(1.0, GyroRange::Dps250));
}

TEST(Mpu6050, TemperatureFormula) {
  // Register Map 4.18: T = TEMP_OUT/340 + 36.53 °C.
  EXPECT_DOUBLE_EQ(temperature_lsb_to_c(0.0), 36.53);
  EXPECT_NEAR(temperature_lsb_to_c(-340.0 * (36.53 - 25.0)), 25.0, 1e-12);
  EXPECT_NEAR(temperature_lsb_to_c(340.0), 37.53, 1e-12);
  EXPECT_EQ(temperature_c_to_lsb(36.53), 0);
  EXPECT_EQ(temperature_c_to_lsb(25.0), -3920);  // −3920.2 rounded to nearest
}

TEST(Mpu6050, LsbSiRoundTripWithinHalfLsb) {
  // Every raw word of every range: LSB → SI → LSB must return the word (the conversion is exact to
  // far below half an LSB, and the rounding picks the nearest word).
  for (const GyroRange r : kGyroRanges) {
    for (int w = -32768; w <= 32767; ++w) {
      ASSERT_EQ(gyro_radps_to_lsb(gyro_lsb_to_radps(w, r), r), w) << int(r);
    }
  }
  for (const AccelRange r : kAccelRanges) {
    for (int w = -32768; w <= 32767; ++w) {
      ASSERT_EQ(accel_mps2_to_lsb(accel_lsb_to_mps2(w, r), r), w) << int(r);
    }
  }
  // SI → LSB → SI: within half an LSB (plus double rounding, 1e-12 relative).
  for (const AccelRange r : kAccelRanges) {
    const double lsb = accel_lsb_to_mps2(1.0, r);
    for (double v = -full_scale_g(r) * 9.0; v < full_scale_g(r) * 9.0; v += 0.0137) {
      ASSERT_LE(std::fabs(accel_lsb_to_mps2(accel_mps2_to_lsb(v, r), r) - v), 0.5 * lsb * (1 + 1e-12)) << v;
    }
  }
  for (const GyroRange r : kGyroRanges) {
    const double lsb = gyro_lsb_to_radps(1.0, r);
    for (double v = -4.0; v < 4.0; v += 0.00071) {
      ASSERT_LE(std::fabs(gyro_lsb_to_radps(gyro_radps_to_lsb(v, r), r) - v), 0.5 * lsb * (1 + 1e-12)) << v;
    }
  }
}

TEST(Mpu6050, SaturatesAtInt16Limits) {
  EXPECT_EQ(accel_mps2_to_lsb(3.0 * 9.80665, AccelRange::G2), 32767);  // 3 g on a ±2 g range
  EXPECT_EQ(accel_mps2_to_lsb(-3.0 * 9.80665, AccelRange::G2), -32768);
  EXPECT_EQ(gyro_radps_to_lsb(1e9, GyroRange::Dps2000), 32767);
  EXPECT_EQ(gyro_radps_to_lsb(-std::numeric_limits<double>::infinity(), GyroRange::Dps250), -32768);
  EXPECT_EQ(saturate_to_int16(32766.4), 32766);
  EXPECT_EQ(saturate_to_int16(32766.5), 32767);
  EXPECT_EQ(saturate_to_int16(-32767.5), -32768);
  EXPECT_EQ(saturate_to_int16(-0.5), -1);  // half away from zero
  EXPECT_EQ(saturate_to_int16(0.49), 0);
  // NaN has no ADC word; the header maps it to 0 (documented there) instead of the UB of a cast.
  EXPECT_EQ(saturate_to_int16(std::numeric_limits<double>::quiet_NaN()), 0);
  EXPECT_TRUE(at_full_scale(32767));
  EXPECT_TRUE(at_full_scale(-32768));
  EXPECT_FALSE(at_full_scale(-32767));
}

TEST(Mpu6050, DecodeDataBytesBigEndian) {
  // ACCEL_X = 0x0102, Y = −2 (0xFFFE), Z = 16384 (0x4000), TEMP = −3920 (0xF0B0),
  // GYRO_X = 131 (0x0083), Y = −32768 (0x8000), Z = 32767 (0x7FFF).
  const std::array<std::uint8_t, kDataBytes> b{0x01, 0x02, 0xFF, 0xFE, 0x40, 0x00, 0xF0,
                                               0xB0, 0x00, 0x83, 0x80, 0x00, 0x7F, 0xFF};
  const RawWords w = decode_data_bytes(b);
  EXPECT_EQ(w.acc[0], 0x0102);
  EXPECT_EQ(w.acc[1], -2);
  EXPECT_EQ(w.acc[2], 16384);
  EXPECT_EQ(w.temp, -3920);
  EXPECT_EQ(w.gyr[0], 131);
  EXPECT_EQ(w.gyr[1], -32768);
  EXPECT_EQ(w.gyr[2], 32767);
  const auto sd = to_si<double>(w, AccelRange::G2, GyroRange::Dps250);
  EXPECT_NEAR(sd.acc_sensor_mps2.z(), imulab::earth::kStandardGravity_mps2, 1e-12);
  EXPECT_NEAR(sd.gyr_sensor_radps.x(), std::numbers::pi / 180.0, 1e-15);
  EXPECT_NEAR(sd.temperature_c, 36.53 - 3920.0 / 340.0, 1e-12);
  const auto sf = to_si<float>(w, AccelRange::G2, GyroRange::Dps250);
  EXPECT_NEAR(sf.acc_sensor_mps2.z(), 9.80665F, 1e-6F);
}

TEST(Mpu6050, RegisterMap) {
  // The 14 data registers 0x3B..0x48, in order ACCEL_XOUT_H .. GYRO_ZOUT_L.
  const std::array<std::uint8_t, 14> data{
      reg::kAccelXoutH, reg::kAccelXoutL, reg::kAccelYoutH, reg::kAccelYoutL, reg::kAccelZoutH,
      reg::kAccelZoutL, reg::kTempOutH,   reg::kTempOutL,   reg::kGyroXoutH,  reg::kGyroXoutL,
      reg::kGyroYoutH,  reg::kGyroYoutL,  reg::kGyroZoutH,  reg::kGyroZoutL};
  for (std::size_t i = 0; i < data.size(); ++i) EXPECT_EQ(data[i], 0x3B + i);
  EXPECT_EQ(reg::kGyroZoutL, 0x48);
  EXPECT_EQ(kDataBytes, 14U);
  EXPECT_EQ(reg::kWhoAmI, 0x75);
  EXPECT_EQ(kWhoAmIValue, 0x68);
  EXPECT_EQ(reg::kPwrMgmt1, 0x6B);
  EXPECT_EQ(reg::kSmplrtDiv, 0x19);
  EXPECT_EQ(reg::kConfig, 0x1A);
  EXPECT_EQ(reg::kGyroConfig, 0x1B);
  EXPECT_EQ(reg::kAccelConfig, 0x1C);
  EXPECT_EQ(kI2cAddressAd0Low, 0x68);
  EXPECT_EQ(kI2cAddressAd0High, 0x69);
}

TEST(Mpu6050, SampleRate) {
  // Register Map 4.2: rate = gyro output rate / (1 + SMPLRT_DIV); 1 kHz with the DLPF on, 8 kHz off.
  EXPECT_DOUBLE_EQ(sample_rate_hz(3, 4), 200.0);
  EXPECT_DOUBLE_EQ(sample_rate_hz(0, 7), 1000.0);
  EXPECT_DOUBLE_EQ(sample_rate_hz(6, 0), 1000.0);
  EXPECT_DOUBLE_EQ(sample_rate_hz(0, 0), 8000.0);
}

}  // namespace
}  // namespace imulab::mpu6050
