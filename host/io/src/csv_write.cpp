// Raw-log writers (csv_log.hpp): a recording chunk by chunk (CsvRecordingWriter; write_csv is its
// one-chunk case) and the streaming, crash-safe writer of live recording (CsvLogWriter). Numbers in shortest
// round-trip form; the live log's time to the µs.
#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

#include "imulab/io/csv_log.hpp"
#include "imulab/io/csv_schema.hpp"
#include "imulab/io/output_file.hpp"

namespace imulab::host {
namespace {

using namespace csv_detail;

[[noreturn]] void throw_io(std::string_view what, const std::string& path, int err) {
  throw std::runtime_error(fmt::format("{} {}: {}", what, path, std::strerror(err)));
}

void close_fd(int fd, const std::string& path) {
  if (::close(fd) != 0) throw_io("cannot close", path, errno);
}

void append_number(std::string& b, double v) {
  if (std::isnan(v)) return;  // empty field: a dropout
  char tmp[32];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, v);
  b.append(tmp, r.ptr);
}

template <typename Int>
void append_integer(std::string& b, Int v) {
  char tmp[24];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, v);
  b.append(tmp, r.ptr);
}

void append_name(std::string& b, std::string_view name) {
  if (name.find_first_of(",;\t\"") == std::string_view::npos) {
    b += name;
    return;
  }
  b += '"';
  for (char c : name) {
    if (c == '"') b += '"';
    b += c;
  }
  b += '"';
}

std::string metadata_block(const Metadata& meta) {
  std::string out = fmt::format("# format: {}\n# format_version: {}\n", kFormatName, kFormatVersion);
  for (const auto& [k, v] : meta.entries()) {
    if (k == "format" || k == "format_version") continue;
    std::string read_key, read_value;
    const std::string line = "# " + k + ": " + escape_meta_value(v);
    if (!parse_meta_line(line, read_key, read_value) || read_key != k || read_value != v)
      throw std::invalid_argument(
          fmt::format("metadata entry '{}' cannot be written (a key is letters, digits, "
                      "'_', '-', '.'; a value has no leading or trailing spaces)",
                      k));
    out += line;
    out += '\n';
  }
  return out;
}

std::string header_row(const CsvRowColumns& l) {
  std::string out;
  auto col = [&](CsvField f) {
    if (!out.empty()) out += ',';
    out += kRawLogNames[idx(f)];
  };
  col(CsvField::Time);
  if (l.sequence) col(CsvField::Sequence);
  if (l.device_time) col(CsvField::DeviceTime);
  for (std::size_t k = 0; k < 6; ++k) col(offset(CsvField::AccX, k));
  if (l.temperature) col(CsvField::Temperature);
  if (l.mag)
    for (std::size_t k = 0; k < 3; ++k) col(offset(CsvField::MagX, k));
  if (l.truth_q)
    for (std::size_t k = 0; k < 4; ++k) col(offset(CsvField::TrueQw, k));
  if (l.truth_pos)
    for (std::size_t k = 0; k < 3; ++k) col(offset(CsvField::TruePosX, k));
  if (l.movement) col(CsvField::Movement);
  for (std::size_t e = 0; e < l.extra.size(); ++e) {
    const std::string& name = l.extra[e];
    if (classify(name).kind != Classified::Kind::Extra || trim(name) != name ||
        name.find_first_of("\r\n") != std::string::npos)
      throw std::invalid_argument(
          fmt::format("extra column name '{}' cannot be written: a reader would take it for a known field or "
                      "not read it back",
                      name));
    for (std::size_t j = 0; j < e; ++j) {
      if (l.extra[j] == name)
        throw std::invalid_argument(fmt::format("extra column '{}' appears twice", name));
    }
    out += ',';
    append_name(out, name);
  }
  out += '\n';
  return out;
}

void check_finite(double v, std::size_t row, std::string_view what) {
  if (!std::isfinite(v))
    throw std::invalid_argument(
        fmt::format("row {}: {} is {}; sensor and time values must be finite", row, what, v));
}

void check_sample(const ImuSampled& s, bool temperature, std::size_t row) {
  check_finite(s.time_s, row, "time_s");
  for (int k = 0; k < 3; ++k) {
    check_finite(s.acc_sensor_mps2[k], row, "acceleration");
    check_finite(s.gyr_sensor_radps[k], row, "angular rate");
  }
  if (temperature) check_finite(s.temperature_c, row, "temperature");
}

// The reference columns of one row, true_qw..true_qz and true_pos_*_m, those given.
void append_truth(std::string& b, const Quatd* q, const Vec3d* pos) {
  if (q != nullptr)
    for (double v : {q->w, q->x, q->y, q->z}) {
      b += ',';
      append_number(b, v);
    }
  if (pos != nullptr)
    for (int k = 0; k < 3; ++k) {
      b += ',';
      append_number(b, (*pos)[k]);
    }
}

// A live log's time to the µs, the resolution of a device's clock (device_time_us): a time stamp
// that arithmetic left a bit off the µs it stands for (69.10000000000001) is written as that µs
// (69.1), which reads back as the double nearest to it. Beyond 2⁵³ µs (285 years) as it is.
void append_time_us(std::string& b, double t) {
  const double us = std::round(t * 1e6);
  if (!(std::fabs(us) < 9e15)) {
    append_number(b, t);
    return;
  }
  auto n = static_cast<std::int64_t>(us);
  if (n < 0) {
    b += '-';
    n = -n;
  }
  append_integer(b, n / 1000000);
  std::int64_t frac = n % 1000000;
  if (frac == 0) return;
  std::array<char, 6> d{};
  for (std::size_t i = d.size(); i-- > 0; frac /= 10) d[i] = static_cast<char>('0' + frac % 10);
  std::size_t len = d.size();
  while (d[len - 1] == '0') --len;
  b += '.';
  b.append(d.data(), len);
}

// `time_us`: time to the µs (the live log) rather than in shortest round-trip form.
void append_sample(std::string& b, const ImuSampled& s, bool seq, bool dev, bool temp, bool time_us = false) {
  if (time_us) {
    append_time_us(b, s.time_s);
  } else {
    append_number(b, s.time_s);
  }
  if (seq) {
    b += ',';
    append_integer(b, s.sequence);
  }
  if (dev) {
    b += ',';
    append_integer(b, s.device_time_us);
  }
  for (int k = 0; k < 3; ++k) {
    b += ',';
    append_number(b, s.acc_sensor_mps2[k]);
  }
  for (int k = 0; k < 3; ++k) {
    b += ',';
    append_number(b, s.gyr_sensor_radps[k]);
  }
  if (temp) {
    b += ',';
    append_number(b, s.temperature_c);
  }
}

CsvRowColumns columns_of(const Recording& r, const std::string& path) {
  const std::size_t n = r.samples.size();
  auto check_size = [&](std::size_t size, std::string_view what) {
    if (size != 0 && size != n)
      throw std::invalid_argument(fmt::format("{}: {} has {} entries for {} samples", path, what, size, n));
  };
  check_size(r.truth_q_earth_sensor.size(), "truth_q_earth_sensor");
  check_size(r.truth_pos_m.size(), "truth_pos_m");
  check_size(r.movement.size(), "movement");
  CsvRowColumns l;
  l.sequence = r.has_sequence;
  l.device_time = r.has_device_time;
  l.temperature = r.has_temperature;
  l.mag = r.has_mag;
  l.truth_q = !r.truth_q_earth_sensor.empty();
  l.truth_pos = !r.truth_pos_m.empty();
  l.movement = !r.movement.empty();
  for (const auto& e : r.extra) {
    if (e.values.size() != n)
      throw std::invalid_argument(fmt::format("{}: extra column '{}' has {} values for {} samples", path,
                                              e.name, e.values.size(), n));
    l.extra.push_back(e.name);
  }
  return l;
}

// Copies `bytes` bytes of the file `from` starting at `offset` to `to`.
void copy_tail(const std::string& from, std::size_t offset, OutputFile& to) {
  const int fd = ::open(from.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) throw_io("cannot reopen", from, errno);
  std::string block(1U << 20U, '\0');
  try {
    for (auto at = static_cast<off_t>(offset);;) {
      const ssize_t got = ::pread(fd, block.data(), block.size(), at);
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw_io("cannot read", from, errno);
      if (got == 0) break;
      to.write(std::string_view(block.data(), static_cast<std::size_t>(got)));
      at += got;
    }
  } catch (...) {
    ::close(fd);
    throw;
  }
  close_fd(fd, from);
}

}  // namespace

void write_csv(const std::string& path, const Recording& r) {
  CsvRecordingWriter w(path);
  w.append(r);
  w.commit();
}

CsvRecordingWriter::CsvRecordingWriter(std::string path) : path_(std::move(path)) {}
CsvRecordingWriter::~CsvRecordingWriter() = default;

void CsvRecordingWriter::open(const Metadata& meta, const CsvRowColumns& columns) {
  buffer_ = metadata_block(meta) + header_row(columns);
  header_bytes_ = buffer_.size();
  meta_ = meta;
  columns_ = columns;
  out_ = std::make_unique<OutputFile>(path_);
}

void CsvRecordingWriter::append(const Recording& r) {
  const CsvRowColumns l = columns_of(r, path_);
  if (r.samples.empty()) {
    // Without rows a chunk cannot show its truth, magnetometer or movement columns: the first
    // chunk with rows decides, and this one's metadata is kept for the header.
    if (!columns_ && !first_empty_) {
      first_empty_ = l;
      meta_ = r.meta;
    }
    return;
  }
  if (!columns_) {
    open(first_empty_ ? meta_ : r.meta, l);
  } else if (l != *columns_) {
    throw std::logic_error(fmt::format("{}: a chunk with the columns {} after a first with {}", path_,
                                       header_row(l), header_row(*columns_)));
  }
  const std::size_t n = r.samples.size();
  for (std::size_t i = 0; i < n; ++i) check_sample(r.samples[i], l.temperature, rows_ + i);
  constexpr std::size_t kFlushBytes = 1U << 20U;
  buffer_.reserve(kFlushBytes + 4096);
  for (std::size_t i = 0; i < n; ++i) {
    append_sample(buffer_, r.samples[i], l.sequence, l.device_time, l.temperature);
    if (l.mag) {
      for (int k = 0; k < 3; ++k) {
        buffer_ += ',';
        append_number(buffer_, r.samples[i].mag_sensor_uT[k]);
      }
    }
    append_truth(buffer_, l.truth_q ? &r.truth_q_earth_sensor[i] : nullptr,
                 l.truth_pos ? &r.truth_pos_m[i] : nullptr);
    if (l.movement) {
      buffer_ += ',';
      append_integer(buffer_, r.movement[i] != 0 ? 1 : 0);
    }
    for (const auto& e : r.extra) {
      buffer_ += ',';
      append_number(buffer_, e.values[i]);
    }
    buffer_ += '\n';
    if (buffer_.size() >= kFlushBytes) {
      out_->write(buffer_);
      buffer_.clear();
    }
  }
  rows_ += n;
}

void CsvRecordingWriter::commit(const Metadata* final_meta) {
  if (!columns_) open(meta_, first_empty_.value_or(CsvRowColumns{}));  // no rows: a header-only file
  out_->write(buffer_);
  buffer_.clear();
  if (final_meta == nullptr || final_meta->entries() == meta_.entries()) {
    out_->commit();
    return;
  }
  // The header grew or changed: a second file with the final header, the rows copied behind it.
  OutputFile again(path_);
  again.write(metadata_block(*final_meta) + header_row(*columns_));
  copy_tail(out_->temp_path(), header_bytes_, again);
  again.commit();
}

CsvLogWriter::CsvLogWriter(const std::string& path, const Metadata& meta, Layout layout,
                           std::chrono::milliseconds flush_interval)
    : path_(path), layout_(std::move(layout)), flush_interval_(flush_interval) {
  const CsvRowColumns& l = layout_.columns;
  if (l.movement)
    throw std::invalid_argument(fmt::format("CsvLogWriter {}: a live log has no movement column", path_));
  buffer_ = metadata_block(meta);
  for (const auto& [key, width] : layout_.live_meta) {
    if (meta.get(key))
      throw std::invalid_argument(
          fmt::format("CsvLogWriter {}: live key '{}' is also in the metadata", path_, key));
    buffer_ += "# " + key + ": ";
    live_.push_back({key, width, buffer_.size(), {}, false});
    buffer_.append(width, ' ');
    buffer_ += '\n';
  }
  buffer_ += header_row(l);
  fd_ = open_stream_output(path_);
  flush();  // the header is on disk at once: the file is readable from the start
}

CsvLogWriter::~CsvLogWriter() {
  try {
    close();
  } catch (...) {  // a destructor cannot report; call close() to see errors
  }
}

void CsvLogWriter::append(const ImuSampled& sample, std::span<const double> extra) {
  if (layout_.columns.truth_q || layout_.columns.truth_pos)
    throw std::logic_error(
        fmt::format("CsvLogWriter {}: the layout has truth columns; pass the truth", path_));
  append_with_truth(sample, Truth{}, extra);
}

void CsvLogWriter::append_with_truth(const ImuSampled& sample, const Truth& truth,
                                     std::span<const double> extra) {
  if (fd_ < 0) throw std::logic_error(fmt::format("CsvLogWriter {}: append after close", path_));
  if (extra.size() != layout_.columns.extra.size())
    throw std::invalid_argument(fmt::format("CsvLogWriter {}: {} extra values for {} extra columns", path_,
                                            extra.size(), layout_.columns.extra.size()));
  const CsvRowColumns& c = layout_.columns;
  check_sample(sample, c.temperature, rows_);
  append_sample(buffer_, sample, c.sequence, c.device_time, c.temperature, true);
  if (c.mag) {  // empty fields between the magnetometer's readings (NaN)
    for (int k = 0; k < 3; ++k) {
      buffer_ += ',';
      append_number(buffer_, sample.mag_sensor_uT[k]);
    }
  }
  append_truth(buffer_, c.truth_q ? &truth.q_earth_sensor : nullptr, c.truth_pos ? &truth.pos_m : nullptr);
  for (double v : extra) {
    buffer_ += ',';
    append_number(buffer_, v);
  }
  buffer_ += '\n';
  ++rows_;
}

void CsvLogWriter::flush_if_due() {
  if (std::chrono::steady_clock::now() - last_flush_ >= flush_interval_) flush();
}

void CsvLogWriter::set_live_meta(std::string_view key, std::string_view value) {
  for (LiveMeta& m : live_) {
    if (m.key != key) continue;
    if (value.size() > m.width || value.find_first_of("\r\n") != std::string_view::npos)
      throw std::invalid_argument(fmt::format(
          "CsvLogWriter {}: value for '{}' longer than {} or not one line: {}", path_, key, m.width, value));
    m.value = std::string(value);
    m.dirty = true;
    return;
  }
  throw std::invalid_argument(fmt::format("CsvLogWriter {}: '{}' is not a live metadata key", path_, key));
}

void CsvLogWriter::flush() {
  if (fd_ < 0) return;
  try {
    write_all(fd_, path_, buffer_);
  } catch (...) {
    // A full disk takes part of the buffer: the file is cut back to its last flush, which ended on a
    // whole row, and closed, so that neither a retry nor close() writes a row twice or half. (If even
    // the cut fails, the write's error is still the one to report.)
    [[maybe_unused]] const int cut = ::ftruncate(fd_, static_cast<off_t>(flushed_bytes_));
    ::close(fd_);
    fd_ = -1;
    buffer_.clear();
    rows_ = flushed_rows_;
    throw;
  }
  flushed_bytes_ += buffer_.size();
  flushed_rows_ = rows_;
  for (LiveMeta& m : live_) {  // after the rows: the counters never describe rows the file lacks
    if (!m.dirty) continue;
    std::string v = m.value;
    v.append(m.width - v.size(), ' ');
    if (::pwrite(fd_, v.data(), v.size(), static_cast<off_t>(m.offset)) != static_cast<ssize_t>(v.size()))
      throw_io("cannot write", path_, errno);
    m.dirty = false;
  }
  buffer_.clear();
  last_flush_ = std::chrono::steady_clock::now();
}

void CsvLogWriter::close() {
  if (fd_ < 0) return;
  flush();
  const int fd = fd_;
  fd_ = -1;
  close_fd(fd, path_);
}

}  // namespace imulab::host
