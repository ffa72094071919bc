// The paired comparison's statistics against what they must be: constant differences have no spread
// and an interval of one point; for many normal differences the percentile bootstrap interval of the
// mean is the normal one, mean ± 1.96·s/√n (central limit theorem), to within the bootstrap's own
// Monte Carlo error.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "imulab/analysis/paired.hpp"

namespace imulab::host {
namespace {

TEST(Paired, ConstantDifferencesHaveAPointInterval) {
  const std::vector<double> d(22, -0.05);
  const PairedSummary s = paired_summary(d);
  EXPECT_EQ(s.n, 22U);
  // To rounding: a sum of 22 equal terms divided by 22.
  EXPECT_NEAR(s.mean_diff, -0.05, 1e-15);
  EXPECT_NEAR(s.sd_diff, 0.0, 1e-15);
  EXPECT_NEAR(s.ci95_low, -0.05, 1e-15);
  EXPECT_NEAR(s.ci95_high, -0.05, 1e-15);
  EXPECT_EQ(s.better, 22U);
  EXPECT_EQ(s.worse, 0U);
}

TEST(Paired, ManyNormalDifferencesGiveTheNormalInterval) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0.1, 0.05);
  std::vector<double> d(400);
  for (double& x : d) x = nd(rng);
  const PairedSummary s = paired_summary(d, 3, 20000);
  double mean = 0.0;
  for (const double x : d) mean += x;
  mean /= 400.0;
  double ss = 0.0;
  for (const double x : d) ss += (x - mean) * (x - mean);
  const double sd = std::sqrt(ss / 399.0);
  EXPECT_NEAR(s.mean_diff, mean, 1e-15);
  EXPECT_NEAR(s.sd_diff, sd, 1e-15);
  const double half = 1.96 * sd / std::sqrt(400.0);  // ≈ 0.0049
  // The bootstrap quantiles of 20 000 resamples scatter by about 2 % of the half-width.
  EXPECT_NEAR(s.ci95_low, mean - half, 0.08 * half);
  EXPECT_NEAR(s.ci95_high, mean + half, 0.08 * half);
  EXPECT_EQ(s.better + s.worse, 400U);
  // The same seed gives the same interval.
  const PairedSummary again = paired_summary(d, 3, 20000);
  EXPECT_EQ(again.ci95_low, s.ci95_low);
  EXPECT_EQ(again.ci95_high, s.ci95_high);
}

TEST(Paired, NothingOrANonFiniteDifferenceIsRefused) {
  EXPECT_THROW(paired_summary(std::vector<double>{}), std::invalid_argument);
  try {
    paired_summary(std::vector<double>{0.1, NAN, 0.2});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("difference 1 is nan"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imulab::host
