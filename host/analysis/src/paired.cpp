#include "imulab/analysis/paired.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>

namespace imulab::host {

PairedSummary paired_summary(std::span<const double> diff, std::uint64_t seed, std::size_t resamples) {
  if (diff.empty()) throw std::invalid_argument("paired comparison: no trial in common");
  for (std::size_t i = 0; i < diff.size(); ++i)
    if (!std::isfinite(diff[i]))
      throw std::invalid_argument(fmt::format("paired comparison: difference {} is {}", i, diff[i]));
  PairedSummary s;
  s.n = diff.size();
  const double n = static_cast<double>(s.n);
  double sum = 0.0;
  for (const double d : diff) {
    sum += d;
    s.better += d < 0.0 ? 1U : 0U;
    s.worse += d > 0.0 ? 1U : 0U;
  }
  s.mean_diff = sum / n;
  double ss = 0.0;
  for (const double d : diff) ss += (d - s.mean_diff) * (d - s.mean_diff);
  s.sd_diff = s.n > 1 ? std::sqrt(ss / (n - 1.0)) : 0.0;
  // The mean of n draws with replacement, `resamples` times; the 2.5 % and 97.5 % quantiles.
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, s.n - 1);
  const std::size_t b = std::max<std::size_t>(resamples, 40);
  std::vector<double> means(b);
  for (double& m : means) {
    double t = 0.0;
    for (std::size_t i = 0; i < s.n; ++i) t += diff[pick(rng)];
    m = t / n;
  }
  std::sort(means.begin(), means.end());
  s.ci95_low = means[static_cast<std::size_t>(0.025 * static_cast<double>(b))];
  s.ci95_high = means[static_cast<std::size_t>(std::ceil(0.975 * static_cast<double>(b))) - 1];
  return s;
}

}  // namespace imulab::host
