// The simulated board on a pseudo-terminal (sim/pty_board.hpp).
#include "imulab/sim/pty_board.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include <fmt/format.h>

#include "imulab/core/protocol.hpp"

namespace imulab::host::sim {
namespace {

std::int64_t mono_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

constexpr std::size_t kUartBuffer = 64;              // bytes: the Arduino core's serial TX buffer
constexpr std::size_t kUnlimitedBuffer = 1U << 20U;  // without UART emulation: what the pty will not take
constexpr std::uint8_t kFirmware[3] = {0, 1, 0};

// Counts and scale of a magnetometer frame for a field in µT: 0.01 µT a count (finer than any chip
// imulab drives) while the field fits 16 bits, else the AK8963's 0.15 µT (±4915 µT).
protocol::Magnetometer mag_frame(const Vec3d& b_uT, std::uint16_t sample_sequence) {
  protocol::Magnetometer g;
  g.sample_sequence = sample_sequence;
  const double peak = b_uT.cwiseAbs().maxCoeff();
  g.uT_per_count = peak < 327.0 ? 0.01F : 0.15F;
  for (int a = 0; a < 3; ++a)
    g.counts[std::size_t(a)] =
        std::int16_t(std::clamp(std::lround(b_uT[a] / double(g.uT_per_count)), -32768L, 32767L));
  return g;
}

}  // namespace

std::string PtyBoardStats::json() const {
  std::string d;
  for (std::size_t i = 0; i < samples_destroyed.size(); ++i)
    d += fmt::format("{}{}", i ? "," : "", samples_destroyed[i]);
  return fmt::format(
      "{{\"samples_taken\":{},\"samples_sent\":{},\"tx_dropped\":{},\"lost_while_away\":{},\"bytes_sent\":{},"
      "\"bytes_corrupted\":{},\"frames_damaged\":{},\"samples_destroyed_count\":{},\"commands\":{},"
      "\"drops_done\":{},\"first_stream_start_ns\":{},\"samples_destroyed\":[{}]}}",
      samples_taken, samples_sent, tx_dropped, lost_while_away, bytes_sent, bytes_corrupted, frames_damaged,
      samples_destroyed.size(), commands, drops_done, first_stream_start_ns, d);
}

PtyBoard::PtyBoard(PtyBoardOptions options) : opt_(std::move(options)) {
  if (!(opt_.corrupt >= 0.0 && opt_.corrupt < 1.0))
    throw std::invalid_argument(fmt::format("--corrupt must be a fraction in [0, 1) (got {})", opt_.corrupt));
  if (!(opt_.baud >= 0.0)) throw std::invalid_argument(fmt::format("--baud must be ≥ 0 (got {})", opt_.baud));
  rng_ = opt_.corrupt_seed * 0x9E3779B97F4A7C15ULL + 1;
  boot_ns_ = mono_ns();
  restart_simulator();
  open_pty();
  streaming_ = opt_.autostart;
}

PtyBoard::~PtyBoard() {
  close_pty();
  if (!opt_.link.empty()) {
    std::error_code ec;
    std::filesystem::remove(opt_.link, ec);
  }
}

void PtyBoard::restart_simulator() {
  if (opt_.replay) {
    replay_next_ = 0;
    return;
  }
  sim_.emplace(opt_.scenario, opt_.model, opt_.config);
}

std::optional<SimSample> PtyBoard::replay_sample() {
  if (replay_next_ >= opt_.replay->samples.size()) return std::nullopt;
  const ImuSampled& m = opt_.replay->samples[replay_next_++];
  SimSample s;
  s.measured = m;
  for (std::size_t a = 0; a < 3; ++a) {
    s.raw.acc[a] = mpu6050::accel_mps2_to_lsb(m.acc_sensor_mps2[int(a)], opt_.config.accel_range);
    s.raw.gyr[a] = mpu6050::gyro_radps_to_lsb(m.gyr_sensor_radps[int(a)], opt_.config.gyro_range);
  }
  s.raw.temp = mpu6050::temperature_c_to_lsb(opt_.replay->has_temperature ? m.temperature_c : 25.0);
  return s;
}

std::uint32_t PtyBoard::now_us() const { return std::uint32_t((mono_ns() - boot_ns_) / 1000); }

void PtyBoard::open_pty() {
  termios t{};
  cfmakeraw(&t);  // raw from the start: no echo, no line editing, 8 bits through
  char name[256] = {};
  if (openpty(&master_, &slave_, name, &t, nullptr) != 0)
    throw std::runtime_error(fmt::format("cannot open a pseudo-terminal: {}", std::strerror(errno)));
  fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
  fcntl(master_, F_SETFD, FD_CLOEXEC);
  fcntl(slave_, F_SETFD, FD_CLOEXEC);
  path_ = name;
  if (!opt_.link.empty()) {  // replace the link atomically: a reader never sees it missing
    const std::string tmp = opt_.link + ".tmp";
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    std::filesystem::create_symlink(path_, tmp);
    std::filesystem::rename(tmp, opt_.link);
  }
  tx_.clear();
  wire_.clear();
  rx_.clear();
  prev_delimiter_damaged_ = false;
  const std::uint8_t zero = 0;  // a boundary marker: the host's decoder starts clean
  queue_frame(&zero, 1, false, 0, mono_ns());
}

void PtyBoard::close_pty() {
  if (master_ >= 0) ::close(master_);
  if (slave_ >= 0) ::close(slave_);
  master_ = slave_ = -1;
}

void PtyBoard::uart_advance(std::int64_t t_ns) {
  std::size_t k = tx_.size();
  if (opt_.baud > 0.0) {
    const double byte_ns = 10.0 / opt_.baud * 1e9;  // 8N1
    k = std::min(k, std::size_t(std::max(0.0, double(t_ns - line_ns_) / byte_ns)));
    line_ns_ += std::llround(double(k) * byte_ns);
  }
  wire_.insert(wire_.end(), tx_.begin(), tx_.begin() + std::ptrdiff_t(k));
  tx_.erase(tx_.begin(), tx_.begin() + std::ptrdiff_t(k));
}

void PtyBoard::queue_frame(const std::uint8_t* bytes, std::size_t n, bool is_sample, std::uint32_t seq,
                           std::int64_t t_ns) {
  uart_advance(t_ns);
  if (tx_.empty()) line_ns_ = std::max(line_ns_, t_ns);  // an idle line starts on this frame
  const std::size_t cap = opt_.baud > 0.0 ? kUartBuffer : kUnlimitedBuffer;
  if (tx_.size() + n > cap || wire_.size() > kUnlimitedBuffer) {
    if (is_sample) ++stats_.tx_dropped;
    return;
  }
  bool damaged = false, last_damaged = false;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t b = bytes[i];
    last_damaged = false;
    if (opt_.corrupt > 0.0) {
      rng_ ^= rng_ << 13U, rng_ ^= rng_ >> 7U, rng_ ^= rng_ << 17U;  // xorshift64
      if (double(rng_ >> 11U) * 0x1.0p-53 < opt_.corrupt) {
        rng_ ^= rng_ << 13U, rng_ ^= rng_ >> 7U, rng_ ^= rng_ << 17U;
        b = std::uint8_t(b ^ std::uint8_t(1U + (rng_ >> 56U) % 255U));  // always another byte
        ++stats_.bytes_corrupted;
        damaged = last_damaged = true;
      }
    }
    tx_.push_back(b);
  }
  if (damaged) ++stats_.frames_damaged;
  if (is_sample) {
    ++stats_.samples_sent;
    if (damaged || prev_delimiter_damaged_) stats_.samples_destroyed.push_back(seq);
  }
  prev_delimiter_damaged_ = last_damaged;  // the last byte is the delimiter
}

void PtyBoard::send_info() {
  protocol::Message m;
  m.header.type = protocol::MsgType::DeviceInfo;
  m.header.sequence = info_seq_++;
  m.header.device_time_us = now_us();
  auto& i = m.info;
  i.firmware = {kFirmware[0], kFirmware[1], kFirmware[2]};
  i.who_am_i = opt_.who_am_i;
  i.accel_range = opt_.config.accel_range;
  i.gyro_range = opt_.config.gyro_range;
  i.dlpf_cfg = std::uint8_t(opt_.config.dlpf_cfg);
  const double base = mpu6050::kDlpf[std::size_t(opt_.config.dlpf_cfg)].gyro_output_rate_hz;
  i.smplrt_div = std::uint8_t(std::clamp(std::lround(base / opt_.config.rate_hz) - 1, 0L, 255L));
  i.rate_mhz = std::uint32_t(std::llround(opt_.config.rate_hz * 1000.0));
  i.flags = protocol::kInfoSimulated | (streaming_ ? protocol::kInfoStreaming : 0);
  // The simulated magnetometer has no chip's name nor a rate the board knows before the samples
  // show it: unnamed, rate not stated, once the first reading came.
  i.magnetometer = mag_seen_ ? wire::kMagUnnamed : wire::kMagNone;
  constexpr std::string_view name = "imulab-sim";
  std::copy(name.begin(), name.end(), i.board.begin());
  i.board_len = std::uint8_t(name.size());
  protocol::FrameBuffer f{};
  queue_frame(f.data(), protocol::encode(m, f), false, 0, mono_ns());
}

void PtyBoard::send_status() {
  protocol::Message m;
  m.header.type = protocol::MsgType::Status;
  m.header.sequence = status_seq_++;
  m.header.device_time_us = now_us();
  m.status.tx_dropped = std::uint32_t(stats_.tx_dropped);
  m.status.flags = stats_.tx_dropped > 0 ? protocol::kStatusTxOverflow : 0;
  protocol::FrameBuffer f{};
  queue_frame(f.data(), protocol::encode(m, f), false, 0, mono_ns());
}

void PtyBoard::send_ack(std::uint16_t seq, std::uint8_t opcode, std::uint8_t result) {
  protocol::Message m;
  m.header.type = protocol::MsgType::Ack;
  m.header.sequence = ack_seq_++;
  m.header.device_time_us = now_us();
  m.ack = {seq, protocol::Opcode(opcode), result};
  protocol::FrameBuffer f{};
  queue_frame(f.data(), protocol::encode(m, f), false, 0, mono_ns());
}

void PtyBoard::run(const std::atomic<bool>& stop, const std::function<void(const std::string&)>& on_reopen) {
  protocol::Decoder commands;
  commands.assume_synced();
  std::int64_t stream_start = 0, k = 0;
  bool was_streaming = false, away = false, finished = false;
  std::int64_t away_until = 0, last_status = mono_ns();
  std::size_t next_drop = 0;
  std::array<std::uint8_t, 512> buf{};
  auto drops = opt_.drops;
  std::sort(drops.begin(), drops.end());

  while (!stop.load(std::memory_order_relaxed)) {
    const std::int64_t now = mono_ns();
    // Commands from the host.
    if (!away) {
      while (true) {
        const ssize_t n = ::read(master_, buf.data(), buf.size());
        if (n <= 0) break;  // EAGAIN: nothing more; EIO: nobody has the slave open (we do, so rare)
        commands.feed(std::span<const std::uint8_t>(buf.data(), std::size_t(n)),
                      [&](const protocol::Message& m) {
                        if (m.header.type != protocol::MsgType::Command) return;
                        ++stats_.commands;
                        const auto& c = m.command;
                        std::uint8_t result = protocol::kAckOk;
                        switch (c.opcode) {
                          case protocol::Opcode::Start:
                            streaming_ = true;
                            break;
                          case protocol::Opcode::Stop:
                            streaming_ = false;
                            break;
                          case protocol::Opcode::GetInfo:
                            break;
                          case protocol::Opcode::SetRate:
                            if (c.rate_hz < 1 || c.rate_hz > 8000) {
                              result = protocol::kAckBadArgument;
                            } else {
                              opt_.config.rate_hz = c.rate_hz;
                              restart_simulator();
                              was_streaming = false;  // re-time the stream at the new rate
                            }
                            break;
                          case protocol::Opcode::SetRanges:
                            opt_.config.accel_range = c.accel_range;
                            opt_.config.gyro_range = c.gyro_range;
                            restart_simulator();
                            break;
                          case protocol::Opcode::SetDlpf:
                            opt_.config.dlpf_cfg = c.dlpf_cfg;
                            restart_simulator();
                            break;
                          default:
                            result = protocol::kAckUnknown;
                            break;  // no on-board estimator on the simulated board
                        }
                        send_ack(m.header.sequence, std::uint8_t(c.opcode), result);
                        if (c.opcode != protocol::Opcode::Start && c.opcode != protocol::Opcode::Stop)
                          send_info();
                      });
      }
    }
    // Samples, paced by the monotonic clock.
    if (streaming_ && !finished) {
      if (!was_streaming) {
        was_streaming = true;
        stream_start = now, k = 0;
        if (stats_.first_stream_start_ns == 0) stats_.first_stream_start_ns = now;
      }
      const double period_ns = 1e9 / opt_.config.rate_hz;
      while (stream_start + std::llround(double(k) * period_ns) <= now) {
        auto s = opt_.replay ? replay_sample() : sim_->next();
        if (!s) {
          if (!opt_.loop) {
            finished = true;
            break;
          }
          restart_simulator();
          continue;
        }
        const std::int64_t due = stream_start + std::llround(double(k) * period_ns);
        ++k;
        ++stats_.samples_taken;
        const auto seq = opt_.replay ? s->measured.sequence : std::uint32_t(sample_seq_++);
        if (away) {
          ++stats_.lost_while_away;
          continue;
        }
        const auto sample_time_us =
            opt_.replay ? std::uint32_t(s->measured.device_time_us) : std::uint32_t((due - boot_ns_) / 1000);
        if (s->measured.has_mag() && s->measured.mag_sensor_uT.allFinite()) {
          if (!mag_seen_) {
            mag_seen_ = true;
            send_info();
          }
          // Just before its raw sample, as the firmware sends it (docs/protocol.md).
          protocol::Message g;
          g.header.type = protocol::MsgType::Magnetometer;
          g.header.sequence = mag_seq_++;
          g.header.device_time_us = sample_time_us;
          g.mag = mag_frame(s->measured.mag_sensor_uT, std::uint16_t(seq));
          protocol::FrameBuffer gf{};
          queue_frame(gf.data(), protocol::encode(g, gf), false, 0, due);
        }
        protocol::Message m;
        m.header.type = protocol::MsgType::RawSample;
        m.header.sequence = std::uint16_t(seq);
        m.header.device_time_us = sample_time_us;
        m.raw = protocol::raw_sample_from_words(s->raw);
        protocol::FrameBuffer f{};
        queue_frame(f.data(), protocol::encode(m, f), true, seq, due);
      }
      if (now - last_status >= 1'000'000'000 && !away) {
        last_status = now;
        send_status();
      }
      // Disappearing and coming back.
      const double streamed_s = double(now - stream_start) * 1e-9;
      if (!away && next_drop < drops.size() && streamed_s >= drops[next_drop].first) {
        close_pty();
        away = true;
        away_until = now + std::llround(drops[next_drop].second * 1e9);
        ++next_drop;
      }
    } else if (!streaming_) {
      was_streaming = false;
    }
    if (away && now >= away_until) {
      open_pty();
      away = false;
      ++stats_.drops_done;
      if (on_reopen) on_reopen(path_);
    }
    // The UART.
    if (!away) {
      uart_advance(mono_ns());
      if (!wire_.empty()) {
        const ssize_t w = ::write(master_, wire_.data(), wire_.size());
        if (w > 0) {
          wire_.erase(wire_.begin(), wire_.begin() + w);
          stats_.bytes_sent += std::uint64_t(w);
        }
      }
    }
    if (finished && ((tx_.empty() && wire_.empty()) || away)) break;
    // Sleep until the next sample is due, a command arrives, or the UART can take more.
    std::int64_t wait_ns = 1'000'000;
    if (streaming_ && !finished)
      wait_ns = std::min<std::int64_t>(
          wait_ns, stream_start + std::llround(double(k) * 1e9 / opt_.config.rate_hz) - mono_ns());
    if ((!tx_.empty() || !wire_.empty()) && opt_.baud > 0.0)
      wait_ns = std::min<std::int64_t>(wait_ns, 200'000);
    if (wait_ns > 0) {
      pollfd p{master_, POLLIN, 0};
      const timespec ts{0, long(wait_ns)};
      ppoll(away ? nullptr : &p, away ? 0 : 1, &ts, nullptr);
    }
  }
}

}  // namespace imulab::host::sim
