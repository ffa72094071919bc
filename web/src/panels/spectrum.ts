// The spectrum of one channel (gyroscope or accelerometer axis): its amplitude spectral density over the
// last samples, log-log, with the white-noise density read off it — the figure a datasheet gives and
// `imulab allan` reports as N — for vibration, noise and the chip's low-pass filter.
import uPlot from 'uplot';
import type { Frame } from '../api';
import { $, type Page, type Panel } from '../page';
import { noiseFloor, welchPsd } from '../spectrum';

const RAD2DEG = 180 / Math.PI;
const G = 9.80665;
const KEEP = 8192;        // samples per channel (41 s at 200 Hz, 8 s at 1 kHz)
const SEGMENT = 256;      // samples per Welch segment: 128 bins
const PERIOD_MS = 500;    // the spectrum is computed at most twice a second
const CHANNELS = ['gyr x', 'gyr y', 'gyr z', 'acc x', 'acc y', 'acc z'];

const MARKUP = `
  <section id="spectrum-panel" class="spectrum">
    <h2><label><input type="checkbox" id="spectrum-open" /> Spectrum</label></h2>
    <div id="spectrum-body" class="hidden">
      <label>channel <select id="spectrum-channel"></select></label>
      <span id="spectrum-floor" class="muted"></span>
      <div id="plot-spectrum"></div>
    </div>
  </section>`;

export function spectrumPanel(page: Page): Panel {
  page.mount('content', MARKUP);
  const open = $<HTMLInputElement>('spectrum-open');
  const channel = $<HTMLSelectElement>('spectrum-channel');
  for (const c of CHANNELS) channel.add(new Option(c, c));
  channel.value = page.pref('spectrum.channel', 'gyr z');
  open.checked = page.pref('spectrum.open', false);
  const buf = CHANNELS.map(() => new Float64Array(KEEP));
  const times = new Float64Array(KEEP);  // s
  let n = 0;         // samples held (≤ KEEP), the newest at (head − 1) mod KEEP
  let head = 0;
  let lastT = NaN, step = NaN;
  let computed = 0;  // performance.now() of the last computation
  let u: uPlot | null = null;
  const shown = { density: NaN, fs: NaN, unit: '', segments: 0 };
  page.expose('spectrum', () => ({ open: open.checked, channel: channel.value, ...shown, samples: n }));

  function clear() { n = 0; head = 0; lastT = NaN; step = NaN; }

  let plotUnit = '';
  function plot(unit = '°/s/√Hz'): uPlot {
    const el = $('plot-spectrum');
    el.innerHTML = '';
    plotUnit = unit;
    return new uPlot({
      title: 'amplitude spectral density', width: el.clientWidth || 600, height: 230,
      scales: { x: { time: false, distr: 3 }, y: { distr: 3 } },
      series: [{ label: 'f (Hz)', value: (_u, v) => (v == null ? '' : v.toFixed(2)) },
        { label: 'density', stroke: '#1f77b4', width: 1, value: (_u, v) => (v == null ? '—' : v.toPrecision(3)) },
        { label: 'white-noise floor', stroke: '#d62728', dash: [6, 4], width: 1, value: (_u, v) => (v == null ? '—' : v.toPrecision(3)) }],
      axes: [{ label: 'f (Hz)' }, { label: unit, size: 70 }],
      legend: { live: true },
    }, [[], [], []], el);
  }

  function show() {
    $('spectrum-body').classList.toggle('hidden', !open.checked);
    if (open.checked && !u) {
      u = plot();
      new ResizeObserver(() => u?.setSize({ width: $('plot-spectrum').clientWidth, height: 230 })).observe($('plot-spectrum'));
    }
    computed = 0;
  }
  // Drawn at once, also when no samples arrive any more (an ended source).
  open.onchange = () => { page.setPref('spectrum.open', open.checked); show(); page.redraw(); };
  channel.onchange = () => { page.setPref('spectrum.channel', channel.value); computed = 0; page.redraw(); };
  show();

  return {
    frame(f: Frame) {
      for (let i = 0; i < f.n; i++) {
        const t = f.t[i];
        const dt = t - lastT;
        // A restart (time backwards) or a gap (3 steps): a spectrum needs evenly spaced samples.
        if (dt <= 0 || dt > 3 * step) clear();
        else if (Number.isFinite(dt)) step = Number.isFinite(step) ? 0.99 * step + 0.01 * dt : dt;
        lastT = t;
        const v = [f.gyr[0][i], f.gyr[1][i], f.gyr[2][i], f.acc[0][i], f.acc[1][i], f.acc[2][i]];
        if (v.some((x) => x == null)) { clear(); continue; }
        for (let c = 0; c < 6; c++) buf[c][head] = v[c]!;
        times[head] = t;
        head = (head + 1) % KEEP;
        n = Math.min(KEEP, n + 1);
      }
    },
    draw(now: number) {
      if (!open.checked || !u || now - computed < PERIOD_MS || n < SEGMENT) return;
      computed = now;
      // The rate from the samples' own times: their count over their span.
      const fs = (n - 1) / (times[(head - 1 + KEEP) % KEEP] - times[(head - n + KEEP) % KEEP]);
      const c = CHANNELS.indexOf(channel.value);
      const gyro = c < 3;
      const x = new Float64Array(n);
      for (let i = 0; i < n; i++) x[i] = buf[c][(head - n + i + KEEP) % KEEP] * (gyro ? RAD2DEG : 1);
      const p = welchPsd(x, fs, SEGMENT);
      if (!p) return;
      const density = p.psd.map(Math.sqrt);
      const floor = noiseFloor(p, fs);
      const unit = gyro ? '°/s/√Hz' : 'm/s²/√Hz';
      if (unit !== plotUnit) { u.destroy(); u = plot(unit); }
      Object.assign(shown, { density: floor, fs, unit, segments: p.segments });
      u.setData([p.f, density, p.f.map(() => floor)]);
      $('spectrum-floor').textContent = `white-noise density ${floor.toPrecision(3)} ${unit}` +
        (gyro ? ` (${(floor / RAD2DEG).toExponential(2)} rad/s/√Hz)` : ` (${((floor / G) * 1e6).toFixed(0)} µg/√Hz)`) +
        ` over ${(n / fs).toFixed(1)} s at ${fs.toFixed(0)} Hz: one-sided, as datasheets give it and imulab allan reports N` +
        ' (the median of 10–40 % of the Nyquist band; hold the board still to read the chip\'s own)';
    },
  };
}
