// Text lines: one sample per printed line, as the line dialects of dialects.hpp describe them
// (MotionCal's "Raw:...", I2Cdev's "a/g:\t...", the Arduino Playground's "AcX = ... | ...", plain
// numbers), read by one parser whether they come from a file or live from a serial port.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "imulab/core/imu_sample.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/io/dialects.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/io/units.hpp"

namespace imulab::host {

// What a number in a text line is.
enum class TextField : std::uint8_t {
  AccX,
  AccY,
  AccZ,
  Temp,
  GyrX,
  GyrY,
  GyrZ,
  Time,
  MagX,
  MagY,
  MagZ,
  Skip
};

// A line dialect resolved for parsing.
struct TextFormat {
  std::string dialect;
  std::string prefix;
  std::vector<TextField> columns;                         // the unlabelled numbers, in order
  std::vector<std::pair<std::string, TextField>> labels;  // lower-case alphanumeric label -> field
  bool any_label = false;
  std::vector<TextField> required;  // on every line, beyond the six axes
  Unit acc, gyr, temp, mag, time;
  std::string units;                     // "acc lsb2g, gyr lsb250dps, temp c, time ms", for metadata
  std::optional<double> accel_range_g;   // g, when the accelerometer numbers are raw MPU6050 words
  std::optional<double> gyro_range_dps;  // °/s, when the gyroscope numbers are raw MPU6050 words
};

// What imulab record's --columns, --acc-unit etc. change in a dialect; empty keeps the dialect's.
struct TextOverrides {
  std::string columns;  // "ax,ay,az,temp,gx,gy,gz": names ax ay az gx gy gz mx my mz temp time skip
  std::string acc_unit, gyr_unit, temp_unit, time_unit;  // units-table names, or "lsb" (at the range)
  std::optional<mpu6050::AccelRange> accel_range;        // for "lsb" accelerometer units
  std::optional<mpu6050::GyroRange> gyro_range;          // for "lsb" gyroscope units
  bool empty() const {
    return columns.empty() && acc_unit.empty() && gyr_unit.empty() && temp_unit.empty() &&
           time_unit.empty() && !accel_range && !gyro_range;
  }
};

// Parses a column map ("ax,ay,az,gx,gy,gz[,temp][,time]"); throws std::invalid_argument naming the
// bad entry.
std::vector<TextField> parse_text_columns(std::string_view spec);
// A line dialect with the overrides applied; throws std::invalid_argument for a CSV dialect, a bad
// column map or a unit that is not one of the quantity's.
TextFormat text_format(const Dialect& d, const TextOverrides& o = {});
// Every line dialect detection knows, in table order: what a live link reads when none was named.
std::vector<TextFormat> auto_text_formats();
// The line formats a live link reads: the dialect named, as the overrides change it; without a name,
// the generic "text" dialect when overrides describe the sketch's numbers, else every detected line
// dialect (auto_text_formats). Throws InputError for an unknown dialect, std::invalid_argument for a
// CSV dialect or a bad override.
std::vector<TextFormat> live_text_formats(std::string_view dialect, const TextOverrides& o = {});

// One line's sample: time_s from the line's time field if it has one (else NaN: the caller stamps it).
struct TextSample {
  ImuSampled sample;  // its mag_sensor_uT is NaN when the line has no magnetometer fields
  bool has_time = false;
  bool has_temperature = false;
};

class TextLineParser {
 public:
  // Takes lines of any of the formats, the first that fits a line winning; throws
  // std::invalid_argument for none.
  explicit TextLineParser(std::vector<TextFormat> formats);
  explicit TextLineParser(TextFormat format) : TextLineParser(std::vector<TextFormat>{std::move(format)}) {}
  // A sample from one line (without its line end), or nullopt for a line that is not one (a banner,
  // a header row, a partial line): such lines are counted, never fatal.
  std::optional<TextSample> parse(std::string_view line) const;
  const std::vector<TextFormat>& formats() const { return formats_; }
  // True when every line the parser takes carries the field.
  bool always_has(TextField f) const;

 private:
  std::vector<TextFormat> formats_;
};

// A file of text lines as a recording: lines that are not samples are counted in the metadata entry
// `text_lines_skipped`, not refused. Sample times come from the lines' time field, else from
// `rate_hz` (t = i / rate); throws InputError when there is neither, or no line is a sample.
Recording read_text_lines(std::string_view text, const std::string& file, const TextLineParser& parser,
                          std::optional<double> rate_hz);

// True when these bytes look like text lines (printable ASCII, tabs, CR/LF) rather than binary frames.
bool looks_like_text(std::string_view bytes);

}  // namespace imulab::host
