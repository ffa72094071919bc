// The one table of units imulab reads: every unit a CSV column name, a --column mapping, a dialect or
// a text line may name, with its conversion to the SI units used inside (m/s², rad/s, °C, µT, m, s).
// Raw MPU6050 words: Register Map rev 4.2 §4.17-4.19, Product Specification rev 3.4 tables 6.1-6.2.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "imulab/io/recording.hpp"

namespace imulab::host {

// What a unit measures.
enum class Dimension : std::uint8_t {
  None,  // dimensionless: sequence numbers, quaternion components, flags
  Time,
  Acceleration,
  AngularRate,
  Temperature,
  MagneticField,
  Length,
};

// SI value = value / divisor * factor + offset. Divisor and factor stay apart so that raw counts
// convert exactly as core/mpu6050.hpp does (LSB / sensitivity * g), bit for bit.
struct Unit {
  Dimension dimension = Dimension::None;
  double divisor = 1.0;
  double factor = 1.0;
  double offset = 0.0;

  bool is_si() const { return divisor == 1.0 && factor == 1.0 && offset == 0.0; }
  bool operator==(const Unit&) const = default;
  double to_si(double v) const { return v / divisor * factor + offset; }
};

struct UnitEntry {
  // Spellings, '|'-separated, as they compare after normalising (lower case, no spaces or '_'); the
  // first is the one messages and docs use.
  std::string_view names;
  Unit unit;
  std::string_view meaning;
};

// Every entry, SI units first within each dimension.
std::span<const UnitEntry> unit_table();

// The unit a text names: a spelling of the table ("m/s^2", "deg/s", "lsb2g", "°C"), or "BASE/N", a
// count of 1/N of a table unit (MotionCal's "g/8192", "dps/16", "ut/10"). Case, spaces and '_' are
// ignored. nullopt: not a unit.
std::optional<Unit> find_unit(std::string_view text);
// The text as find_unit compares it.
std::string normalise_unit_text(std::string_view text);
// The SI unit of a dimension (None for dimensionless).
Unit si_unit(Dimension d);
// Names for messages: "mps2, g, lsb2g, ..." (first spelling of each entry of the dimension).
std::string unit_names(Dimension d);

// The full scale of the MPU6050 range whose raw words a unit counts, in the unit the range is named
// in: g for an accelerometer word (lsb2g, g/16384), °/s for a gyroscope word (lsb250dps, dps/131);
// nullopt for any other unit.
std::optional<double> mpu6050_full_scale(const Unit& u);
// The full scale the three axes of one sensor share (mpu6050_full_scale of each), or nullopt when
// they are not all words of the same range.
std::optional<double> mpu6050_full_scale(const std::array<Unit, 3>& axes);
// States the chip's ranges as the device's own logs do (`accel_range_g` in g, `gyro_range_dps` in °/s)
// when a reader converted raw MPU6050 words at a known range (mpu6050_full_scale) and the metadata does
// not state them already: every verb that reads such a file then knows the full scale (the samples at
// it that `info` counts, the estimators' input limits and saturation check).
void state_word_ranges(Metadata& meta, std::optional<double> accel_range_g,
                       std::optional<double> gyro_range_dps);

}  // namespace imulab::host
