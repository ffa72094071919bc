// Register-level fakes of the magnetometers the firmware drives (mag_driver.h) and an I²C bus that
// joins them with the MPU6050 fake or the ICM-20948 fake (icm20948_fake.hpp). Each
// fake follows its datasheet's register map: the ID registers, the mode registers, measurements
// made at the output rate the mode selects (advance(now_us)), the data registers in the chip's byte
// order and axes, the ready/overrun bits with their clearing rules, and overflow as the chip reports
// it. A test gives a fake a physical field in µT in the chip's own axes and compares what the host
// decodes with it. Sources are those named in mag_driver.h.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "icm20948_fake.hpp"
#include "mpu6050_fake.hpp"

namespace imulab::fw::test {

inline std::int16_t sat16(double v) {
  const double r = std::round(v);
  return std::int16_t(r > 32767.0 ? 32767.0 : r < -32768.0 ? -32768.0 : r);
}

// A chip at one 7-bit address with a register file.
class FakeMagChip {
 public:
  explicit FakeMagChip(std::uint8_t address) : address_(address) {}
  virtual ~FakeMagChip() = default;
  FakeMagChip(const FakeMagChip&) = delete;
  FakeMagChip& operator=(const FakeMagChip&) = delete;
  std::uint8_t address() const { return address_; }
  virtual bool write(std::uint8_t reg, std::uint8_t v) = 0;
  virtual void read(std::uint8_t reg, std::uint8_t* out, std::uint8_t n) = 0;
  virtual void advance(std::uint32_t now_us) = 0;
  void set_field_uT(const std::array<double, 3>& b) { field_uT_ = b; }  // µT, the chip's axes

  bool behind_bypass = false;  // on the IMU's auxiliary bus: reachable only with its bypass open
  int measurements = 0;        // readings the chip made
  int transfers = 0;           // transfers addressed to it

 protected:
  // A measurement is due every period_us while a continuous mode runs.
  bool due(std::uint32_t now_us, std::uint32_t period_us) {
    if (period_us == 0) {
      running_ = false;
      return false;
    }
    if (!running_) running_ = true, next_us_ = now_us + period_us;
    if (std::int32_t(now_us - next_us_) < 0) return false;
    next_us_ += period_us;
    ++measurements;
    return true;
  }
  std::array<double, 3> field_uT_{};

 private:
  std::uint8_t address_;
  bool running_ = false;
  std::uint32_t next_us_ = 0;
};

// AK8963 (MPU-9250's die) or AK09916 (ICM-20948's die): AKM's common scheme, different maps.
class FakeAkm : public FakeMagChip {
 public:
  // AK8963: WIA 0x48 at 0x00, INFO at 0x01, ST1 0x02, HXL 0x03.., ST2 0x09, CNTL1 0x0A, ASA 0x10..0x12.
  // AK09916: WIA1 0x48 at 0x00, WIA2 0x09 at 0x01, ST1 0x10, HXL 0x11.., TMPS 0x17, ST2 0x18, CNTL2 0x31.
  explicit FakeAkm(bool ak09916, std::uint8_t wia = 0x48, std::array<std::uint8_t, 3> asa = {128, 128, 128})
      : FakeMagChip(0x0C), ak09916_(ak09916), asa_(asa) {
    regs_.fill(0);
    regs_[0x00] = wia;
    regs_[0x01] = ak09916 ? 0x09 : 0x9A;  // AK8963 INFO: AKM's, any value; not 0x09 here
  }

  bool write(std::uint8_t reg, std::uint8_t v) override {
    ++transfers, ++since_power_down_;
    if (reg != mode_reg()) return true;
    const std::uint8_t mode = std::uint8_t(v & (ak09916_ ? 0x1FU : 0x0FU));
    // Both datasheets: a mode is entered from power-down only, at least 100 µs after it (here: two
    // transfers at 400 kHz, as mag_driver.h reasons).
    if (mode != 0 && (mode_ != 0 || since_power_down_ < 3)) ++mode_errors;
    if (mode == 0) since_power_down_ = 0;
    mode_ = mode;
    bit16_ = ak09916_ || (v & 0x10U) != 0;
    regs_[reg] = v;
    return true;
  }
  void read(std::uint8_t reg, std::uint8_t* out, std::uint8_t n) override {
    ++transfers, ++since_power_down_;
    for (std::uint8_t i = 0; i < n; ++i) {
      const auto r = std::uint8_t(reg + i);
      if (!ak09916_ && r >= 0x10 && r <= 0x12) {
        out[i] = mode_ == 0x0F ? asa_[r - 0x10U] : 0;  // the fuse ROM reads in fuse-ROM mode only
        continue;
      }
      out[i] = r < regs_.size() ? regs_[r] : 0;
      // DRDY and DOR return to 0 when ST2 or any data register is read.
      if (r >= st1() + 1 && r <= st2()) regs_[st1()] = 0;
    }
  }
  void advance(std::uint32_t now_us) override {
    if (!due(now_us, period_us())) return;
    const double lsb_uT = bit16_ ? 0.15 : 0.6;
    double sum = 0.0;
    for (std::size_t i = 0; i < 3; ++i) {
      sum += std::abs(field_uT_[i]);
      // The register holds the unadjusted count: Hadj = H (ASA + 128) / 256 is the field.
      const double adj = ak09916_ ? 1.0 : (asa_[i] + 128.0) / 256.0;
      const auto c = std::uint16_t(sat16(field_uT_[i] / lsb_uT / adj));
      regs_[std::size_t(st1() + 1 + 2 * i)] = std::uint8_t(c & 0xFFU);
      regs_[std::size_t(st1() + 2 + 2 * i)] = std::uint8_t(c >> 8U);
    }
    // HOFL when |X| + |Y| + |Z| ≥ 4912 µT (AK8963 8.3.5; AK09916 the same), BITM (AK8963 bit 4).
    regs_[st2()] = std::uint8_t((sum >= 4912.0 ? 0x08U : 0U) | (!ak09916_ && bit16_ ? 0x10U : 0U));
    const bool unread = (regs_[st1()] & 0x01U) != 0;
    regs_[st1()] = std::uint8_t(0x01U | (unread ? 0x02U : 0U));
  }

  int mode_errors = 0;
  std::uint8_t mode() const { return mode_; }

 private:
  std::uint8_t mode_reg() const { return ak09916_ ? 0x31 : 0x0A; }
  std::uint8_t st1() const { return ak09916_ ? 0x10 : 0x02; }
  std::uint8_t st2() const { return ak09916_ ? 0x18 : 0x09; }
  std::uint32_t period_us() const {
    if (ak09916_) {
      switch (mode_) {
        case 0x02:
          return 100000;  // 10 Hz
        case 0x04:
          return 50000;  // 20 Hz
        case 0x06:
          return 20000;  // 50 Hz
        case 0x08:
          return 10000;  // 100 Hz
        default:
          return 0;
      }
    }
    return mode_ == 0x02 ? 125000 : mode_ == 0x06 ? 10000 : 0;  // continuous 1: 8 Hz, 2: 100 Hz
  }

  bool ak09916_;
  std::array<std::uint8_t, 3> asa_;
  std::array<std::uint8_t, 0x33> regs_{};
  std::uint8_t mode_ = 0;
  bool bit16_ = false;
  int since_power_down_ = 100;
};

// HMC5883L at 0x1E: CRA 0x00 (reset 0x10), CRB 0x01 (0x20), mode 0x02 (0x01), data X/Z/Y big-endian
// 0x03..0x08, status 0x09 (RDY), identification 'H' '4' '3' at 0x0A..0x0C.
class FakeHmc5883l : public FakeMagChip {
 public:
  explicit FakeHmc5883l(std::array<std::uint8_t, 3> id = {'H', '4', '3'}) : FakeMagChip(0x1E) {
    regs_.fill(0);
    regs_[0] = 0x10, regs_[1] = 0x20, regs_[2] = 0x01;
    regs_[0x0A] = id[0], regs_[0x0B] = id[1], regs_[0x0C] = id[2];
  }
  bool write(std::uint8_t reg, std::uint8_t v) override {
    ++transfers;
    if (reg <= 2) regs_[reg] = v;
    return true;
  }
  void read(std::uint8_t reg, std::uint8_t* out, std::uint8_t n) override {
    ++transfers;
    // RDY is not cleared by reading: it stays set until the chip writes the next reading.
    for (std::uint8_t i = 0; i < n; ++i) out[i] = regs_[std::size_t(reg + i) % 13U];
  }
  void advance(std::uint32_t now_us) override {
    static constexpr std::array<double, 8> kRateHz{0.75, 1.5, 3, 7.5, 15, 30, 75, 0};
    static constexpr std::array<double, 8> kGain{1370, 1090, 820, 660, 440, 390, 330, 230};  // LSB/Ga
    const double rate = (regs_[2] & 3U) == 0 ? kRateHz[(regs_[0] >> 2U) & 7U] : 0.0;
    if (!due(now_us, rate > 0.0 ? std::uint32_t(std::lround(1e6 / rate)) : 0)) return;
    const double gain = kGain[(regs_[1] >> 5U) & 7U];
    std::array<std::int16_t, 3> xyz{};
    for (std::size_t i = 0; i < 3; ++i) {
      const double c = std::round(field_uT_[i] / 100.0 * gain);                      // 1 Ga = 100 µT
      xyz[i] = (c < -2048.0 || c > 2047.0) ? std::int16_t(-4096) : std::int16_t(c);  // -4096: overflow
    }
    const std::array<std::int16_t, 3> order{xyz[0], xyz[2], xyz[1]};  // X, Z, Y
    for (std::size_t i = 0; i < 3; ++i) {
      const auto u = std::uint16_t(order[i]);
      regs_[3 + 2 * i] = std::uint8_t(u >> 8U), regs_[4 + 2 * i] = std::uint8_t(u & 0xFFU);
    }
    regs_[9] = 0x01;
  }
  std::uint8_t reg(std::uint8_t r) const { return regs_[r]; }

 private:
  std::array<std::uint8_t, 13> regs_{};
};

// QMC5883L at 0x0D: data X/Y/Z little-endian 0x00..0x05, status 0x06 (DRDY, OVL, DOR), control 1 0x09
// (OSR, RNG, ODR, MODE), control 2 0x0A, SET/RESET period 0x0B, chip id 0xFF at 0x0D.
class FakeQmc5883l : public FakeMagChip {
 public:
  explicit FakeQmc5883l(std::uint8_t chip_id = 0xFF) : FakeMagChip(0x0D) {
    regs_.fill(0);
    regs_[0x0D] = chip_id;
  }
  bool write(std::uint8_t reg, std::uint8_t v) override {
    ++transfers;
    if (reg >= 0x09 && reg <= 0x0B) regs_[reg] = v;
    return true;
  }
  void read(std::uint8_t reg, std::uint8_t* out, std::uint8_t n) override {
    ++transfers;
    for (std::uint8_t i = 0; i < n; ++i) {
      const std::size_t r = std::size_t(reg + i);
      out[i] = r < regs_.size() ? regs_[r] : 0;
      if (r <= 0x05) regs_[6] = std::uint8_t(regs_[6] & ~0x05U);  // DRDY and DOR reset by a data read
    }
  }
  void advance(std::uint32_t now_us) override {
    static constexpr std::array<std::uint32_t, 4> kPeriodUs{100000, 20000, 10000, 5000};  // 10/50/100/200 Hz
    const bool continuous = (regs_[9] & 3U) == 1U;
    if (!due(now_us, continuous ? kPeriodUs[(regs_[9] >> 2U) & 3U] : 0)) return;
    const double lsb_per_uT = ((regs_[9] >> 4U) & 3U) == 0 ? 120.0 : 30.0;  // 12000 / 3000 LSB/G
    bool ovl = false;
    for (std::size_t i = 0; i < 3; ++i) {
      const double c = std::round(field_uT_[i] * lsb_per_uT);
      ovl = ovl || c > 32767.0 || c < -32768.0;
      const auto u = std::uint16_t(sat16(c));
      regs_[2 * i] = std::uint8_t(u & 0xFFU), regs_[2 * i + 1] = std::uint8_t(u >> 8U);
    }
    const bool unread = (regs_[6] & 0x01U) != 0;
    regs_[6] = std::uint8_t(0x01U | (ovl ? 0x02U : 0U) | (unread ? 0x04U : 0U));
  }
  std::uint8_t reg(std::uint8_t r) const { return regs_[r]; }

 private:
  std::array<std::uint8_t, 0x0E> regs_{};
};

// The board's I²C bus: the IMU (an MPU6050-family fake or an ICM-20948 fake) and the magnetometers;
// a chip behind the IMU's bypass answers only while the bypass is open (the MPU's INT_PIN_CFG
// I2C_BYPASS_EN set and USER_CTRL I2C_MST_EN clear; the ICM's the same bits in bank 0).
class FakeBus {
 public:
  bool write_reg(std::uint8_t address, std::uint8_t reg, std::uint8_t v) {
    if (mpu != nullptr && mpu->write_reg(address, reg, v)) return true;
    if (icm != nullptr && icm->write_reg(address, reg, v)) return true;
    FakeMagChip* c = find(address);
    return c != nullptr && c->write(reg, v);
  }
  bool read_regs(std::uint8_t address, std::uint8_t first, std::uint8_t* out, std::uint8_t n) {
    if (mpu != nullptr && mpu->read_regs(address, first, out, n)) return true;
    if (icm != nullptr && icm->read_regs(address, first, out, n)) return true;
    FakeMagChip* c = find(address);
    if (c == nullptr) return false;
    if (fail_mag_reads > 0) return --fail_mag_reads, false;
    c->read(first, out, n);
    return true;
  }
  void advance(std::uint32_t now_us) {
    for (FakeMagChip* c : chips) c->advance(now_us);
  }
  bool bypass_open() const {
    if (mpu != nullptr) return (mpu->reg(0x37) & 0x02U) != 0 && (mpu->reg(0x6A) & 0x20U) == 0;
    return icm != nullptr && icm->bypass_open();
  }

  FakeMpu6050* mpu = nullptr;
  FakeIcm20948* icm = nullptr;
  std::vector<FakeMagChip*> chips;
  int fail_mag_reads = 0;  // the next n reads addressed to a magnetometer are not ACKed

 private:
  FakeMagChip* find(std::uint8_t address) {
    for (FakeMagChip* c : chips)
      if (c->address() == address && (!c->behind_bypass || bypass_open())) return c;
    return nullptr;
  }
};

}  // namespace imulab::fw::test
