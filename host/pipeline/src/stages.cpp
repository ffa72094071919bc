#include "imulab/pipeline/stages.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

namespace imulab::host {

EstimatorCounters counters_of(const AnyEstimator& estimator) {
  const est::Diagnostics<double> d = estimator.diagnostics();
  return {d.samples, d.skipped_nonfinite, d.skipped_dt, d.skipped_range, d.acc_rejected};
}

void Stages::restart(std::optional<double> nominal_rate_hz, bool has_sequence) {
  clock_ = StepClock(nominal_rate_hz);
  has_sequence_ = has_sequence;
  sequence_ = SequenceCounter{};
  counters_ = StreamCounters{};
}

ImuSampled Stages::estimator_input(const ImuSampled& s) const {
  ImuSampled o = s;
  if (!magnetometer_) o.mag_sensor_uT.setConstant(std::numeric_limits<double>::quiet_NaN());
  return o;
}

void Stages::process(std::span<const SourceSample> in, std::span<AnyEstimator* const> estimators,
                     std::vector<ProcessedSample>& out) {
  if (estimators.size() > kMaxEstimators)
    throw std::invalid_argument(fmt::format("at most {} estimators run at once", kMaxEstimators));
  const SampleCorrection* correction = correction_.get();
  out.reserve(out.size() + in.size());
  for (const SourceSample& s : in) {
    ProcessedSample& p = out.emplace_back();
    p.raw = s;
    p.corrected = s.imu;
    if (correction) counters_.calibration.add(correction->apply(p.corrected), s.imu.temperature_c);
    if (s.restart) {
      clock_.restart();
      sequence_.restart();
      for (AnyEstimator* e : estimators)
        if (e != nullptr) e->reset();
    }
    p.dt_s = clock_.step(s.imu.time_s);
    if (has_sequence_) sequence_.add(s.imu.sequence);
    p.estimators = estimators.size();
    const ImuSampled in_est = estimator_input(p.corrected);
    for (std::size_t k = 0; k < estimators.size(); ++k) {
      if (estimators[k] == nullptr) continue;  // a smoother's slot, filled by run_to_end
      const est::UpdateStatus st = estimators[k]->update(in_est, p.dt_s);
      p.q_earth_sensor[k] = estimators[k]->orientation();
      const est::Diagnostics<double> d = estimators[k]->diagnostics();
      SampleDiagnostics& o = p.diag[k];
      for (int a = 0; a < 3; ++a) o.gyr_bias_radps[std::size_t(a)] = static_cast<float>(d.gyr_bias_radps[a]);
      o.acc_norm_rel_error = static_cast<float>(d.acc_norm_rel_error);
      o.status = st;
      o.rest = d.rest;
    }
  }
  counters_.samples += in.size();
  counters_.sequence_gaps = sequence_.gaps();
  counters_.lost_samples = sequence_.lost();
  counters_.sequence_restarts = sequence_.restarts();
  counters_.time_gaps = clock_.time_gaps();
}

StreamCounters run_to_end(Source& source, Stages& stages, std::span<AnyEstimator* const> estimators,
                          std::span<SampleSink* const> sinks, std::size_t chunk) {
  chunk = std::max<std::size_t>(chunk, 1);
  // A smoother needs the whole stream: its slot stays empty while the samples pass (kept, not yet
  // handed on), then its run() fills it and the kept samples go to the sinks.
  std::vector<AnyEstimator*> causal(estimators.begin(), estimators.end());
  bool smoothing = false;
  for (auto*& e : causal)
    if (e != nullptr && e->smoother()) e = nullptr, smoothing = true;
  std::vector<SourceSample> in;
  std::vector<ProcessedSample> out;
  in.reserve(chunk);
  for (;;) {
    in.clear();
    const ReadStatus st = source.read(in, std::chrono::milliseconds(0));
    for (std::size_t i = 0; i < in.size(); i += chunk) {
      const std::size_t n = std::min(chunk, in.size() - i);
      if (!smoothing) out.clear();
      stages.process(std::span(in).subspan(i, n), causal, out);
      if (!smoothing)
        for (SampleSink* sink : sinks) sink->on_samples(out);
    }
    if (st == ReadStatus::End) break;
  }
  if (smoothing) {
    std::vector<ImuSampled> samples(out.size());
    std::vector<double> dt(out.size());
    std::vector<Quatd> q(out.size());
    for (std::size_t i = 0; i < out.size(); ++i)
      samples[i] = stages.estimator_input(out[i].corrected), dt[i] = out[i].dt_s;
    for (std::size_t k = 0; k < estimators.size(); ++k) {
      if (estimators[k] == nullptr || causal[k] != nullptr) continue;
      estimators[k]->run(samples, dt, q);
      for (std::size_t i = 0; i < out.size(); ++i) out[i].q_earth_sensor[k] = q[i];
    }
    for (std::size_t i = 0; i < out.size(); i += chunk) {
      const auto part = std::span(out).subspan(i, std::min(chunk, out.size() - i));
      for (SampleSink* sink : sinks) sink->on_samples(part);
    }
  }
  for (SampleSink* sink : sinks) sink->finish();
  return stages.counters();
}

}  // namespace imulab::host
