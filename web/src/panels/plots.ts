// The live plots (uPlot): accelerometer, gyroscope (°/s), roll/pitch/yaw of every running estimator
// with the reference dashed, temperature; pause, the time window, drag to zoom, double-click to reset.
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import type { Column, Frame } from '../api';
import { $, type Page, type Panel } from '../page';

const RAD2DEG = 180 / Math.PI;
const COLORS = ['#d62728', '#2ca02c', '#1f77b4', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#17becf'];

// A time window of columns, trimmed as it grows.
class Window {
  t: number[] = [];
  cols: (number | null)[][];
  constructor(n: number) { this.cols = Array.from({ length: n }, () => []); }
  push(t: number[], cols: Column[]) {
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

const MARKUP = `
  <div class="toolbar">
    <button id="pause">Pause</button>
    <label>window
      <select id="window">
        <option value="2">2 s</option>
        <option value="5">5 s</option>
        <option value="10" selected>10 s</option>
        <option value="30">30 s</option>
      </select>
    </label>
    <span class="muted">drag on a plot to zoom, double-click to reset</span>
  </div>
  <div class="grid">
    <div class="plot" id="plot-acc"></div>
    <div class="plot" id="plot-gyr"></div>
    <div class="plot" id="plot-angle"></div>
    <div class="plot" id="plot-temp"></div>
  </div>`;

export function plotsPanel(page: Page): Panel {
  page.mount('content', MARKUP);
  let windowS = 10;
  let zoomed = false;
  let angleKey = '';  // the estimator set the angle plot was built for
  const plots: Record<string, Plot> = {};
  page.expose('plots', () => plots);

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

  function ensureAnglePlot(f: Frame) {
    const labels: string[] = [], dashed: boolean[] = [];
    for (const e of f.est) for (const a of ['roll', 'pitch', 'yaw']) { labels.push(`${e.name}#${e.id} ${a}`); dashed.push(false); }
    if (f.truth) for (const a of ['roll', 'pitch', 'yaw']) { labels.push(`truth ${a}`); dashed.push(true); }
    const key = labels.join('|');
    if (key === angleKey) return;
    angleKey = key;
    const el = $('plot-angle');
    if (plots.angle) plots.angle.u.destroy();
    el.innerHTML = '';
    plots.angle = makePlot(el, 'roll / pitch / yaw', '°', labels, dashed);
  }

  plots.acc = makePlot($('plot-acc'), 'accelerometer', 'm/s²', ['x', 'y', 'z']);
  plots.gyr = makePlot($('plot-gyr'), 'gyroscope', '°/s', ['x', 'y', 'z']);
  plots.temp = makePlot($('plot-temp'), 'temperature', '°C', ['die']);
  document.querySelector('.grid')!.addEventListener('dblclick', () => { zoomed = false; page.redraw(); });
  $('pause').onclick = () => {
    page.paused = !page.paused;
    $('pause').textContent = page.paused ? 'Resume' : 'Pause';
  };
  const win = $<HTMLSelectElement>('window');
  win.onchange = () => { windowS = Number(win.value); page.redraw(); };

  return {
    frame(f: Frame) {
      const t = f.t;
      const last = plots.acc.w.t.length ? plots.acc.w.t[plots.acc.w.t.length - 1] : -Infinity;
      if (t[0] < last) { for (const p of Object.values(plots)) p.w.clear(); }  // a new source: time restarted
      plots.acc.w.push(t, f.acc);
      plots.gyr.w.push(t, f.gyr.map((c) => c.map((v) => (v == null ? null : v * RAD2DEG))));
      plots.temp.w.push(t, [f.temp]);
      ensureAnglePlot(f);
      const cols: Column[] = [];
      for (const e of f.est) cols.push(e.roll, e.pitch, e.yaw);
      if (f.truth) cols.push(f.truth.roll, f.truth.pitch, f.truth.yaw);
      plots.angle.w.push(t, cols);
      for (const p of Object.values(plots)) p.w.trim(windowS);
    },
    draw() {
      for (const p of Object.values(plots)) {
        const n = p.w.t.length;
        if (!n) continue;
        // batch(): one synchronous redraw for the data and the scale together (timed by the page).
        p.u.batch(() => {
          if (zoomed) {
            p.u.setData(p.w.data(), false);
          } else {
            p.u.setData(p.w.view(p.w.t[n - 1] - windowS, p.u.bbox.width / devicePixelRatio), false);
            // One sample (a plot just rebuilt, a slow source) is a window that fills: uPlot cannot draw an
            // x range of zero width.
            const max = p.w.t[n - 1];
            p.u.setScale('x', { min: n > 1 ? Math.max(p.w.t[0], max - windowS) : max - windowS, max });
          }
        });
      }
    },
  };
}
