#include "imulab/hdf5/log_io.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <stdexcept>
#include <utility>

#include "imulab/hdf5/broad_hdf5.hpp"
#include "imulab/rosbag/ros_bag.hpp"

namespace imulab::host {

namespace {
void check_readable(const std::string& path) {
  if (!std::filesystem::exists(path)) throw InputError({path, 0, 0, {}, {}}, "no such file");
  if (std::filesystem::is_directory(path))
    throw InputError({path, 0, 0, {}, {}}, "is a directory, not a log file");
  // A log's format is told from its first bytes and it is read in pieces, by offset: a pipe would
  // lose what was looked at, and its reads failed as "Illegal seek" (or blocked on a FIFO nobody writes).
  if (!std::filesystem::is_regular_file(path))
    throw InputError({path, 0, 0, {}, {}},
                     "not a regular file (a pipe, a FIFO or a device): save the log to a file first");
}
}  // namespace

LogFormat detect_format(const std::string& path) {
  check_readable(path);
  if (is_hdf5_file(path)) return LogFormat::BroadHdf5;
  if (mcap::is_mcap_file(path)) return LogFormat::Mcap;
  if (is_sqlite_file(path)) return LogFormat::Ros2Sqlite;
  return LogFormat::Csv;
}

const char* format_name(LogFormat format) {
  switch (format) {
    case LogFormat::BroadHdf5:
      return "broad-hdf5";
    case LogFormat::Mcap:
      return "mcap";
    case LogFormat::Ros2Sqlite:
      return "ros2-sqlite3";
    case LogFormat::Csv:
      break;
  }
  return "csv";
}

LogFormat format_for_output(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext == ".h5" || ext == ".hdf5" || ext == ".hdf") return LogFormat::BroadHdf5;
  if (ext == ".csv" || ext == ".txt" || ext == ".tsv") return LogFormat::Csv;
  if (ext == ".mcap") return LogFormat::Mcap;
  if (ext == ".db3")
    throw std::invalid_argument(path +
                                ": .db3 bags are read, not written; write .mcap (ROS 2 plays MCAP bags)");
  throw std::invalid_argument(path + ": cannot tell the output format from the extension '" + ext +
                              "' (use .csv for the raw-log CSV, .hdf5 for the BROAD layout, .mcap for MCAP)");
}

Recording load_recording(const std::string& path, const CsvReadOptions& csv_options) {
  switch (detect_format(path)) {
    case LogFormat::BroadHdf5:
      return read_broad_hdf5(path);
    case LogFormat::Mcap:
    case LogFormat::Ros2Sqlite:
      return read_ros_bag(path, csv_options.topic);
    case LogFormat::Csv:
      break;
  }
  return read_csv(path, csv_options);
}

void save_recording(const std::string& path, const Recording& recording) {
  LogChunkWriter w(path);
  w.append(recording);
  w.commit();
}

LogChunkWriter::LogChunkWriter(const std::string& path, std::string_view mcap_compression) {
  const LogFormat f = format_for_output(path);
  const mcap::Compression compression = mcap::parse_compression(mcap_compression);
  if (f == LogFormat::BroadHdf5)
    hdf5_ = std::make_unique<BroadHdf5Writer>(path);
  else if (f == LogFormat::Mcap)
    mcap_ = std::make_unique<McapRecordingWriter>(path, compression);
  else
    csv_ = std::make_unique<CsvRecordingWriter>(path);
}

LogChunkWriter::~LogChunkWriter() = default;

void LogChunkWriter::append(const Recording& chunk) {
  if (csv_)
    csv_->append(chunk);
  else if (mcap_)
    mcap_->append(chunk);
  else
    hdf5_->append(chunk);
}

void LogChunkWriter::commit(const Metadata* final_meta) {
  if (csv_)
    csv_->commit(final_meta);
  else if (mcap_)
    mcap_->commit(final_meta);
  else
    hdf5_->commit(final_meta);
}

std::size_t LogChunkWriter::rows() const {
  if (csv_) return csv_->rows();
  return mcap_ ? mcap_->rows() : hdf5_->rows();
}

LogChunkReader::LogChunkReader(const std::string& path, const CsvReadOptions& csv_options,
                               std::size_t csv_block_bytes) {
  format_ = detect_format(path);  // refuses what is not a readable regular file
  if (format_ == LogFormat::Csv) {
    csv_ = std::make_unique<CsvChunkReader>(path, csv_options, csv_block_bytes);
  } else {
    whole_ = std::make_unique<Recording>(
        format_ == LogFormat::BroadHdf5 ? read_broad_hdf5(path) : read_ros_bag(path, csv_options.topic));
    meta_ = whole_->meta;
  }
}

LogChunkReader::~LogChunkReader() = default;

bool LogChunkReader::next(Recording& chunk) {
  const bool first = std::exchange(first_, false);
  if (csv_) {
    if (csv_->next(chunk)) return true;
    if (!first) return false;
    chunk = Recording{};  // an empty file still tells its metadata
    chunk.meta = csv_->metadata();
    return true;
  }
  if (!whole_) return false;
  chunk = std::move(*whole_);
  whole_.reset();
  return true;
}

const Metadata& LogChunkReader::metadata() const { return csv_ ? csv_->metadata() : meta_; }

}  // namespace imulab::host
