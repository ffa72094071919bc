// The raw-log CSV (docs/formats.md): `# key: value` metadata lines, one header row whose names carry
// units, one row per sample. The reader also takes other people's CSVs: columns are matched by name,
// with the unit read from the name, or mapped explicitly; and the dialects of dialects.hpp, named or
// detected from the first lines (the line dialects through the text-line parser of text_stream.hpp).
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "imulab/io/dialects.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

// What a column of a CSV can feed. Axis fields are contiguous so code may index them.
// clang-format off
enum class CsvField {
  Time,
  Sequence,
  DeviceTime,
  AccX, AccY, AccZ,
  GyrX, GyrY, GyrZ,
  Temperature,
  MagX, MagY, MagZ,
  TrueQw, TrueQx, TrueQy, TrueQz,
  TruePosX, TruePosY, TruePosZ,
  Movement,
};
// clang-format on

// An explicit column assignment, from the command line as "FIELD=COLUMN[:UNIT]", e.g.
// "acc_x=AcX:lsb2g", "gyr_z=Gyro Z:dps", "time=millis:ms". FIELD names: time, seq, device_time,
// acc_x..acc_z, gyr_x..gyr_z, temp, mag_x..mag_z. UNIT as in docs/formats.md.
struct CsvColumnMapping {
  CsvField field;
  std::string column;
  std::string unit;  // empty: take the unit from the column name, else the field's SI unit
};
// Parses "FIELD=COLUMN[:UNIT]"; throws InputError naming the bad part.
CsvColumnMapping parse_column_mapping(std::string_view spec);

struct CsvReadOptions {
  std::string dialect;                     // a name of dialects.hpp; empty: detect from the first lines
  std::vector<CsvColumnMapping> mappings;  // override name matching and the dialect for these fields
  char delimiter = '\0';                   // '\0': detect from the header (',', ';', '\t')
  std::optional<double> rate_hz;           // for files without a time column: t = (first_row + i) / rate
  std::size_t first_row = 0;               // index of the text's first row in its file (a chunk's)
  unsigned threads = 0;                    // parser threads; 0: by file size and core count
  // The unknown columns read as numbers, the others skipped as text; nullopt: decided on the first
  // data row (a chunk reader passes what the file's first row decided, so that every chunk has the
  // same columns).
  std::optional<std::vector<std::string>> numeric_extra_columns;
  // A ROS 2 bag's sensor_msgs/msg/Imu topic to read (imulab/rosbag/ros_bag.hpp); empty: the only one.
  std::string topic;
};

// Reads a whole CSV file. Throws InputError (file:line:column, field, value) on anything it cannot
// take: unknown file, no accelerometer/gyroscope columns, text in a number field, a short or long
// row, NaN or Inf in a sensor field. What it tolerates it notes in Recording::meta:
// `csv_dropped_partial_rows` (a last line cut short by a crash, without its newline),
// `csv_time_backwards` (how many times time decreased), `csv_skipped_text_columns` (unknown
// columns holding text, not numbers).
Recording read_csv(const std::string& path, const CsvReadOptions& options = {});
// Same on text already in memory; `name` stands for the file in messages.
Recording read_csv_text(std::string_view text, std::string_view name, const CsvReadOptions& options = {});
// The dialect read_csv reads the file as: the one named in the options, else the one detected.
const Dialect& csv_dialect_of(const std::string& path, const CsvReadOptions& options = {});

// One column of CsvColumns: `rows` rows of `width` values each, row-major, in memory from malloc that
// release() hands over (its new owner frees it with std::free). Empty when the file has no such column.
class CsvColumnBuffer {
 public:
  CsvColumnBuffer() = default;
  CsvColumnBuffer(void* data, std::size_t rows, std::size_t width)
      : data_(data), rows_(rows), width_(width) {}
  ~CsvColumnBuffer() { std::free(data_); }  // NOLINT(cppcoreguidelines-no-malloc)
  CsvColumnBuffer(CsvColumnBuffer&& o) noexcept : data_(o.data_), rows_(o.rows_), width_(o.width_) {
    o.data_ = nullptr;
  }
  CsvColumnBuffer& operator=(CsvColumnBuffer&& o) noexcept {
    std::swap(data_, o.data_);
    rows_ = o.rows_;
    width_ = o.width_;
    return *this;
  }
  CsvColumnBuffer(const CsvColumnBuffer&) = delete;
  CsvColumnBuffer& operator=(const CsvColumnBuffer&) = delete;

  bool empty() const { return data_ == nullptr; }
  std::size_t rows() const { return rows_; }
  std::size_t width() const { return width_; }
  template <typename T>
  const T* as() const {
    return static_cast<const T*>(data_);
  }
  void* release() { return std::exchange(data_, nullptr); }

 private:
  void* data_ = nullptr;
  std::size_t rows_ = 0, width_ = 0;
};

// A table CSV's rows as columns, one array per quantity, for callers that want arrays rather than
// samples (the Python module's read). The same parser as read_csv writes them straight in, with no
// samples in between; the numbers are read_csv's bit for bit (CsvLog tests).
struct CsvColumns {
  std::string source;  // the path, for messages
  Metadata meta;       // as read_csv's Recording::meta, counters included
  std::size_t rows = 0;
  CsvColumnBuffer time_s;          // double, s (from the rate when the file has no time column)
  CsvColumnBuffer acc_mps2;        // double ×3, m/s², sensor frame
  CsvColumnBuffer gyr_radps;       // double ×3, rad/s, sensor frame
  CsvColumnBuffer temperature_c;   // double, °C
  CsvColumnBuffer sequence;        // std::uint32_t
  CsvColumnBuffer device_time_us;  // std::uint64_t, µs
  CsvColumnBuffer mag_uT;          // double ×3, µT; NaN in every axis: no reading on that row
  CsvColumnBuffer truth_q;         // double ×4, [w x y z] earth from sensor (ENU); NaN where it dropped out
  CsvColumnBuffer truth_pos_m;     // double ×3, m; NaN where it dropped out
  CsvColumnBuffer movement;        // std::uint8_t, 0 or 1
  std::vector<std::pair<std::string, CsvColumnBuffer>> extra;  // double; name as in the header
};

// Reads a whole CSV file into columns, as read_csv would into a Recording (the same errors, the same
// metadata). A file in a line dialect (DialectKind::Lines) is not a table: std::invalid_argument;
// read it with read_csv.
CsvColumns read_csv_columns(const std::string& path, const CsvReadOptions& options = {});
// Same on text already in memory; `name` stands for the file in messages.
CsvColumns read_csv_text_columns(std::string_view text, std::string_view name,
                                 const CsvReadOptions& options = {});

// Writes a whole recording as an imulab raw log, numbers in shortest round-trip form: a
// CsvRecordingWriter given the recording as its one chunk.
void write_csv(const std::string& path, const Recording& recording);

class OutputFile;

// The optional columns of a raw-log row, in the order they are written after time_s.
struct CsvRowColumns {
  bool sequence = false, device_time = false, temperature = false;
  bool mag = false, truth_q = false, truth_pos = false, movement = false;
  std::vector<std::string> extra;  // names, unit included
  bool operator==(const CsvRowColumns&) const = default;
};

// A recording written as an imulab raw log chunk by chunk, in memory that does not grow with its
// length. The columns are those of the first chunk; every later chunk must have the same. The file
// appears at commit(), whole (OutputFile: never through a link); a throw before it leaves the target
// as it was. A sample with a non-finite time, acceleration, rate or temperature is refused with its
// row number.
class CsvRecordingWriter {
 public:
  explicit CsvRecordingWriter(std::string path);
  ~CsvRecordingWriter();
  CsvRecordingWriter(const CsvRecordingWriter&) = delete;
  CsvRecordingWriter& operator=(const CsvRecordingWriter&) = delete;

  // The first chunk with rows decides the columns and (with the chunks before it) the header.
  void append(const Recording& chunk);
  // Renames the file onto the path. `final_meta`, when given and unlike the first chunk's metadata
  // (a reader's counters known only at the end), replaces it in the header: the rows are then
  // copied once behind the new header.
  void commit(const Metadata* final_meta = nullptr);
  std::size_t rows() const { return rows_; }

 private:
  void open(const Metadata& meta, const CsvRowColumns& columns);

  std::string path_;
  std::unique_ptr<OutputFile> out_;
  std::optional<CsvRowColumns> columns_;      // set by the first chunk with rows
  std::optional<CsvRowColumns> first_empty_;  // the columns of a first chunk without rows
  Metadata meta_;                             // as written in the header
  std::size_t header_bytes_ = 0;
  std::size_t rows_ = 0;
  std::string buffer_;
};

// Streaming raw-log writer for live recording. time_s is written to the µs (a device's clock has no
// finer step; 69.10000000000001 s is written 69.1), the other numbers in shortest round-trip form.
// Rows go to the OS at the first flush_if_due() after
// `flush_interval` of wall time, so a crash of the process loses about that much; the file is valid
// CSV after every flush (a row is never split across flushes).
class CsvLogWriter {
 public:
  struct Layout {
    // The row's columns: sequence, device time, temperature, the magnetometer (fields left empty on
    // rows without a reading), the reference orientation (true_qw..true_qz) and position
    // (true_pos_x_m..), extra columns. No movement column (the constructor refuses it).
    CsvRowColumns columns{.sequence = true,
                          .device_time = true,
                          .temperature = true,
                          .mag = false,
                          .truth_q = false,
                          .truth_pos = false,
                          .movement = false,
                          .extra = {}};
    // Metadata whose values change while recording (counters): `# key: value` lines with room for
    // `width` characters, rewritten in place at every flush (set_live_meta), so that even a file cut by
    // a crash carries the values of its last flush.
    std::vector<std::pair<std::string, std::size_t>> live_meta;
  };
  // The reference of one row, for layouts with truth_q / truth_pos (NaN where it dropped out).
  struct Truth {
    Quatd q_earth_sensor = Quatd::identity();
    Vec3d pos_m = Vec3d::Zero();
  };
  CsvLogWriter(const std::string& path, const Metadata& meta, Layout layout,
               std::chrono::milliseconds flush_interval = std::chrono::milliseconds(100));
  ~CsvLogWriter();
  CsvLogWriter(const CsvLogWriter&) = delete;
  CsvLogWriter& operator=(const CsvLogWriter&) = delete;

  // Appends one row; `extra` has one value per Layout::columns.extra entry.
  void append(const ImuSampled& sample, std::span<const double> extra = {});
  // Same, with the reference columns the layout asks for.
  void append_with_truth(const ImuSampled& sample, const Truth& truth, std::span<const double> extra = {});
  // New value of a Layout::live_meta key, written at the next flush. Throws std::invalid_argument for
  // an unknown key, a value longer than its width, or a line break.
  void set_live_meta(std::string_view key, std::string_view value);
  // Flushes when `flush_interval` has passed since the last flush. Called after a batch of rows and
  // the counters set for them (set_live_meta), so that a flush never holds rows its counters do not
  // count, nor counters of rows it does not hold.
  void flush_if_due();
  // Hands buffered rows to the OS now. When a write fails (std::system_error; a full disk:
  // std::errc::no_space_on_device) the file is cut back to the end of the last flush, a whole
  // row, and closed: rows() is then what the file holds, and further appends throw.
  void flush();
  void close();  // flush and close; further appends throw
  std::size_t rows() const { return rows_; }

 private:
  std::string path_;
  Layout layout_;
  std::chrono::milliseconds flush_interval_;
  std::chrono::steady_clock::time_point last_flush_;
  std::string buffer_;
  int fd_ = -1;
  std::size_t rows_ = 0;
  std::uint64_t flushed_bytes_ = 0;  // bytes, the file's size after the last flush
  std::size_t flushed_rows_ = 0;     // rows in the file after the last flush
  struct LiveMeta {
    std::string key;
    std::size_t width = 0;
    std::size_t offset = 0;  // file offset of the value
    std::string value;
    bool dirty = false;
  };
  std::vector<LiveMeta> live_;
};

}  // namespace imulab::host
