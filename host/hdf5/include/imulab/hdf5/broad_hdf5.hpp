// The BROAD benchmark's HDF5 layout (Laidig et al., Data 6(7) 2021):
// imu_acc, imu_gyr, imu_mag (N×3 float64), movement (N, bool), opt_pos (N×3), opt_quat (N×4, w x y z,
// sensor-to-ENU), root attributes `sampling_rate` (Hz) and `info`.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "imulab/io/recording.hpp"

namespace imulab::host {

// True when the file starts with the HDF5 signature (\x89HDF\r\n\x1a\n).
bool is_hdf5_file(const std::string& path);

// Reads a BROAD-layout file. Sample i gets t = i / sampling_rate unless the file carries a `time_s`
// dataset (written by imulab for logs whose rate is not constant). Datasets `seq`, `device_time_us`
// and `temp_c`, when present, fill the sample fields; other 1-D float64 datasets under /imulab_extra
// become extra columns. Throws InputError naming the file and dataset.
Recording read_broad_hdf5(const std::string& path);

// What to read besides the samples, truth orientation and movement flags. Orientation evaluation
// needs none of these, and leaving them out skips a third of the decompression.
struct BroadReadOptions {
  bool magnetometer = true;  // imu_mag
  bool position = true;      // opt_pos
  bool extra = true;         // the imulab_extra columns
};
Recording read_broad_hdf5(const std::string& path, const BroadReadOptions& options);

// Writes a recording in the BROAD layout (gzip-compressed, chunked), so BROAD tools read it. What the
// layout has no place for (time, sequence, device time, temperature, extra columns, metadata) is
// kept in additional datasets and attributes, so read_broad_hdf5 gives the recording back. A
// BroadHdf5Writer given the recording as its one chunk.
void write_broad_hdf5(const std::string& path, const Recording& recording);

// The same chunk by chunk, in memory that does not grow with the recording: the datasets grow as
// chunks are appended. The columns are those of the first chunk with rows; a later chunk with other
// columns is a std::logic_error. `time_s` is written only when the times are not i / rate of the
// metadata's rate (or when it states none). The file appears at commit(), whole (OutputFile); the
// attributes come from `final_meta` when given (a reader's counters over the whole file), else
// from the first chunk.
class BroadHdf5Writer {
 public:
  explicit BroadHdf5Writer(std::string path);
  ~BroadHdf5Writer();
  BroadHdf5Writer(const BroadHdf5Writer&) = delete;
  BroadHdf5Writer& operator=(const BroadHdf5Writer&) = delete;
  void append(const Recording& chunk);
  void commit(const Metadata* final_meta = nullptr);
  std::size_t rows() const;

 private:
  struct Impl;
  std::string path_;
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<Recording> first_empty_;  // a first chunk without rows: its metadata
};

}  // namespace imulab::host
