// Magnetometer drivers of the imulab firmware: AK8963 (inside the MPU-9250, behind its I²C bypass),
// AK09916 (inside the ICM-20948, behind its bypass), HMC5883L and QMC5883L, against the same abstract
// I²C bus as mpu6050_driver.h (write_reg / read_regs). At start-up begin() opens the IMU's bypass,
// probes the chips' addresses and ID registers and configures the first one present; none is fine
// (a 6-D board). A reading comes out in the accelerometer's axes, as counts with the chip's µT per
// count, and readings the chip flags as overflowed are dropped and counted. C++11 without the
// standard library (avr-gcc 5.4, avr-libc).
//
// Register maps: AK8963 — MPU-9250 Register Map and Descriptions RM-MPU-9250A-00 rev 1.6, section 5 and
// the AK8963 datasheet; MPU-9250 INT_PIN_CFG/USER_CTRL — the same register map 4.15 and 4.23;
// AK09916 and ICM-20948 bank 0 — ICM-20948 datasheet DS-000189 rev 1.3, sections 8 and 13;
// HMC5883L — Honeywell HMC5883L datasheet (Form #900405 Rev E), register list and tables 1–9;
// QMC5883L — QST QMC5883L datasheet rev 1.0, section 9.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "i2c_bus.h"

#include "icm20948_driver.h"
#include "imulab/core/wire_codec.hpp"

namespace imulab {
namespace fw {
namespace mag {

// AK8963 (7-bit address 0x0C inside the MPU-9250).
static const uint8_t kAk8963Address = 0x0C;
static const uint8_t kAk8963Wia = 0x00;  // WIA: company id 0x48 (AKM)
static const uint8_t kAkmCompanyId = 0x48;
static const uint8_t kAk8963St1 = 0x02;    // ST1: DRDY[0], DOR[1]
static const uint8_t kAk8963Hxl = 0x03;    // HXL..HZH 0x03..0x08 little-endian, then ST2 0x09
static const uint8_t kAk8963Cntl1 = 0x0A;  // CNTL1: BIT[4] (1 = 16-bit output), MODE[3:0]
static const uint8_t kAk8963Asax = 0x10;   // ASAX..ASAZ 0x10..0x12, readable in fuse-ROM mode only
static const uint8_t kAk8963ModePowerDown = 0x00;
static const uint8_t kAk8963ModeFuseRom = 0x0F;
static const uint8_t kAk8963Continuous2_16bit = 0x16;  // continuous measurement mode 2 (100 Hz), 16-bit
// AK09916 (0x0C inside the ICM-20948).
static const uint8_t kAk09916Wia2 = 0x01;  // WIA2: device id 0x09 (WIA1 at 0x00 is AKM's 0x48)
static const uint8_t kAk09916DeviceId = 0x09;
static const uint8_t kAk09916St1 = 0x10;    // ST1: DRDY[0], DOR[1]
static const uint8_t kAk09916Hxl = 0x11;    // HXL..HZH 0x11..0x16 little-endian, TMPS 0x17, ST2 0x18
static const uint8_t kAk09916Cntl2 = 0x31;  // CNTL2: MODE[4:0]
static const uint8_t kAk09916ModePowerDown = 0x00;
static const uint8_t kAk09916Continuous4 = 0x08;  // continuous measurement mode 4: 100 Hz
static const uint8_t kAkSt1Drdy = 0x01;
static const uint8_t kAkSt2Hofl = 0x08;  // ST2 bit 3: magnetic sensor overflow, the data are not correct
// HMC5883L (0x1E).
static const uint8_t kHmc5883lAddress = 0x1E;
static const uint8_t kHmcConfigA = 0x00;          // MA[6:5] averaged samples, DO[4:2] output rate, MS[1:0]
static const uint8_t kHmcConfigB = 0x01;          // GN[7:5] gain
static const uint8_t kHmcMode = 0x02;             // MD[1:0]: 0 continuous
static const uint8_t kHmcDataXMsb = 0x03;         // X, Z, Y (in that order), big-endian, 0x03..0x08
static const uint8_t kHmcStatus = 0x09;           // RDY[0], LOCK[1]
static const uint8_t kHmcIdA = 0x0A;              // identification A, B, C: 'H', '4', '3'
static const uint8_t kHmcConfigA8Avg75Hz = 0x78;  // MA = 3 (8 samples averaged), DO = 6 (75 Hz), normal
static const uint8_t kHmcGain1090 = 0x20;         // GN = 1: ±1.3 Ga, 1090 LSB/Ga (table 9)
static const int16_t kHmcOverflow = -4096;        // a data register's value on ADC over/underflow
// QMC5883L (0x0D).
static const uint8_t kQmc5883lAddress = 0x0D;
static const uint8_t kQmcDataXLsb = 0x00;        // X, Y, Z little-endian 0x00..0x05
static const uint8_t kQmcStatus = 0x06;          // DRDY[0], OVL[1], DOR[2]
static const uint8_t kQmcControl1 = 0x09;        // OSR[7:6], RNG[5:4], ODR[3:2], MODE[1:0]
static const uint8_t kQmcSetResetPeriod = 0x0B;  // the datasheet asks for 0x01
static const uint8_t kQmcChipId = 0x0D;          // 0xFF
static const uint8_t kQmcChipIdValue = 0xFF;
static const uint8_t kQmcOsr512Rng8gOdr100Cont = 0x19;  // OSR 512, ±8 G (3000 LSB/G), 100 Hz, continuous
static const uint8_t kQmcDrdy = 0x01, kQmcOvl = 0x02;
// The IMUs whose bypass puts the magnetometer on the host's bus.
static const uint8_t kMpuIntPinCfg = 0x37;  // MPU-6050/9250: I2C_BYPASS_EN is bit 1
static const uint8_t kMpuUserCtrl = 0x6A;   // MPU-6050/9250: I2C_MST_EN is bit 5 (must be 0 for bypass)
// The ICM-20948's (bank 0): icm20948_driver.h.
static const uint8_t kBypassEn = 0x02;
static const uint8_t kI2cMstEn = 0x20;

}  // namespace mag

// The accelerometer's axis i is sign[i] times the chip's axis from[i].
struct MagAxes {
  uint8_t from[3];
  int8_t sign[3];
};

// Where each chip's axes point against the accelerometer's. The AK8963 and AK09916 are dies in the
// IMU's package, so the mapping is the package's: MPU-9250 Product Specification PS-MPU-9250A-01
// rev 1.1, 9.1 (figure 3, "Orientation of Axes of Sensitivity"): the magnetometer's x is the
// accelerometer's y, its y the accelerometer's x, its z the accelerometer's −z; ICM-20948 DS-000189
// 11.1 (the same figure): x along x, y and z opposite. The HMC5883L and QMC5883L are separate
// chips whose placement is the module's, so they default to the identity and a board's sketch states
// its own (Firmware::set_mag_axes).
inline MagAxes default_axes(uint8_t chip) {
  MagAxes a = {{0, 1, 2}, {1, 1, 1}};
  if (chip == wire::kMagAk8963) {
    a.from[0] = 1, a.from[1] = 0, a.sign[2] = -1;
  } else if (chip == wire::kMagAk09916) {
    a.sign[1] = -1, a.sign[2] = -1;
  }
  return a;
}

enum MagResult {
  kMagNotReady = 0,  // no new reading since the last (poll again later)
  kMagReading = 1,   // a new reading in `out`
  kMagOverflow = 2,  // the chip flagged this reading as overflowed: dropped, counted
  kMagBusError = 3,  // a transfer failed: counted
};

template <typename Bus>
class MagDriver {
 public:
  explicit MagDriver(Bus& bus) : bus_(bus) { reset_state(); }

  // Opens the bypass of the IMU at `imu_address` (an MPU-family chip when its WHO_AM_I, read by the
  // MPU6050 driver, says so; else an ICM-20948 when its own WHO_AM_I says so), then probes for
  // AK09916, AK8963 (both at 0x0C, told apart by the AK09916's device id), HMC5883L and QMC5883L and
  // configures the first present. Returns its wire::kMag* id, kMagNone when there is none. Probing
  // is not an error: absent chips do not count in i2c_errors().
  uint8_t begin(uint8_t imu_address, uint8_t imu_who_am_i) {
    reset_state();
    open_bypass(imu_address, imu_who_am_i);
    uint8_t id[3] = {0, 0, 0};
    if (probe(mag::kAk8963Address, mag::kAk8963Wia, id, 2) && id[0] == mag::kAkmCompanyId) {
      if (id[1] == mag::kAk09916DeviceId) {
        if (setup_ak09916()) return found(wire::kMagAk09916, mag::kAk8963Address);
      } else if (setup_ak8963()) {
        return found(wire::kMagAk8963, mag::kAk8963Address);
      }
      reset_state();
    }
    if (probe(mag::kHmc5883lAddress, mag::kHmcIdA, id, 3) && id[0] == 'H' && id[1] == '4' && id[2] == '3') {
      address_ = mag::kHmc5883lAddress;
      if (write(mag::kHmcConfigA, mag::kHmcConfigA8Avg75Hz) && write(mag::kHmcConfigB, mag::kHmcGain1090) &&
          write(mag::kHmcMode, 0x00))
        return found(wire::kMagHmc5883l, mag::kHmc5883lAddress);
      reset_state();
    }
    if (probe(mag::kQmc5883lAddress, mag::kQmcChipId, id, 1) && id[0] == mag::kQmcChipIdValue) {
      address_ = mag::kQmc5883lAddress;
      if (write(mag::kQmcSetResetPeriod, 0x01) && write(mag::kQmcControl1, mag::kQmcOsr512Rng8gOdr100Cont))
        return found(wire::kMagQmc5883l, mag::kQmc5883lAddress);
      reset_state();
    }
    return wire::kMagNone;
  }

  // Reads a new reading when the chip has one: the status register, and the data only when it says
  // ready, so a poll between readings costs a one-byte transfer. Poll no sooner than min_poll_gap_us()
  // after the last reading.
  MagResult read_field(int16_t out[3]) {
    uint8_t d[9];
    int16_t v[3];
    switch (chip_) {
      case wire::kMagAk8963:
      case wire::kMagAk09916: {
        const bool ak8963 = chip_ == wire::kMagAk8963;
        if (!read(ak8963 ? mag::kAk8963St1 : mag::kAk09916St1, d, 1)) return kMagBusError;
        if ((d[0] & mag::kAkSt1Drdy) == 0) return kMagNotReady;
        // The data and ST2 in one burst: reading ST2 ends the read and releases the data registers.
        const uint8_t n = ak8963 ? 7 : 8;  // HXL..HZH, (TMPS), ST2
        if (!read(ak8963 ? mag::kAk8963Hxl : mag::kAk09916Hxl, d, n)) return kMagBusError;
        if ((d[n - 1] & mag::kAkSt2Hofl) != 0) return overflow();
        for (uint8_t i = 0; i < 3; ++i) v[i] = le16(d + 2 * i);
        if (ak8963) {
          // Sensitivity adjustment from the fuse ROM (AK8963 datasheet 8.3.11):
          // Hadj = H · ((ASA − 128) · 0.5 / 128 + 1) = H · (ASA + 128) / 256, rounded.
          for (uint8_t i = 0; i < 3; ++i) {
            const int32_t p = static_cast<int32_t>(v[i]) * (static_cast<int32_t>(asa_[i]) + 128);
            v[i] = clamp16((p >= 0 ? p + 128 : p - 128) / 256);
          }
        }
        break;
      }
      case wire::kMagHmc5883l: {
        if (!read(mag::kHmcStatus, d, 1)) return kMagBusError;
        if ((d[0] & 0x01) == 0) return kMagNotReady;
        if (!read(mag::kHmcDataXMsb, d, 6)) return kMagBusError;
        const int16_t x = be16(d), z = be16(d + 2), y = be16(d + 4);
        if (x == mag::kHmcOverflow || y == mag::kHmcOverflow || z == mag::kHmcOverflow) return overflow();
        v[0] = x, v[1] = y, v[2] = z;
        break;
      }
      case wire::kMagQmc5883l: {
        if (!read(mag::kQmcStatus, d, 1)) return kMagBusError;
        if ((d[0] & mag::kQmcDrdy) == 0) return kMagNotReady;
        const bool ovl = (d[0] & mag::kQmcOvl) != 0;
        // Read the data even when overflowed: that clears DRDY for the next reading.
        if (!read(mag::kQmcDataXLsb, d, 6)) return kMagBusError;
        if (ovl) return overflow();
        for (uint8_t i = 0; i < 3; ++i) v[i] = le16(d + 2 * i);
        break;
      }
      default:
        return kMagNotReady;
    }
    for (uint8_t i = 0; i < 3; ++i) {
      const int16_t c = v[axes_.from[i]];
      out[i] = axes_.sign[i] < 0 ? clamp16(-static_cast<int32_t>(c)) : c;
    }
    return kMagReading;
  }

  uint8_t chip() const { return chip_; }
  bool present() const { return chip_ != wire::kMagNone; }
  // µT per count of read()'s output: AK8963/AK09916 0.15 (16-bit; AK8963 after its adjustment),
  // HMC5883L 100/1090 (1 Ga = 100 µT), QMC5883L 100/3000 at ±8 G.
  float uT_per_count() const {
    switch (chip_) {
      case wire::kMagAk8963:
      case wire::kMagAk09916:
        return 0.15F;
      case wire::kMagHmc5883l:
        return 100.0F / 1090.0F;
      case wire::kMagQmc5883l:
        return 100.0F / 3000.0F;
      default:
        return 0.0F;
    }
  }
  // The chip's output rate, mHz: the modes begin() sets (100 Hz; the HMC5883L's fastest continuous
  // rate, 75 Hz).
  uint32_t rate_mhz() const {
    return chip_ == wire::kMagNone ? 0 : chip_ == wire::kMagHmc5883l ? 75000UL : 100000UL;
  }
  uint32_t period_us() const {
    return rate_mhz() == 0 ? 0 : static_cast<uint32_t>(1000000000UL / rate_mhz());
  }
  // The AKM chips and the QMC5883L clear their ready bit when the data are read, so polling may start
  // early and takes each reading once: three quarters of a period after the last reading, or sooner,
  // mag period − IMU period, when the IMU's samples (at which the loop polls) are that far apart. A
  // reading is taken up to one IMU period after the chip made it; polling later than that before the
  // next one lets the lag grow by a sample each time until the chip overwrites a reading (an IMU at
  // 187.5 Hz lost 7 of 100 AK09916 readings a second that way). The HMC5883L's RDY stays set until
  // the chip writes the next reading (datasheet, status register), so it is polled a whole period
  // after the last: a chip clock slower than nominal can then repeat a reading, a faster one skip one.
  uint32_t min_poll_gap_us(uint32_t imu_period_us) const {
    const uint32_t p = period_us();
    if (chip_ == wire::kMagHmc5883l) return p;
    const uint32_t early = p - p / 4U;
    const uint32_t latest = imu_period_us < p ? p - imu_period_us : 0;
    return early < latest ? early : latest;
  }
  const MagAxes& axes() const { return axes_; }
  void set_axes(const MagAxes& a) { axes_ = a; }
  uint32_t i2c_errors() const { return errors_; }    // failed transfers since the chip was found
  uint32_t overflows() const { return overflows_; }  // readings dropped as overflowed

 private:
  void reset_state() {
    chip_ = wire::kMagNone, address_ = 0, asa_[0] = asa_[1] = asa_[2] = 128;
    axes_ = default_axes(wire::kMagNone);
  }
  uint8_t found(uint8_t chip, uint8_t address) {
    chip_ = chip, address_ = address, axes_ = default_axes(chip);
    return chip;
  }

  // Best effort: a bus without such an IMU leaves nothing to open.
  void open_bypass(uint8_t imu, uint8_t who_am_i) {
    uint8_t v = 0;
    if (who_am_i != 0x00 && who_am_i != 0xFF) {  // an MPU-6050/6500/9250-family chip answered at 0x75
      if (bus_.read_regs(imu, mag::kMpuUserCtrl, &v, 1) && (v & mag::kI2cMstEn) != 0)
        bus_.write_reg(imu, mag::kMpuUserCtrl, static_cast<uint8_t>(v & ~mag::kI2cMstEn));
      bus_.write_reg(imu, mag::kMpuIntPinCfg, mag::kBypassEn);
      return;
    }
    if (!bus_.write_reg(imu, icm::kRegBankSel, icm::kBank0) || !bus_.read_regs(imu, icm::kRegWhoAmI, &v, 1) ||
        v != icm::kWhoAmIValue)
      return;
    bus_.write_reg(imu, icm::kRegPwrMgmt1, icm::kPwrMgmt1WakeAuto);  // awake, auto-selected clock
    if (bus_.read_regs(imu, icm::kRegUserCtrl, &v, 1) && (v & mag::kI2cMstEn) != 0)
      bus_.write_reg(imu, icm::kRegUserCtrl, static_cast<uint8_t>(v & ~mag::kI2cMstEn));
    bus_.write_reg(imu, icm::kRegIntPinCfg, mag::kBypassEn);
  }

  bool probe(uint8_t address, uint8_t reg, uint8_t* out, uint8_t n) {
    return bus_.read_regs(address, reg, out, n);  // a NACK: nobody there, not an error
  }

  // AKM's rule (AK8963 6.3, AK09916 9.3): from power-down, at least 100 µs before another mode. Two
  // one-byte reads take ≥ 2 × 36 bit times ≥ 180 µs at 400 kHz, so the bus itself is the clock.
  bool ak_wait() {
    uint8_t d = 0;
    return read(mag::kAk8963Wia, &d, 1) && read(mag::kAk8963Wia, &d, 1);
  }
  bool setup_ak8963() {
    address_ = mag::kAk8963Address;
    uint8_t asa[3] = {128, 128, 128};
    if (!write(mag::kAk8963Cntl1, mag::kAk8963ModePowerDown) || !ak_wait() ||
        !write(mag::kAk8963Cntl1, mag::kAk8963ModeFuseRom) || !read(mag::kAk8963Asax, asa, 3) ||
        !write(mag::kAk8963Cntl1, mag::kAk8963ModePowerDown) || !ak_wait() ||
        !write(mag::kAk8963Cntl1, mag::kAk8963Continuous2_16bit))
      return false;
    for (uint8_t i = 0; i < 3; ++i) asa_[i] = asa[i];
    return true;
  }
  bool setup_ak09916() {
    address_ = mag::kAk8963Address;
    return write(mag::kAk09916Cntl2, mag::kAk09916ModePowerDown) && ak_wait() &&
           write(mag::kAk09916Cntl2, mag::kAk09916Continuous4);
  }

  MagResult overflow() {
    ++overflows_;
    return kMagOverflow;
  }
  static int16_t le16(const uint8_t* p) {
    return static_cast<int16_t>(static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8)));
  }
  static int16_t be16(const uint8_t* p) {
    return static_cast<int16_t>(static_cast<uint16_t>((static_cast<uint16_t>(p[0]) << 8) | p[1]));
  }
  static int16_t clamp16(int32_t v) {
    return static_cast<int16_t>(v > 32767 ? 32767 : v < -32768 ? -32768 : v);
  }
  bool write(uint8_t reg, uint8_t v) { return counted_write(bus_, address_, reg, v, errors_); }
  bool read(uint8_t reg, uint8_t* out, uint8_t n) {
    return counted_read(bus_, address_, reg, out, n, errors_);
  }

  Bus& bus_;
  uint8_t chip_;
  uint8_t address_;
  uint8_t asa_[3];  // AK8963 fuse-ROM sensitivity adjustment, 128 = none
  MagAxes axes_;
  uint32_t errors_ = 0;
  uint32_t overflows_ = 0;
};

}  // namespace fw
}  // namespace imulab
