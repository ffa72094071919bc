// The magnetometer, when the source has one: 6-D or 9-D (whether the estimators get its readings), its
// latest reading, and its calibration (hard and soft iron) with the readings on a live sphere, the
// sphere's 100 equal-area bins the corrected readings hit shaded, and MotionCal's figures beside it.
import * as THREE from 'three';
import { api, type Frame, type MagProgress, type Status } from '../api';
import { $, setText, type Page, type Panel } from '../page';

// The fit refuses below 50 % of the sphere; MotionCal's users aim for gaps under 15 %; the page asks
// for 70 %, where hard and soft iron come out within a small fraction of the field (docs/calibration.md).
const COVERAGE_AIM_PERCENT = 70;
const POINTS = 600;  // the server sends at most this many points
const HIT = new THREE.Color(0x2e9d5b), MISSED = new THREE.Color(0xc9ced6);

const MARKUP = `
  <section id="mag-panel" class="hidden">
    <h2>Magnetometer</h2>
    <label title="9-D: every running estimator gets the magnetometer's readings (heading from the field, disturbances rejected); 6-D: gyro and accelerometer only, the heading drifts">
      <input id="mag-use" type="checkbox" /> 9-D: the estimators use it (off: 6-D)</label>
    <div id="mag-reading" class="muted"></div>
    <h3>Calibration: hard and soft iron</h3>
    <p class="muted">Start, then turn the board slowly through every orientation, away from magnets, steel and
      motors, until the sphere is covered (≥ ${COVERAGE_AIM_PERCENT} %). Drag the sphere to turn it.</p>
    <button id="mag-start">Start</button>
    <button id="mag-fit" disabled>Fit &amp; apply</button>
    <button id="mag-cancel" disabled>Cancel</button>
    <div id="mag-sphere"></div>
    <div id="mag-state" class="muted"></div>
  </section>`;

// The readings, corrected by the trial fit and divided by the field strength, around the unit sphere
// with its bins; x y z in the sensor's axes, drawn with z up.
class SphereView {
  private renderer: THREE.WebGLRenderer | null = null;
  private scene = new THREE.Scene();
  private camera = new THREE.PerspectiveCamera(35, 1, 0.1, 100);
  private world = new THREE.Group();
  private cloud: THREE.Points;
  private binMarks: THREE.Mesh[] = [];
  readonly ok: boolean;
  renders = 0;
  points = 0;
  binsHit = 0;

  constructor(private el: HTMLElement, centres: number[][]) {
    try {
      this.renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
    } catch {
      this.renderer = null;
    }
    this.ok = this.renderer !== null;
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * POINTS), 3));
    geometry.setDrawRange(0, 0);
    this.cloud = new THREE.Points(geometry, new THREE.PointsMaterial({ color: 0x1f5fa8, size: 3, sizeAttenuation: false }));
    if (!this.renderer) {
      el.textContent = 'no WebGL in this browser: the sphere is off (the figures below still are)';
      return;
    }
    el.appendChild(this.renderer.domElement);
    this.scene.background = new THREE.Color(0xffffff);
    this.world.rotation.x = -Math.PI / 2;  // z up (three.js is y-up)
    this.scene.add(this.world);
    this.world.add(new THREE.Mesh(new THREE.SphereGeometry(1, 24, 16),
      new THREE.MeshBasicMaterial({ color: 0xb8c2cc, wireframe: true, transparent: true, opacity: 0.35 })));
    const mark = new THREE.SphereGeometry(0.06, 8, 6);
    for (const c of centres) {
      const m = new THREE.Mesh(mark, new THREE.MeshBasicMaterial({ color: MISSED }));
      m.position.set(c[0], c[1], c[2]);
      this.binMarks.push(m);
      this.world.add(m);
    }
    this.world.add(this.cloud, new THREE.AxesHelper(1.3));
    this.camera.position.set(2.0, 1.55, 2.6);
    this.camera.lookAt(0, 0, 0);
    // Drag to turn the sphere about the vertical and the horizontal axes.
    let from: { x: number; y: number } | null = null;
    el.addEventListener('pointerdown', (e) => { from = { x: e.clientX, y: e.clientY }; el.setPointerCapture(e.pointerId); });
    el.addEventListener('pointerup', () => { from = null; });
    el.addEventListener('pointermove', (e) => {
      if (!from) return;
      this.world.rotation.z += (e.clientX - from.x) * 0.01;
      this.world.rotation.x = Math.max(-Math.PI, Math.min(0, this.world.rotation.x + (e.clientY - from.y) * 0.01));
      from = { x: e.clientX, y: e.clientY };
      this.render();
    });
    new ResizeObserver(() => this.render()).observe(el);
  }

  set(p: MagProgress) {
    const pts = p.points_uT ?? [], c = p.centre_uT ?? [0, 0, 0];
    const s = p.soft_iron ?? [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    const f = p.field_uT && p.field_uT > 0 ? p.field_uT : 1;
    const pos = this.cloud.geometry.getAttribute('position') as THREE.BufferAttribute;
    const n = Math.min(pts.length, POINTS);
    for (let i = 0; i < n; i++) {
      const d = [pts[i][0] - c[0], pts[i][1] - c[1], pts[i][2] - c[2]];
      for (let k = 0; k < 3; k++) pos.array[3 * i + k] = (s[k][0] * d[0] + s[k][1] * d[1] + s[k][2] * d[2]) / f;
    }
    pos.needsUpdate = true;
    this.cloud.geometry.setDrawRange(0, n);
    this.points = n;
    const bins = p.bins ?? [];
    this.binsHit = 0;
    this.binMarks.forEach((m, i) => {
      const hit = bins[i] === 1;
      if (hit) this.binsHit++;
      (m.material as THREE.MeshBasicMaterial).color.copy(hit ? HIT : MISSED);
    });
    this.render();
  }

  private render() {
    if (!this.renderer) return;
    const w = this.el.clientWidth || 260, h = this.el.clientHeight || 220;
    const size = this.renderer.getSize(new THREE.Vector2());
    if (size.x !== w || size.y !== h) {
      this.renderer.setSize(w, h, false);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
    }
    this.renders++;
    this.renderer.render(this.scene, this.camera);
  }
}

const pct = (v: number | undefined) => (v ?? 0).toFixed(1);

export function magnetometerPanel(page: Page): Panel {
  page.mount('side', MARKUP);
  const sphere = new SphereView($('mag-sphere'), page.info.sphere_bin_centres);
  let poll: number | undefined;
  let last: MagProgress = { active: false };
  page.expose('magnetometer', () => ({ ok: sphere.ok, renders: sphere.renders, points: sphere.points, binsHit: sphere.binsHit, progress: last }));

  function render(p: MagProgress) {
    last = p;
    if (p.active) sphere.set(p);
    const aim = (p.coverage_percent ?? 0) >= COVERAGE_AIM_PERCENT;
    // Until a fit holds the figures are about the readings' mean, not a calibration: only the
    // coverage and the reason are shown then.
    const head = `${p.readings ?? 0} readings${p.full ? ' (full)' : ''} · coverage ${pct(p.coverage_percent)} % (gaps ${pct(p.gaps_percent)} %)`;
    setText($('mag-state'), !p.active ? ''
      : p.fit_ok
        ? `${head} · variance ${pct(p.variance_percent)} % · wobble ${pct(p.wobble_percent)} % · fit error ${pct(p.fit_error_percent)} %` +
          ` · field ${pct(p.field_uT)} µT · ${aim ? 'ready to fit' : `the fit holds; turn on to ${COVERAGE_AIM_PERCENT} %`}`
        : `${head} about the readings' mean · ${p.message ?? ''}`);
    const fit = $<HTMLButtonElement>('mag-fit');
    fit.disabled = !(p.active && p.fit_ok);
    fit.title = fit.disabled ? (p.active ? (p.message ?? '') : 'start the calibration first') : '';
    $<HTMLButtonElement>('mag-cancel').disabled = !p.active;
    $<HTMLButtonElement>('mag-start').disabled = p.active;
  }

  function polling(on: boolean) {
    if (poll !== undefined) window.clearInterval(poll);
    poll = undefined;
    if (!on) return;
    poll = window.setInterval(async () => {
      try {
        const p = await api.magStatus();
        render(p);
        if (!p.active) polling(false);
      } catch { /* the next poll retries */ }
    }, 500);
  }

  // The box follows the status, except while a change of the user's is on its way and for a second
  // after it: a status sent before the change would turn the box back.
  const use = $<HTMLInputElement>('mag-use');
  let changedAt = -Infinity;
  use.onchange = async () => {
    const want = use.checked;
    changedAt = Infinity;
    const r = await page.act(want ? '9-D' : '6-D', () => api.useMagnetometer(want));
    if (!r) use.checked = !want;
    changedAt = performance.now();
  };
  $('mag-start').onclick = async () => {
    const p = await page.act('magnetometer calibration', () => api.magStart());
    if (p) { render(p); polling(true); page.message('turn the board slowly through every orientation'); }
  };
  $('mag-cancel').onclick = async () => {
    const p = await page.act('cancel magnetometer calibration', () => api.magCancel());
    if (p) { polling(false); render(p); }
  };
  $('mag-fit').onclick = async () => {
    const r = await page.act('magnetometer fit', () => api.magFit());
    if (!r) return;
    polling(false);
    render({ ...last, active: false });
    page.message(`magnetometer calibrated: field ${r.fit.field_uT.toFixed(1)} µT, coverage ${pct(r.fit.quality.coverage_percent)} %, fit error ${r.fit.quality.fit_error_percent.toFixed(2)} %`);
  };

  return {
    async start() {
      const p = await api.magStatus();  // a calibration running from before a reload
      render(p);
      if (p.active) polling(true);
    },
    status(s: Status) {
      $('mag-panel').classList.toggle('hidden', !s.magnetometer.available);
      if (performance.now() - changedAt > 1000 && use.checked !== s.magnetometer.used) use.checked = s.magnetometer.used;
    },
    text(f: Frame) {
      const m = f.mag;
      if (!m) return;
      for (let i = m[0].length - 1; i >= 0; i--) {
        const x = m[0][i], y = m[1][i], z = m[2][i];
        if (x == null || y == null || z == null) continue;
        setText($('mag-reading'), `|m| ${Math.hypot(x, y, z).toFixed(1)} µT · [${x.toFixed(1)}, ${y.toFixed(1)}, ${z.toFixed(1)}] µT`);
        return;
      }
    },
  };
}
