// The server's HTTP API (docs/dashboard.md). Every call returns the parsed JSON or throws an Error
// carrying the server's message.
import type { Console, ConsoleEntry, Status } from './generated/contract';

// The status and the stream frame are generated from contract.schema.json, the schema the server is
// tested against (npm run build makes src/generated/contract.ts first); the rest is typed here.
export type { Column, Console, ConsoleEntry, Frame, Quaternion, RunningEstimator, Status } from './generated/contract';
export interface ParamDesc { name: string; unit: string; meaning: string; default: number; min: number; max: number; flag: boolean }
export interface EstimatorDesc { name: string; summary: string; params: ParamDesc[] }
export interface Info {
  version: string;
  default_estimator: string;
  estimators: EstimatorDesc[];
  scenarios: string[];
  models: string[];
  // Unit vectors at the middle of the magnetometer calibration's 100 equal-area sphere bins.
  sphere_bin_centres: number[][];
  max_estimators: number;
}
// A sketch's text lines: how the server reads them (POST /api/source, kind serial); empty: detected.
export interface SerialText { mode?: 'auto' | 'binary' | 'text'; dialect?: string; accel_range_g?: number; gyro_range_dps?: number }
export interface LineDialect { name: string; description: string; acc_unit: string; gyr_unit: string; detected: boolean }
export interface Recordings { directory: string; recordings: { name: string; bytes: number }[] }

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
  addEstimator: (name: string, params: Record<string, number> = {}) =>
    call<Status>('POST', '/api/estimators/add', { name, params }),
  switchEstimator: (id: number, name: string) => call<Status>('POST', '/api/estimators/switch', { id, name }),
  removeEstimator: (id: number) => call<Status>('POST', '/api/estimators/remove', { id }),
  sourceMetadata: () => call<{ kind: string; entries: [string, string][] }>('GET', '/api/source/metadata'),
  setParam: (id: number, key: string, value: number) => call<Status>('POST', '/api/estimators/param', { id, key, value }),
  simulate: (scenario: string, rate_hz: number, speed = 1) =>
    call<Status>('POST', '/api/source', { kind: 'sim', scenario, rate_hz, speed }),
  replay: (file: string, speed: number) => call<Status>('POST', '/api/source', { kind: 'replay', file, speed, loop: true }),
  serial: (port: string, baud: number, text: SerialText = {}) => call<Status>('POST', '/api/source', { kind: 'serial', port, baud, ...text }),
  dialects: () => call<{ dialects: LineDialect[] }>('GET', '/api/dialects'),
  console: (after: number) => call<Console>('GET', `/api/source/console?after=${after}`),
  consoleSend: (line: string) => call<ConsoleEntry>('POST', '/api/source/console', { line }),
  disconnect: () => call<Status>('POST', '/api/source/disconnect', {}),
  replayControl: (c: { paused?: boolean; speed?: number; position_s?: number }) => call<Status>('POST', '/api/replay', c),
  ports: () => call<{ ports: { path: string; description: string }[]; bauds: number[] }>('GET', '/api/ports'),
  recStart: () => call<Status>('POST', '/api/recording/start', {}),
  recStop: () => call<Status & { stopped: string }>('POST', '/api/recording/stop', {}),
  recordings: () => call<Recordings>('GET', '/api/recordings'),
  gyroBias: (seconds: number) =>
    call<Status & { gyro_bias_radps: number[]; gyro_std_dps: number }>('POST', '/api/calibration/gyro-bias', { seconds }),
  calClear: () => call<Status>('POST', '/api/calibration/clear', {}),
  accStart: () => call<Coverage>('POST', '/api/calibration/accel/start', {}),
  accStatus: () => call<Coverage>('GET', '/api/calibration/accel'),
  accCancel: () => call<Coverage>('POST', '/api/calibration/accel/cancel', {}),
  accFit: () => call<Status & { fit: { residual_rms_mps2: number; raw_residual_rms_mps2: number; distinct_poses: number } }>(
    'POST', '/api/calibration/accel/fit', { method: 'multi-position' }),
  useMagnetometer: (use: boolean) => call<Status>('POST', '/api/magnetometer', { use }),
  magStart: () => call<MagProgress>('POST', '/api/calibration/mag/start', {}),
  magStatus: () => call<MagProgress>('GET', '/api/calibration/mag'),
  magCancel: () => call<MagProgress>('POST', '/api/calibration/mag/cancel', {}),
  magFit: () => call<Status & { fit: { field_uT: number; quality: { coverage_percent: number; fit_error_percent: number } } }>(
    'POST', '/api/calibration/mag/fit', {}),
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

// The magnetometer calibration's progress (GET /api/calibration/mag): the readings so far, a trial
// fit's figures (MotionCal's, in %) or why it refuses, and which sphere bins the corrected readings hit.
export interface MagProgress {
  active: boolean;
  readings?: number;
  full?: boolean;
  points_uT?: number[][];   // µT, raw readings, an evenly spaced subset (≤ 600)
  fit_ok?: boolean;
  message?: string;
  centre_uT?: number[];     // µT, the trial fit's hard iron (the readings' mean while no fit holds)
  soft_iron?: number[][];   // the trial fit's soft iron (identity while no fit holds)
  field_uT?: number;        // µT, the field strength of the corrected readings
  bins?: number[];          // 1 per sphere bin hit (Info.sphere_bin_centres)
  coverage_percent?: number;
  gaps_percent?: number;
  variance_percent?: number;
  wobble_percent?: number;
  fit_error_percent?: number;
}
