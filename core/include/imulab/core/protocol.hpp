// The imulab wire protocol, typed (docs/protocol.md): the messages between a board and the host, their
// encoding into COBS frames with a CRC-16 (wire_codec.hpp), and a streaming decoder that drops and
// counts whatever arrives damaged and resynchronises at the next frame delimiter. No heap, no
// exceptions: the board, the simulated board and the host use this same code.
#pragma once

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>

#include "imulab/core/mpu6050.hpp"
#include "imulab/core/types.hpp"
#include "imulab/core/wire_codec.hpp"

namespace imulab::protocol {

enum class MsgType : std::uint8_t {
  DeviceInfo = wire::kTypeDeviceInfo,
  RawSample = wire::kTypeRawSample,
  Orientation = wire::kTypeOrientation,
  Status = wire::kTypeStatus,
  Ack = wire::kTypeAck,
  Magnetometer = wire::kTypeMagnetometer,
  Command = wire::kTypeCommand,
};

enum class Opcode : std::uint8_t {
  Start = wire::kCmdStart,
  Stop = wire::kCmdStop,
  SetRate = wire::kCmdSetRate,
  SetRanges = wire::kCmdSetRanges,
  SetDlpf = wire::kCmdSetDlpf,
  SetEstimatorParam = wire::kCmdSetEstimatorParam,
  GetInfo = wire::kCmdGetInfo,
  SetEstimator = wire::kCmdSetEstimator,
};

// Common to every frame.
struct Header {
  MsgType type = MsgType::RawSample;
  std::uint8_t version = wire::kVersion;  // of the frame; the encoder writes the layouts of this version
  std::uint16_t sequence = 0;             // per message type, wraps at 2^16; a gap is lost frames
  std::uint32_t device_time_us = 0;       // µs, device clock when the content was taken (wraps, ~71.6 min)
};

// DeviceInfo flags.
inline constexpr std::uint8_t kInfoStreaming = 0x01;      // the board is streaming samples
inline constexpr std::uint8_t kInfoSimulated = 0x02;      // a simulated board, not silicon
inline constexpr std::uint8_t kInfoWhoAmIUnknown = 0x04;  // WHO_AM_I is not 0x68 (a clone, 0x70/0x72/0x98)

struct DeviceInfo {
  std::array<std::uint8_t, 3> firmware{0, 0, 0};  // major, minor, patch
  std::uint8_t who_am_i = mpu6050::kWhoAmIValue;
  mpu6050::AccelRange accel_range = mpu6050::AccelRange::G2;
  mpu6050::GyroRange gyro_range = mpu6050::GyroRange::Dps250;
  std::uint8_t dlpf_cfg = 0;
  std::uint8_t smplrt_div = 0;
  std::uint32_t rate_mhz = 0;                     // mHz, the configured output rate
  std::uint8_t estimator = 0;                     // on-board estimator id, 0 = none
  std::uint8_t flags = 0;                         // kInfo* bits
  std::array<char, wire::kMaxBoardName> board{};  // board name, not NUL-terminated when full
  std::uint8_t board_len = 0;
  std::uint8_t magnetometer = wire::kMagNone;  // wire::kMag*: the chip found at start-up (version 2 on)
  std::uint32_t mag_rate_mhz = 0;              // mHz, the magnetometer's own output rate; 0 = not stated
};

// The name of a magnetometer id, for messages and log metadata.
constexpr const char* magnetometer_name(std::uint8_t id) {
  switch (id) {
    case wire::kMagNone:
      return "none";
    case wire::kMagAk8963:
      return "AK8963";
    case wire::kMagAk09916:
      return "AK09916";
    case wire::kMagHmc5883l:
      return "HMC5883L";
    case wire::kMagQmc5883l:
      return "QMC5883L";
    case wire::kMagUnnamed:
      return "unnamed";
    default:
      return "unknown";
  }
}

// The 14 bytes of registers 0x3B..0x48 as the chip gives them (big-endian words).
struct RawSample {
  std::array<std::uint8_t, mpu6050::kDataBytes> data{};
  mpu6050::RawWords words() const {
    return mpu6050::decode_data_bytes(std::span<const std::uint8_t, 14>(data));
  }
};
constexpr RawSample raw_sample_from_words(const mpu6050::RawWords& w) {
  RawSample r;
  const std::array<std::int16_t, 7> v{w.acc[0], w.acc[1], w.acc[2], w.temp, w.gyr[0], w.gyr[1], w.gyr[2]};
  for (std::size_t i = 0; i < 7; ++i) {
    const auto u = std::uint16_t(v[i]);
    r.data[2 * i] = std::uint8_t(u >> 8U);
    r.data[2 * i + 1] = std::uint8_t(u & 0xFFU);
  }
  return r;
}

// Orientation of the on-board estimator: q_earth_sensor [w x y z] as IEEE-754 float32.
struct Orientation {
  std::array<float, 4> q{1.0F, 0.0F, 0.0F, 0.0F};
  std::uint8_t estimator = 0;
};

// Status flags.
inline constexpr std::uint8_t kStatusFifoOverflow = 0x01;  // the chip's FIFO or the sample timer overran
inline constexpr std::uint8_t kStatusI2cError = 0x02;      // an I²C transfer failed since the last status
inline constexpr std::uint8_t kStatusTxOverflow = 0x04;    // the serial link could not take a sample

struct Status {
  std::uint8_t flags = 0;
  std::uint32_t i2c_errors = 0;      // since power-up
  std::uint32_t fifo_overflows = 0;  // since power-up
  std::uint32_t tx_dropped = 0;      // samples not sent because the link was full, since power-up
  std::uint32_t mag_overflows = 0;   // magnetometer readings dropped: the chip flagged overflow (version 2)
};

// One magnetometer reading (version 2 on), sent just before the raw sample it was taken with. Counts in
// the accelerometer's axes (the firmware maps each chip's axes), times a scale that travels with them,
// so the host needs no table of chips, ranges or fuse-ROM adjustments.
struct Magnetometer {
  std::uint16_t sample_sequence = 0;     // sequence of the raw-sample frame this reading belongs to
  std::array<std::int16_t, 3> counts{};  // x, y, z in the accelerometer's axes
  float uT_per_count = 0.0F;             // µT per count, finite and > 0
  Vec3<double> field_uT() const {
    return Vec3<double>(double(counts[0]), double(counts[1]), double(counts[2])) * double(uT_per_count);
  }
};

struct Ack {
  std::uint16_t command_sequence = 0;  // sequence of the command answered
  Opcode opcode = Opcode::Start;
  std::uint8_t result = 0;  // kAck*
};
inline constexpr std::uint8_t kAckOk = 0;
inline constexpr std::uint8_t kAckBadArgument = 1;
inline constexpr std::uint8_t kAckUnknown = 2;

struct Command {
  Opcode opcode = Opcode::Start;
  std::uint16_t rate_hz = 0;                                   // SetRate
  mpu6050::AccelRange accel_range = mpu6050::AccelRange::G2;   // SetRanges
  mpu6050::GyroRange gyro_range = mpu6050::GyroRange::Dps250;  // SetRanges
  std::uint8_t dlpf_cfg = 0;                                   // SetDlpf
  std::uint8_t index = 0;  // SetEstimatorParam: parameter; SetEstimator: id
  float value = 0.0F;      // SetEstimatorParam
};

// One decoded frame: the header says which member holds the content.
struct Message {
  Header header;
  DeviceInfo info;
  RawSample raw;
  Orientation orientation;
  Status status;
  Ack ack;
  Command command;
  Magnetometer mag;
};

using FrameBuffer = std::array<std::uint8_t, wire::kMaxFrameBytes>;

namespace detail {
inline void put_f32(std::uint8_t* p, float f) { wire::put_u32(p, std::bit_cast<std::uint32_t>(f)); }
inline float get_f32(const std::uint8_t* p) { return std::bit_cast<float>(wire::get_u32(p)); }
}  // namespace detail

// Encodes `m.header` and the member its type names into one frame (delimiter included). Returns the
// length to send from `out`.
inline std::size_t encode(const Message& m, FrameBuffer& out) {
  std::array<std::uint8_t, wire::kMaxBodyBytes> b{};
  std::size_t n = 0;
  switch (m.header.type) {
    case MsgType::DeviceInfo: {
      const DeviceInfo& i = m.info;
      b[0] = i.firmware[0], b[1] = i.firmware[1], b[2] = i.firmware[2], b[3] = i.who_am_i;
      b[4] = std::uint8_t(i.accel_range), b[5] = std::uint8_t(i.gyro_range);
      b[6] = i.dlpf_cfg, b[7] = i.smplrt_div;
      wire::put_u32(&b[8], i.rate_mhz);
      b[12] = i.estimator, b[13] = i.flags;
      std::size_t fixed = wire::kDeviceInfoFixedBodyV1;
      if (m.header.version >= 2) {
        b[14] = i.magnetometer;
        wire::put_u32(&b[15], i.mag_rate_mhz);
        fixed = wire::kDeviceInfoFixedBody;
      }
      const std::size_t len = i.board_len < wire::kMaxBoardName ? i.board_len : wire::kMaxBoardName;
      for (std::size_t k = 0; k < len; ++k) b[fixed + k] = std::uint8_t(i.board[k]);
      n = fixed + len;
      break;
    }
    case MsgType::RawSample:
      for (std::size_t k = 0; k < wire::kRawSampleBody; ++k) b[k] = m.raw.data[k];
      n = wire::kRawSampleBody;
      break;
    case MsgType::Orientation:
      for (std::size_t k = 0; k < 4; ++k) detail::put_f32(&b[4 * k], m.orientation.q[k]);
      b[16] = m.orientation.estimator;
      n = wire::kOrientationBody;
      break;
    case MsgType::Status:
      b[0] = m.status.flags;
      wire::put_u32(&b[1], m.status.i2c_errors);
      wire::put_u32(&b[5], m.status.fifo_overflows);
      wire::put_u32(&b[9], m.status.tx_dropped);
      n = wire::kStatusBodyV1;
      if (m.header.version >= 2) wire::put_u32(&b[13], m.status.mag_overflows), n = wire::kStatusBody;
      break;
    case MsgType::Magnetometer:
      wire::put_u16(&b[0], m.mag.sample_sequence);
      for (std::size_t k = 0; k < 3; ++k) wire::put_u16(&b[2 + 2 * k], std::uint16_t(m.mag.counts[k]));
      detail::put_f32(&b[8], m.mag.uT_per_count);
      n = wire::kMagnetometerBody;
      break;
    case MsgType::Ack:
      wire::put_u16(&b[0], m.ack.command_sequence);
      b[2] = std::uint8_t(m.ack.opcode), b[3] = m.ack.result;
      n = wire::kAckBody;
      break;
    case MsgType::Command: {
      const Command& c = m.command;
      b[0] = std::uint8_t(c.opcode);
      n = 1;
      switch (c.opcode) {
        case Opcode::SetRate:
          wire::put_u16(&b[1], c.rate_hz), n = 3;
          break;
        case Opcode::SetRanges:
          b[1] = std::uint8_t(c.accel_range), b[2] = std::uint8_t(c.gyro_range), n = 3;
          break;
        case Opcode::SetDlpf:
          b[1] = c.dlpf_cfg, n = 2;
          break;
        case Opcode::SetEstimator:
          b[1] = c.index, n = 2;
          break;
        case Opcode::SetEstimatorParam:
          b[1] = c.index, detail::put_f32(&b[2], c.value), n = 6;
          break;
        default:
          break;
      }
      break;
    }
  }
  return wire::encode_frame(std::uint8_t(m.header.type), m.header.sequence, m.header.device_time_us, b.data(),
                            n, out.data(), m.header.version);
}

// Why a frame was dropped.
enum class DropReason : std::uint8_t { Cobs, TooShort, Crc, Version, UnknownType, BadLength, Oversize };

// What the decoder has seen. Every byte is accounted for: bytes = bytes in frames delivered + bytes
// dropped + bytes skipped before the first delimiter + bytes of a frame still in progress.
struct DecoderCounters {
  std::uint64_t bytes = 0;                   // bytes fed
  std::uint64_t frames = 0;                  // frames delivered (CRC good, known type, right length)
  std::uint64_t bytes_skipped_at_start = 0;  // before the first delimiter (joined mid-frame), not an error
  std::uint64_t bytes_dropped = 0;           // in frames dropped below
  std::uint64_t cobs_errors = 0;             // byte stuffing broken
  std::uint64_t too_short = 0;               // shorter than header + CRC
  std::uint64_t crc_errors = 0;              // CRC mismatch
  std::uint64_t version_errors = 0;          // a protocol version this decoder does not speak
  std::uint64_t unknown_types = 0;           // a message type it does not know
  std::uint64_t length_errors = 0;           // known type, wrong body length
  std::uint64_t oversize = 0;                // no delimiter within kMaxFrameBytes
  std::uint64_t resyncs = 0;                 // frames dropped, i.e. times it resynchronised at a delimiter
  std::uint64_t samples = 0;                 // raw-sample frames delivered
  std::uint64_t sample_gaps = 0;             // times the raw-sample sequence jumped forward
  std::uint64_t samples_lost = 0;            // raw samples missing by the sequence (mod 2^16 per gap)
  std::uint64_t sequence_restarts = 0;       // sequence went backwards (board reset): counted, not lost
};

// Streaming decoder: feed bytes as they arrive, in any chunks; complete frames come out through the
// callback. After any corruption it drops bytes up to the next 0x00 and decodes the frame after it.
class Decoder {
 public:
  // Feeds bytes; calls on_message(const Message&) for every good frame. Returns the frames delivered.
  template <typename OnMessage>
  std::size_t feed(std::span<const std::uint8_t> bytes, OnMessage&& on_message) {
    std::size_t delivered = 0;
    for (const std::uint8_t b : bytes) {
      if (push(b)) {
        on_message(message_);
        ++delivered;
      }
    }
    return delivered;
  }

  // Feeds one byte; true when it completed a good frame, then message() holds it.
  bool push(std::uint8_t b) {
    ++c_.bytes;
    if (!synced_) {
      if (b == 0) synced_ = true;
      ++c_.bytes_skipped_at_start;
      return false;
    }
    if (b != 0) {
      if (len_ < buf_.size()) {
        buf_[len_++] = b;
      } else {
        if (!overlong_) drop(DropReason::Oversize, 0);
        overlong_ = true;
        ++c_.bytes_dropped;
      }
      return false;
    }
    // Delimiter: the frame in buf_ is complete.
    if (overlong_) {
      c_.bytes_dropped += len_ + 1;
      overlong_ = false;
      len_ = 0;
      return false;
    }
    const std::size_t n = len_;
    len_ = 0;
    if (n == 0) return false;  // an empty frame: a sender's resync marker
    return finish(n);
  }

  const Message& message() const { return message_; }
  const DecoderCounters& counters() const { return c_; }
  // Last reason a frame was dropped (for messages), valid when counters().resyncs > 0.
  DropReason last_drop() const { return last_drop_; }
  // Starts over as after power-up: unsynchronised, counters kept unless asked.
  void reset(bool clear_counters = false) {
    synced_ = false, overlong_ = false, len_ = 0, have_seq_ = false;
    if (clear_counters) c_ = {};
  }
  // A decoder that trusts the first byte to start a frame (when the link is known to begin cleanly).
  void assume_synced() { synced_ = true; }

 private:
  void drop(DropReason why, std::size_t n) {
    last_drop_ = why;
    ++c_.resyncs;
    c_.bytes_dropped += n;
    switch (why) {
      case DropReason::Cobs:
        ++c_.cobs_errors;
        break;
      case DropReason::TooShort:
        ++c_.too_short;
        break;
      case DropReason::Crc:
        ++c_.crc_errors;
        break;
      case DropReason::Version:
        ++c_.version_errors;
        break;
      case DropReason::UnknownType:
        ++c_.unknown_types;
        break;
      case DropReason::BadLength:
        ++c_.length_errors;
        break;
      case DropReason::Oversize:
        ++c_.oversize;
        break;
    }
  }

  bool finish(std::size_t n) {
    const std::size_t wire_bytes = n + 1;  // with the delimiter
    std::array<std::uint8_t, wire::kMaxFrameBytes> p{};
    const std::size_t m = wire::cobs_decode(buf_.data(), n, p.data());
    if (m == wire::kCobsError) return drop(DropReason::Cobs, wire_bytes), false;
    if (m < wire::kHeaderBytes + wire::kCrcBytes) return drop(DropReason::TooShort, wire_bytes), false;
    const std::size_t body_len = m - wire::kHeaderBytes - wire::kCrcBytes;
    if (wire::crc16(p.data(), m - wire::kCrcBytes) != wire::get_u16(&p[m - wire::kCrcBytes]))
      return drop(DropReason::Crc, wire_bytes), false;
    const std::uint8_t version = p[0] >> 4U;
    if (!wire::version_supported(version)) return drop(DropReason::Version, wire_bytes), false;
    Header h;
    h.version = version;
    h.sequence = wire::get_u16(&p[1]);
    h.device_time_us = wire::get_u32(&p[3]);
    const std::uint8_t* body = &p[wire::kHeaderBytes];
    auto want = [&](std::size_t expected) { return body_len == expected; };
    switch (p[0] & 0x0FU) {
      case wire::kTypeDeviceInfo: {
        const std::size_t fixed = version >= 2 ? wire::kDeviceInfoFixedBody : wire::kDeviceInfoFixedBodyV1;
        if (body_len < fixed || body_len > fixed + wire::kMaxBoardName || (body[4] > 3) || (body[5] > 3))
          return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::DeviceInfo;
        DeviceInfo& i = message_.info;
        i.firmware = {body[0], body[1], body[2]};
        i.who_am_i = body[3];
        i.accel_range = mpu6050::AccelRange(body[4]);
        i.gyro_range = mpu6050::GyroRange(body[5]);
        i.dlpf_cfg = body[6], i.smplrt_div = body[7];
        i.rate_mhz = wire::get_u32(&body[8]);
        i.estimator = body[12], i.flags = body[13];
        // Version 1 boards had no magnetometer to tell of.
        i.magnetometer = version >= 2 ? body[14] : wire::kMagNone;
        i.mag_rate_mhz = version >= 2 ? wire::get_u32(&body[15]) : 0;
        i.board_len = std::uint8_t(body_len - fixed);
        i.board = {};
        for (std::size_t k = 0; k < i.board_len; ++k) i.board[k] = char(body[fixed + k]);
        break;
      }
      case wire::kTypeRawSample:
        if (!want(wire::kRawSampleBody)) return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::RawSample;
        for (std::size_t k = 0; k < wire::kRawSampleBody; ++k) message_.raw.data[k] = body[k];
        track_sequence(h.sequence);
        break;
      case wire::kTypeOrientation:
        if (!want(wire::kOrientationBody)) return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::Orientation;
        for (std::size_t k = 0; k < 4; ++k) message_.orientation.q[k] = detail::get_f32(body + 4 * k);
        message_.orientation.estimator = body[16];
        break;
      case wire::kTypeStatus:
        if (!want(version >= 2 ? wire::kStatusBody : wire::kStatusBodyV1))
          return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::Status;
        message_.status = {body[0], wire::get_u32(body + 1), wire::get_u32(body + 5), wire::get_u32(body + 9),
                           version >= 2 ? wire::get_u32(body + 13) : 0};
        break;
      case wire::kTypeMagnetometer: {
        if (version < 2) return drop(DropReason::UnknownType, wire_bytes), false;
        const float scale = detail::get_f32(body + 8);
        // A scale that is not a positive finite number cannot come from any board: damage.
        if (!want(wire::kMagnetometerBody) || !(scale > 0.0F && scale < 1e30F))
          return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::Magnetometer;
        message_.mag.sample_sequence = wire::get_u16(body);
        for (std::size_t k = 0; k < 3; ++k)
          message_.mag.counts[k] = std::int16_t(wire::get_u16(body + 2 + 2 * k));
        message_.mag.uT_per_count = scale;
        break;
      }
      case wire::kTypeAck:
        if (!want(wire::kAckBody)) return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::Ack;
        message_.ack = {wire::get_u16(body), Opcode(body[2]), body[3]};
        break;
      case wire::kTypeCommand: {
        if (body_len < 1 || !decode_command(body, body_len))
          return drop(DropReason::BadLength, wire_bytes), false;
        h.type = MsgType::Command;
        break;
      }
      default:
        return drop(DropReason::UnknownType, wire_bytes), false;
    }
    message_.header = h;
    ++c_.frames;
    return true;
  }

  bool decode_command(const std::uint8_t* body, std::size_t n) {
    Command c;
    c.opcode = Opcode(body[0]);
    switch (body[0]) {
      case wire::kCmdStart:
      case wire::kCmdStop:
      case wire::kCmdGetInfo:
        return n == 1 ? (message_.command = c, true) : false;
      case wire::kCmdSetRate:
        if (n != 3) return false;
        c.rate_hz = wire::get_u16(body + 1);
        break;
      case wire::kCmdSetRanges:
        if (n != 3 || body[1] > 3 || body[2] > 3) return false;
        c.accel_range = mpu6050::AccelRange(body[1]);
        c.gyro_range = mpu6050::GyroRange(body[2]);
        break;
      case wire::kCmdSetDlpf:
        if (n != 2 || body[1] > 6) return false;
        c.dlpf_cfg = body[1];
        break;
      case wire::kCmdSetEstimator:
        if (n != 2) return false;
        c.index = body[1];
        break;
      case wire::kCmdSetEstimatorParam:
        if (n != 6) return false;
        c.index = body[1];
        c.value = detail::get_f32(body + 2);
        break;
      default:
        return false;
    }
    message_.command = c;
    return true;
  }

  void track_sequence(std::uint16_t seq) {
    ++c_.samples;
    if (have_seq_) {
      const auto diff = std::uint16_t(seq - next_seq_);
      if (diff != 0 && diff < 0x8000U) {
        ++c_.sample_gaps;
        c_.samples_lost += diff;
      } else if (diff >= 0x8000U) {
        ++c_.sequence_restarts;
      }
    }
    have_seq_ = true;
    next_seq_ = std::uint16_t(seq + 1U);
  }

  std::array<std::uint8_t, wire::kMaxFrameBytes> buf_{};
  std::size_t len_ = 0;
  bool synced_ = false;
  bool overlong_ = false;
  bool have_seq_ = false;
  std::uint16_t next_seq_ = 0;
  DropReason last_drop_ = DropReason::Crc;
  DecoderCounters c_;
  Message message_;
};

// Wire size of a raw-sample frame and the sample rate a link of `baud` (8N1: 10 bits a byte) carries.
inline constexpr std::size_t kRawSampleFrameBytes = 25;
inline constexpr std::size_t kMagnetometerFrameBytes = 23;  // 7 + 12 + 2 payload, COBS byte, delimiter
constexpr double max_sample_rate_hz(double baud) { return baud / 10.0 / double(kRawSampleFrameBytes); }

}  // namespace imulab::protocol
