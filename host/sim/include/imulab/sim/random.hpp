// Random numbers for the simulator that are the same on every compiler and standard library.
//
// std::mt19937_64 is fully specified by the standard, but the distributions are not: the algorithm of
// std::normal_distribution (and even std::uniform_real_distribution) is implementation-defined, so the
// same seed would draw different chips with libstdc++ and libc++. The distributions here are written out.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace imulab::host::sim {

// SplitMix64 finaliser (Steele, Lea, Flood, "Fast splittable pseudorandom number generators", OOPSLA
// 2014): decorrelates the streams derived from one user seed (chip, noise, motion, timing).
constexpr std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31U);
}

// Stream numbers, so that each use of the seed draws from its own sequence: the chip does not change
// when the scenario (and with it the number of noise draws) does.
enum class Stream : std::uint64_t { Chip = 1, Noise = 2, Motion = 3, Timing = 4, MagChip = 5, MagNoise = 6 };

class Rng {
 public:
  Rng(std::uint64_t seed, Stream stream, std::uint64_t substream = 0)
      : engine_(mix_seed(seed, static_cast<std::uint64_t>(stream) * 0x100000000ULL + substream)) {}

  // Uniform in [0, 1): the top 53 bits of one engine output.
  double uniform() { return static_cast<double>(engine_() >> 11U) * 0x1.0p-53; }
  // Uniform in [a, b).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  // Standard normal by Marsaglia's polar method (no trigonometry; deterministic given the engine).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u = 0.0, v = 0.0, s = 0.0;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace imulab::host::sim
