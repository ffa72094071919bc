// A paired comparison of two estimators over the same trials: the mean of the per-trial differences
// (first minus second, so negative means the first is better), how many trials each wins, and a
// percentile bootstrap 95 % interval of that mean (B. Efron, R. J. Tibshirani, "An Introduction to
// the Bootstrap", 1993, ch. 13), deterministic for a seed. A claim that one estimator is better
// carries it: an interval that contains 0 is no claim.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace imulab::host {

struct PairedSummary {
  std::size_t n = 0;       // trials compared
  double mean_diff = 0.0;  // mean of the differences (their unit)
  double sd_diff = 0.0;    // sample standard deviation of the differences (n − 1)
  double ci95_low = 0.0;   // percentile bootstrap 95 % interval of the mean
  double ci95_high = 0.0;
  std::size_t better = 0;  // differences below 0: trials the first wins
  std::size_t worse = 0;   // differences above 0
};

// Throws std::invalid_argument when `diff` is empty or holds a non-finite value (naming its index).
PairedSummary paired_summary(std::span<const double> diff, std::uint64_t seed = 1,
                             std::size_t resamples = 10000);

}  // namespace imulab::host
