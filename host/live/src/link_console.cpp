// The raw console's ring, command names and frame summaries (link_console.hpp).
#include "imulab/live/link_console.hpp"

#include <array>
#include <cctype>
#include <charconv>
#include <vector>

#include <fmt/format.h>

namespace imulab::host {

namespace {

struct OpcodeName {
  protocol::Opcode op;
  const char* name;
};
constexpr std::array<OpcodeName, 8> kOpcodeNames{{
    {protocol::Opcode::Start, "start"},
    {protocol::Opcode::Stop, "stop"},
    {protocol::Opcode::GetInfo, "info"},
    {protocol::Opcode::SetRate, "rate"},
    {protocol::Opcode::SetRanges, "ranges"},
    {protocol::Opcode::SetDlpf, "dlpf"},
    {protocol::Opcode::SetEstimatorParam, "estimator-param"},
    {protocol::Opcode::SetEstimator, "estimator"},
}};

const char* opcode_name(protocol::Opcode op) {
  for (const auto& o : kOpcodeNames)
    if (o.op == op) return o.name;
  return "?";
}

constexpr const char* kAccepted =
    "expected start, stop, info, rate HZ (1-65535), ranges G DPS (2/4/8/16 g, 250/500/1000/2000 deg/s) "
    "or dlpf N (0-6)";

std::vector<std::string> words(std::string_view line) {
  std::vector<std::string> w;
  std::string cur;
  for (char c : line) {
    if (std::isspace(static_cast<unsigned char>(c)) != 0) {
      if (!cur.empty()) w.push_back(std::move(cur)), cur.clear();
    } else {
      cur += char(std::tolower(static_cast<unsigned char>(c)));
    }
  }
  if (!cur.empty()) w.push_back(std::move(cur));
  return w;
}

std::optional<long> integer(const std::string& s) {
  long v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

}  // namespace

ConsoleEntry ConsoleRing::add(ConsoleEntry::Kind kind, std::string_view text, double time_s) {
  ConsoleEntry e;
  e.index = ++last_;
  e.time_s = time_s;
  e.kind = kind;
  // A device's bytes as they came, but a console is text: anything else shows as \xNN.
  for (char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (e.text.size() >= kMaxConsoleText) break;
    if ((u >= 0x20 && u < 0x7F) ||
        (u >= 0x80 && kind != ConsoleEntry::Kind::Line && kind != ConsoleEntry::Kind::Skipped))
      e.text += c;  // (the summaries' own UTF-8: µs, °)
    else
      e.text += fmt::format("\\x{:02x}", u);
  }
  entries_.push_back(e);
  if (entries_.size() > kMaxConsoleEntries) entries_.pop_front();
  return e;
}

ConsoleView ConsoleRing::after(std::uint64_t after, std::chrono::steady_clock::time_point now) {
  hold(now);
  ConsoleView v;
  v.next = last_;
  const std::uint64_t oldest = entries_.empty() ? last_ + 1 : entries_.front().index;
  if (after + 1 < oldest && after < last_) v.missed = oldest - after - 1;
  for (const auto& e : entries_)
    if (e.index > after) v.entries.push_back(e);
  return v;
}

std::optional<protocol::Command> console_command(std::string_view line, std::string& why) {
  const auto w = words(line);
  why.clear();
  if (w.empty()) {
    why = std::string("an empty line: ") + kAccepted;
    return std::nullopt;
  }
  protocol::Command c;
  const auto args = [&](std::size_t n) {
    if (w.size() == n + 1) return true;
    why = fmt::format("'{}' takes {} argument{}: {}", w[0], n, n == 1 ? "" : "s", kAccepted);
    return false;
  };
  if (w[0] == "start" || w[0] == "stop" || w[0] == "info") {
    if (!args(0)) return std::nullopt;
    c.opcode = w[0] == "start"  ? protocol::Opcode::Start
               : w[0] == "stop" ? protocol::Opcode::Stop
                                : protocol::Opcode::GetInfo;
    return c;
  }
  if (w[0] == "rate") {
    if (!args(1)) return std::nullopt;
    const auto hz = integer(w[1]);
    if (!hz || *hz < 1 || *hz > 65535) {
      why = fmt::format("rate '{}': expected a whole number of Hz, 1-65535", w[1]);
      return std::nullopt;
    }
    c.opcode = protocol::Opcode::SetRate;
    c.rate_hz = std::uint16_t(*hz);
    return c;
  }
  if (w[0] == "ranges") {
    if (!args(2)) return std::nullopt;
    const auto g = integer(w[1]);
    const auto dps = integer(w[2]);
    bool acc_ok = false, gyr_ok = false;
    for (auto r : mpu6050::kAccelRanges)
      if (g && double(*g) == mpu6050::full_scale_g(r)) c.accel_range = r, acc_ok = true;
    for (auto r : mpu6050::kGyroRanges)
      if (dps && double(*dps) == mpu6050::full_scale_dps(r)) c.gyro_range = r, gyr_ok = true;
    if (!acc_ok || !gyr_ok) {
      why = fmt::format("ranges '{} {}': expected 2, 4, 8 or 16 (g) and 250, 500, 1000 or 2000 (deg/s)", w[1],
                        w[2]);
      return std::nullopt;
    }
    c.opcode = protocol::Opcode::SetRanges;
    return c;
  }
  if (w[0] == "dlpf") {
    if (!args(1)) return std::nullopt;
    const auto n = integer(w[1]);
    if (!n || *n < 0 || *n > 6) {
      why = fmt::format("dlpf '{}': expected DLPF_CFG 0-6", w[1]);
      return std::nullopt;
    }
    c.opcode = protocol::Opcode::SetDlpf;
    c.dlpf_cfg = std::uint8_t(*n);
    return c;
  }
  why = fmt::format("'{}' is not a command: {}", w[0], kAccepted);
  return std::nullopt;
}

std::string command_text(const protocol::Command& c) {
  switch (c.opcode) {
    case protocol::Opcode::SetRate:
      return fmt::format("rate {}", c.rate_hz);
    case protocol::Opcode::SetRanges:
      return fmt::format("ranges {} {}", mpu6050::full_scale_g(c.accel_range),
                         mpu6050::full_scale_dps(c.gyro_range));
    case protocol::Opcode::SetDlpf:
      return fmt::format("dlpf {}", c.dlpf_cfg);
    case protocol::Opcode::SetEstimatorParam:
      return fmt::format("estimator-param {} {}", c.index, c.value);
    case protocol::Opcode::SetEstimator:
      return fmt::format("estimator {}", c.index);
    default:
      return opcode_name(c.opcode);
  }
}

std::string describe_message(const protocol::Message& m) {
  const auto& h = m.header;
  switch (h.type) {
    case protocol::MsgType::RawSample: {
      const auto w = m.raw.words();
      return fmt::format("raw #{} t {} µs  acc {} {} {}  temp {}  gyr {} {} {}", h.sequence, h.device_time_us,
                         w.acc[0], w.acc[1], w.acc[2], w.temp, w.gyr[0], w.gyr[1], w.gyr[2]);
    }
    case protocol::MsgType::DeviceInfo: {
      const auto& i = m.info;
      return fmt::format(
          "info #{}: firmware {}.{}.{}, WHO_AM_I 0x{:02x}, ±{} g, ±{} °/s, DLPF {}, SMPLRT_DIV {}, {:.3f} "
          "Hz, "
          "estimator {}, flags 0x{:02x}, board '{}'{}",
          h.sequence, i.firmware[0], i.firmware[1], i.firmware[2], i.who_am_i,
          mpu6050::full_scale_g(i.accel_range), mpu6050::full_scale_dps(i.gyro_range), i.dlpf_cfg,
          i.smplrt_div, double(i.rate_mhz) * 1e-3, i.estimator, i.flags,
          std::string_view(i.board.data(), i.board_len),
          i.magnetometer == wire::kMagNone
              ? std::string()
              : fmt::format(", magnetometer {} at {:.3f} Hz", protocol::magnetometer_name(i.magnetometer),
                            double(i.mag_rate_mhz) * 1e-3));
    }
    case protocol::MsgType::Orientation: {
      const auto& q = m.orientation.q;
      return fmt::format("orientation #{}: q {:.4f} {:.4f} {:.4f} {:.4f} (estimator {})", h.sequence, q[0],
                         q[1], q[2], q[3], m.orientation.estimator);
    }
    case protocol::MsgType::Status: {
      const auto& s = m.status;
      return fmt::format("status #{}: flags 0x{:02x}, I2C errors {}, FIFO overflows {}, samples not sent {}",
                         h.sequence, s.flags, s.i2c_errors, s.fifo_overflows, s.tx_dropped);
    }
    case protocol::MsgType::Ack: {
      const auto& a = m.ack;
      return fmt::format("ack of command #{} ({}): {}", a.command_sequence, opcode_name(a.opcode),
                         a.result == protocol::kAckOk            ? "ok"
                         : a.result == protocol::kAckBadArgument ? "bad argument"
                                                                 : "unknown command");
    }
    case protocol::MsgType::Command:
      return fmt::format("command #{}: {}", h.sequence, command_text(m.command));
    case protocol::MsgType::Magnetometer: {
      const auto& g = m.mag;
      return fmt::format("mag #{} for raw #{}: {} {} {} × {:.5f} µT", h.sequence, g.sample_sequence,
                         g.counts[0], g.counts[1], g.counts[2], double(g.uT_per_count));
    }
  }
  return fmt::format("frame of type {}", unsigned(h.type));
}

}  // namespace imulab::host
