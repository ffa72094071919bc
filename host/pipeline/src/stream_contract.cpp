#include "imulab/pipeline/stream_contract.hpp"

#include <cmath>
#include <filesystem>
#include <functional>
#include <iterator>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "imulab/core/rotation.hpp"

namespace imulab::host {

namespace {

using json = nlohmann::json;

// Text from a source (a port's description, a log's file name) need not be UTF-8: replaced, not thrown
// on, since the frame is made on the pipeline thread.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

// The sample columns, most of a frame's bytes, go straight into the string (no tree of one value per
// sample); a number that is not finite becomes null. Six significant digits by default (the sensors
// resolve less); `decimals` fixed ones where a value grows: time stamps (µs at any length of run) and
// sequence numbers (exact).
void append_array(std::string& out, std::size_t n, const std::function<double(std::size_t)>& value,
                  int decimals = -1) {
  out.push_back('[');
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out.push_back(',');
    const double v = value(i);
    if (!std::isfinite(v)) {
      out += "null";
    } else if (decimals < 0) {
      fmt::format_to(std::back_inserter(out), "{:.6g}", v);
    } else {
      fmt::format_to(std::back_inserter(out), "{:.{}f}", v, decimals);
    }
  }
  out.push_back(']');
}

// 0/1 per sample: a flag column (a third of the bytes of true/false, and plotted as it is).
void append_flags(std::string& out, std::size_t n, const std::function<bool(std::size_t)>& value) {
  out.push_back('[');
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out.push_back(',');
    out.push_back(value(i) ? '1' : '0');
  }
  out.push_back(']');
}

void append_quat(std::string& out, const Quatd& q) {
  fmt::format_to(std::back_inserter(out), "[{:.6g},{:.6g},{:.6g},{:.6g}]", q.w, q.x, q.y, q.z);
}

}  // namespace

DashboardStatus dashboard_status(Pipeline& pipeline) {
  DashboardStatus s;
  s.pipeline = pipeline.status();
  s.estimators = pipeline.estimators();
  pipeline.with_source([&](Source& src) {
    if (const PlaybackControl* p = src.playback())
      s.playback = PlaybackState{p->paused(), p->speed(), p->position_s(), p->duration_s()};
  });
  return s;
}

std::string status_json(const DashboardStatus& status) {
  const PipelineStatus& st = status.pipeline;
  json est = json::array();
  for (const auto& e : status.estimators) {
    json params = json::object();
    for (const auto& p : e.params) params[p.name] = p.value;
    est.push_back({{"id", e.id}, {"name", e.name}, {"params", params}});
  }
  json replay = nullptr;
  if (const auto& p = status.playback)
    replay = {{"paused", p->paused},
              {"speed", p->speed},
              {"position_s", p->position_s},
              {"duration_s", p->duration_s}};
  const json j = {
      {"source",
       {{"kind", st.source_kind},
        {"description", st.source_description},
        {"running", st.running},
        {"error", st.last_error},
        {"idle_s", st.idle_s},
        {"nominal_rate_hz", st.nominal_rate_hz ? json(*st.nominal_rate_hz) : json(nullptr)},
        {"link_lost", st.wire.link_lost}}},
      {"samples", st.samples},
      {"rate_hz", st.rate_hz},
      {"sequence_gaps", st.sequence_gaps},
      {"lost_samples", st.lost_samples},
      {"time_gaps", st.time_gaps},
      {"sequence_restarts", st.sequence_restarts},
      {"wire",
       {{"bytes", st.wire.bytes},
        {"frames", st.wire.frames},
        {"crc_errors", st.wire.crc_errors},
        {"dropped_bytes", st.wire.dropped_bytes}}},
      {"dropped_backlog", st.dropped_backlog},
      // The file's name only: the page addresses recordings by name, never by path.
      {"recording",
       {{"active", st.recording},
        {"file", std::filesystem::path(st.recording_path).filename().string()},
        {"rows", st.recorded_rows},
        {"status", st.recording_status}}},
      {"stream",
       {{"clients", st.stream_clients}, {"dropped", st.stream_dropped}, {"frames", st.frames_published}}},
      {"calibration", st.calibration},
      {"sensor_delay", st.sensor_delay},
      {"magnetometer", {{"available", st.magnetometer_available}, {"used", st.magnetometer_used}}},
      {"load", st.processing_load},
      {"estimators", est},
      {"replay", replay}};
  return dump(j);
}

std::string frame_json(const FrameContent& frame, const DashboardStatus& status) {
  const auto& samples = frame.samples;
  const std::size_t n = samples.size();
  std::string m;
  m.reserve(1024 + n * 200);
  fmt::format_to(std::back_inserter(m),
                 "{{\"frame\":{},\"n\":{},\"sent_ms\":{:.3f},\"oldest_age_ms\":{:.3f},\"t\":", frame.frame, n,
                 frame.sent_ms, frame.oldest_age_ms);
  append_array(
      m, n, [&](std::size_t i) { return samples[i].raw.imu.time_s; }, 6);
  m += ",\"seq\":";
  append_array(
      m, n, [&](std::size_t i) { return static_cast<double>(samples[i].raw.imu.sequence); }, 0);
  m += ",\"acc\":[";
  for (int a = 0; a < 3; ++a) {
    if (a) m.push_back(',');
    append_array(m, n, [&](std::size_t i) { return samples[i].corrected.acc_sensor_mps2[a]; });
  }
  m += "],\"gyr\":[";
  for (int a = 0; a < 3; ++a) {
    if (a) m.push_back(',');
    append_array(m, n, [&](std::size_t i) { return samples[i].corrected.gyr_sensor_radps[a]; });
  }
  m += "],\"temp\":";
  append_array(m, n, [&](std::size_t i) { return samples[i].corrected.temperature_c; });
  if (status.pipeline.magnetometer_available) {
    // µT, calibrated when the calibration has a magnetometer section; null on samples without a reading.
    m += ",\"mag\":[";
    for (int a = 0; a < 3; ++a) {
      if (a) m.push_back(',');
      append_array(m, n, [&](std::size_t i) { return samples[i].corrected.mag_sensor_uT[a]; });
    }
    m += "]";
  }
  m += ",\"est\":[";
  std::vector<const ProcessedSample*> ran;  // the samples estimator k ran on
  ran.reserve(n);
  for (std::size_t k = 0; k < frame.estimators.size(); ++k) {
    if (k) m.push_back(',');
    ran.clear();
    for (const auto& s : samples)
      if (k < s.estimators) ran.push_back(&s);
    std::vector<Quatd> q(ran.size());
    std::vector<EulerZyxDeg<double>> e(ran.size());
    for (std::size_t i = 0; i < ran.size(); ++i) {
      q[i] = ran[i]->q_earth_sensor[k];
      e[i] = to_deg(to_euler_zyx(q[i]));
    }
    fmt::format_to(std::back_inserter(m), "{{\"id\":{},\"name\":{},\"roll\":", frame.estimators[k].first,
                   dump(frame.estimators[k].second));
    append_array(m, e.size(), [&](std::size_t i) { return e[i].roll_deg; });
    m += ",\"pitch\":";
    append_array(m, e.size(), [&](std::size_t i) { return e[i].pitch_deg; });
    m += ",\"yaw\":";
    append_array(m, e.size(), [&](std::size_t i) { return e[i].yaw_deg; });
    m += ",\"gyr_bias\":[";
    for (std::size_t a = 0; a < 3; ++a) {
      if (a) m.push_back(',');
      append_array(m, ran.size(),
                   [&](std::size_t i) { return static_cast<double>(ran[i]->diag[k].gyr_bias_radps[a]); });
    }
    m += "],\"acc_norm_rel_error\":";
    append_array(m, ran.size(),
                 [&](std::size_t i) { return static_cast<double>(ran[i]->diag[k].acc_norm_rel_error); });
    m += ",\"rest\":";
    append_flags(m, ran.size(), [&](std::size_t i) { return ran[i]->diag[k].rest; });
    m += ",\"acc_rejected\":";
    append_flags(m, ran.size(), [&](std::size_t i) { return ran[i]->diag[k].acc_rejected(); });
    m += ",\"counters\":";
    if (k < frame.counters.size()) {
      const EstimatorCounters& c = frame.counters[k];
      fmt::format_to(std::back_inserter(m),
                     "{{\"samples\":{},\"skipped_nonfinite\":{},\"skipped_dt\":{},\"skipped_range\":{},"
                     "\"acc_rejected\":{}}}",
                     c.samples, c.skipped_nonfinite, c.skipped_dt, c.skipped_range, c.acc_rejected);
    } else {
      m += "null";
    }
    if (!q.empty()) {
      m += ",\"q\":";
      append_quat(m, q.back());
    }
    m.push_back('}');
  }
  m += "]";
  if (n > 0 && samples.back().raw.has_truth()) {
    std::vector<EulerZyxDeg<double>> e(n);
    for (std::size_t i = 0; i < n; ++i)
      e[i] = samples[i].raw.has_truth() ? to_deg(to_euler_zyx(samples[i].raw.truth_q_earth_sensor))
                                        : EulerZyxDeg<double>{NAN, NAN, NAN};
    m += ",\"truth\":{\"roll\":";
    append_array(m, n, [&](std::size_t i) { return e[i].roll_deg; });
    m += ",\"pitch\":";
    append_array(m, n, [&](std::size_t i) { return e[i].pitch_deg; });
    m += ",\"yaw\":";
    append_array(m, n, [&](std::size_t i) { return e[i].yaw_deg; });
    m += ",\"q\":";
    append_quat(m, samples.back().raw.truth_q_earth_sensor);
    m.push_back('}');
  }
  m += ",\"status\":";
  m += status_json(status);
  m.push_back('}');
  return m;
}

}  // namespace imulab::host
