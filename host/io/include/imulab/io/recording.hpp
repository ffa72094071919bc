// A recording in memory: the samples of one stream plus whatever travelled with them (metadata,
// ground truth, other columns). Every reader fills it and every writer takes it, so converting
// between formats is read + write.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"

namespace imulab::host {

using Vec3d = Vec3<double>;

// Ordered key/value metadata, as the `# key: value` lines of a raw log or a dataset's attributes.
class Metadata {
 public:
  std::optional<std::string> get(std::string_view key) const;
  std::optional<double> get_number(std::string_view key) const;  // nullopt if absent or not a number
  void set(std::string key, std::string value);  // replaces an existing key, keeps its position
  const std::vector<std::pair<std::string, std::string>>& entries() const { return entries_; }

 private:
  std::vector<std::pair<std::string, std::string>> entries_;
};

// A named column carried through untouched (simulator truth, raw LSB words, a user's own columns).
struct ExtraColumn {
  std::string name;  // as in the file header, unit included (e.g. "true_gyr_x_radps")
  std::vector<double> values;
};

struct Recording {
  std::string source;  // where it came from (file path), for messages
  Metadata meta;
  std::vector<ImuSampled> samples;
  bool has_sequence = false;                // samples[i].sequence is meaningful
  bool has_device_time = false;             // samples[i].device_time_us is meaningful
  bool has_temperature = false;             // samples[i].temperature_c is meaningful
  bool has_mag = false;                     // samples[i].mag_sensor_uT is meaningful (NaN: no reading)
  std::vector<Quatd> truth_q_earth_sensor;  // reference orientation (ENU); NaN where it dropped out
  std::vector<Vec3d> truth_pos_m;           // reference position, m; NaN where it dropped out
  std::vector<std::uint8_t> movement;       // 1 where the sample is in an evaluated movement phase
  std::vector<ExtraColumn> extra;

  std::size_t size() const { return samples.size(); }
  bool has_truth() const { return !truth_q_earth_sensor.empty(); }
  // Nominal sample rate: metadata `sample_rate_hz` if given, else nullopt.
  std::optional<double> nominal_rate_hz() const { return meta.get_number("sample_rate_hz"); }
};

// A problem with input data, located as precisely as the format allows. what() reads
// "FILE:LINE:COLUMN: message (field 'F', value 'V')" with the parts that are known.
class InputError : public std::runtime_error {
 public:
  struct Where {
    std::string file;
    std::size_t line = 0;    // 1-based; 0 = not applicable
    std::size_t column = 0;  // 1-based field index within the line; 0 = not applicable
    std::string field;       // column name or dataset name
    std::string value;       // offending text, possibly shortened
  };
  InputError(Where where, const std::string& message);
  const Where& where() const { return where_; }
  const std::string& message() const { return message_; }  // without the location

 private:
  Where where_;
  std::string message_;
};

// The error for a JSON document `text` of `file` that does not parse: the line and column of the
// parser's byte offset `byte` (1-based, as nlohmann::json::parse_error::byte counts), and its message.
InputError json_syntax_error(std::string_view text, std::size_t byte, const std::string& file,
                             const char* what);

}  // namespace imulab::host
