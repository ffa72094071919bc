// The logic of the imulab firmware, apart from the board: sample timing, framing (core's wire codec,
// the same lines the host decodes with), the host → board commands, device info, status and the
// optional on-board estimator. The example sketch (examples/imulab_stream) only supplies the I²C bus,
// the serial port and the microsecond clock; the host tests (tests/firmware/) supply register-level
// fakes of the MPU6050, the ICM-20948 and the magnetometers, a byte buffer and a fake clock. C++11
// without the standard library (avr-gcc 5.4, avr-libc).
//
//   Port:      size_t room();  void write(const uint8_t* bytes, size_t n);
//   Estimator: uint8_t id();  bool select(uint8_t id);  bool set_param(uint8_t index, float value);
//              bool update(const int16_t words[7], uint8_t accel_fs, uint8_t gyro_fs, float dt_s,
//                          float q_wxyz[4]);   // true when q is worth sending
//   NoEstimator below is the Uno's: it offers none.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "imu_driver.h"
#include "imulab/core/wire_codec.hpp"
#include "mag_driver.h"

namespace imulab {
namespace fw {

static const uint8_t kFirmwareVersion[3] = {0, 8, 0};  // 0.7: magnetometers, protocol 2; 0.8: ICM-20948

// Device-info and status flags, as in docs/protocol.md (core/protocol.hpp names them for the host).
static const uint8_t kInfoStreaming = 0x01;
static const uint8_t kInfoWhoAmIUnknown = 0x04;
static const uint8_t kStatusTimerOverrun = 0x01;
static const uint8_t kStatusI2cError = 0x02;
static const uint8_t kStatusTxFull = 0x04;
static const uint8_t kAckOk = 0, kAckBadArgument = 1, kAckUnknown = 2;

static const uint32_t kStatusPeriodUs = 1000000UL;     // a status frame once a second
static const uint32_t kFlagStatusMinGapUs = 100000UL;  // a risen flag: at once, but ≤ 10 such frames/s
static const uint32_t kRetryPeriodUs = 1000000UL;      // retry a chip that did not answer, once a second

struct NoEstimator {
  uint8_t id() const { return 0; }
  bool select(uint8_t id) { return id == 0; }
  bool set_param(uint8_t, float) { return false; }
  bool update(const int16_t*, uint8_t, uint8_t, float, float*) { return false; }
};

// Counters since power-up (the status frame's fields).
struct FirmwareCounters {
  uint32_t samples_taken;    // burst reads that succeeded
  uint32_t timer_overruns;   // times the loop fell a whole sample period or more behind (samples skipped)
  uint32_t samples_skipped;  // samples the chip produced that the loop missed in those overruns
  uint32_t tx_dropped;       // samples read but not sent because the serial buffer was full
  uint32_t commands;         // good command frames
  uint32_t bad_frames;       // received frames with broken stuffing, CRC, version or type
  uint32_t mag_readings;     // magnetometer readings taken (each sent with the sample it came with)
  uint32_t mag_tx_dropped;   // of those, not sent because the serial buffer was full
};

template <typename Bus, typename Port, typename Estimator = NoEstimator>
class Firmware {
 public:
  Firmware(Bus& bus, Port& port, Estimator& est, const char* board_name)
      : driver_(bus), mag_(bus), port_(port), est_(est), board_(board_name) {}

  // Power-up: a lone delimiter (so the host's decoder starts clean), the chip set-up, device info.
  void begin(const Mpu6050Config& config, uint32_t now_us, bool stream = true) {
    config_ = config;
    const uint8_t zero = 0;
    port_.write(&zero, 1);
    streaming_ = stream;
    last_status_us_ = now_us;
    setup_chip(now_us);
    send_info(now_us);
  }

  // One received byte from the host; a complete command frame is executed and acknowledged.
  void on_byte(uint8_t b, uint32_t now_us) {
    if (b != 0) {
      if (rx_len_ < sizeof rx_)
        rx_[rx_len_++] = b;
      else
        rx_overlong_ = true;
      return;
    }
    const size_t n = rx_len_;
    const bool overlong = rx_overlong_;
    rx_len_ = 0, rx_overlong_ = false;
    if (n == 0) return;  // a resync marker
    if (overlong) {
      ++c_.bad_frames;
      return;
    }
    handle_frame(n, now_us);
  }

  // Call as often as possible: takes a sample when one is due, sends status when due.
  void poll(uint32_t now_us) {
    if (!driver_.configured()) {
      if (static_cast<uint32_t>(now_us - last_retry_us_) >= kRetryPeriodUs) {
        setup_chip(now_us);
        if (driver_.configured()) send_info(now_us);
      }
    } else if (streaming_ && static_cast<int32_t>(now_us - next_sample_us_) >= 0) {
      const uint32_t late = now_us - next_sample_us_;
      uint32_t missed = 0;
      if (late >= period_us_) {  // the loop was held up: the chip's samples in between are gone
        missed = late / period_us_;
        ++c_.timer_overruns;
        c_.samples_skipped += missed;
        raise(kStatusTimerOverrun);
        sample_seq_ = static_cast<uint16_t>(sample_seq_ + missed);  // the host sees them as lost
      }
      next_sample_us_ += (missed + 1U) * period_us_;
      take_sample(now_us);
    }
    const uint32_t since = now_us - last_status_us_;
    if (since >= kStatusPeriodUs || (pending_flags_ != 0 && since >= kFlagStatusMinGapUs))
      send_status(now_us);
  }

  bool streaming() const { return streaming_; }
  const FirmwareCounters& counters() const { return c_; }
  const ImuDriver<Bus>& driver() const { return driver_; }
  const MagDriver<Bus>& mag() const { return mag_; }
  IdKind id_kind() const { return id_kind_; }
  // A board whose HMC5883L/QMC5883L module sits turned against the IMU states the mapping here, after
  // begin() (which sets the chip's default, mag_driver.h).
  void set_mag_axes(const MagAxes& axes) { mag_.set_axes(axes); }

 private:
  void setup_chip(uint32_t now_us) {
    last_retry_us_ = now_us;
    id_kind_ = driver_.begin(config_);
    if (!driver_.configured()) raise(kStatusI2cError);
    mag_.begin(driver_.config().address, driver_.mpu_who_am_i());
    have_mag_reading_ = false;
    restart_timing(now_us);
  }
  void restart_timing(uint32_t now_us) {
    const uint32_t mhz = driver_.rate_mhz();
    period_us_ =
        mhz == 0 ? static_cast<uint32_t>(1000000UL) : static_cast<uint32_t>((1000000000ULL + mhz / 2) / mhz);
    next_sample_us_ = now_us;
  }
  void raise(uint8_t flag) { pending_flags_ = static_cast<uint8_t>(pending_flags_ | flag); }

  void take_sample(uint32_t now_us) {
    uint8_t data[kDataBytes];
    const uint32_t errors_before = driver_.i2c_errors();
    if (!driver_.read_sample(data)) {
      if (driver_.i2c_errors() != errors_before) raise(kStatusI2cError);
      sample_seq_ = static_cast<uint16_t>(sample_seq_ + 1U);  // a sample the host will count as lost
      return;
    }
    ++c_.samples_taken;
    const uint16_t seq = sample_seq_;
    sample_seq_ = static_cast<uint16_t>(sample_seq_ + 1U);
    if (mag_.present()) take_mag(seq, now_us);
    if (!send(wire::kTypeRawSample, seq, now_us, data, kDataBytes)) {
      ++c_.tx_dropped;
      raise(kStatusTxFull);
    }
    if (est_.id() != 0) {
      int16_t words[7];
      for (uint8_t i = 0; i < 7; ++i) words[i] = data_word(data, i);
      const float dt = have_last_sample_ ? static_cast<float>(now_us - last_sample_us_) * 1e-6F : 0.0F;
      float q[4];
      const Mpu6050Config& cfg = driver_.config();
      if (est_.update(words, cfg.accel_fs, cfg.gyro_fs, dt, q)) send_orientation(now_us, q);
    }
    have_last_sample_ = true;
    last_sample_us_ = now_us;
  }

  // The magnetometer at its own, slower rate: polled with the IMU's samples once a reading can be
  // due, and a new reading goes out just before the raw sample it was taken with (its sequence in
  // the frame), so the host attaches it to that sample.
  void take_mag(uint16_t seq, uint32_t now_us) {
    if (have_mag_reading_ && static_cast<uint32_t>(now_us - last_mag_us_) < mag_.min_poll_gap_us(period_us_))
      return;
    int16_t v[3];
    const uint32_t errors_before = mag_.i2c_errors();
    const MagResult r = mag_.read_field(v);
    if (r == kMagBusError && mag_.i2c_errors() != errors_before) raise(kStatusI2cError);
    if (r == kMagNotReady || r == kMagBusError) return;
    have_mag_reading_ = true;
    last_mag_us_ = now_us;
    if (r != kMagReading) return;  // overflowed: counted by the driver, in the status frame
    ++c_.mag_readings;
    uint8_t b[wire::kMagnetometerBody];
    wire::put_u16(b, seq);
    for (uint8_t k = 0; k < 3; ++k) wire::put_u16(b + 2 + 2 * k, static_cast<uint16_t>(v[k]));
    const float scale = mag_.uT_per_count();
    uint32_t u;
    __builtin_memcpy(&u, &scale, 4);
    wire::put_u32(b + 8, u);
    if (!send(wire::kTypeMagnetometer, mag_seq_, now_us, b, sizeof b)) {
      ++c_.mag_tx_dropped;
      raise(kStatusTxFull);
    }
    ++mag_seq_;
  }

  // Frames and sends; false (nothing sent) when the port has no room for the whole frame, so a
  // frame is never cut and the link never blocks the sample loop.
  bool send(uint8_t type, uint16_t seq, uint32_t now_us, const uint8_t* body, size_t n) {
    uint8_t frame[wire::kMaxFrameBytes];
    const size_t len = wire::encode_frame(type, seq, now_us, body, n, frame);
    if (len == 0 || port_.room() < len) return false;
    port_.write(frame, len);
    return true;
  }

  void send_info(uint32_t now_us) {
    uint8_t b[wire::kDeviceInfoFixedBody + wire::kMaxBoardName];
    const Mpu6050Config& cfg = driver_.config();
    b[0] = kFirmwareVersion[0], b[1] = kFirmwareVersion[1], b[2] = kFirmwareVersion[2];
    b[3] = driver_.who_am_i();
    b[4] = cfg.accel_fs, b[5] = cfg.gyro_fs, b[6] = cfg.dlpf_cfg, b[7] = driver_.smplrt_div();
    wire::put_u32(b + 8, driver_.rate_mhz());
    b[12] = est_.id();
    b[13] = static_cast<uint8_t>((streaming_ ? kInfoStreaming : 0) |
                                 (id_kind_ != kIdGenuine ? kInfoWhoAmIUnknown : 0));
    b[14] = mag_.chip();
    wire::put_u32(b + 15, mag_.rate_mhz());
    size_t n = wire::kDeviceInfoFixedBody;
    for (const char* p = board_; p != 0 && *p != 0 && n < sizeof b; ++p) b[n++] = static_cast<uint8_t>(*p);
    send(wire::kTypeDeviceInfo, info_seq_++, now_us, b, n);
  }

  void send_status(uint32_t now_us) {
    uint8_t b[wire::kStatusBody];
    b[0] = pending_flags_;
    wire::put_u32(b + 1, driver_.i2c_errors() + mag_.i2c_errors());
    wire::put_u32(b + 5, c_.timer_overruns);
    wire::put_u32(b + 9, c_.tx_dropped);
    wire::put_u32(b + 13, mag_.overflows());
    // A status that does not fit now goes out at the next poll, flags kept.
    if (send(wire::kTypeStatus, status_seq_, now_us, b, sizeof b)) {
      ++status_seq_;
      pending_flags_ = 0;
      last_status_us_ = now_us;
    }
  }

  void send_orientation(uint32_t now_us, const float* q) {
    uint8_t b[wire::kOrientationBody];
    for (uint8_t k = 0; k < 4; ++k) {
      uint32_t u;
      __builtin_memcpy(&u, &q[k], 4);  // IEEE-754 float32 on every target here (AVR, ARM, x86)
      wire::put_u32(b + 4 * k, u);
    }
    b[16] = est_.id();
    send(wire::kTypeOrientation, orientation_seq_++, now_us, b, sizeof b);
  }

  void send_ack(uint16_t command_seq, uint8_t opcode, uint8_t result, uint32_t now_us) {
    uint8_t b[wire::kAckBody];
    wire::put_u16(b, command_seq);
    b[2] = opcode, b[3] = result;
    send(wire::kTypeAck, ack_seq_++, now_us, b, sizeof b);
  }

  void handle_frame(size_t n, uint32_t now_us) {
    uint8_t p[sizeof rx_];
    const size_t m = wire::cobs_decode(rx_, n, p);
    if (m == wire::kCobsError || m < wire::kHeaderBytes + wire::kCrcBytes + 1 ||
        wire::crc16(p, m - wire::kCrcBytes) != wire::get_u16(p + m - wire::kCrcBytes) ||
        !wire::version_supported(static_cast<uint8_t>(p[0] >> 4)) || (p[0] & 0x0F) != wire::kTypeCommand) {
      ++c_.bad_frames;
      return;
    }
    ++c_.commands;
    const uint16_t seq = wire::get_u16(p + 1);
    const uint8_t* a = p + wire::kHeaderBytes;  // opcode, then its arguments
    const size_t nargs = m - wire::kHeaderBytes - wire::kCrcBytes - 1;
    const uint8_t op = a[0];
    uint8_t result = kAckOk;
    bool changed = false;
    switch (op) {
      case wire::kCmdStart:
      case wire::kCmdStop:
        if (nargs != 0) {
          result = kAckBadArgument;
          break;
        }
        if (op == wire::kCmdStart && !streaming_) restart_timing(now_us);
        streaming_ = op == wire::kCmdStart;
        break;
      case wire::kCmdGetInfo:
        if (nargs != 0) result = kAckBadArgument;
        break;
      case wire::kCmdSetRate:
        result = nargs == 2 && driver_.set_rate(wire::get_u16(a + 1)) ? kAckOk : kAckBadArgument;
        changed = true;
        break;
      case wire::kCmdSetRanges:
        result = nargs == 2 && driver_.set_ranges(a[1], a[2]) ? kAckOk : kAckBadArgument;
        changed = true;
        break;
      case wire::kCmdSetDlpf:
        result = nargs == 1 && driver_.set_dlpf(a[1]) ? kAckOk : kAckBadArgument;
        changed = true;
        break;
      case wire::kCmdSetEstimator:
        result = nargs == 1 && est_.select(a[1]) ? kAckOk : kAckBadArgument;
        have_last_sample_ = false;
        break;
      case wire::kCmdSetEstimatorParam: {
        if (nargs != 5) {
          result = kAckBadArgument;
          break;
        }
        const uint32_t u = wire::get_u32(a + 2);
        float v;
        __builtin_memcpy(&v, &u, 4);
        result = est_.set_param(a[1], v) ? kAckOk : (est_.id() == 0 ? kAckUnknown : kAckBadArgument);
        break;
      }
      default:
        result = kAckUnknown;
        break;
    }
    if (changed) {
      config_ = driver_.config();  // what a retry after a lost chip re-applies
      restart_timing(now_us);
    }
    send_ack(seq, op, result, now_us);
    if (op != wire::kCmdStart && op != wire::kCmdStop) send_info(now_us);
  }

  ImuDriver<Bus> driver_;
  MagDriver<Bus> mag_;
  Port& port_;
  Estimator& est_;
  const char* board_;
  Mpu6050Config config_ = default_config();
  IdKind id_kind_ = kIdNoDevice;
  FirmwareCounters c_ = {0, 0, 0, 0, 0, 0, 0, 0};
  bool streaming_ = false;
  bool have_last_sample_ = false;
  bool have_mag_reading_ = false;
  uint8_t pending_flags_ = 0;
  uint16_t sample_seq_ = 0, info_seq_ = 0, status_seq_ = 0, ack_seq_ = 0, orientation_seq_ = 0, mag_seq_ = 0;
  uint32_t period_us_ = 5000, next_sample_us_ = 0, last_sample_us_ = 0, last_status_us_ = 0,
           last_retry_us_ = 0, last_mag_us_ = 0;
  uint8_t rx_[wire::kMaxFrameBytes];
  size_t rx_len_ = 0;
  bool rx_overlong_ = false;
};

}  // namespace fw
}  // namespace imulab
