// The time and sequence rules of a sample stream, written once: the step each sample is integrated
// over (dt), the gaps in time and in the sample sequence, and the nominal rate of a recorded
// stream. The pipeline's stages apply them to every stream, live or batch; the analyses of a whole
// recording (statistics, navigation) use the same so that every verb states the same gaps.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "imulab/core/imu_sample.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

// The nominal rate of a recorded stream, the same for every file source: the metadata's
// `sample_rate_hz`, else the mean rate of its first samples (at most kRateProbeSamples), else none.
inline constexpr std::size_t kRateProbeSamples = 4096;
std::optional<double> recorded_rate_hz(const Metadata& meta, std::span<const ImuSampled> first_samples);

// The one dt rule. The step of a sample is its time less the previous sample's; the first sample of
// a stream gets the nominal step 1/rate when the rate is known, else 0 (the estimators skip a step
// ≤ 0 and start on the next sample). A live source cannot look ahead, so neither does a file. Steps
// the estimators refuse (≤ 0, NaN, too long) are passed on as they are, so that they skip and count
// them; a step above 3 nominal steps, or one that is not positive, is a time gap.
class StepClock {
 public:
  explicit StepClock(std::optional<double> nominal_rate_hz = std::nullopt);
  double step(double time_s);  // s, this sample's dt; counts time gaps
  // The stream starts again (a replay looped or sought): the next sample is a first one, with the
  // nominal step and no gap; the gaps counted so far are kept.
  void restart() { prev_time_s_.reset(); }
  std::uint64_t time_gaps() const { return time_gaps_; }
  std::optional<double> nominal_step_s() const { return nominal_dt_; }
  std::optional<double> last_time_s() const { return prev_time_s_; }  // s, of the last sample stepped

 private:
  std::optional<double> nominal_dt_;  // s
  std::optional<double> prev_time_s_;
  std::uint64_t time_gaps_ = 0;
};

// The one gap rule, on a stream's 32-bit sample sequence (a device's 16-bit wire counter is
// unwrapped by its decoder first). A step of 1 is the next sample; a step of 2..2³¹ lost step − 1
// samples (one gap); a step of 0 or "backwards" (≥ 2³¹ modulo 2³²) is a restart of the device's
// counter, not a loss. The sequence wraps at 2³² without a gap.
class SequenceCounter {
 public:
  void add(std::uint32_t sequence);
  // The stream starts again: the next number is a first one (no gap, no restart of the device's
  // counter); the counts so far are kept.
  void restart() { prev_.reset(); }
  std::uint64_t gaps() const { return gaps_; }
  std::uint64_t lost() const { return lost_; }
  std::uint64_t restarts() const { return restarts_; }

 private:
  std::optional<std::uint32_t> prev_;
  std::uint64_t gaps_ = 0, lost_ = 0, restarts_ = 0;
};

// The step of every sample of a recording, by StepClock at recorded_rate_hz.
std::vector<double> sample_steps(const Recording& rec);

}  // namespace imulab::host
