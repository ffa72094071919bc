// The dashboard's wire contract: the status (GET /api/status, and the `status` of every stream frame:
// one shape) and the stream frame (GET /api/stream), serialised here and nowhere else.
// web/src/contract.schema.json is their schema (JSON Schema); the page's types are generated from it
// (web/scripts/contract-types.mjs) and a test checks what `imulab serve` sends against it, so a field
// added here without the schema, or to the schema without here, fails that test.
//
// Units as everywhere inside: s, m/s², rad/s, °C; angles in the frame in degrees (Euler ZYX),
// quaternions [w, x, y, z] sensor-to-earth. A number that is not finite is sent as null.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "imulab/pipeline/pipeline.hpp"

namespace imulab::host {

// Where a source that plays back is (PlaybackControl's state, read at one moment).
struct PlaybackState {
  bool paused = false;
  double speed = 1.0;       // × real time
  double position_s = 0.0;  // s, recorded time of the next sample, relative to the first
  double duration_s = 0.0;  // s, recorded time from the first sample to the last
};

// Everything the status carries: the pipeline's counters, the running estimators with their current
// parameter values, and the playback state when the source plays back (nullopt otherwise).
struct DashboardStatus {
  PipelineStatus pipeline;
  std::vector<EstimatorSlot> estimators;
  std::optional<PlaybackState> playback;
};

// Reads it from a running pipeline (any thread; takes the pipeline's locks one after the other).
DashboardStatus dashboard_status(Pipeline& pipeline);

// The status as a JSON object (schema: $defs/Status).
std::string status_json(const DashboardStatus& status);

// What one stream frame carries besides the status: the samples since the last frame (corrected, with
// one orientation per running estimator) and when it was sent.
struct FrameContent {
  std::uint64_t frame = 0;                                  // number of the frame, from 1
  std::span<const ProcessedSample> samples;                 // oldest first
  std::span<const std::pair<int, std::string>> estimators;  // id and name, in the samples' order
  double sent_ms = 0.0;                                     // ms since the Unix epoch (wall clock) at sending
  double oldest_age_ms = 0.0;  // ms the oldest sample waited in the pipeline; 0 without samples
  // Each estimator's counters after the frame's last sample, in the order of `estimators`; one left
  // out is sent as null.
  std::span<const EstimatorCounters> counters;
};

// The frame as a JSON object (schema: $defs/Frame), the status included.
std::string frame_json(const FrameContent& frame, const DashboardStatus& status);

}  // namespace imulab::host
