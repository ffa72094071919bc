// The core on a recorded input, built twice from this one file: for the Arduino Due's Cortex-M3
// (bare metal, run in qemu-system-arm on mps2-an385 with semihosting) and for the host. The ctest
// cortex_m3.qemu_matches_host compares the two outputs (compare_outputs.cmake states the tolerance).
//
// What it does with the embedded input (recorded_input.inc: a simulated MPU6050 log, fixed seed, as
// the raw LSB words and device times the firmware would read):
//  1. codec round trip: every sample framed (core's protocol::encode), the byte stream decoded
//     (protocol::Decoder) and compared word by word; prints frame/byte counts and a CRC of the stream;
//  2. each estimator (eskf, madgwick, mahony, quaternion-ekf; float) over the samples converted to SI
//     (mpu6050::to_si), printing the quaternion every 250 samples and at the end;
//  3. on the target only: the instructions per update, from the CMSDK timer under QEMU -icount
//     shift=0 (one instruction = 1 ns of virtual time; the timer is calibrated against a loop of known
//     instruction count, so its clock rate is measured rather than assumed).
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "core_estimator.h"  // firmware/arduino/imulab/src: the on-board estimator
#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/madgwick.hpp"
#include "imulab/core/estimators/mahony.hpp"
#include "imulab/core/estimators/quaternion_ekf.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/core/protocol.hpp"
#include "imulab_firmware.h"  // the firmware logic
#include "recorded_input.inc"  // kInputSamples, kInputWords[][7], kInputTimeUs[], kInputAccelRange, kInputGyroRange

namespace {

using namespace imulab;

#if defined(__arm__)
// CMSDK APB timer 0 of the MPS2 (AN385 application note: 0x40000000; CTRL, VALUE, RELOAD): a 32-bit
// down-counter on the peripheral clock.
volatile std::uint32_t* const kTimerCtrl = reinterpret_cast<volatile std::uint32_t*>(0x40000000U);
volatile std::uint32_t* const kTimerValue = reinterpret_cast<volatile std::uint32_t*>(0x40000004U);
volatile std::uint32_t* const kTimerReload = reinterpret_cast<volatile std::uint32_t*>(0x40000008U);
void timer_start() {
  *kTimerCtrl = 0;
  *kTimerReload = 0xFFFFFFFFU;
  *kTimerValue = 0xFFFFFFFFU;
  *kTimerCtrl = 1;  // enable
}
std::uint32_t timer_ticks() { return 0xFFFFFFFFU - *kTimerValue; }
// A loop of exactly 2 instructions per iteration (subs, bne), to measure instructions per tick.
void known_loop(std::uint32_t n) { asm volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc"); }
constexpr bool kTimed = true;
#else
void timer_start() {}
std::uint32_t timer_ticks() { return 0; }
void known_loop(std::uint32_t) {}
constexpr bool kTimed = false;
#endif

ImuSamplef sample_at(std::size_t k) {
  mpu6050::RawWords w;
  const std::int16_t* v = kInputWords[k];
  w.acc = {v[0], v[1], v[2]}, w.temp = v[3], w.gyr = {v[4], v[5], v[6]};
  ImuSamplef s =
      mpu6050::to_si<float>(w, mpu6050::AccelRange(kInputAccelRange), mpu6050::GyroRange(kInputGyroRange));
  s.device_time_us = kInputTimeUs[k];
  return s;
}

float dt_at(std::size_t k) { return k == 0 ? 0.005F : float(kInputTimeUs[k] - kInputTimeUs[k - 1]) * 1e-6F; }

int codec_round_trip() {
  protocol::Decoder dec;
  dec.assume_synced();
  std::uint16_t crc = 0xFFFF;
  std::uint32_t bytes = 0, mismatches = 0;
  std::size_t next = 0;
  for (std::size_t k = 0; k < kInputSamples; ++k) {
    protocol::Message m;
    m.header.type = protocol::MsgType::RawSample;
    m.header.sequence = std::uint16_t(k);
    m.header.device_time_us = kInputTimeUs[k];
    mpu6050::RawWords w;
    const std::int16_t* v = kInputWords[k];
    w.acc = {v[0], v[1], v[2]}, w.temp = v[3], w.gyr = {v[4], v[5], v[6]};
    m.raw = protocol::raw_sample_from_words(w);
    protocol::FrameBuffer f{};
    const std::size_t n = protocol::encode(m, f);
    for (std::size_t i = 0; i < n; ++i) crc = wire::crc16_update(crc, f[i]);
    bytes += std::uint32_t(n);
    dec.feed(std::span<const std::uint8_t>(f.data(), n), [&](const protocol::Message& got) {
      const mpu6050::RawWords g = got.raw.words();
      const std::int16_t* e = kInputWords[next];
      const bool same = got.header.sequence == std::uint16_t(next) &&
                        got.header.device_time_us == kInputTimeUs[next] && g.acc[0] == e[0] &&
                        g.acc[1] == e[1] && g.acc[2] == e[2] && g.temp == e[3] && g.gyr[0] == e[4] &&
                        g.gyr[1] == e[5] && g.gyr[2] == e[6];
      if (!same) ++mismatches;
      ++next;
    });
  }
  const auto& c = dec.counters();
  std::printf("codec frames %lu bytes %lu crc16 0x%04X decoded %lu mismatches %lu resyncs %lu lost %lu\n",
              static_cast<unsigned long>(kInputSamples), static_cast<unsigned long>(bytes), unsigned(crc),
              static_cast<unsigned long>(c.frames), static_cast<unsigned long>(mismatches),
              static_cast<unsigned long>(c.resyncs), static_cast<unsigned long>(c.samples_lost));
  return (c.frames == kInputSamples && mismatches == 0 && c.resyncs == 0) ? 0 : 1;
}

// Timer ticks of the conversion alone, the baseline subtracted from each estimator's loop.
std::uint32_t baseline_ticks() {
  timer_start();
  float sink = 0.0F;
  for (std::size_t k = 0; k < kInputSamples; ++k) {
    const ImuSamplef s = sample_at(k);
    sink += s.acc_sensor_mps2.x() + dt_at(k);
  }
  const std::uint32_t t = timer_ticks();
  volatile float keep = sink;
  (void)keep;
  return t;
}

template <typename Est>
void run(const char* name, double instructions_per_tick, std::uint32_t base) {
  Est est;
  std::uint32_t ok = 0;
  timer_start();
  for (std::size_t k = 0; k < kInputSamples; ++k) {
    const ImuSamplef s = sample_at(k);
    if (est.update(s, dt_at(k)) != est::UpdateStatus::SkippedNonFinite) ++ok;
  }
  const std::uint32_t ticks = timer_ticks();
  // The printed quaternions come from a second, untimed pass, so printing does not enter the count.
  Est again;
  for (std::size_t k = 0; k < kInputSamples; ++k) {
    again.update(sample_at(k), dt_at(k));
    if ((k + 1) % 250 == 0 || k + 1 == kInputSamples) {
      const Quaternion<float> q = again.orientation();
      // In units of 1e-9, as integers, so that the comparison script needs no float parsing.
      auto nano = [](float c) { return static_cast<long>(std::lround(double(c) * 1e9)); };
      std::printf("q %s %lu %ld %ld %ld %ld\n", name, static_cast<unsigned long>(k + 1), nano(q.w), nano(q.x),
                  nano(q.y), nano(q.z));
    }
  }
  if (kTimed) {
    const double per_update =
        double(ticks > base ? ticks - base : 0) * instructions_per_tick / double(kInputSamples);
    std::printf("instructions %s %.0f per update (%lu samples, %lu used)\n", name, per_update,
                static_cast<unsigned long>(kInputSamples), static_cast<unsigned long>(ok));
  }
}

// The firmware itself (imulab_firmware.h) with the on-board eskf, on the recorded input: a bus that
// answers WHO_AM_I 0x68 and returns the recorded words for each burst read, a port that feeds the
// host's decoder. Prints the orientation frames like run() and the instructions per sample of the
// whole firmware path (burst read, raw frame, eskf, orientation frame — and the port's decoding,
// which runs inline, so the figure is an upper bound of the board's own work).
struct InputBus {
  std::size_t next = 0;
  bool write_reg(std::uint8_t, std::uint8_t, std::uint8_t) { return true; }
  bool read_regs(std::uint8_t, std::uint8_t first, std::uint8_t* out, std::uint8_t n) {
    if (first == 0x75 && n == 1) return out[0] = 0x68, true;
    if (first != 0x3B || n != 14 || next >= kInputSamples) return false;
    for (std::size_t i = 0; i < 7; ++i) {
      const auto u = std::uint16_t(kInputWords[next][i]);
      out[2 * i] = std::uint8_t(u >> 8U), out[2 * i + 1] = std::uint8_t(u & 0xFFU);
    }
    ++next;
    return true;
  }
};
struct DecodingPort {
  protocol::Decoder dec;
  std::uint32_t orientations = 0;
  std::size_t room() { return 64; }
  void write(const std::uint8_t* b, std::size_t n) {
    dec.feed(std::span<const std::uint8_t>(b, n), [&](const protocol::Message& m) {
      if (m.header.type != protocol::MsgType::Orientation) return;
      ++orientations;
      if (orientations % 250 == 0) {
        auto nano = [](float c) { return static_cast<long>(std::lround(double(c) * 1e9)); };
        const auto& q = m.orientation.q;
        std::printf("q firmware-eskf %lu %ld %ld %ld %ld\n", static_cast<unsigned long>(orientations),
                    nano(q[0]), nano(q[1]), nano(q[2]), nano(q[3]));
      }
    });
  }
};

void run_firmware(double instructions_per_tick) {
  InputBus bus;
  DecodingPort port;
  fw::CoreEstimator est;
  est.select(fw::kEstimatorEskf);
  fw::Firmware<InputBus, DecodingPort, fw::CoreEstimator> board(bus, port, est, "qemu-mps2-an385");
  fw::Mpu6050Config cfg = fw::default_config();
  cfg.accel_fs = kInputAccelRange, cfg.gyro_fs = kInputGyroRange, cfg.rate_hz = 200;
  const std::uint32_t t0 = 1000;
  board.begin(cfg, t0);
  timer_start();
  for (std::size_t k = 0; k < kInputSamples; ++k) board.poll(t0 + kInputTimeUs[k]);
  const std::uint32_t ticks = timer_ticks();
  const auto& c = port.dec.counters();
  (void)ticks;  // only printed on the target
  std::printf("firmware samples %lu orientations %lu lost %lu\n", static_cast<unsigned long>(c.samples),
              static_cast<unsigned long>(port.orientations), static_cast<unsigned long>(c.samples_lost));
  if (kTimed)
    std::printf(
        "instructions firmware-eskf %.0f per sample (read, frame, eskf, orientation frame, host decode)\n",
        double(ticks) * instructions_per_tick / double(kInputSamples));
}

}  // namespace

int main() {
  double per_tick = 0.0;
  if (kTimed) {
    const std::uint32_t n = 1000000;
    timer_start();
    known_loop(n);
    const std::uint32_t t = timer_ticks();
    per_tick = 2.0 * double(n) / double(t == 0 ? 1 : t);
    std::printf("timer %.3f instructions per tick (%lu ticks for %lu instructions)\n", per_tick,
                static_cast<unsigned long>(t), 2UL * n);
  }
  const int rc = codec_round_trip();
  const std::uint32_t base = kTimed ? baseline_ticks() : 0;
  run<est::ErrorStateKf<float>>("eskf", per_tick, base);
  run<est::Madgwick<float>>("madgwick", per_tick, base);
  run<est::Mahony<float>>("mahony", per_tick, base);
  run<est::QuaternionEkf<float>>("quaternion-ekf", per_tick, base);
  run_firmware(per_tick);
  std::printf("done %d\n", rc);
  return rc;
}
