// A float as the decimal it stands for: the double that the float's shortest decimal form reads as.
// Boards and the estimators' float diagnostics hand over floats; 0.15F is 0.1500000059604645 exactly,
// and a log or a product should carry the 0.15 that was meant (it still reads back as the same float).
#pragma once

#include <array>
#include <charconv>
#include <cmath>

namespace imulab::host {

inline double float_as_decimal(float v) {
  if (!std::isfinite(v)) return static_cast<double>(v);
  std::array<char, 32> text{};
  const auto end = std::to_chars(text.data(), text.data() + text.size(), v).ptr;
  double d = static_cast<double>(v);
  std::from_chars(text.data(), end, d);
  return d;
}

}  // namespace imulab::host
