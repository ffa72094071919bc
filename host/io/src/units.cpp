// The units table (units.hpp).
#include "imulab/io/units.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "imulab/core/mpu6050.hpp"

namespace imulab::host {
namespace {

using mpu6050::AccelRange;
using mpu6050::GyroRange;
constexpr double kG = earth::kStandardGravity_mps2;
constexpr double kRad = std::numbers::pi / 180.0;

constexpr Unit acc_lsb(AccelRange r) {
  return {Dimension::Acceleration, mpu6050::accel_sensitivity_lsb_per_g(r), kG, 0.0};
}
constexpr Unit gyr_lsb(GyroRange r) {
  return {Dimension::AngularRate, mpu6050::gyro_sensitivity_lsb_per_dps(r), kRad, 0.0};
}

constexpr std::array<UnitEntry, 22> kUnits{{
    {"s|sec|seconds", {Dimension::Time}, "second"},
    {"ms|msec|millis", {Dimension::Time, 1e3}, "millisecond (Arduino millis())"},
    {"us|µs|μs|usec|micros", {Dimension::Time, 1e6}, "microsecond (Arduino micros())"},
    {"ns|nsec", {Dimension::Time, 1e9}, "nanosecond (EuRoC timestamps)"},
    {"mps2|m/s^2|m/s²|m/s2|ms2|m/s/s|ms^-2|mps^2", {Dimension::Acceleration}, "metre per second squared"},
    {"g", {Dimension::Acceleration, 1.0, kG}, "standard gravity, 9.80665 m/s² (CGPM 1901)"},
    {"lsb2g", acc_lsb(AccelRange::G2), "MPU6050 accelerometer word at ±2 g: 16384 LSB/g"},
    {"lsb4g", acc_lsb(AccelRange::G4), "MPU6050 accelerometer word at ±4 g: 8192 LSB/g"},
    {"lsb8g", acc_lsb(AccelRange::G8), "MPU6050 accelerometer word at ±8 g: 4096 LSB/g"},
    {"lsb16g", acc_lsb(AccelRange::G16), "MPU6050 accelerometer word at ±16 g: 2048 LSB/g"},
    {"radps|rad/s|rads|rad/sec|rads^-1", {Dimension::AngularRate}, "radian per second"},
    {"dps|deg/s|°/s|degps|degs|deg/sec|deg/s^1", {Dimension::AngularRate, 1.0, kRad}, "degree per second"},
    {"lsb250dps", gyr_lsb(GyroRange::Dps250), "MPU6050 gyroscope word at ±250 °/s: 131 LSB/(°/s)"},
    {"lsb500dps", gyr_lsb(GyroRange::Dps500), "MPU6050 gyroscope word at ±500 °/s: 65.5 LSB/(°/s)"},
    {"lsb1000dps", gyr_lsb(GyroRange::Dps1000), "MPU6050 gyroscope word at ±1000 °/s: 32.8 LSB/(°/s)"},
    {"lsb2000dps", gyr_lsb(GyroRange::Dps2000), "MPU6050 gyroscope word at ±2000 °/s: 16.4 LSB/(°/s)"},
    {"c|°c|degc|celsius|℃", {Dimension::Temperature}, "degree Celsius"},
    {"lsbtemp", {Dimension::Temperature, 340.0, 1.0, 36.53}, "MPU6050 TEMP_OUT word: LSB/340 + 36.53 °C"},
    {"ut|µt|μt", {Dimension::MagneticField}, "microtesla"},
    {"gauss", {Dimension::MagneticField, 1.0, 100.0}, "gauss, 100 µT"},
    {"m", {Dimension::Length}, "metre"},
    {"1", {Dimension::None}, "dimensionless"},
}};

// Each '|'-separated spelling of an entry.
template <typename Fn>
bool any_name(std::string_view names, Fn fn) {
  std::size_t pos = 0;
  for (;;) {
    const std::size_t bar = names.find('|', pos);
    if (fn(names.substr(pos, bar == std::string_view::npos ? std::string_view::npos : bar - pos)))
      return true;
    if (bar == std::string_view::npos) return false;
    pos = bar + 1;
  }
}

const UnitEntry* lookup(std::string_view normalised) {
  for (const UnitEntry& e : kUnits)
    if (any_name(e.names, [&](std::string_view n) { return n == normalised; })) return &e;
  return nullptr;
}

}  // namespace

std::span<const UnitEntry> unit_table() { return kUnits; }

std::string normalise_unit_text(std::string_view text) {
  std::string out;
  for (char c : text) {
    if (c == ' ' || c == '_') continue;
    out += c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c;
  }
  return out;
}

std::optional<Unit> find_unit(std::string_view text) {
  const std::string n = normalise_unit_text(text);
  if (const UnitEntry* e = lookup(n)) return e->unit;
  // "BASE/N": counts of 1/N BASE.
  const auto slash = n.rfind('/');
  if (slash == std::string::npos || slash == 0) return std::nullopt;
  double count = 0.0;
  const char* b = n.data() + slash + 1;
  const char* e = n.data() + n.size();
  const auto [p, ec] = std::from_chars(b, e, count);
  if (ec != std::errc{} || p != e || !(count > 0.0) || !std::isfinite(count)) return std::nullopt;
  const UnitEntry* base = lookup(std::string_view(n).substr(0, slash));
  if (!base || base->unit.offset != 0.0) return std::nullopt;
  Unit u = base->unit;
  u.divisor *= count;
  return u;
}

Unit si_unit(Dimension d) { return {d}; }

std::optional<double> mpu6050_full_scale(const Unit& u) {
  for (auto r : mpu6050::kAccelRanges)
    if (u == acc_lsb(r)) return mpu6050::full_scale_g(r);
  for (auto r : mpu6050::kGyroRanges)
    if (u == gyr_lsb(r)) return mpu6050::full_scale_dps(r);
  return std::nullopt;
}

std::optional<double> mpu6050_full_scale(const std::array<Unit, 3>& axes) {
  const auto fs = mpu6050_full_scale(axes[0]);
  if (fs && mpu6050_full_scale(axes[1]) == fs && mpu6050_full_scale(axes[2]) == fs) return fs;
  return std::nullopt;
}

std::string unit_names(Dimension d) {
  std::string out;
  for (const UnitEntry& e : kUnits) {
    if (e.unit.dimension != d) continue;
    if (!out.empty()) out += ", ";
    out += e.names.substr(0, e.names.find('|'));
  }
  return out;
}

void state_word_ranges(Metadata& meta, std::optional<double> accel_range_g,
                       std::optional<double> gyro_range_dps) {
  const auto state = [&meta](const char* key, std::optional<double> full_scale) {
    if (full_scale && !meta.get(key)) meta.set(key, fmt::format("{}", *full_scale));
  };
  state("accel_range_g", accel_range_g);
  state("gyro_range_dps", gyro_range_dps);
}

}  // namespace imulab::host
