// The imulab dashboard: live plots (uPlot), the numbers, link status, the 3-D view (three.js) and
// the panels that drive the server's pipeline through its API.
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import './style.css';
import { api, type Coverage, type Frame, type Info, type Status } from './api';
import { BoardView } from './view3d';
import { mountKalmanPlayground } from './kalman';

const $ = <T extends HTMLElement = HTMLElement>(id: string) => document.getElementById(id) as T;
const RAD2DEG = 180 / Math.PI;
const COLORS = ['#d62728', '#2ca02c', '#1f77b4', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#17becf'];

// ---- A time window of columns, trimmed as it grows. ----------------------------------------------
class Window {
  t: number[] = [];
  cols: (number | null)[][];
  constructor(n: number) { this.cols = Array.from({ length: n }, () => []); }
  push(t: number[], cols: (number | null)[][]) {
    for (let i = 0; i < t.length; i++) this.t.push(t[i]);
    for (let c = 0; c < this.cols.length; c++) {
      const src = cols[c];
      const dst = this.cols[c];
      for (let i = 0; i < t.length; i++) dst.push(src ? src[i] ?? null : null);
    }
  }
  trim(seconds: number) {
    if (!this.t.length) return;
    const cut = this.t[this.t.length - 1] - seconds;
    let k = 0;
    while (k < this.t.length && this.t[k] < cut) k++;
    if (k > 0 && (k > 2048 || k > this.t.length / 4)) {
      this.t.splice(0, k);
      for (const c of this.cols) c.splice(0, k);
    }
  }
  clear() { this.t = []; for (const c of this.cols) c.length = 0; }
  data(): uPlot.AlignedData { return [this.t, ...this.cols] as unknown as uPlot.AlignedData; }
  // At most ~2 points per pixel column: each bucket of samples becomes its first and last time with
  // the bucket's min and max of every column (the envelope a plot of all points would show).
  view(from: number, pixels: number): uPlot.AlignedData {
    let i0 = 0;
    while (i0 < this.t.length && this.t[i0] < from) i0++;
    const n = this.t.length - i0;
    const buckets = Math.max(1, Math.floor(pixels));
    if (n <= 2 * buckets) {
      return [this.t.slice(i0), ...this.cols.map((c) => c.slice(i0))] as unknown as uPlot.AlignedData;
    }
    const per = n / buckets;
    const t: number[] = [];
    const cols: (number | null)[][] = this.cols.map(() => []);
    for (let b = 0; b < buckets; b++) {
      const a = i0 + Math.floor(b * per), e = i0 + Math.floor((b + 1) * per);
      if (e <= a) continue;
      t.push(this.t[a], this.t[e - 1]);
      for (let c = 0; c < this.cols.length; c++) {
        const src = this.cols[c];
        let lo = Infinity, hi = -Infinity;
        for (let i = a; i < e; i++) { const v = src[i]; if (v != null) { if (v < lo) lo = v; if (v > hi) hi = v; } }
        cols[c].push(isFinite(lo) ? lo : null, isFinite(hi) ? hi : null);
      }
    }
    return [t, ...cols] as unknown as uPlot.AlignedData;
  }
}

interface Plot { u: uPlot; w: Window; el: HTMLElement }

function makePlot(el: HTMLElement, title: string, unit: string, labels: string[], dashed: boolean[] = []): Plot {
  const series: uPlot.Series[] = [{ label: 't (s)', value: (_u, v) => (v == null ? '' : v.toFixed(2)) }];
  labels.forEach((l, i) =>
    series.push({ label: l, stroke: COLORS[i % COLORS.length], width: 1, dash: dashed[i] ? [6, 4] : undefined,
      value: (_u, v) => (v == null ? '—' : v.toFixed(3)) }),
  );
  const opts: uPlot.Options = {
    title: `${title} (${unit})`,
    width: el.clientWidth || 500,
    height: 210,
    scales: { x: { time: false } },
    series,
    axes: [{ label: 't (s)' }, { label: unit, size: 60 }],
    cursor: { drag: { x: true, y: false } },
    legend: { live: true },
    hooks: { setSelect: [() => { zoomed = true; }] },
  };
  const w = new Window(labels.length);
  const u = new uPlot(opts, w.data(), el);
  new ResizeObserver(() => u.setSize({ width: el.clientWidth, height: 210 })).observe(el);
  return { u, w, el };
}

// ---- State ----------------------------------------------------------------------------------------
let info: Info;
let status: Status | null = null;
let paused = false;
let windowS = 10;
let zoomed = false;
const plots: Record<string, Plot> = {};
let angleKey = '';  // the estimator set the angle plot was built for
let lastFrame: Frame | null = null;
let dirty = false;       // new samples since the plots were last drawn
let textDirty = false;   // new link status / numbers since they were last written
let lastText = 0;        // performance.now() of the last numbers/link update (ms)
let lastBoard = 0;       // performance.now() of the last 3-D draw (ms)
// Wall clock (ms since the epoch, the server's and the page's clock: both run on this machine when
// measured) at which the oldest sample not yet drawn arrived in the pipeline; Infinity when all are drawn.
let undrawnSince = Infinity;
// Numbers and the link line change at most 10 times a second: nobody reads digits faster, and every
// change of text costs the page a layout. The 3-D view draws with every plot draw on a GPU, but at most
// 20 times a second where WebGL is software-rendered (no GPU, a VM, headless Chromium): there each draw
// is read back into the page on the main thread (~5 ms on a busy 2-core machine), time in which the
// stream's frames wait.
const TEXT_PERIOD_MS = 100;
const BOARD_PERIOD_SOFTWARE_MS = 1000 / 20;

// What the browser tests and the measurements read: frames, samples, page fps, the latency of the
// oldest sample of each frame at its arrival in the page (time it waited in the pipeline + time on the
// way + time the frame waited for the page's main thread; ageMs: the first part alone) and at the draw
// that first shows it, and the main thread's time per frame handled and per plot draw (ms).
const perf = {
  frames: 0, samples: 0, lastT: NaN, renders: 0, draws: 0, fps: 0, latestArrival: 0,
  latencyMs: [] as number[], ageMs: [] as number[], drawnLatencyMs: [] as number[], handleMs: [] as number[], drawMs: [] as number[],
  reset() { for (const a of [this.latencyMs, this.ageMs, this.drawnLatencyMs, this.handleMs, this.drawMs]) a.length = 0; },
};
const keep = (a: number[], x: number) => { a.push(x); if (a.length > 1200) a.splice(0, a.length - 1200); };
(window as unknown as { __imulab: unknown }).__imulab = {
  perf,
  plots,
  get status() { return status; },
  get last() { return lastFrame; },
  get board3d() { return board ? { ok: board.ok, antialiased: board.antialiased } : null; },
};

function message(text: string, error = false) {
  const m = $('message');
  m.textContent = text;
  m.className = error ? 'message error' : 'message';
}

async function act<T>(what: string, fn: () => Promise<T>): Promise<T | undefined> {
  try {
    const r = await fn();
    message(`${what}: done`);
    return r;
  } catch (e) {
    message(`${what}: ${(e as Error).message}`, true);
    return undefined;
  }
}

function angleLabels(f: Frame): { labels: string[]; dashed: boolean[]; key: string } {
  const labels: string[] = [], dashed: boolean[] = [];
  for (const e of f.est) for (const a of ['roll', 'pitch', 'yaw']) { labels.push(`${e.name}#${e.id} ${a}`); dashed.push(false); }
  if (f.truth) for (const a of ['roll', 'pitch', 'yaw']) { labels.push(`truth ${a}`); dashed.push(true); }
  return { labels, dashed, key: labels.join('|') };
}

function ensureAnglePlot(f: Frame) {
  const { labels, dashed, key } = angleLabels(f);
  if (key === angleKey) return;
  angleKey = key;
  const el = $('plot-angle');
  if (plots.angle) plots.angle.u.destroy();
  el.innerHTML = '';
  plots.angle = makePlot(el, 'roll / pitch / yaw', '°', labels, dashed);
}

// ---- The stream ------------------------------------------------------------------------------------
// A frame is decoded and appended to the plots' windows as it arrives, and nothing is drawn here: the
// plots, the numbers and the 3-D view are drawn by render(), at most once per animation frame, so a
// frame never waits behind a draw that the next frame would redo anyway.
function onFrame(f: Frame) {
  const h0 = performance.now();
  perf.frames++;
  perf.latestArrival = h0;
  if (f.n > 0) {
    const now = Date.now();
    keep(perf.latencyMs, now - f.sent_ms + f.oldest_age_ms);
    keep(perf.ageMs, f.oldest_age_ms);
    undrawnSince = Math.min(undrawnSince, f.sent_ms - f.oldest_age_ms);
  }
  lastFrame = f;
  textDirty = true;
  if (f.n === 0) return;
  perf.samples += f.n;
  perf.lastT = f.t[f.n - 1];
  if (paused) return;
  const t = f.t;
  const last = plots.acc.w.t.length ? plots.acc.w.t[plots.acc.w.t.length - 1] : -Infinity;
  if (t[0] < last) { for (const p of Object.values(plots)) p.w.clear(); }  // a new source: time restarted
  plots.acc.w.push(t, f.acc);
  plots.gyr.w.push(t, f.gyr.map((c) => c.map((v) => v * RAD2DEG)));
  plots.temp.w.push(t, [f.temp]);
  ensureAnglePlot(f);
  const cols: number[][] = [];
  for (const e of f.est) cols.push(e.roll, e.pitch, e.yaw);
  if (f.truth) cols.push(f.truth.roll, f.truth.pitch, f.truth.yaw);
  plots.angle.w.push(t, cols);
  for (const p of Object.values(plots)) p.w.trim(windowS);
  dirty = true;
  keep(perf.handleMs, performance.now() - h0);
}

function connectStream() {
  const es = new EventSource('/api/stream?rate=60');
  es.onmessage = (ev) => onFrame(JSON.parse(ev.data) as Frame);
  es.onerror = () => { $('link').textContent = 'stream lost: reconnecting…'; $('link').className = 'link bad'; };
}

function render(now: number) {
  perf.renders++;
  const live = !$('live').classList.contains('hidden');  // the Kalman tab hides the live view: draw nothing
  if (lastFrame && textDirty && now - lastText >= TEXT_PERIOD_MS) {
    textDirty = false;
    lastText = now;
    updateLink(lastFrame);
    if (lastFrame.n > 0 && live && !paused) updateNumbers(lastFrame);
  }
  if (dirty && !paused && live) {
    const d0 = performance.now();
    dirty = false;
    perf.draws++;
    for (const p of Object.values(plots)) {
      const n = p.w.t.length;
      if (!n) continue;
      // batch(): one synchronous redraw for the data and the scale together (timed here).
      p.u.batch(() => {
        if (zoomed) {
          p.u.setData(p.w.data(), false);
        } else {
          p.u.setData(p.w.view(p.w.t[n - 1] - windowS, p.u.bbox.width / devicePixelRatio), false);
          p.u.setScale('x', { min: Math.max(p.w.t[0], p.w.t[n - 1] - windowS), max: p.w.t[n - 1] });
        }
      });
    }
    // (4 ms early is on time: animation frames come every ~16.7 ms.)
    if (lastFrame && (board?.antialiased || now - lastBoard >= BOARD_PERIOD_SOFTWARE_MS - 4)) {
      lastBoard = now;
      board?.set(lastFrame.est[0]?.q, lastFrame.truth?.q);
    }
    keep(perf.drawMs, performance.now() - d0);
    if (isFinite(undrawnSince)) keep(perf.drawnLatencyMs, Date.now() - undrawnSince);
    undrawnSince = Infinity;
  } else if (paused || !live) {
    undrawnSince = Infinity;  // nothing is drawn on purpose: no latency to count
  }
  requestAnimationFrame(render);
}

// Frames per second of the page, measured with the browser's performance clock.
function measureFps() {
  let count = 0, t0 = performance.now();
  const tick = () => {
    count++;
    const t = performance.now();
    if (t - t0 >= 1000) { perf.fps = (count * 1000) / (t - t0); count = 0; t0 = t; }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}

// ---- Numbers and link status -------------------------------------------------------------------
function fmt(v: number | null | undefined, d = 3) { return v == null || !isFinite(v) ? '—' : v.toFixed(d); }

function updateNumbers(f: Frame) {
  const i = f.n - 1;
  const rows: string[] = [];
  rows.push(`<tr><th></th><th>x</th><th>y</th><th>z</th></tr>`);
  rows.push(`<tr><td>acc (m/s²)</td>${f.acc.map((c) => `<td>${fmt(c[i])}</td>`).join('')}</tr>`);
  rows.push(`<tr><td>gyro (°/s)</td>${f.gyr.map((c) => `<td>${fmt(c[i] * RAD2DEG)}</td>`).join('')}</tr>`);
  rows.push(`<tr><th></th><th>roll</th><th>pitch</th><th>yaw</th></tr>`);
  for (const e of f.est)
    rows.push(`<tr><td>${e.name} (°)</td><td>${fmt(e.roll[i], 2)}</td><td>${fmt(e.pitch[i], 2)}</td><td>${fmt(e.yaw[i], 2)}</td></tr>`);
  if (f.truth)
    rows.push(`<tr><td>truth (°)</td><td>${fmt(f.truth.roll[i], 2)}</td><td>${fmt(f.truth.pitch[i], 2)}</td><td>${fmt(f.truth.yaw[i], 2)}</td></tr>`);
  rows.push(`<tr><td>temperature</td><td colspan="3">${fmt(f.temp[i], 2)} °C</td></tr>`);
  rows.push(`<tr><td>t, seq</td><td colspan="3">${fmt(f.t[i], 3)} s, #${f.seq[i]}</td></tr>`);
  $('numbers').innerHTML = rows.join('');
}

function updateLink(f: Frame) {
  const s = f.status;
  const el = $('link');
  if (!s.running) {
    el.textContent = `no source${s.error ? ': ' + s.error : ''}`;
    el.className = 'link bad';
  } else {
    el.textContent = `${s.source_kind} · ${s.rate_hz.toFixed(0)} Hz · ${s.samples} samples · gaps ${s.sequence_gaps} (lost ${s.lost_samples}` +
      (s.dropped_backlog ? `, ${s.dropped_backlog} dropped: processing behind` : '') + `) · ` +
      `CRC errors ${s.crc_errors} · dropped bytes ${s.dropped_bytes} · clients ${s.stream_clients}` +
      (s.recording ? ` · ● REC ${s.recorded_rows}` : '');
    el.className = s.sequence_gaps || s.crc_errors ? 'link warn' : 'link ok';
  }
  $('source-desc').textContent = s.source;
  // A recording that stopped on its own (a full disk) says so until the next one starts.
  $('rec-state').textContent = s.recording ? `recording: ${s.recorded_rows} rows`
    : s.recording_status ? `${s.recording_status} (${s.recorded_rows} rows kept)` : '';
  $('rec-state').className = !s.recording && s.recording_status ? 'message error' : 'muted';
  ($('rec-start') as HTMLButtonElement).disabled = s.recording;
  ($('rec-stop') as HTMLButtonElement).disabled = !s.recording;
  $('cal-state').textContent = s.calibration ? `applied: ${s.calibration}` : 'no calibration applied';
}

// ---- Estimator panel ---------------------------------------------------------------------------
function renderEstimators(st: Status) {
  const box = $('estimators');
  box.innerHTML = '';
  for (const e of st.estimators) {
    const desc = info.estimators.find((d) => d.name === e.name);
    const div = document.createElement('div');
    div.className = 'estimator';
    div.dataset.id = String(e.id);
    const head = document.createElement('div');
    head.className = 'est-head';
    const sel = document.createElement('select');
    sel.className = 'est-name';
    for (const d of info.estimators) sel.add(new Option(d.name, d.name, false, d.name === e.name));
    sel.title = desc?.summary ?? '';
    sel.onchange = async () => {
      const list = st.estimators.map((x) => (x.id === e.id ? { name: sel.value } : { name: x.name, params: x.params }));
      const r = await act(`estimator ${sel.value}`, () => api.setEstimators(list));
      if (r) { status = r; renderEstimators(r); }
    };
    head.appendChild(sel);
    if (st.estimators.length > 1) {
      const rm = document.createElement('button');
      rm.textContent = '✕';
      rm.title = 'remove';
      rm.onclick = async () => {
        const list = st.estimators.filter((x) => x.id !== e.id).map((x) => ({ name: x.name, params: x.params }));
        const r = await act('remove estimator', () => api.setEstimators(list));
        if (r) { status = r; renderEstimators(r); }
      };
      head.appendChild(rm);
    }
    div.appendChild(head);
    for (const p of desc?.params ?? []) {
      const row = document.createElement('label');
      row.className = 'param';
      row.title = p.meaning;
      const value = e.params[p.name] ?? p.default;
      const num = document.createElement('input');
      num.type = 'number';
      num.className = 'param-value';
      num.dataset.key = p.name;
      num.min = String(p.min);
      num.max = String(p.max);
      num.step = 'any';
      num.value = String(value);
      const slider = document.createElement('input');
      slider.type = 'range';
      slider.className = 'param-slider';
      // Log scale for wide positive ranges (variances, gains), linear otherwise.
      const logScale = p.min > 0 ? p.max / p.min > 100 : p.max > 100 * Math.max(Math.abs(value), 1e-9) && value > 0;
      const lo = logScale ? Math.log10(Math.max(p.min, value / 1e4, 1e-12)) : p.min;
      const hi = logScale ? Math.log10(Math.min(p.max, Math.max(value, 1e-12) * 1e4)) : p.max;
      slider.min = String(lo);
      slider.max = String(hi);
      slider.step = String((hi - lo) / 200);
      slider.value = String(logScale ? Math.log10(Math.max(value, 1e-12)) : value);
      const apply = async (v: number) => {
        try {
          const r = await api.setParam(e.id, p.name, v);
          status = r;
          message(`${e.name}.${p.name} = ${v}`);
        } catch (err) { message((err as Error).message, true); }
      };
      slider.oninput = () => {
        const v = logScale ? 10 ** Number(slider.value) : Number(slider.value);
        num.value = String(Number(v.toPrecision(4)));
        void apply(Number(num.value));
      };
      num.onchange = () => void apply(Number(num.value));
      row.append(`${p.name} (${p.unit}) `, slider, num);
      div.appendChild(row);
    }
    box.appendChild(div);
  }
}

// ---- Other panels --------------------------------------------------------------------------------
async function refreshRecordings() {
  const r = await api.recordings();
  const ul = $('recordings');
  ul.innerHTML = '';
  const sel = $('replay-file') as HTMLSelectElement;
  const keep = sel.value;
  sel.innerHTML = '';
  for (const f of r.recordings) {
    const li = document.createElement('li');
    const a = document.createElement('a');
    a.href = `/api/recordings/${encodeURIComponent(f.name)}`;
    a.download = f.name;
    a.textContent = `${f.name} (${(f.bytes / 1024).toFixed(0)} KiB)`;
    a.className = 'recording';
    li.appendChild(a);
    ul.appendChild(li);
    sel.add(new Option(f.name, f.name, false, f.name === keep));
  }
}

// ---- Guided accelerometer calibration ------------------------------------------------------------
const FACES = ['+x up', '-x up', '+y up', '-y up', '+z up', '-z up'];
let calPoll: number | undefined;

function renderCoverage(c: Coverage) {
  const box = $('cal-faces');
  box.innerHTML = '';
  for (const f of FACES) {
    const chip = document.createElement('span');
    const done = c.faces_done?.includes(f) ?? false;
    chip.className = `face ${done ? 'done' : 'missing'}`;
    chip.dataset.face = f;
    chip.textContent = `${done ? '✓' : '○'} ${f}`;
    box.appendChild(chip);
  }
  $('cal-acc-state').textContent = c.active
    ? `${c.distinct_poses ?? 0} distinct poses · ${c.message ?? ''}${c.full ? ' · buffer full' : ''}`
    : '';
  ($('cal-acc-fit') as HTMLButtonElement).disabled = !(c.active && c.enough);
  ($('cal-acc-cancel') as HTMLButtonElement).disabled = !c.active;
  ($('cal-acc-start') as HTMLButtonElement).disabled = c.active;
  (window as unknown as { __calibration: Coverage }).__calibration = c;
}

function pollCoverage(on: boolean) {
  if (calPoll !== undefined) window.clearInterval(calPoll);
  calPoll = undefined;
  if (!on) return;
  calPoll = window.setInterval(async () => {
    try {
      const c = await api.accStatus();
      renderCoverage(c);
      if (!c.active) pollCoverage(false);
    } catch { /* the next poll retries */ }
  }, 500);
}

async function refreshCalibrations() {
  const r = await api.calibrations();
  const sel = $('cal-load-name') as HTMLSelectElement;
  sel.innerHTML = '';
  for (const n of r.calibrations) sel.add(new Option(n, n));
}

function wireGuidedCalibration() {
  renderCoverage({ active: false });
  $('cal-acc-start').onclick = async () => {
    const c = await act('guided calibration', () => api.accStart());
    if (c) { renderCoverage(c); pollCoverage(true); message('hold still, then turn the board through the poses'); }
  };
  $('cal-acc-cancel').onclick = async () => {
    const c = await act('cancel calibration', () => api.accCancel());
    if (c) { renderCoverage(c); pollCoverage(false); }
  };
  $('cal-acc-fit').onclick = async () => {
    const r = await act('fit', () => api.accFit());
    if (!r) return;
    pollCoverage(false);
    renderCoverage({ active: false });
    const mg = (v: number) => (v / 9.80665 * 1000).toFixed(2);
    message(`accelerometer calibrated from ${r.fit.distinct_poses} poses: residual ${mg(r.fit.residual_rms_mps2)} mg rms (raw ${mg(r.fit.raw_residual_rms_mps2)} mg)`);
  };
  $('cal-save').onclick = async () => {
    const name = ($('cal-name') as HTMLInputElement).value.trim();
    const r = await act(`save ${name}`, () => api.calSave(name));
    if (r) { message(`saved calibration ${r.saved}`); await refreshCalibrations(); }
  };
  $('cal-load').onclick = () => {
    const name = ($('cal-load-name') as HTMLSelectElement).value;
    if (!name) { message('no saved calibration to load', true); return; }
    void act(`load ${name}`, () => api.calLoad(name));
  };
  void refreshCalibrations();
}

async function refreshPorts() {
  const p = await api.ports();
  const sel = $('port') as HTMLSelectElement;
  sel.innerHTML = '';
  if (!p.ports.length) sel.add(new Option('(no serial ports found)', ''));
  for (const x of p.ports) sel.add(new Option(x.description, x.path));
  const baud = $('baud') as HTMLSelectElement;
  baud.innerHTML = '';
  for (const b of p.bauds) baud.add(new Option(String(b), String(b), false, b === 115200));
}

function wirePanels() {
  const sc = $('sim-scenario') as HTMLSelectElement;
  for (const s of info.scenarios) sc.add(new Option(s, s, false, s === 'random-motion'));
  $('sim-start').onclick = () =>
    void act('simulated board', () => api.simulate(sc.value, Number(($('sim-rate') as HTMLInputElement).value)));
  $('replay-start').onclick = () =>
    void act('replay', () => api.replay(($('replay-file') as HTMLSelectElement).value, Number(($('replay-speed') as HTMLInputElement).value)));
  $('replay-pause').onclick = async () => {
    const st = await api.status();
    if (!st.replay) { message('the source is not a replay', true); return; }
    await act(st.replay.paused ? 'play' : 'pause', () => api.replayControl({ paused: !st.replay!.paused }));
  };
  ($('replay-speed') as HTMLInputElement).onchange = async () => {
    const st = await api.status();
    if (st.replay) void act('speed', () => api.replayControl({ speed: Number(($('replay-speed') as HTMLInputElement).value) }));
  };
  $('port-connect').onclick = () => {
    // A typed path (a pseudo-terminal, a port the OS does not list) wins over the list's choice.
    const typed = ($('port-path') as HTMLInputElement).value.trim();
    const port = typed || ($('port') as HTMLSelectElement).value;
    if (!port) { message('choose a port or type its path', true); return; }
    void act(`connect ${port}`, () => api.serial(port, Number(($('baud') as HTMLSelectElement).value)));
  };
  $('disconnect').onclick = () => void act('disconnect', () => api.disconnect());
  const add = $('est-add') as HTMLSelectElement;
  for (const d of info.estimators) add.add(new Option(d.name, d.name));
  $('est-add-btn').onclick = async () => {
    const st = await api.status();
    const list = st.estimators.map((x) => ({ name: x.name, params: x.params }));
    list.push({ name: add.value, params: {} });
    const r = await act(`add ${add.value}`, () => api.setEstimators(list));
    if (r) { status = r; renderEstimators(r); }
  };
  $('rec-start').onclick = () => void act('record', () => api.recStart());
  $('rec-stop').onclick = async () => {
    const r = await act('stop', () => api.recStop());
    if (r) { message(`saved ${r.stopped}`); await refreshRecordings(); }
  };
  $('cal-gyro').onclick = async () => {
    message('hold the board still…');
    const r = await act('gyro bias', () => api.gyroBias(2));
    if (r) message(`gyro bias ${r.gyro_bias_radps.map((v) => (v * RAD2DEG).toFixed(3)).join(', ')} °/s (spread ${r.gyro_std_dps.toFixed(3)} °/s)`);
  };
  $('cal-clear').onclick = () => void act('clear calibration', () => api.calClear());
  wireGuidedCalibration();
  $('pause').onclick = () => {
    paused = !paused;
    $('pause').textContent = paused ? 'Resume' : 'Pause';
  };
  ($('window') as HTMLSelectElement).onchange = () => { windowS = Number(($('window') as HTMLSelectElement).value); dirty = true; };
  for (const b of document.querySelectorAll<HTMLButtonElement>('button.tab')) {
    b.onclick = () => {
      for (const x of document.querySelectorAll('button.tab')) x.classList.toggle('active', x === b);
      for (const v of document.querySelectorAll('main.view')) v.classList.toggle('hidden', v.id !== b.dataset.tab);
    };
  }
}

let board: BoardView | null = null;

async function main() {
  info = await api.info();
  plots.acc = makePlot($('plot-acc'), 'accelerometer', 'm/s²', ['x', 'y', 'z']);
  plots.gyr = makePlot($('plot-gyr'), 'gyroscope', '°/s', ['x', 'y', 'z']);
  plots.temp = makePlot($('plot-temp'), 'temperature', '°C', ['die']);
  document.querySelector('.grid')!.addEventListener('dblclick', () => { zoomed = false; dirty = true; });
  board = new BoardView($('view3d'));
  wirePanels();
  status = await api.status();
  renderEstimators(status);
  await Promise.all([refreshRecordings(), refreshPorts()]);
  connectStream();
  measureFps();
  requestAnimationFrame(render);
  mountKalmanPlayground($('kalman'));
  setInterval(async () => {
    try {
      const st = await api.status();
      const changed = JSON.stringify(st.estimators.map((e) => [e.id, e.name])) !== JSON.stringify(status?.estimators.map((e) => [e.id, e.name]));
      status = st;
      if (changed) renderEstimators(st);
      $('replay-pos').textContent = st.replay ? `${st.replay.paused ? 'paused' : 'playing'} at ${st.replay.speed}× — ${st.replay.position_s.toFixed(1)} / ${st.replay.duration_s.toFixed(1)} s` : '';
    } catch { /* the stream reports the link */ }
  }, 1000);
}

void main();
