// The thesis' chapter-4 demo (its figures 22–25): an angle that grows at 1 °/s for 45 s, seen through
// a noisy rate sensor (integrating it drifts away) and a noisy angle measurement, and the scalar Kalman
// filter of core/estimators/kalman1d.hpp combining the two (predict x⁻ = x⁺ + ω·dt, P⁻ = P⁺ + Q;
// correct K = P⁻/(P⁻+R), x⁺ = x⁻ + K(z − x⁻), P⁺ = P⁻R/(P⁻+R)). Sliders set the noise variance of the
// rate, the system variance Q and the measurement variance R, and a gyro bias the thesis' figures do
// not have (without one, integrating the rate beats the filter: the lesson is why one filters); a
// fixed seed makes every figure reproducible. Below the angles, each one's error over time (the
// measurement's on an axis of its own, ten times larger) and the gain K with the variance P⁺.
import uPlot from 'uplot';
import type { Panel } from '../page';

export interface DemoParams {
  noiseVar: number;  // (°/s)², variance of the rate sensor's noise
  measVarTrue: number;  // °², variance of the angle measurement's noise
  q: number;  // °², system variance per step
  r: number;  // °², measurement variance the filter assumes
  seed: number;
  biasDps?: number;  // °/s, a constant error of the rate sensor (0 in the thesis' figures)
}

// Mulberry32 + Box–Muller: a small seeded normal generator.
function rng(seed: number) {
  let a = seed >>> 0;
  const u = () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
  return () => Math.sqrt(-2 * Math.log(1 - u())) * Math.cos(2 * Math.PI * u());
}

export function runDemo(p: DemoParams, rateDps = 1, duration = 45, dt = 0.1) {
  const n = Math.round(duration / dt) + 1;
  const g = rng(p.seed);
  const t: number[] = [], truth: number[] = [], integ: number[] = [], meas: number[] = [], kf: number[] = [], gain: number[] = [], varP: number[] = [];
  let xi = 0, x = 0, P = 1e3;
  for (let k = 0; k < n; k++) {
    const tk = k * dt;
    const th = rateDps * tk;
    const w = rateDps + (p.biasDps ?? 0) + Math.sqrt(p.noiseVar) * g();
    const z = th + Math.sqrt(p.measVarTrue) * g();
    if (k > 0) {
      xi += w * dt;
      x += w * dt;
      P += p.q;
    }
    const K = P / (P + p.r);
    x += K * (z - x);
    P = (P * p.r) / (P + p.r);
    t.push(tk); truth.push(th); integ.push(xi); meas.push(z); kf.push(x); gain.push(K); varP.push(P);
  }
  return { t, truth, integ, meas, kf, gain, varP };
}

// Presets with the thesis' values (docs/thesis.md: noise variance 0.1/0.4, system variance
// 0.1/0.01/1e-5, measurement variance 5/1000).
const PRESETS: Record<string, DemoParams & { label: string }> = {
  fig22: { label: 'Fig. 22: noise 0.1, Q 0.1, R 5', noiseVar: 0.1, measVarTrue: 5, q: 0.1, r: 5, seed: 22 },
  fig23: { label: 'Fig. 23: noise 0.4, Q 0.01, R 5', noiseVar: 0.4, measVarTrue: 5, q: 0.01, r: 5, seed: 23 },
  fig24: { label: 'Fig. 24: noise 0.4, Q 1e-5, R 5', noiseVar: 0.4, measVarTrue: 5, q: 1e-5, r: 5, seed: 24 },
  fig25: { label: 'Fig. 25: noise 0.4, Q 0.01, R 1000', noiseVar: 0.4, measVarTrue: 5, q: 0.01, r: 1000, seed: 25 },
};

function mountKalmanPlayground(el: HTMLElement) {
  el.innerHTML = `
    <section class="kalman">
      <h2>Kalman playground — the thesis' 1-D demo (ch. 4, figures 22–25)</h2>
      <p class="muted">True angle: 1 °/s for 45 s (dt 0.1 s). The rate sensor adds white noise; integrating it
      drifts. The angle measurement is noisy but does not drift. The scalar Kalman filter combines both.</p>
      <div class="kalman-controls">
        <label>preset <select id="kf-preset"></select></label>
        <label>rate noise variance (°/s)² <input id="kf-noise" type="range" min="-3" max="1" step="0.01" /><span id="kf-noise-v"></span></label>
        <label>system variance Q (°²) <input id="kf-q" type="range" min="-6" max="1" step="0.01" /><span id="kf-q-v"></span></label>
        <label>measurement variance R (°²) <input id="kf-r" type="range" min="-2" max="3.5" step="0.01" /><span id="kf-r-v"></span></label>
        <label>measurement noise variance (°²) <input id="kf-m" type="range" min="-2" max="3.5" step="0.01" /><span id="kf-m-v"></span></label>
        <label>gyro bias (°/s) <input id="kf-bias" type="range" min="0" max="1" step="0.01" value="0" /><span id="kf-bias-v"></span></label>
        <label>seed <input id="kf-seed" type="number" value="22" /></label>
      </div>
      <div id="kf-plot"></div>
      <div id="kf-stats" class="muted"></div>
      <div class="kalman-row"><div id="kf-err"></div><div id="kf-gain"></div></div>
      <p class="muted">Read the error plot against the gain: at the start P is large, K near 1 and the estimate
      follows the measurement; as P settles the filter trusts its prediction and K falls to its steady
      state K = P⁻/(P⁻+R), P⁻ = (Q + √(Q² + 4QR))/2. Without a gyro bias the integrated rate only
      random-walks (its error grows as √t) and beats the filter, which carries a share of the measurement
      noise; give the rate sensor a bias and the integration drifts away linearly while the filter's error
      stays bounded — the reason an orientation filter corrects the gyro with the accelerometer. A small Q
      (figure 24) trusts the prediction so much that the filter follows the bias for a long time.</p>
    </section>`;
  const q = <T extends HTMLElement>(id: string) => el.querySelector<T>('#' + id)!;
  const preset = q<HTMLSelectElement>('kf-preset');
  for (const [k, v] of Object.entries(PRESETS)) preset.add(new Option(v.label, k));
  const sliders = { noiseVar: q<HTMLInputElement>('kf-noise'), q: q<HTMLInputElement>('kf-q'), r: q<HTMLInputElement>('kf-r'), measVarTrue: q<HTMLInputElement>('kf-m') };
  const labels = { noiseVar: q('kf-noise-v'), q: q('kf-q-v'), r: q('kf-r-v'), measVarTrue: q('kf-m-v') };
  const seed = q<HTMLInputElement>('kf-seed');
  const bias = q<HTMLInputElement>('kf-bias');
  const plotEl = q('kf-plot'), errEl = q('kf-err'), gainEl = q('kf-gain');
  let u: uPlot | null = null, uErr: uPlot | null = null, uGain: uPlot | null = null;
  const sized = (plot: uPlot, box: HTMLElement, h: number) => new ResizeObserver(() => plot.setSize({ width: box.clientWidth, height: h })).observe(box);
  // Exact values (a preset's, or a slider's once it is moved): the sliders' steps do not round them.
  const current: DemoParams = { ...PRESETS.fig22 };
  const params = (): DemoParams => ({ ...current, seed: Number(seed.value) || 1, biasDps: Number(bias.value) });
  const draw = () => {
    const p = params();
    for (const k of Object.keys(sliders) as (keyof typeof sliders)[]) labels[k].textContent = ` ${Number(p[k].toPrecision(3))}`;
    q('kf-bias-v').textContent = ` ${p.biasDps}`;
    const d = runDemo(p);
    const data: uPlot.AlignedData = [d.t, d.truth, d.integ, d.meas, d.kf];
    const rms = (a: number[]) => Math.sqrt(a.reduce((s, v, i) => s + (v - d.truth[i]) ** 2, 0) / a.length);
    q('kf-stats').textContent = `RMS error vs truth: integrated rate ${rms(d.integ).toFixed(3)}°, measurement ${rms(d.meas).toFixed(3)}°, ` +
      `Kalman ${rms(d.kf).toFixed(3)}°; final gain K = ${d.gain[d.gain.length - 1].toFixed(4)}`;
    const last = d.t.length - 1;
    (window as unknown as { __kalman: unknown }).__kalman = { params: p, rms: { integ: rms(d.integ), meas: rms(d.meas), kf: rms(d.kf) },
      gain: d.gain[last], firstGain: d.gain[0], endError: { integ: d.integ[last] - d.truth[last], kf: d.kf[last] - d.truth[last] },
      plots: { err: uErr?.series.length ?? 0, gain: uGain?.series.length ?? 0 } };
    const err = (a: number[]) => a.map((v, i) => v - d.truth[i]);
    const errData: uPlot.AlignedData = [d.t, err(d.integ), err(d.kf), err(d.meas)];
    const gainData: uPlot.AlignedData = [d.t, d.gain, d.varP];
    if (!uErr) {
      uErr = new uPlot({
        title: 'error against the true angle (°)', width: errEl.clientWidth || 400, height: 240, scales: { x: { time: false }, meas: {} },
        series: [{ label: 't (s)' }, { label: 'integrated rate', stroke: '#d62728' }, { label: 'Kalman', stroke: '#1f77b4', width: 2 },
          { label: 'measurement (right axis)', stroke: '#bbb', scale: 'meas' }],
        axes: [{ label: 't (s)' }, { label: '° (integrated, Kalman)' }, { side: 1, scale: 'meas', label: '° (measurement)', grid: { show: false } }],
      }, errData, errEl);
      sized(uErr, errEl, 240);
      uGain = new uPlot({
        title: 'gain K and variance P⁺', width: gainEl.clientWidth || 400, height: 240, scales: { x: { time: false }, P: { distr: 3 } },
        series: [{ label: 't (s)' }, { label: 'K', stroke: '#2ca02c', width: 2 }, { label: 'P⁺ (°², right axis, log)', stroke: '#9467bd', scale: 'P' }],
        axes: [{ label: 't (s)' }, { label: 'K' }, { side: 1, scale: 'P', label: 'P⁺ (°²)', grid: { show: false } }],
      }, gainData, gainEl);
      sized(uGain, gainEl, 240);
    } else {
      uErr.setData(errData);
      uGain!.setData(gainData);
    }
    if (!u) {
      u = new uPlot({
        title: 'angle (°)', width: plotEl.clientWidth || 800, height: 360, scales: { x: { time: false } },
        series: [{ label: 't (s)' }, { label: 'true angle', stroke: '#000', width: 2 }, { label: 'integrated rate', stroke: '#d62728' },
          { label: 'measurement', stroke: '#aaa', points: { show: false } }, { label: 'Kalman', stroke: '#1f77b4', width: 2 }],
        axes: [{ label: 't (s)' }, { label: '°' }],
      }, data, plotEl);
      new ResizeObserver(() => u!.setSize({ width: plotEl.clientWidth, height: 360 })).observe(plotEl);
    } else {
      u.setData(data);
    }
  };
  const applyPreset = () => {
    const p = PRESETS[preset.value];
    Object.assign(current, { noiseVar: p.noiseVar, q: p.q, r: p.r, measVarTrue: p.measVarTrue });
    sliders.noiseVar.value = String(Math.log10(p.noiseVar));
    sliders.q.value = String(Math.log10(p.q));
    sliders.r.value = String(Math.log10(p.r));
    sliders.measVarTrue.value = String(Math.log10(p.measVarTrue));
    seed.value = String(p.seed);
    bias.value = '0';  // the thesis' figures have none
    draw();
  };
  preset.onchange = applyPreset;
  for (const k of Object.keys(sliders) as (keyof typeof sliders)[])
    sliders[k].oninput = () => { current[k] = 10 ** Number(sliders[k].value); draw(); };
  seed.onchange = draw;
  bias.oninput = draw;
  applyPreset();
}

// The Kalman playground tab (#kalman): it needs nothing from the stream or the server.
export function kalmanPanel(): Panel {
  mountKalmanPlayground(document.getElementById('kalman')!);
  return {};
}
