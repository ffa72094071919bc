// The stages every sample goes through, whatever its source and wherever it goes: the step clock
// (the one dt rule), the sequence counter (the one gap rule), the correction (the one place a
// calibration is applied), the estimators, then the sinks. The live pipeline (pipeline.hpp) runs
// them on its thread, paced by its source; the batch verbs run them unpaced with run_to_end().
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "imulab/core/calibration.hpp"
#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/calibration_file.hpp"
#include "imulab/io/recording.hpp"
#include "imulab/io/stream_clock.hpp"
#include "imulab/pipeline/source.hpp"

namespace imulab::host {

// What the stages counted over a stream.
struct StreamCounters {
  std::uint64_t samples = 0;
  std::uint64_t sequence_gaps = 0;  // by SequenceCounter
  std::uint64_t lost_samples = 0;   // by SequenceCounter
  std::uint64_t sequence_restarts = 0;
  std::uint64_t time_gaps = 0;  // by StepClock
  ApplyReport calibration;      // what the correction did (samples outside its temperature range, ...)
};

// What one estimator said about one sample, the part of its diagnostics (est::Diagnostics) worth a
// plot. Floats: 20 bytes a sample and estimator (doubles would take 40, for digits no sensor has).
struct SampleDiagnostics {
  std::array<float, 3> gyr_bias_radps{};             // rad/s, the bias estimate after this sample (0: none)
  float acc_norm_rel_error = 0.0F;                   // | |a| − g | / g of the last sample it used
  est::UpdateStatus status = est::UpdateStatus::Ok;  // what update() did with this sample
  bool rest = false;                                 // rest detected (estimators that detect it)
  bool acc_rejected() const { return status == est::UpdateStatus::AccRejected; }
};

// An estimator's counters since its start or reset (est::Diagnostics): sent once per stream frame.
struct EstimatorCounters {
  std::uint64_t samples = 0;            // update() calls
  std::uint64_t skipped_nonfinite = 0;  // samples with NaN/Inf, not used
  std::uint64_t skipped_dt = 0;         // samples with a bad or too long step, not integrated
  std::uint64_t skipped_range = 0;      // samples beyond the physically possible (InputLimits), not used
  std::uint64_t acc_rejected = 0;       // samples whose accelerometer correction was not applied
};
EstimatorCounters counters_of(const AnyEstimator& estimator);

// A processed sample: raw from the source, corrected, and one orientation per running estimator.
inline constexpr std::size_t kMaxEstimators = 8;  // running at once
struct ProcessedSample {
  SourceSample raw;
  ImuSampled corrected;
  double dt_s = 0.0;                                     // s, the step the estimators were given
  std::array<Quatd, kMaxEstimators> q_earth_sensor{};    // after this sample, in the order of the estimators
  std::array<SampleDiagnostics, kMaxEstimators> diag{};  // the same order
  std::size_t estimators = 0;
};

// Receives processed samples in order, on the thread that runs the stages. Must return quickly on a
// live pipeline.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  virtual void on_samples(std::span<const ProcessedSample> samples) = 0;
  // The stream has ended (batch: the source's end); flush and close. Throws on a failed write.
  virtual void finish() {}
};

// Clock, counters and correction of one stream. The estimators are the caller's (the live pipeline
// adds and removes them while it runs): process() takes them for each batch.
class Stages {
 public:
  // `has_sequence`: the source numbers its samples (a log without a sequence column does not).
  explicit Stages(std::optional<double> nominal_rate_hz = std::nullopt, bool has_sequence = true)
      : clock_(nominal_rate_hz), has_sequence_(has_sequence) {}
  // For `source`'s stream: its nominal rate and whether it numbers its samples.
  explicit Stages(const Source& source) : Stages(source.nominal_rate_hz(), source.has_sequence()) {}
  // A new stream: fresh clock and counters (the estimators are the caller's to reset).
  void restart(std::optional<double> nominal_rate_hz, bool has_sequence = true);
  void set_correction(std::shared_ptr<const SampleCorrection> correction) {
    correction_ = std::move(correction);
  }
  const std::shared_ptr<const SampleCorrection>& correction() const { return correction_; }
  // 9-D: the estimators get the samples' magnetometer readings. Off (the default) they get NaN
  // readings, as from a board without one, and run 6-D whatever the source carries; the sinks see the
  // readings either way (ProcessedSample::corrected keeps them).
  void set_magnetometer(bool on) { magnetometer_ = on; }
  bool magnetometer() const { return magnetometer_; }
  // The sample as the estimators get it: `s`, without its magnetometer reading unless magnetometer().
  ImuSampled estimator_input(const ImuSampled& s) const;
  // Appends one ProcessedSample per input sample to `out`; a null estimator's slot is left as it is.
  // At a sample that starts the stream again (SourceSample::restart) the clock and the sequence
  // start afresh and the estimators are reset, as for a new source; the counts go on.
  void process(std::span<const SourceSample> in, std::span<AnyEstimator* const> estimators,
               std::vector<ProcessedSample>& out);
  const StreamCounters& counters() const { return counters_; }
  std::optional<double> nominal_step_s() const { return clock_.nominal_step_s(); }
  std::optional<double> last_time_s() const { return clock_.last_time_s(); }

 private:
  StepClock clock_;
  bool has_sequence_ = true;
  SequenceCounter sequence_;
  StreamCounters counters_;
  std::shared_ptr<const SampleCorrection> correction_;
  bool magnetometer_ = false;
};

// The batch road: reads `source` to its end, unpaced, in chunks of at most `chunk` samples, through
// the stages and the estimators into every sink (then finish()es them). Memory stays that of one
// chunk, however long the stream — except with a smoother (AnyEstimator::smoother(), `offline`):
// it needs the whole stream, so the processed samples are kept until its pass over all of them
// (sizeof(ProcessedSample) ≈ 0.7 kB, plus 88 B of its input and its own forward pass, per sample).
// Returns what the stages counted.
StreamCounters run_to_end(Source& source, Stages& stages, std::span<AnyEstimator* const> estimators,
                          std::span<SampleSink* const> sinks, std::size_t chunk = 4096);

}  // namespace imulab::host
