// How every writer of the project creates its files, so that none destroys its input or follows a
// link it did not make.
//
// A file written whole (a converted log, an orientation or navigation CSV, a calibration, a plot)
// goes through OutputFile: the bytes go to a new temporary file in the target's folder, created
// exclusively (mkstemp: a name that already exists, a planted link included, is never opened), which
// replaces the target by rename() at commit(). rename() replaces a link at the target itself, never
// the file it points to, and a reader of the target sees the old file or the whole new one. Without
// commit() (an error, an exception, a full disk) the temporary file is removed and the target is as
// it was.
//
// A stream that must survive a crash up to its last flush (a live recording) cannot wait for a
// rename: open_stream_output() writes in place, but never through a symbolic link and never into
// anything but a regular file.
#pragma once

#include <initializer_list>
#include <string>
#include <string_view>

namespace imulab::host {

// Throws std::invalid_argument when `output` exists and is not a regular file (a directory, a device
// node, a FIFO, a socket), or is the same file as one of `inputs` (same device and inode: through a
// hard or a symbolic link too). Empty input names are skipped. The verbs call it before they read.
void check_output_path(const std::string& output, std::initializer_list<std::string_view> inputs = {});

class OutputFile {
 public:
  // Creates the temporary file beside `path`; throws std::runtime_error (with the reason) when it
  // cannot, std::invalid_argument when check_output_path refuses `path`.
  explicit OutputFile(std::string path);
  ~OutputFile();  // removes the temporary file unless committed
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  void write(std::string_view bytes);  // all of it; throws std::runtime_error naming the target
  // The temporary file's name, for a library that opens files by name (HDF5); it must have
  // closed the file before commit().
  const std::string& temp_path() const { return temp_; }
  const std::string& path() const { return path_; }
  // Flushes to the disk, closes and renames onto the target; throws std::runtime_error (the target
  // is then untouched).
  void commit();

 private:
  std::string path_;
  std::string temp_;
  int fd_ = -1;
  bool committed_ = false;
};

// Writes all of `data` to `fd`, again after EINTR; throws std::system_error naming `path`, its code
// the reason (std::errc::no_space_on_device: the disk is full).
void write_all(int fd, const std::string& path, std::string_view data);

// Writes `text` to `path` through an OutputFile.
void write_file(const std::string& path, std::string_view text);

// Opens `path` for writing in place (created 0644 if absent, else truncated): refuses a symbolic link
// (O_NOFOLLOW) and anything but a regular file. Returns the descriptor; throws std::runtime_error.
int open_stream_output(const std::string& path);

}  // namespace imulab::host
