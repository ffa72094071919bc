// Decimal text -> double for the CSV reader, bit for bit what std::from_chars gives, ~15 % faster on
// the numbers a log holds. It takes the common form [-]digits[.digits][e±dd] with at most 19 significant
// digits m and |decimal exponent q| <= 27, and hands everything else to from_chars.
//
// Why it is exact: the Eisel-Lemire algorithm (D. Lemire, "Number parsing at a gigabyte per second",
// Software: Practice and Experience 51(8), 2021), as the fast_float library runs it for binary64: m
// times a 128-bit approximation of 5^q, which for -27 <= q <= 55 always decides the rounding, with
// its exact-halfway test (round half to even); subnormal and overflowing results go to from_chars.
// libstdc++ 12's from_chars runs the same algorithm: the gain is in reading the digits (eight at a
// time, the run's end from a bit mask, no branch per digit).
#pragma once

#include <array>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <system_error>

namespace imulab::host::csv_detail {

inline constexpr int kMaxPow10 = 27;

__extension__ using u128 = unsigned __int128;

// 5^q for q in [-kMaxPow10, kMaxPow10], normalised to [2^127, 2^128) as fast_float tabulates it: exact
// for q >= 0 (5^27 < 2^64); for q < 0, floor(2^b / 5^-q) + 1 with b = 127 + ceil(log2 5^-q).
constexpr std::array<u128, 2 * kMaxPow10 + 1> make_pow5() {
  std::array<u128, 2 * kMaxPow10 + 1> t{};
  for (int q = -kMaxPow10; q <= kMaxPow10; ++q) {
    std::uint64_t p5 = 1;
    for (int i = 0; i < (q < 0 ? -q : q); ++i) p5 *= 5U;
    u128 v = 0;
    if (q >= 0) {
      v = static_cast<u128>(p5);
      while ((v >> 127U) == 0) v <<= 1U;
    } else {
      int z = 0;
      while ((std::uint64_t{1} << static_cast<unsigned>(z)) < p5) ++z;
      // Long division of 2^(127 + z) by 5^-q, one quotient bit at a time (the remainder stays < 2^63).
      std::uint64_t r = 0;
      for (int bit = 127 + z; bit >= 0; --bit) {
        r = r * 2U + (bit == 127 + z ? 1U : 0U);
        v <<= 1U;
        if (r >= p5) {
          r -= p5;
          v |= 1U;
        }
      }
      v += 1U;
    }
    t[static_cast<std::size_t>(q + kMaxPow10)] = v;
  }
  return t;
}
inline constexpr std::array<u128, 2 * kMaxPow10 + 1> kPow5 = make_pow5();

// m * 10^q correctly rounded into `value` (m != 0, |q| <= kMaxPow10); false when the result is subnormal
// or overflows (the caller asks from_chars).
inline bool eisel_lemire(std::uint64_t m, int q, double& value) {
  const int lz = std::countl_zero(m);
  const std::uint64_t w = m << static_cast<unsigned>(lz);
  const u128 t = kPow5[static_cast<std::size_t>(q + kMaxPow10)];
  const u128 first = static_cast<u128>(w) * static_cast<std::uint64_t>(t >> 64U);
  auto hi = static_cast<std::uint64_t>(first >> 64U);
  auto lo = static_cast<std::uint64_t>(first);
  constexpr std::uint64_t kPrecisionMask = ~std::uint64_t{0} >> 55U;  // below the 52 + 3 bits kept
  if ((hi & kPrecisionMask) == kPrecisionMask) {  // the product's low half may carry into them
    const auto second =
        static_cast<std::uint64_t>((static_cast<u128>(w) * static_cast<std::uint64_t>(t)) >> 64U);
    lo += second;
    if (second > lo) ++hi;
  }
  const unsigned upper = static_cast<unsigned>(hi >> 63U);
  const unsigned shift = upper + 64U - 52U - 3U;
  std::uint64_t mantissa = hi >> shift;
  // floor(log2(10^q)) + 63, the binary exponent of the normalised product, biased (1023).
  const int power2 = (((152170 + 65536) * q) >> 16) + 63 + static_cast<int>(upper) - lz + 1023;
  if (power2 <= 0) return false;
  // Exactly halfway between two doubles: possible only for -4 <= q <= 23; round to even.
  if (lo <= 1 && q >= -4 && q <= 23 && (mantissa & 3U) == 1U && (mantissa << shift) == hi)
    mantissa &= ~std::uint64_t{1};
  mantissa += mantissa & 1U;
  mantissa >>= 1U;
  int exponent = power2;
  if (mantissa >= (std::uint64_t{2} << 52U)) {
    mantissa = std::uint64_t{1} << 52U;
    ++exponent;
  }
  mantissa &= ~(std::uint64_t{1} << 52U);
  if (exponent >= 0x7FF) return false;
  value = std::bit_cast<double>(mantissa | (static_cast<std::uint64_t>(exponent) << 52U));
  return true;
}

inline constexpr std::array<std::uint64_t, 9> kPow10U64 = {1,      10,      100,      1000,     10000,
                                                           100000, 1000000, 10000000, 100000000};

// Eight bytes holding one decimal digit value each (0..9), p[0] in the low byte as the most
// significant digit, as one number.
inline std::uint64_t eight_digit_values(std::uint64_t x) {
  x = x * 10U + (x >> 8U);
  x = ((x & 0x000000FF000000FFU) * 0x000F424000000064U +
       ((x >> 16U) & 0x000000FF000000FFU) * 0x0000271000000001U) >>
      32U;
  return x;
}

// Appends the run of digits at p to m (wrapping past 2^64: callers reject more than 19 digits). Eight
// bytes at a time: the run's length within them from a mask of the non-digit bytes, so that where a
// number ends costs no branch per digit.
inline const char* read_digits(const char* p, const char* end, std::uint64_t& m, int& count) {
  while (end - p >= 8) {
    std::uint64_t v = 0;
    std::memcpy(&v, p, sizeof v);                     // little-endian: p[0] in the low byte
    const std::uint64_t x = v ^ 0x3030303030303030U;  // digits become their values 0..9
    // A byte's high bit set where it is not a digit (x >= 10); a carry out of such a byte only
    // touches the bytes after it, which the first non-digit already ends.
    const std::uint64_t non_digit = ((x + 0x7676767676767676U) | x) & 0x8080808080808080U;
    if (non_digit == 0) {
      m = m * 100000000U + eight_digit_values(x);
      p += 8;
      count += 8;
      continue;
    }
    const auto len = static_cast<unsigned>(std::countr_zero(non_digit)) / 8U;
    if (len > 0) {
      // The run's digits moved to the top bytes, zeros (leading zeros of the number) below them.
      m = m * kPow10U64[len] + eight_digit_values(x << (64U - 8U * len));
      p += len;
      count += static_cast<int>(len);
    }
    return p;
  }
  while (p < end && static_cast<unsigned>(*p - '0') < 10U) {
    m = m * 10U + static_cast<unsigned>(*p - '0');
    ++p;
    ++count;
  }
  return p;
}

// Parses a number at [p, end) like std::from_chars(p, end, value) (chars_format::general). Always
// inlined: out of line it was a call per number, and in the Python module (position-independent code,
// default visibility) one through the PLT.
[[gnu::always_inline]] inline std::from_chars_result parse_double(const char* p, const char* end,
                                                                  double& value) {
  const char* const start = p;
  bool negative = false;
  if (p < end && *p == '-') {
    negative = true;
    ++p;
  }
  std::uint64_t m = 0;
  int digits = 0;    // significant digits in m (leading zeros not counted)
  int exponent = 0;  // decimal exponent of m's last digit
  const char* const int_begin = p;
  while (p < end && *p == '0') ++p;
  p = read_digits(p, end, m, digits);
  bool any_digit = p != int_begin;
  if (p < end && *p == '.') {
    ++p;
    const char* const frac_begin = p;
    if (digits == 0) {
      while (p < end && *p == '0') ++p;
      exponent -= static_cast<int>(p - frac_begin);
    }
    const int before = digits;
    p = read_digits(p, end, m, digits);
    exponent -= digits - before;
    any_digit = any_digit || p != frac_begin;
  }
  if (!any_digit || digits > 19) return std::from_chars(start, end, value);
  if (p < end && (*p == 'e' || *p == 'E')) {
    const char* q = p + 1;
    bool exp_negative = false;
    if (q < end && (*q == '-' || *q == '+')) {
      exp_negative = *q == '-';
      ++q;
    }
    int e = 0;
    const char* const exp_begin = q;
    while (q < end && static_cast<unsigned>(*q - '0') < 10U && e < 1000) {
      e = e * 10 + (*q - '0');
      ++q;
    }
    if (q == exp_begin || (q < end && static_cast<unsigned>(*q - '0') < 10U))
      return std::from_chars(start, end, value);
    exponent += exp_negative ? -e : e;
    p = q;
  }
  if (m == 0) {
    value = negative ? -0.0 : 0.0;
    return {p, std::errc{}};
  }
  if (exponent < -kMaxPow10 || exponent > kMaxPow10) return std::from_chars(start, end, value);
  double d = 0.0;
  if (!eisel_lemire(m, exponent, d)) return std::from_chars(start, end, value);
  value = negative ? -d : d;
  return {p, std::errc{}};
}

}  // namespace imulab::host::csv_detail
