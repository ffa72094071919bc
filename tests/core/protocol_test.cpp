// The wire protocol against outside references (the CRC catalogue's check value, the COBS paper's and
// Wikipedia's worked examples) and, for the decoder, against an independent prediction of which frames
// a given corruption must destroy: a frame survives exactly when none of its bytes nor the delimiter
// before it was touched.
#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cstdint>
#include <random>
#include <set>
#include <string_view>
#include <vector>

#include "imulab/core/protocol.hpp"

namespace imulab::protocol {
namespace {

std::vector<std::uint8_t> cobs(const std::vector<std::uint8_t>& in) {
  std::vector<std::uint8_t> out(in.size() + in.size() / 254 + 1);
  out.resize(wire::cobs_encode(in.data(), in.size(), out.data()));
  return out;
}

std::vector<std::uint8_t> uncobs(const std::vector<std::uint8_t>& in) {
  std::vector<std::uint8_t> out(in.size());
  const std::size_t n = wire::cobs_decode(in.data(), in.size(), out.data());
  if (n == wire::kCobsError) return {0xDE, 0xAD};
  out.resize(n);
  return out;
}

TEST(WireCrc, CatalogueCheckValue) {
  // CRC-16/CCITT-FALSE (a.k.a. CRC-16/IBM-3740) check value from the CRC RevEng catalogue.
  constexpr std::string_view s = "123456789";
  std::vector<std::uint8_t> b(s.begin(), s.end());
  EXPECT_EQ(wire::crc16(b.data(), b.size()), 0x29B1);
  EXPECT_EQ(wire::crc16(b.data(), 0), 0xFFFF);
}

TEST(WireCobs, WorkedExamples) {
  using V = std::vector<std::uint8_t>;
  EXPECT_EQ(cobs(V{0x00}), (V{0x01, 0x01}));
  EXPECT_EQ(cobs(V{0x00, 0x00}), (V{0x01, 0x01, 0x01}));
  EXPECT_EQ(cobs(V{0x00, 0x11, 0x00}), (V{0x01, 0x02, 0x11, 0x01}));
  EXPECT_EQ(cobs(V{0x11, 0x22, 0x00, 0x33}), (V{0x03, 0x11, 0x22, 0x02, 0x33}));
  EXPECT_EQ(cobs(V{0x11, 0x22, 0x33, 0x44}), (V{0x05, 0x11, 0x22, 0x33, 0x44}));
  EXPECT_EQ(cobs(V{0x11, 0x00, 0x00, 0x00}), (V{0x02, 0x11, 0x01, 0x01, 0x01}));
  V run254(254), run255(255);
  for (std::size_t i = 0; i < 254; ++i) run254[i] = std::uint8_t(i + 1);
  for (std::size_t i = 0; i < 255; ++i) run255[i] = std::uint8_t(i + 1);
  V e254{0xFF};
  e254.insert(e254.end(), run254.begin(), run254.end());
  EXPECT_EQ(cobs(run254), e254);  // 01..FE → FF 01..FE (no extra block)
  V e255 = e254;
  e255.push_back(0x02);
  e255.push_back(0xFF);
  EXPECT_EQ(cobs(run255), e255);  // 01..FF → FF 01..FE 02 FF
  for (const V& v : {V{}, V{0}, run254, run255, V{0x11, 0x00, 0x00, 0x00}}) EXPECT_EQ(uncobs(cobs(v)), v);
  EXPECT_EQ(uncobs(V{0x05, 0x11}), (V{0xDE, 0xAD}));        // code past the end
  EXPECT_EQ(uncobs(V{0x03, 0x11, 0x00}), (V{0xDE, 0xAD}));  // zero inside
}

Message sample_message(std::uint16_t seq, std::uint32_t t_us) {
  Message m;
  m.header.type = MsgType::RawSample;
  m.header.sequence = seq;
  m.header.device_time_us = t_us;
  const auto k = std::int16_t(seq);
  m.raw = raw_sample_from_words(
      {{k, std::int16_t(-k), 16384}, std::int16_t(-521), {0, std::int16_t(k ^ 0x5A5A), -32768}});
  return m;
}

std::vector<Message> decode_all(const std::vector<std::uint8_t>& bytes, Decoder& d) {
  std::vector<Message> out;
  d.feed(bytes, [&](const Message& m) { out.push_back(m); });
  return out;
}

TEST(Protocol, RawSampleFrameIs25BytesAnd115200CarriesOver400PerSecond) {
  FrameBuffer f{};
  EXPECT_EQ(encode(sample_message(7, 123), f), kRawSampleFrameBytes);
  // 8N1: 11520 bytes/s at 115200 baud; 11520 / 25 = 460.8 frames/s.
  EXPECT_NEAR(max_sample_rate_hz(115200.0), 460.8, 1e-9);
  EXPECT_GE(max_sample_rate_hz(115200.0), 400.0);
}

TEST(Protocol, EveryMessageRoundTrips) {
  std::vector<Message> sent;
  Message info;
  info.header = {MsgType::DeviceInfo, wire::kVersion, 1, 99};
  info.info.firmware = {1, 2, 3};
  info.info.who_am_i = 0x72;
  info.info.accel_range = mpu6050::AccelRange::G8;
  info.info.gyro_range = mpu6050::GyroRange::Dps2000;
  info.info.dlpf_cfg = 3, info.info.smplrt_div = 4, info.info.rate_mhz = 200000;
  info.info.estimator = 2, info.info.flags = kInfoStreaming | kInfoWhoAmIUnknown;
  constexpr std::string_view name = "imulab-sim";
  for (std::size_t i = 0; i < name.size(); ++i) info.info.board[i] = name[i];
  info.info.board_len = std::uint8_t(name.size());
  sent.push_back(info);
  sent.push_back(sample_message(65535, 0xFFFFFFFFU));
  Message o;
  o.header = {MsgType::Orientation, wire::kVersion, 3, 5};
  o.orientation.q = {0.5F, -0.5F, 0.5F, -0.5F};
  o.orientation.estimator = 4;
  sent.push_back(o);
  Message st;
  st.header = {MsgType::Status, wire::kVersion, 4, 6};
  st.status = {kStatusI2cError | kStatusTxOverflow, 7, 8, 0xA0B0C0D0U, 0};
  sent.push_back(st);
  Message ack;
  ack.header = {MsgType::Ack, wire::kVersion, 5, 7};
  ack.ack = {0x1234, Opcode::SetRate, kAckBadArgument};
  sent.push_back(ack);
  Command cmds[] = {
      {Opcode::Start},
      {Opcode::Stop},
      {Opcode::GetInfo},
      {Opcode::SetRate, 1000},
      {Opcode::SetRanges, 0, mpu6050::AccelRange::G16, mpu6050::GyroRange::Dps500},
      {Opcode::SetDlpf, 0, mpu6050::AccelRange::G2, mpu6050::GyroRange::Dps250, 6},
      {Opcode::SetEstimator, 0, mpu6050::AccelRange::G2, mpu6050::GyroRange::Dps250, 0, 3},
      {Opcode::SetEstimatorParam, 0, mpu6050::AccelRange::G2, mpu6050::GyroRange::Dps250, 0, 2, 0.041F}};
  std::uint16_t cseq = 0;
  for (const Command& c : cmds) {
    Message m;
    m.header = {MsgType::Command, wire::kVersion, cseq++, 0};
    m.command = c;
    sent.push_back(m);
  }
  std::vector<std::uint8_t> stream{0};
  for (const Message& m : sent) {
    FrameBuffer f{};
    const std::size_t n = encode(m, f);
    ASSERT_GT(n, 0U);
    for (std::size_t i = 0; i + 1 < n; ++i) ASSERT_NE(f[i], 0) << "a zero inside a frame";
    ASSERT_EQ(f[n - 1], 0);
    stream.insert(stream.end(), f.begin(), f.begin() + std::ptrdiff_t(n));
  }
  Decoder d;
  const auto got = decode_all(stream, d);
  ASSERT_EQ(got.size(), sent.size());
  EXPECT_EQ(d.counters().resyncs, 0U);
  EXPECT_EQ(d.counters().bytes, stream.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    const Header& a = got[i].header;
    const Header& b = sent[i].header;
    EXPECT_EQ(a.type, b.type);
    EXPECT_EQ(a.sequence, b.sequence);
    EXPECT_EQ(a.device_time_us, b.device_time_us);
  }
  EXPECT_EQ(got[0].info.firmware, info.info.firmware);
  EXPECT_EQ(got[0].info.who_am_i, 0x72);
  EXPECT_EQ(got[0].info.accel_range, mpu6050::AccelRange::G8);
  EXPECT_EQ(got[0].info.gyro_range, mpu6050::GyroRange::Dps2000);
  EXPECT_EQ(got[0].info.rate_mhz, 200000U);
  EXPECT_EQ(std::string_view(got[0].info.board.data(), got[0].info.board_len), name);
  const mpu6050::RawWords w = got[1].raw.words();
  EXPECT_EQ(w.acc[0], -1);  // sequence 65535 as int16
  EXPECT_EQ(w.acc[2], 16384);
  EXPECT_EQ(w.temp, -521);
  EXPECT_EQ(w.gyr[2], -32768);
  EXPECT_EQ(got[2].orientation.q, o.orientation.q);
  EXPECT_EQ(got[2].orientation.estimator, 4);
  EXPECT_EQ(got[3].status.tx_dropped, 0xA0B0C0D0U);
  EXPECT_EQ(got[3].status.flags, kStatusI2cError | kStatusTxOverflow);
  EXPECT_EQ(got[4].ack.command_sequence, 0x1234);
  EXPECT_EQ(got[4].ack.opcode, Opcode::SetRate);
  for (std::size_t i = 0; i < std::size(cmds); ++i) {
    const Command& c = got[5 + i].command;
    EXPECT_EQ(c.opcode, cmds[i].opcode);
    EXPECT_EQ(c.rate_hz, cmds[i].rate_hz);
    EXPECT_EQ(c.accel_range, cmds[i].accel_range);
    EXPECT_EQ(c.gyro_range, cmds[i].gyro_range);
    EXPECT_EQ(c.dlpf_cfg, cmds[i].dlpf_cfg);
    EXPECT_EQ(c.index, cmds[i].index);
    EXPECT_EQ(c.value, cmds[i].value);
  }
}

// A stream of raw-sample frames with the byte range each occupies.
struct Stream {
  std::vector<std::uint8_t> bytes;
  std::vector<std::pair<std::size_t, std::size_t>> frame;  // [first byte, delimiter]
};

Stream sample_stream(std::size_t n, std::uint16_t first_seq = 0) {
  Stream s;
  s.bytes.push_back(0);
  for (std::size_t i = 0; i < n; ++i) {
    FrameBuffer f{};
    const std::size_t len = encode(sample_message(std::uint16_t(first_seq + i), std::uint32_t(i * 1000)), f);
    s.frame.emplace_back(s.bytes.size(), s.bytes.size() + len - 1);
    s.bytes.insert(s.bytes.end(), f.begin(), f.begin() + std::ptrdiff_t(len));
  }
  return s;
}

TEST(Protocol, CorruptionDropsExactlyTheTouchedFramesAndResyncsAtTheNext) {
  for (const double fraction : {0.001, 0.01, 0.05}) {
    Stream s = sample_stream(20000);
    std::mt19937_64 rng(42);
    std::bernoulli_distribution hit(fraction);
    std::uniform_int_distribution<int> flip(1, 255);
    std::vector<bool> touched(s.bytes.size(), false);
    for (std::size_t i = 1; i < s.bytes.size(); ++i) {
      if (hit(rng)) {
        s.bytes[i] = std::uint8_t(s.bytes[i] ^ flip(rng));  // always a different byte
        touched[i] = true;
      }
    }
    std::set<std::uint16_t> expected;
    for (std::size_t k = 0; k < s.frame.size(); ++k) {
      bool clean = true;
      for (std::size_t b = s.frame[k].first - 1; b <= s.frame[k].second; ++b) clean = clean && !touched[b];
      if (clean) expected.insert(std::uint16_t(k));
    }
    Decoder d;
    const auto got = decode_all(s.bytes, d);
    std::set<std::uint16_t> delivered;
    for (const Message& m : got) {
      ASSERT_EQ(m.header.type, MsgType::RawSample);
      const Message ref = sample_message(m.header.sequence, std::uint32_t(m.header.sequence * 1000U));
      ASSERT_EQ(m.raw.data, ref.raw.data) << "a corrupted sample got through at seq " << m.header.sequence;
      ASSERT_EQ(m.header.device_time_us, ref.header.device_time_us);
      delivered.insert(m.header.sequence);
    }
    EXPECT_EQ(delivered, expected) << "fraction " << fraction;
    const auto& c = d.counters();
    EXPECT_EQ(c.samples, expected.size());
    // Losses after the last delivered frame cannot show as a gap; everything before it does.
    const std::size_t last = *expected.rbegin(), first = *expected.begin();
    EXPECT_EQ(c.samples_lost, last - first + 1 - expected.size()) << "fraction " << fraction;
    EXPECT_GT(c.resyncs, 0U);
    EXPECT_EQ(c.resyncs, c.cobs_errors + c.too_short + c.crc_errors + c.version_errors + c.unknown_types +
                             c.length_errors + c.oversize);
  }
}

TEST(Protocol, JoinsMidFrameWithoutCountingAnError) {
  const Stream s = sample_stream(10);
  const std::vector<std::uint8_t> tail(s.bytes.begin() + std::ptrdiff_t(s.frame[3].first + 5), s.bytes.end());
  Decoder d;
  const auto got = decode_all(tail, d);
  ASSERT_EQ(got.size(), 6U);
  EXPECT_EQ(got.front().header.sequence, 4);
  EXPECT_EQ(d.counters().resyncs, 0U);
  EXPECT_EQ(d.counters().bytes_skipped_at_start, s.frame[3].second - s.frame[3].first - 4);
}

TEST(Protocol, RunawayBytesWithoutDelimiterAreBoundedAndCounted) {
  std::vector<std::uint8_t> bytes{0};
  bytes.insert(bytes.end(), 1000, 0x41);
  const Stream s = sample_stream(3);
  bytes.insert(bytes.end(), s.bytes.begin(), s.bytes.end());
  Decoder d;
  const auto got = decode_all(bytes, d);
  EXPECT_EQ(got.size(), 3U);
  EXPECT_EQ(d.counters().oversize, 1U);
  EXPECT_EQ(d.counters().bytes_dropped, 1001U);  // 1000 bytes and the delimiter that ended them
}

TEST(Protocol, SequenceWrapIsNotAGapAndARestartIsNotALoss) {
  Stream s = sample_stream(70000, 65000);  // wraps through 65535 → 0
  Decoder d;
  decode_all(s.bytes, d);
  EXPECT_EQ(d.counters().samples, 70000U);
  EXPECT_EQ(d.counters().samples_lost, 0U);
  EXPECT_EQ(d.counters().sample_gaps, 0U);
  const Stream again = sample_stream(5, 0);  // the board rebooted: its sequence starts over at 0
  const Stream jump = sample_stream(5, 30);  // then 25 samples were lost
  d.feed(std::span(again.bytes).subspan(1), [](const Message&) {});
  d.feed(std::span(jump.bytes).subspan(1), [](const Message&) {});
  EXPECT_EQ(d.counters().sequence_restarts, 1U);
  EXPECT_EQ(d.counters().samples_lost, 25U);
  EXPECT_EQ(d.counters().sample_gaps, 1U);
}

TEST(Protocol, WrongVersionUnknownTypeAndWrongLengthAreDroppedWithTheirReason) {
  auto frame = [](std::uint8_t first, std::size_t body_len) {
    std::vector<std::uint8_t> p(wire::kHeaderBytes + body_len + 2, 0x11);
    p[0] = first;
    const std::size_t n = p.size() - 2;
    wire::put_u16(&p[n], wire::crc16(p.data(), n));
    std::vector<std::uint8_t> out = cobs(p);
    out.push_back(0);
    return out;
  };
  std::vector<std::uint8_t> bytes{0};
  // Version 3 (none yet), type 0xE (none), raw samples of 13 and 2 bytes, one good raw sample.
  for (const auto& f : {frame(0x32, 14), frame(0x1E, 14), frame(0x12, 13), frame(0x12, 14), frame(0x12, 2)})
    bytes.insert(bytes.end(), f.begin(), f.end());
  bytes.insert(bytes.end(), {0x02, 0x33, 0x00});  // a frame of one byte
  Decoder d;
  const auto got = decode_all(bytes, d);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].header.type, MsgType::RawSample);
  EXPECT_EQ(d.counters().version_errors, 1U);
  EXPECT_EQ(d.counters().unknown_types, 1U);
  EXPECT_EQ(d.counters().length_errors, 2U);
  EXPECT_EQ(d.counters().too_short, 1U);
  EXPECT_EQ(d.last_drop(), DropReason::TooShort);
}

TEST(Protocol, ArbitraryBytesNeverYieldAFrameWithABadLength) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  Decoder d;
  std::size_t frames = 0;
  for (int i = 0; i < 200000; ++i) {
    if (d.push(std::uint8_t(byte(rng)))) ++frames;
  }
  // Random 0x00-delimited chunks pass a 16-bit CRC with probability 2^-16 and then need a valid type
  // and length as well; with ~780 chunks here, essentially none gets through.
  EXPECT_LE(frames, 1U);
  EXPECT_EQ(d.counters().bytes, 200000U);
}

// Frames of firmware 0.6.0 (protocol version 1), byte for byte as its encoder sent them: a device info
// (±4 g, ±500 °/s, DLPF 3, SMPLRT_DIV 4, 200 Hz, streaming, "arduino-uno"), a raw sample (words 4096
// −8192 16384, −521, 131 −262 0) and a status (I²C flag; 5, 6, 7).
const std::vector<std::uint8_t> kV1Info{0x03, 0x11, 0x03, 0x03, 0xE8, 0x03, 0x01, 0x01, 0x02,
                                        0x06, 0x09, 0x68, 0x01, 0x01, 0x03, 0x04, 0x40, 0x0D,
                                        0x03, 0x01, 0x0F, 0x01, 0x61, 0x72, 0x64, 0x75, 0x69,
                                        0x6E, 0x6F, 0x2D, 0x75, 0x6E, 0x6F, 0x1B, 0x51, 0x00};
const std::vector<std::uint8_t> kV1Raw{0x03, 0x12, 0x07, 0x03, 0xD0, 0x07, 0x01, 0x02, 0x10,
                                       0x02, 0xE0, 0x02, 0x40, 0x03, 0xFD, 0xF7, 0x04, 0x83,
                                       0xFE, 0xFA, 0x01, 0x03, 0x0E, 0x43, 0x00};
const std::vector<std::uint8_t> kV1Status{0x03, 0x14, 0x02, 0x03, 0xB8, 0x0B, 0x01, 0x03,
                                          0x02, 0x05, 0x01, 0x01, 0x02, 0x06, 0x01, 0x01,
                                          0x02, 0x07, 0x01, 0x01, 0x03, 0x6A, 0x1E, 0x00};

TEST(ProtocolVersions, Firmware060FramesStillDecodeWithoutAMagnetometer) {
  std::vector<std::uint8_t> bytes{0};
  for (const auto* f : {&kV1Info, &kV1Raw, &kV1Status}) bytes.insert(bytes.end(), f->begin(), f->end());
  Decoder d;
  const auto got = decode_all(bytes, d);
  ASSERT_EQ(got.size(), 3U);
  EXPECT_EQ(d.counters().resyncs, 0U);
  for (const Message& m : got) EXPECT_EQ(m.header.version, 1);
  const DeviceInfo& i = got[0].info;
  EXPECT_EQ(got[0].header.type, MsgType::DeviceInfo);
  EXPECT_EQ(i.firmware, (std::array<std::uint8_t, 3>{0, 6, 0}));
  EXPECT_EQ(i.accel_range, mpu6050::AccelRange::G4);
  EXPECT_EQ(i.gyro_range, mpu6050::GyroRange::Dps500);
  EXPECT_EQ(i.rate_mhz, 200000U);
  EXPECT_EQ(i.flags, kInfoStreaming);
  EXPECT_EQ(std::string_view(i.board.data(), i.board_len), "arduino-uno");
  EXPECT_EQ(i.magnetometer, wire::kMagNone);
  EXPECT_EQ(i.mag_rate_mhz, 0U);
  const auto w = got[1].raw.words();
  EXPECT_EQ(got[1].header.sequence, 7);
  EXPECT_EQ(w.acc[1], -8192);
  EXPECT_EQ(w.temp, -521);
  EXPECT_EQ(w.gyr[1], -262);
  EXPECT_EQ(got[2].status.i2c_errors, 5U);
  EXPECT_EQ(got[2].status.tx_dropped, 7U);
  EXPECT_EQ(got[2].status.mag_overflows, 0U);
  // The encoder writes version 1's layouts when asked, so the same bytes come back out.
  for (std::size_t k = 0; k < 3; ++k) {
    FrameBuffer f{};
    const std::size_t n = encode(got[k], f);
    const auto& want = k == 0 ? kV1Info : k == 1 ? kV1Raw : kV1Status;
    EXPECT_EQ(std::vector<std::uint8_t>(f.begin(), f.begin() + std::ptrdiff_t(n)), want) << k;
  }
}

TEST(ProtocolVersions, Version2CarriesTheMagnetometer) {
  Message info;
  info.header = {MsgType::DeviceInfo, wire::kVersion, 2, 10};
  info.info.magnetometer = wire::kMagAk8963;
  info.info.mag_rate_mhz = 100000;
  constexpr std::string_view name = "imulab-mpu9250-uno-24ch";  // 23 of the 24 bytes a name may take
  for (std::size_t k = 0; k < name.size(); ++k) info.info.board[k] = name[k];
  info.info.board_len = std::uint8_t(name.size());
  Message mag;
  mag.header = {MsgType::Magnetometer, wire::kVersion, 65535, 0xFFFFFFFFU};
  mag.mag = {40000, {-32768, 32767, -1}, 0.15F};
  Message st;
  st.header = {MsgType::Status, wire::kVersion, 1, 20};
  st.status = {0, 1, 2, 3, 0xDEADBEEFU};
  std::vector<std::uint8_t> bytes{0};
  std::vector<std::size_t> sizes;
  for (const Message* m : {&info, &mag, &st}) {
    FrameBuffer f{};
    const std::size_t n = encode(*m, f);
    sizes.push_back(n);
    bytes.insert(bytes.end(), f.begin(), f.begin() + std::ptrdiff_t(n));
  }
  EXPECT_EQ(sizes[1], kMagnetometerFrameBytes);  // 7 + 12 + 2, the COBS byte, the delimiter
  Decoder d;
  const auto got = decode_all(bytes, d);
  ASSERT_EQ(got.size(), 3U);
  EXPECT_EQ(got[0].header.version, 2);
  EXPECT_EQ(got[0].info.magnetometer, wire::kMagAk8963);
  EXPECT_EQ(got[0].info.mag_rate_mhz, 100000U);
  EXPECT_EQ(std::string_view(got[0].info.board.data(), got[0].info.board_len), name);
  EXPECT_STREQ(magnetometer_name(got[0].info.magnetometer), "AK8963");
  EXPECT_EQ(got[1].header.type, MsgType::Magnetometer);
  EXPECT_EQ(got[1].header.sequence, 65535);
  EXPECT_EQ(got[1].mag.sample_sequence, 40000);
  EXPECT_EQ(got[1].mag.counts, (std::array<std::int16_t, 3>{-32768, 32767, -1}));
  EXPECT_EQ(got[1].mag.uT_per_count, 0.15F);
  EXPECT_NEAR(got[1].mag.field_uT().x(), -32768 * 0.15, 1e-3);
  EXPECT_EQ(got[2].status.mag_overflows, 0xDEADBEEFU);
  EXPECT_EQ(d.counters().samples, 0U);  // magnetometer frames are not raw samples
}

TEST(ProtocolVersions, MagnetometerFramesOfVersion1OrDamagedAreDroppedAndTheNextDecodes) {
  auto frame = [](std::uint8_t version, std::uint8_t type, std::vector<std::uint8_t> body) {
    FrameBuffer f{};
    const std::size_t n = wire::encode_frame(type, 0, 0, body.data(), body.size(), f.data(), version);
    return std::vector<std::uint8_t>(f.begin(), f.begin() + std::ptrdiff_t(n));
  };
  std::vector<std::uint8_t> good(12, 0);
  const float scale = 0.15F;
  wire::put_u32(&good[8], std::bit_cast<std::uint32_t>(scale));
  std::vector<std::uint8_t> nan_scale = good, zero_scale = good, short_body(good.begin(), good.end() - 1);
  wire::put_u32(&nan_scale[8], 0x7FC00000U);
  wire::put_u32(&zero_scale[8], 0);
  std::vector<std::uint8_t> bytes{0};
  for (const auto& f :
       {frame(1, wire::kTypeMagnetometer, good), frame(2, wire::kTypeMagnetometer, nan_scale),
        frame(2, wire::kTypeMagnetometer, zero_scale), frame(2, wire::kTypeMagnetometer, short_body),
        frame(2, wire::kTypeDeviceInfo, std::vector<std::uint8_t>(14, 0)),  // v1's length in v2
        frame(2, wire::kTypeMagnetometer, good)})
    bytes.insert(bytes.end(), f.begin(), f.end());
  // A good one with a flipped byte of its scale (not a COBS code byte: the scale has no zero): the CRC.
  auto damaged = frame(2, wire::kTypeMagnetometer, good);
  ASSERT_EQ(damaged.size(), kMagnetometerFrameBytes);
  damaged[damaged.size() - 5] ^= 0x40U;
  bytes.insert(bytes.end(), damaged.begin(), damaged.end());
  FrameBuffer f{};
  bytes.insert(bytes.end(), f.begin(), f.begin() + std::ptrdiff_t(encode(sample_message(1, 2), f)));
  Decoder d;
  const auto got = decode_all(bytes, d);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].header.type, MsgType::Magnetometer);
  EXPECT_EQ(got[1].header.type, MsgType::RawSample);
  EXPECT_EQ(d.counters().unknown_types, 1U);  // version 1 had no type 0x6
  EXPECT_EQ(d.counters().length_errors, 4U);
  EXPECT_EQ(d.counters().crc_errors, 1U);
  EXPECT_EQ(d.counters().resyncs, 6U);
  EXPECT_EQ(d.counters().bytes, bytes.size());
}

}  // namespace
}  // namespace imulab::protocol
