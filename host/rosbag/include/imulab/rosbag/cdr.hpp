// The bytes of a ROS 2 message: OMG CDR as ROS 2's middlewares serialise messages on the wire and in
// bags (OMG DDS-XTypes 1.3, §7.4.3.5 "XCDR version 1", with the RTPS 2.3 §10 encapsulation header).
// A message is
//   - a 4-byte encapsulation header: 0x00 0x01 (CDR, little-endian), then two option bytes;
//   - the fields in declaration order, each primitive aligned to its own size (1, 2, 4 or 8 bytes;
//     float64 and uint64 to 8) counted from the end of the header;
//   - a string: uint32 length counting its terminating NUL, the bytes, the NUL;
//   - a fixed array (float64[9]): its elements, no count; a sequence (float64[]): uint32 count, then
//     its elements.
// Only the little-endian encapsulation is read (0x00 0x00, big-endian, is refused with its name): every
// ROS 2 platform writes it.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace imulab::host::cdr {

static_assert(std::endian::native == std::endian::little, "CDR here is read and written in host order");

// A message that does not decode; offset() is the byte (from the message's first byte) where it failed.
class CdrError : public std::runtime_error {
 public:
  CdrError(std::size_t offset, const std::string& what)
      : std::runtime_error("CDR byte " + std::to_string(offset) + ": " + what), offset_(offset) {}
  std::size_t offset() const { return offset_; }

 private:
  std::size_t offset_;
};

inline constexpr std::size_t kHeaderBytes = 4;

class Writer {
 public:
  Writer() : buf_{'\x00', '\x01', '\x00', '\x00'} {}
  void u8(std::uint8_t v) { put(v); }
  void i32(std::int32_t v) { put(v); }
  void u32(std::uint32_t v) { put(v); }
  void u64(std::uint64_t v) { put(v); }
  void f64(double v) { put(v); }
  void str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));
    buf_.append(s);
    buf_.push_back('\0');
  }
  void f64_sequence(std::span<const double> v) {
    u32(static_cast<std::uint32_t>(v.size()));
    for (double x : v) f64(x);
  }
  const std::string& bytes() const { return buf_; }

 private:
  template <typename T>
  void put(T v) {
    while ((buf_.size() - kHeaderBytes) % sizeof(T) != 0) buf_.push_back('\0');
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    buf_.append(b, sizeof(T));
  }
  std::string buf_;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> bytes) : b_(bytes) {
    if (b_.size() < kHeaderBytes) throw CdrError(0, "shorter than the 4-byte encapsulation header");
    if (b_[0] != 0x00 || b_[1] != 0x01) {
      throw CdrError(0,
                     b_[0] == 0x00 && b_[1] == 0x00
                         ? "big-endian CDR (encapsulation 0x0000) is not read, only little-endian (0x0001)"
                         : "encapsulation " + hex(b_[0]) + hex(b_[1]) + " is not CDR little-endian (0x0001)");
    }
    pos_ = kHeaderBytes;
  }
  std::uint8_t u8() { return get<std::uint8_t>(); }
  std::int32_t i32() { return get<std::int32_t>(); }
  std::uint32_t u32() { return get<std::uint32_t>(); }
  std::uint64_t u64() { return get<std::uint64_t>(); }
  double f64() { return get<double>(); }
  std::string str() {
    const std::size_t at = pos_;
    const std::uint32_t n = u32();
    if (n == 0) throw CdrError(at, "string length 0 (a CDR string counts its NUL)");
    need(n, at, "string");
    const auto* p =
        reinterpret_cast<const char*>(b_.data() + pos_);  // NOLINT(*-reinterpret-cast): bytes as chars
    if (p[n - 1] != '\0') throw CdrError(at, "string not NUL-terminated");
    pos_ += n;
    return {p, n - 1};
  }
  std::vector<double> f64_sequence() {
    const std::size_t at = pos_;
    const std::uint32_t n = u32();
    if (n > (b_.size() - pos_) / sizeof(double) + 1)
      throw CdrError(at, "sequence of " + std::to_string(n) + " float64 longer than the message");
    std::vector<double> v(n);
    for (auto& x : v) x = f64();
    return v;
  }
  std::size_t offset() const { return pos_; }

 private:
  static std::string hex(std::uint8_t v) {
    const char* d = "0123456789abcdef";
    return {d[v >> 4U], d[v & 15U]};
  }
  void need(std::size_t n, std::size_t at, const char* what) const {
    if (b_.size() - pos_ < n)
      throw CdrError(
          at, std::string("message ends inside a ") + what + " (" + std::to_string(b_.size()) + " bytes)");
  }
  template <typename T>
  T get() {
    const std::size_t at = pos_;
    while ((pos_ - kHeaderBytes) % sizeof(T) != 0 && pos_ < b_.size()) ++pos_;
    need(sizeof(T), at, "field");
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
};

}  // namespace imulab::host::cdr
