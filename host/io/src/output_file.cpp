#include "imulab/io/output_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <stdexcept>
#include <system_error>
#include <vector>

#include <fmt/format.h>

namespace imulab::host {
namespace {

// A std::system_error, so that a caller can tell a full disk (ENOSPC) from other failures.
[[noreturn]] void fail(const std::string& what, const std::string& path, int err) {
  throw std::system_error(err, std::generic_category(), fmt::format("{}: {}", path, what));
}

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

}  // namespace

void check_output_path(const std::string& output, std::initializer_list<std::string_view> inputs) {
  struct stat out {};
  if (::stat(output.c_str(), &out) != 0) return;  // a new file (or a dangling link, which rename replaces)
  if (!S_ISREG(out.st_mode))
    throw std::invalid_argument(
        fmt::format("{}: is {}: refusing to write over it", output, kind_of(out.st_mode)));
  for (const auto in : inputs) {
    if (in.empty()) continue;
    struct stat s {};
    if (::stat(std::string(in).c_str(), &s) == 0 && s.st_dev == out.st_dev && s.st_ino == out.st_ino)
      throw std::invalid_argument(
          fmt::format("{}: is the input {} (the same file): refusing to overwrite it; choose another output",
                      output, in));
  }
}

OutputFile::OutputFile(std::string path) : path_(std::move(path)) {
  check_output_path(path_);
  const std::filesystem::path target(path_);
  const std::filesystem::path dir =
      target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  std::string name = (dir / ("." + target.filename().string() + ".XXXXXX")).string();
  std::vector<char> buf(name.begin(), name.end());
  buf.push_back('\0');
  fd_ = ::mkostemp(buf.data(), O_CLOEXEC);
  if (fd_ < 0) fail("cannot create a temporary file beside it", path_, errno);
  temp_ = buf.data();
  ::fchmod(fd_, 0644);  // mkstemp makes 0600; a log or a plot is for others to read too
}

OutputFile::~OutputFile() {
  if (committed_) return;
  if (fd_ >= 0) ::close(fd_);
  ::unlink(temp_.c_str());
}

void write_all(int fd, const std::string& path, std::string_view data) {
  while (!data.empty()) {
    const ssize_t w = ::write(fd, data.data(), data.size());
    if (w < 0) {
      if (errno == EINTR) continue;
      fail("cannot write", path, errno);
    }
    data.remove_prefix(static_cast<std::size_t>(w));
  }
}

void OutputFile::write(std::string_view data) { write_all(fd_, path_, data); }

void OutputFile::commit() {
  if (::fsync(fd_) != 0) fail("cannot write", path_, errno);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) fail("cannot write", path_, errno);
  check_output_path(path_);  // nothing but a regular file appeared there meanwhile
  if (::rename(temp_.c_str(), path_.c_str()) != 0) fail("cannot replace", path_, errno);
  committed_ = true;
}

void write_file(const std::string& path, std::string_view text) {
  OutputFile out(path);
  out.write(text);
  out.commit();
}

int open_stream_output(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK, 0644);
  if (fd < 0) {
    if (errno == ELOOP)
      throw std::runtime_error(fmt::format("{}: is a symbolic link: refusing to write through it", path));
    fail("cannot open for writing", path, errno);
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw std::runtime_error(fmt::format("{}: is {}: refusing to write into it", path, kind_of(st.st_mode)));
  }
  // Regular: truncate now (not at open, which would have emptied a FIFO's reader or a device) and
  // write blocking again.
  if (::ftruncate(fd, 0) != 0 || ::fcntl(fd, F_SETFL, 0) != 0) {
    const int err = errno;
    ::close(fd);
    fail("cannot open for writing", path, err);
  }
  return fd;
}

}  // namespace imulab::host
