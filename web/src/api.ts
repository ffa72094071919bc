// The server's HTTP API (docs/dashboard.md). Every call returns the parsed JSON or throws an Error
// carrying the server's message.
export interface ParamDesc { name: string; unit: string; meaning: string; default: number; min: number; max: number; flag: boolean }
export interface EstimatorDesc { name: string; summary: string; params: ParamDesc[] }
export interface Info {
  version: string;
  default_estimator: string;
  estimators: EstimatorDesc[];
  scenarios: string[];
  max_estimators: number;
}
export interface RunningEstimator { id: number; name: string; params: Record<string, number> }
export interface Status {
  source: { kind: string; description: string; running: boolean; error: string };
  samples: number;
  rate_hz: number;
  sequence_gaps: number;
  lost_samples: number;
  time_gaps: number;
  crc_errors: number;
  dropped_bytes: number;
  dropped_backlog: number;  // samples dropped because the processing fell behind the source
  // status: "recording", why the last one stopped on its own ("stopped: disk full"), or ""
  recording: { active: boolean; file: string; rows: number; status: string };
  stream: { clients: number; dropped: number; frames: number };
  calibration: string;
  load: number;
  estimators: RunningEstimator[];
  replay: null | { paused: boolean; speed: number; position_s: number; duration_s: number };
}
export interface Frame {
  frame: number;
  n: number;
  sent_ms: number;
  oldest_age_ms: number;
  t: number[];
  seq: number[];
  acc: number[][];
  gyr: number[][];
  temp: (number | null)[];
  est: { id: number; name: string; roll: number[]; pitch: number[]; yaw: number[]; q?: number[] }[];
  truth?: { roll: number[]; pitch: number[]; yaw: number[]; q: number[] };
  status: {
    source: string; source_kind: string; running: boolean; error: string; samples: number; rate_hz: number;
    sequence_gaps: number; lost_samples: number; time_gaps: number; crc_errors: number; dropped_bytes: number;
    dropped_backlog: number; recording: boolean; recorded_rows: number; recording_status: string;
    stream_clients: number; stream_dropped: number; load: number; calibration: string;
  };
}

async function call<T>(method: string, path: string, body?: unknown): Promise<T> {
  const init: RequestInit = { method };
  if (body !== undefined) {
    init.headers = { 'Content-Type': 'application/json' };
    init.body = JSON.stringify(body);
  }
  const r = await fetch(path, init);
  const text = await r.text();
  let j: unknown = null;
  try { j = text ? JSON.parse(text) : null; } catch { /* not JSON */ }
  if (!r.ok) {
    const msg = j && typeof j === 'object' && 'error' in j ? String((j as { error: unknown }).error) : text;
    throw new Error(`${r.status}: ${msg}`);
  }
  return j as T;
}

export const api = {
  info: () => call<Info>('GET', '/api/info'),
  status: () => call<Status>('GET', '/api/status'),
  setEstimators: (list: { name: string; params?: Record<string, number> }[]) =>
    call<Status>('POST', '/api/estimators', { estimators: list }),
  setParam: (id: number, key: string, value: number) => call<Status>('POST', '/api/estimators/param', { id, key, value }),
  simulate: (scenario: string, rate_hz: number) => call<Status>('POST', '/api/source', { kind: 'sim', scenario, rate_hz }),
  replay: (file: string, speed: number) => call<Status>('POST', '/api/source', { kind: 'replay', file, speed, loop: true }),
  serial: (port: string, baud: number) => call<Status>('POST', '/api/source', { kind: 'serial', port, baud }),
  disconnect: () => call<Status>('POST', '/api/source/disconnect', {}),
  replayControl: (c: { paused?: boolean; speed?: number }) => call<Status>('POST', '/api/replay', c),
  ports: () => call<{ ports: { path: string; description: string }[]; bauds: number[] }>('GET', '/api/ports'),
  recStart: () => call<Status>('POST', '/api/recording/start', {}),
  recStop: () => call<Status & { stopped: string }>('POST', '/api/recording/stop', {}),
  recordings: () => call<{ directory: string; recordings: { name: string; bytes: number }[] }>('GET', '/api/recordings'),
  gyroBias: (seconds: number) =>
    call<Status & { gyro_bias_radps: number[]; gyro_std_dps: number }>('POST', '/api/calibration/gyro-bias', { seconds }),
  calClear: () => call<Status>('POST', '/api/calibration/clear', {}),
  accStart: () => call<Coverage>('POST', '/api/calibration/accel/start', {}),
  accStatus: () => call<Coverage>('GET', '/api/calibration/accel'),
  accCancel: () => call<Coverage>('POST', '/api/calibration/accel/cancel', {}),
  accFit: () => call<Status & { fit: { residual_rms_mps2: number; raw_residual_rms_mps2: number; distinct_poses: number } }>(
    'POST', '/api/calibration/accel/fit', { method: 'multi-position' }),
  calibrations: () => call<{ directory: string; calibrations: string[] }>('GET', '/api/calibrations'),
  calSave: (name: string) => call<{ saved: string; calibrations: string[] }>('POST', '/api/calibration/save', { name }),
  calLoad: (name: string) => call<Status>('POST', '/api/calibration/load', { name }),
};

// The guided accelerometer calibration's progress (GET /api/calibration/accel).
export interface Coverage {
  active: boolean;
  samples?: number;
  full?: boolean;
  poses?: number;
  distinct_poses?: number;
  faces_done?: string[];
  faces_missing?: string[];
  enough?: boolean;
  message?: string;
}
