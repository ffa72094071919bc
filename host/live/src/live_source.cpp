// A live device over a serial link (live_source.hpp).
#include "imulab/live/live_source.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "imulab/io/float_decimal.hpp"

namespace imulab::host {

namespace {
constexpr std::size_t kDetectBytes = 256;  // at most this many bytes to tell binary from text
constexpr std::size_t kMaxLine = 512;      // longer text lines are junk
constexpr std::size_t kMaxPending = 4096;  // raw samples held while waiting for device info

// s += c, counter by counter (the decoder's counts over every connection).
void add_counters(protocol::DecoderCounters& s, const protocol::DecoderCounters& c) {
  s.bytes += c.bytes, s.frames += c.frames, s.bytes_skipped_at_start += c.bytes_skipped_at_start;
  s.bytes_dropped += c.bytes_dropped, s.cobs_errors += c.cobs_errors, s.too_short += c.too_short;
  s.crc_errors += c.crc_errors, s.version_errors += c.version_errors, s.unknown_types += c.unknown_types;
  s.length_errors += c.length_errors, s.oversize += c.oversize, s.resyncs += c.resyncs;
  s.samples += c.samples, s.sample_gaps += c.sample_gaps, s.samples_lost += c.samples_lost;
  s.sequence_restarts += c.sequence_restarts;
}
}  // namespace

LiveSource::LiveSource(LiveOptions options) : opt_(std::move(options)), mode_(opt_.mode) {
  text_.emplace(opt_.text);  // refuses an empty list whatever the mode
}

void LiveSource::open() {
  port_.open(opt_.port, opt_.baud);
  link_up_ = true;
  start_ = std::chrono::steady_clock::now();
  connect_commands();
}

void LiveSource::connect_commands() {
  if (mode_ == LinkMode::Text || !opt_.command_board) return;
  // A lone delimiter first: whatever the board's decoder holds is ended there.
  try {
    const std::array<std::uint8_t, 1> zero{0};
    port_.write(zero);
    send({protocol::Opcode::GetInfo});
    send({protocol::Opcode::Start});
  } catch (const LinkLost&) {
    lose_link();
  }
}

void LiveSource::send(const protocol::Command& command) {
  if (write_command(command) && tapping_) note(ConsoleEntry::Kind::Sent, command_text(command));
}

bool LiveSource::write_command(const protocol::Command& command) {
  if (mode_ == LinkMode::Text || !port_.is_open()) return false;
  protocol::Message m;
  m.header.type = protocol::MsgType::Command;
  m.header.sequence = command_seq_++;
  m.command = command;
  protocol::FrameBuffer f{};
  const std::size_t n = protocol::encode(m, f);
  port_.write(std::span<const std::uint8_t>(f.data(), n));
  return true;
}

double LiveSource::host_time_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void LiveSource::note(ConsoleEntry::Kind kind, std::string_view text) {
  const std::lock_guard lock(console_mutex_);
  console_.add(kind, text, host_time_s());
}

ConsoleView LiveSource::console_after(std::uint64_t after) {
  ConsoleView v;
  {
    const std::lock_guard lock(console_mutex_);
    v = console_.after(after, std::chrono::steady_clock::now());
  }
  const LinkMode m = mode_;
  v.mode = m == LinkMode::Text ? "text" : m == LinkMode::Binary ? "binary" : "detecting";
  return v;
}

ConsoleEntry LiveSource::send_line(std::string_view line) {
  if (!link_up_) throw std::runtime_error("the device is away: nothing can be sent until it is back");
  const LinkMode m = mode_;
  if (m == LinkMode::Auto)
    throw std::runtime_error("the link is still telling binary from text: send again once it has");
  Outgoing out;
  std::string shown;
  if (m == LinkMode::Binary) {
    std::string why;
    const auto c = console_command(line, why);
    if (!c) throw std::invalid_argument(why);
    out.command = *c;
    shown = command_text(*c);
  } else {
    if (line.size() > kMaxConsoleText)
      throw std::invalid_argument(
          fmt::format("a line of {} bytes: at most {}", line.size(), kMaxConsoleText));
    for (char c : line)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F)
        throw std::invalid_argument(
            fmt::format("a control character (0x{:02x}) in the line: send printable text",
                        unsigned(static_cast<unsigned char>(c))));
    out.text = std::string(line) + '\n';
    shown = line;
  }
  const std::lock_guard lock(console_mutex_);
  if (outbox_.size() >= kMaxOutbox)
    throw std::runtime_error("the link is still sending the lines before: try again");
  outbox_.push_back(std::move(out));
  console_.hold(std::chrono::steady_clock::now());  // what the line brings back shows too
  return console_.add(ConsoleEntry::Kind::Sent, shown, host_time_s());
}

// The console's lines, written on the reading thread (the port is not shared between threads).
void LiveSource::flush_outbox() {
  std::deque<Outgoing> todo;
  {
    const std::lock_guard lock(console_mutex_);
    if (outbox_.empty()) return;
    todo.swap(outbox_);
  }
  for (const Outgoing& o : todo) {
    if (o.command) {
      write_command(*o.command);  // its console entry was made when the line was taken
    } else {
      port_.write(
          std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(o.text.data()), o.text.size()));
    }
  }
}

void LiveSource::close() {
  if (!port_.is_open()) return;
  try {
    send({protocol::Opcode::Stop});
  } catch (const LinkLost&) {  // gone already: nothing to stop
  }
  port_.close();
  link_up_ = false;
}

void LiveSource::lose_link() {
  port_.close();
  link_up_ = false;
  {
    const std::lock_guard lock(console_mutex_);
    if (!outbox_.empty())
      console_.add(ConsoleEntry::Kind::Damaged,
                   fmt::format("{} line(s) not sent: the device went away", outbox_.size()), host_time_s());
    outbox_.clear();
  }
  if (!lost_) {
    lost_ = true;
    lost_at_ = std::chrono::steady_clock::now();
    gap_open_ = true;
    next_attempt_ = lost_at_;
  }
  add_counters(decoder_before_, decoder_.counters());
  decoder_.reset(true);
  mag_.reset();  // its sample will not come on the new connection
  text_line_.clear();
}

std::size_t LiveSource::poll(std::chrono::milliseconds timeout, std::vector<ImuSampled>& out) {
  const std::size_t before = out.size();
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::array<std::uint8_t, 4096> buf{};
  {
    const std::lock_guard lock(console_mutex_);
    tapping_ = console_.on(std::chrono::steady_clock::now());
  }
  while (true) {
    const auto now = std::chrono::steady_clock::now();
    if (lost_) {
      if (now >= next_attempt_) {
        next_attempt_ = now + opt_.reconnect_interval;
        try {
          port_.open(opt_.port, opt_.baud);
          lost_ = false;
          link_up_ = true;
          ++stats_.reconnects;
          connect_commands();
        } catch (const std::runtime_error&) {  // not back yet
        }
      }
      if (lost_) {
        if (now >= deadline) break;
        std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(
            deadline - now, std::max<std::chrono::steady_clock::duration>(next_attempt_ - now, {})));
        continue;
      }
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now);
    std::size_t n = 0;
    try {
      flush_outbox();
      n = port_.read(buf, std::max(left, std::chrono::milliseconds(0)));
    } catch (const LinkLost&) {
      lose_link();
      continue;
    }
    if (n > 0) on_bytes(std::span<const std::uint8_t>(buf.data(), n), out);
    if (out.size() > before || std::chrono::steady_clock::now() >= deadline) break;
  }
  stats_.decoder = decoder_before_;
  add_counters(stats_.decoder, decoder_.counters());
  return out.size() - before;
}

void LiveSource::on_bytes(std::span<const std::uint8_t> bytes, std::vector<ImuSampled>& out) {
  if (mode_ == LinkMode::Auto) {
    // Decide from the bytes: a good frame means binary; two lines of printable text mean text.
    detect_buffer_.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    protocol::Decoder probe;
    bool binary = false;
    probe.feed(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(detect_buffer_.data()),
                                             detect_buffer_.size()),
               [&](const protocol::Message&) { binary = true; });
    std::size_t lines = 0;
    for (char c : detect_buffer_) lines += c == '\n' ? 1U : 0U;
    if (binary) {
      mode_ = LinkMode::Binary;
    } else if (lines >= 2 && looks_like_text(detect_buffer_)) {
      mode_ = LinkMode::Text;
    } else if (detect_buffer_.size() >= kDetectBytes) {
      mode_ = looks_like_text(detect_buffer_) ? LinkMode::Text : LinkMode::Binary;
    } else {
      return;
    }
    const std::string held = std::move(detect_buffer_);
    detect_buffer_.clear();
    on_bytes(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(held.data()), held.size()),
             out);
    return;
  }
  if (mode_ == LinkMode::Text) {
    for (const std::uint8_t b : bytes) {
      if (b == '\n') {
        std::string_view l = text_line_;
        if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
        on_text_line(l, out);
        text_line_.clear();
      } else if (text_line_.size() < kMaxLine) {
        text_line_ += char(b);
      }
    }
    return;
  }
  if (!tapping_) {
    decoder_.feed(bytes, [&](const protocol::Message& m) { on_message(m, out); });
    return;
  }
  const protocol::DecoderCounters before = decoder_.counters();
  decoder_.feed(bytes, [&](const protocol::Message& m) {
    note(ConsoleEntry::Kind::Frame, describe_message(m));
    on_message(m, out);
  });
  const protocol::DecoderCounters& after = decoder_.counters();
  if (after.bytes_dropped > before.bytes_dropped)
    note(ConsoleEntry::Kind::Damaged,
         fmt::format("{} bytes dropped ({} CRC errors, {} COBS errors, {} too short)",
                     after.bytes_dropped - before.bytes_dropped, after.crc_errors - before.crc_errors,
                     after.cobs_errors - before.cobs_errors, after.too_short - before.too_short));
}

void LiveSource::on_text_line(std::string_view line, std::vector<ImuSampled>& out) {
  ++stats_.text_lines;
  auto parsed = text_->parse(line);
  if (tapping_) note(parsed ? ConsoleEntry::Kind::Line : ConsoleEntry::Kind::Skipped, line);
  if (!parsed) {
    ++stats_.text_lines_skipped;
    return;
  }
  ImuSampled s = parsed->sample;
  const double host_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (!parsed->has_time) s.time_s = host_s;
  s.sequence = std::uint32_t(stats_.samples);
  s.device_time_us = parsed->has_time ? std::uint64_t(std::llround(std::max(0.0, s.time_s) * 1e6)) : 0;
  if (parsed->has_time) {
    if (!have_last_) first_time_us_ = s.device_time_us, have_last_ = true;
    s.time_s = double(s.device_time_us - std::min(s.device_time_us, first_time_us_)) * 1e-6;
  }
  ++stats_.samples;
  out.push_back(s);
}

void LiveSource::on_message(const protocol::Message& m, std::vector<ImuSampled>& out) {
  switch (m.header.type) {
    case protocol::MsgType::DeviceInfo:
      info_ = m.info;
      info_version_ = m.header.version;
      for (const PendingRaw& p : pending_) emit_raw(p.header, p.words, p.mag_uT, out);
      pending_.clear();
      break;
    case protocol::MsgType::Magnetometer:
      if (mag_) ++stats_.mag_unmatched;  // the sample it came with was lost
      mag_ = m.mag;
      break;
    case protocol::MsgType::RawSample: {
      const Vec3d mag_uT = take_mag(m.header.sequence);
      if (!info_) {
        if (pending_.size() < kMaxPending) pending_.push_back({m.header, m.raw.words(), mag_uT});
        ++stats_.samples_before_info;
        if (const auto now = std::chrono::steady_clock::now(); now >= next_info_request_) {
          next_info_request_ = now + std::chrono::milliseconds(200);  // the answer may have been damaged
          try {
            send({protocol::Opcode::GetInfo});
          } catch (const LinkLost&) {  // poll() notices on its next read
          }
        }
        break;
      }
      emit_raw(m.header, m.raw.words(), mag_uT, out);
      break;
    }
    case protocol::MsgType::Status:
      stats_.device_status = m.status;
      break;
    default:
      break;  // acks, orientation: not samples
  }
}

// The board sends a magnetometer reading just before the raw sample it was taken with, naming that
// sample's sequence: a reading waits for its sample, and one whose sample was lost is counted, not
// attached to another.
Vec3d LiveSource::take_mag(std::uint16_t sample_sequence) {
  constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  if (!mag_) return Vec3d::Constant(kNone);
  const auto ahead = std::uint16_t(mag_->sample_sequence - sample_sequence);
  if (ahead == 0) {
    // The scale travels as a float: 0.15 µT a count, not 0.1500000059604645, gives 4.8 µT in the logs.
    const double scale = float_as_decimal(mag_->uT_per_count);
    const auto& c = mag_->counts;
    Vec3d b{double(c[0]) * scale, double(c[1]) * scale, double(c[2]) * scale};
    mag_.reset();
    return b;
  }
  if (ahead >= 0x8000U) {  // its sample is behind this one: lost
    ++stats_.mag_unmatched;
    mag_.reset();
  }
  return Vec3d::Constant(kNone);
}

void LiveSource::emit_raw(const protocol::Header& h, const mpu6050::RawWords& w, const Vec3d& mag_uT,
                          std::vector<ImuSampled>& out) {
  const double period_us = info_ && info_->rate_mhz > 0 ? 1e9 / double(info_->rate_mhz) : 0.0;
  if (!have_last_) {
    have_last_ = true;
    seq_ = h.sequence;
    time_us_ = first_time_us_ = h.device_time_us;
  } else {
    const std::uint32_t dt = h.device_time_us - last_time32_;  // mod 2^32
    std::uint64_t step = std::uint16_t(h.sequence - last_seq16_);
    if (step >= 0x8000U && !(period_us > 0.0 && double(dt) / period_us > 0x8000)) {
      // Backwards: the board restarted its sequence (and clock). Keep the log monotonic.
      ++stats_.device_restarts;
      step = 1;
      time_us_ += std::uint64_t(std::llround(period_us));
    } else {
      if (period_us > 0.0) {  // more than 2^15 samples away: let the clock say how many wraps
        const double by_clock = double(dt) / period_us;
        if (by_clock > double(step) + 0x8000)
          step += 0x10000ULL * std::uint64_t(std::llround((by_clock - double(step)) / 65536.0));
      }
      time_us_ += dt;
    }
    seq_ += step;
    if (step > 1) {
      stats_.samples_lost += step - 1;
      ++stats_.sample_gaps;
    }
    if (gap_open_) {
      gap_open_ = false;
      const double away = std::chrono::duration<double>(std::chrono::steady_clock::now() - lost_at_).count();
      stats_.gaps.push_back({double(time_us_ - first_time_us_) * 1e-6, away, step > 0 ? step - 1 : 0});
    }
  }
  gap_open_ = false;
  last_seq16_ = h.sequence;
  last_time32_ = h.device_time_us;
  const auto ar = info_ ? info_->accel_range : mpu6050::AccelRange::G2;
  const auto gr = info_ ? info_->gyro_range : mpu6050::GyroRange::Dps250;
  ImuSampled s = mpu6050::to_si<double>(w, ar, gr);
  s.mag_sensor_uT = mag_uT;
  if (s.has_mag()) ++stats_.mag_samples;
  s.sequence = std::uint32_t(seq_);
  s.device_time_us = time_us_;
  s.time_s = double(time_us_ - first_time_us_) * 1e-6;
  ++stats_.samples;
  out.push_back(s);
}

Metadata LiveSource::metadata() const {
  Metadata m;
  m.set("sensor", "MPU6050");
  m.set("source", "serial");
  m.set("link_port", opt_.port);
  m.set("link_baud", fmt::format("{}", opt_.baud));
  m.set("link_mode", mode_ == LinkMode::Text ? "text" : mode_ == LinkMode::Binary ? "binary" : "auto");
  if (mode_ == LinkMode::Text) {
    std::string names;
    for (const TextFormat& f : opt_.text) names += (names.empty() ? "" : " or ") + f.dialect;
    m.set("text_dialect", opt_.text.size() == 1 ? names : "each line by its look: " + names);
    if (opt_.text.size() == 1) {
      const TextFormat& f = opt_.text.front();
      m.set("text_units", f.units);
      if (f.accel_range_g) m.set("accel_range_g", fmt::format("{}", *f.accel_range_g));
      if (f.gyro_range_dps) m.set("gyro_range_dps", fmt::format("{}", *f.gyro_range_dps));
    }
    m.set("time_source", "the line's time field if it has one, else host arrival time");
  }
  if (info_) {
    const auto& i = *info_;
    m.set("protocol_version", fmt::format("{}", info_version_));
    m.set("device_board", std::string(i.board.data(), i.board_len));
    m.set("device_firmware", fmt::format("{}.{}.{}", i.firmware[0], i.firmware[1], i.firmware[2]));
    // The firmware drives the MPU6050 (0x68; clones answer otherwise) and the ICM-20948 (0xEA, its
    // own register map, sent in the MPU6050's layout).
    constexpr std::uint8_t kIcm20948WhoAmI = 0xEA;
    m.set("device_who_am_i", fmt::format("0x{:02X}{}", i.who_am_i,
                                         i.who_am_i == mpu6050::kWhoAmIValue ? ""
                                         : i.who_am_i == kIcm20948WhoAmI     ? " (ICM-20948)"
                                                                             : " (not 0x68: a clone?)"));
    m.set("device_simulated", (i.flags & protocol::kInfoSimulated) != 0 ? "yes" : "no");
    m.set("sample_rate_hz", fmt::format("{}", double(i.rate_mhz) * 1e-3));
    m.set("accel_range_g", fmt::format("{}", mpu6050::full_scale_g(i.accel_range)));
    m.set("gyro_range_dps", fmt::format("{}", mpu6050::full_scale_dps(i.gyro_range)));
    m.set("dlpf_cfg", fmt::format("{}", i.dlpf_cfg));
    m.set("smplrt_div", fmt::format("{}", i.smplrt_div));
    m.set("device_estimator", fmt::format("{}", i.estimator));
    if (i.magnetometer != wire::kMagNone) {
      m.set("device_magnetometer", protocol::magnetometer_name(i.magnetometer));
      if (i.mag_rate_mhz > 0) m.set("device_mag_rate_hz", fmt::format("{}", double(i.mag_rate_mhz) * 1e-3));
    }
    m.set("time_source", "device clock (device_time_us)");
  }
  m.set("calibration_applied", "no");
  return m;
}

std::vector<std::pair<std::string, std::string>> LiveSource::counter_entries() const {
  const auto& d = stats_.decoder;
  std::vector<std::pair<std::string, std::string>> e{
      {"link_samples", fmt::format("{}", stats_.samples)},
      {"link_samples_lost", fmt::format("{}", stats_.samples_lost)},
      {"link_sample_gaps", fmt::format("{}", stats_.sample_gaps)},
      {"link_crc_errors", fmt::format("{}", d.crc_errors)},
      {"link_frames_dropped", fmt::format("{}", d.resyncs)},
      {"link_frames_dropped_by_reason",
       fmt::format("cobs {} short {} crc {} version {} type {} length {} oversize {}", d.cobs_errors,
                   d.too_short, d.crc_errors, d.version_errors, d.unknown_types, d.length_errors,
                   d.oversize)},
      {"link_bytes", fmt::format("{}", d.bytes)},
      {"link_bytes_dropped", fmt::format("{}", d.bytes_dropped)},
      {"link_reconnects", fmt::format("{}", stats_.reconnects)},
      {"link_device_restarts", fmt::format("{}", stats_.device_restarts)},
      {"link_text_lines_skipped", fmt::format("{}", stats_.text_lines_skipped)},
  };
  std::string gaps;
  for (const LinkGap& g : stats_.gaps) {
    if (gaps.size() > 400) {
      gaps += " ...";
      break;
    }
    gaps += fmt::format("{}t={:.3f}s lost={} away={:.3f}s", gaps.empty() ? "" : "; ", g.at_time_s,
                        g.samples_lost, g.duration_s);
  }
  e.emplace_back("link_gaps", gaps.empty() ? "none" : gaps);
  if (stats_.device_status) {
    const auto& s = *stats_.device_status;
    e.emplace_back("device_tx_dropped", fmt::format("{}", s.tx_dropped));
    e.emplace_back("device_i2c_errors", fmt::format("{}", s.i2c_errors));
    e.emplace_back("device_fifo_overflows", fmt::format("{}", s.fifo_overflows));
  }
  return e;
}

}  // namespace imulab::host
