// Reading and writing recordings whatever their format: the one entry point the commands use.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

#include "imulab/io/csv_chunks.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

// Mcap and Ros2Sqlite are ROS 2 bags (imulab/rosbag/ros_bag.hpp); .db3 is read, not written.
enum class LogFormat { Csv, BroadHdf5, Mcap, Ros2Sqlite };

// Format of an existing file: HDF5, MCAP or SQLite by its signature, CSV otherwise. InputError for a
// path that is missing, a directory, or not a regular file (a pipe: its first bytes would be lost).
LogFormat detect_format(const std::string& path);
// Format for a file to be written, from its extension (.h5/.hdf5/.hdf → HDF5, .csv/.txt → CSV,
// .mcap → MCAP); throws std::invalid_argument for anything else.
LogFormat format_for_output(const std::string& path);
// "csv", "broad-hdf5", "mcap", "ros2-sqlite3".
const char* format_name(LogFormat format);

Recording load_recording(const std::string& path, const CsvReadOptions& csv_options = {});
void save_recording(const std::string& path, const Recording& recording);

class BroadHdf5Writer;
class McapRecordingWriter;

// A recording written chunk by chunk in the format its path's extension names (format_for_output):
// a CsvRecordingWriter, a BroadHdf5Writer or a McapRecordingWriter. save_recording is its one-chunk case.
class LogChunkWriter {
 public:
  // `mcap_compression`: an MCAP file's chunks ("zstd", "lz4" or "none"; std::invalid_argument
  // otherwise); the other formats have none to choose.
  explicit LogChunkWriter(const std::string& path, std::string_view mcap_compression = "zstd");
  ~LogChunkWriter();
  LogChunkWriter(const LogChunkWriter&) = delete;
  LogChunkWriter& operator=(const LogChunkWriter&) = delete;
  void append(const Recording& chunk);
  // The file appears whole; `final_meta` (when given) replaces the first chunk's metadata.
  void commit(const Metadata* final_meta = nullptr);
  std::size_t rows() const;

 private:
  std::unique_ptr<CsvRecordingWriter> csv_;
  std::unique_ptr<BroadHdf5Writer> hdf5_;
  std::unique_ptr<McapRecordingWriter> mcap_;
};

// A log file read in chunks of whole samples, whatever its format: a CSV by CsvChunkReader (memory
// flat in the file's size), a BROAD HDF5 file or a ROS 2 bag as one chunk (read whole). Throws
// InputError as load_recording does.
class LogChunkReader {
 public:
  LogChunkReader(const std::string& path, const CsvReadOptions& csv_options = {},
                 std::size_t csv_block_bytes = 8U << 20U);
  ~LogChunkReader();
  LogChunkReader(const LogChunkReader&) = delete;
  LogChunkReader& operator=(const LogChunkReader&) = delete;

  // The next samples into `chunk`, replacing what it held; false at the end. The first chunk (even
  // of an empty file) carries the file's metadata and tells which columns it has.
  bool next(Recording& chunk);
  LogFormat format() const { return format_; }
  // The metadata with the reader's counters of every chunk so far (csv_* keys of a CSV).
  const Metadata& metadata() const;

 private:
  LogFormat format_;
  std::unique_ptr<CsvChunkReader> csv_;  // nullptr for HDF5 and bags
  std::unique_ptr<Recording> whole_;     // the HDF5 or bag recording until handed out
  Metadata meta_;
  bool first_ = true;
};

}  // namespace imulab::host
