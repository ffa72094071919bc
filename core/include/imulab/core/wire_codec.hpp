// The byte layer of the imulab wire protocol (docs/protocol.md): CRC-16/CCITT-FALSE, COBS framing and
// little-endian field access. Written in the C++11 subset that avr-gcc 5.4 with avr-libc (no C++
// standard library) also compiles, so the Arduino firmware, the simulated board and the host decoder
// share these exact lines; that is why it takes pointer + length where the rest of core takes spans.
// The typed messages and the decoder are in protocol.hpp.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace imulab {
namespace wire {

// Protocol version, the high nibble of the first payload byte: 2 since firmware 0.7 (magnetometer frames,
// device info and status with magnetometer fields). A decoder also takes every version from
// kOldestVersion on, each with its own layouts, so logs and boards of version 1 still read.
static const uint8_t kVersion = 2;
static const uint8_t kOldestVersion = 1;
static const size_t kHeaderBytes = 7;    // type/version byte, sequence u16, device time u32 (µs)
static const size_t kCrcBytes = 2;       // CRC-16/CCITT-FALSE of header + body, little-endian
static const size_t kMaxBodyBytes = 48;  // largest message body the protocol defines or accepts
static const size_t kMaxPayloadBytes = kHeaderBytes + kMaxBodyBytes + kCrcBytes;
static const size_t kMaxFrameBytes = kMaxPayloadBytes + kMaxPayloadBytes / 254 + 2;  // COBS + 0x00
static const size_t kCobsError = ~static_cast<size_t>(0);

// Message types (low nibble of the first payload byte).
static const uint8_t kTypeDeviceInfo = 0x1;    // device → host
static const uint8_t kTypeRawSample = 0x2;     // device → host
static const uint8_t kTypeOrientation = 0x3;   // device → host
static const uint8_t kTypeStatus = 0x4;        // device → host
static const uint8_t kTypeAck = 0x5;           // device → host, answer to a command
static const uint8_t kTypeMagnetometer = 0x6;  // device → host, version 2 on
static const uint8_t kTypeCommand = 0x8;       // host → device

// Body sizes in bytes (the device-info body carries 0..kMaxBoardName name bytes after its fixed part).
static const size_t kRawSampleBody = 14;
static const size_t kDeviceInfoFixedBody = 19;    // version 2: version 1's and magnetometer id, rate
static const size_t kDeviceInfoFixedBodyV1 = 14;  // version 1
static const size_t kMaxBoardName = 24;
static const size_t kOrientationBody = 17;
static const size_t kStatusBody = 17;    // version 2: version 1's and magnetometer overflows
static const size_t kStatusBodyV1 = 13;  // version 1
static const size_t kMagnetometerBody = 12;
static const size_t kAckBody = 4;
static const size_t kCommandMaxBody = 6;

// Command opcodes (first body byte of a command).
static const uint8_t kCmdStart = 1;              // start streaming
static const uint8_t kCmdStop = 2;               // stop streaming
static const uint8_t kCmdSetRate = 3;            // u16 sample rate, Hz
static const uint8_t kCmdSetRanges = 4;          // u8 AFS_SEL, u8 FS_SEL
static const uint8_t kCmdSetDlpf = 5;            // u8 DLPF_CFG
static const uint8_t kCmdSetEstimatorParam = 6;  // u8 parameter index, f32 value
static const uint8_t kCmdGetInfo = 7;            // answer with a device-info frame
static const uint8_t kCmdSetEstimator = 8;       // u8 estimator id (0 = off)

// Magnetometer ids (device info, version 2): which chip the board found at start-up.
static const uint8_t kMagNone = 0;        // no magnetometer: a 6-D board
static const uint8_t kMagAk8963 = 1;      // AKM AK8963, the MPU-9250's die, behind its I²C bypass
static const uint8_t kMagAk09916 = 2;     // AKM AK09916, the ICM-20948's die, behind its I²C bypass
static const uint8_t kMagHmc5883l = 3;    // Honeywell HMC5883L (GY-271, GY-87 behind the MPU6050's bypass)
static const uint8_t kMagQmc5883l = 4;    // QST QMC5883L (the chip on most "HMC5883L" modules sold now)
static const uint8_t kMagUnnamed = 0xFF;  // one the board does not name (the simulated board)

inline bool version_supported(uint8_t version) { return version >= kOldestVersion && version <= kVersion; }

// CRC-16/CCITT-FALSE: polynomial 0x1021, initial 0xFFFF, no reflection, no final XOR
// (check value of "123456789" is 0x29B1). Bitwise, so that small boards need no table.
inline uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  crc = static_cast<uint16_t>(crc ^ static_cast<uint16_t>(byte << 8));
  for (int i = 0; i < 8; ++i)
    crc =
        (crc & 0x8000U) != 0 ? static_cast<uint16_t>((crc << 1) ^ 0x1021U) : static_cast<uint16_t>(crc << 1);
  return crc;
}
inline uint16_t crc16(const uint8_t* data, size_t n) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < n; ++i) crc = crc16_update(crc, data[i]);
  return crc;
}

// Consistent Overhead Byte Stuffing (Cheshire & Baker, IEEE/ACM Trans. Networking 7(2), 1999): the
// output holds no 0x00, so 0x00 can delimit frames. `out` needs n + n/254 + 1 bytes. Returns the
// encoded length.
inline size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t code_at = 0, o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      if (++code == 0xFF && i + 1 < n) {  // a full block; none after the last byte
        out[code_at] = code;
        code_at = o++;
        code = 1;
      }
    }
  }
  out[code_at] = code;
  return o;
}

// Inverse of cobs_encode on one frame without its delimiter; `out` needs n bytes (may be `in`).
// Returns the decoded length, or kCobsError for input no encoder produces (a 0x00 inside, a code
// pointing past the end).
inline size_t cobs_decode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t i = 0, o = 0;
  while (i < n) {
    const uint8_t code = in[i];
    if (code == 0 || i + code > n) return kCobsError;
    ++i;
    for (uint8_t k = 1; k < code; ++k) {
      if (in[i] == 0) return kCobsError;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < n) out[o++] = 0;
  }
  return o;
}

inline void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFFU);
  p[1] = static_cast<uint8_t>(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>((v >> (8 * i)) & 0xFFU);
}
inline uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
inline uint32_t get_u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}

// One whole frame on the wire: COBS(header ‖ body ‖ CRC) then the 0x00 delimiter. `out` needs
// kMaxFrameBytes. Returns the bytes to send, or 0 when the body is longer than kMaxBodyBytes. `version`
// other than kVersion only to reproduce older boards' frames (tests, the simulated board).
inline size_t encode_frame(uint8_t type, uint16_t seq, uint32_t device_time_us, const uint8_t* body,
                           size_t body_len, uint8_t* out, uint8_t version = kVersion) {
  if (body_len > kMaxBodyBytes) return 0;
  uint8_t payload[kMaxPayloadBytes];
  payload[0] = static_cast<uint8_t>((version << 4) | (type & 0x0FU));
  put_u16(payload + 1, seq);
  put_u32(payload + 3, device_time_us);
  for (size_t i = 0; i < body_len; ++i) payload[kHeaderBytes + i] = body[i];
  const size_t n = kHeaderBytes + body_len;
  put_u16(payload + n, crc16(payload, n));
  const size_t len = cobs_encode(payload, n + kCrcBytes, out);
  out[len] = 0;
  return len + 1;
}

}  // namespace wire
}  // namespace imulab
