// Browser tests of the dashboard: a real `imulab serve` on the simulated board and Debian's Chromium
// driven by playwright-core (headless). Screenshots go to the artefact directory; their paths are printed.
//
//   node web/tests/browser.mjs IMULAB_BINARY ARTEFACT_DIR [--no-measure] [--strict] [--only=PART,...]
//
// PART is one of page, views, requests, clients, measure (--only runs those alone, while iterating).
// IMULAB_WEB=DIR serves the page from DIR instead of the binary's own (e.g. an older build of the page,
// to see a test fail on it).
// The last part measures the performance at 1 kHz input (server CPU, page fps, latency, the main
// thread's CPU per plot draw; ~30 s) and
// prints it against the issue's targets; --no-measure leaves it out (quicker while iterating). A
// missed speed target is printed as MISS and fails the run only with --strict: speed targets are
// measurements, not tests (a loaded machine can keep Chromium off the CPU), so CI reports them.
import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, writeFileSync, rmSync, symlinkSync } from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [bin, artefacts = 'build/web-artifacts'] = process.argv.slice(2).filter((a) => !a.startsWith('--'));
const measure = !process.argv.includes('--no-measure');
const strict = process.argv.includes('--strict');
const only = (process.argv.find((a) => a.startsWith('--only=')) ?? '').slice(7).split(',').filter(Boolean);
const part = (name) => !only.length || only.includes(name);
if (!bin) {
  console.error('usage: node web/tests/browser.mjs IMULAB_BINARY ARTEFACT_DIR [--no-measure] [--strict]');
  process.exit(2);
}
mkdirSync(artefacts, { recursive: true });
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

let failures = 0;
const results = [];
function check(cond, what) {
  if (!cond) { failures++; console.log(`  FAIL ${what}`); } else console.log(`  ok   ${what}`);
  return cond;
}
// A speed target: fails the run only with --strict, otherwise printed as met or MISS.
function target(cond, what) {
  if (strict) return check(cond, what);
  console.log(`  ${cond ? 'ok  ' : 'MISS'} ${what}`);
  return cond;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// Starts `imulab serve` on a free port; resolves with its base URL once it listens.
function startServer(extra = []) {
  const rec = mkdtempSync(path.join(os.tmpdir(), 'imulab-rec-'));
  const web = process.env.IMULAB_WEB ? ['--web', process.env.IMULAB_WEB] : [];
  const child = spawn(bin, ['serve', '--listen', '127.0.0.1:0', '--recordings', rec, ...web, ...extra], { stdio: ['ignore', 'pipe', 'pipe'] });
  let err = '';
  child.stderr.on('data', (d) => { err += d; });
  return new Promise((resolve, reject) => {
    let out = '';
    const timer = setTimeout(() => reject(new Error(`serve did not start: ${out} ${err}`)), 15000);
    child.stdout.on('data', (d) => {
      out += d;
      const m = /http:\/\/(127\.0\.0\.1:\d+)\//.exec(out);
      if (m) { clearTimeout(timer); resolve({ child, base: `http://${m[1]}`, rec, stop: () => stopServer(child, rec) }); }
    });
    child.on('exit', (code) => { clearTimeout(timer); reject(new Error(`serve exited (${code}): ${err}`)); });
  });
}
function stopServer(child, rec) {
  return new Promise((resolve) => {
    child.removeAllListeners('exit');
    child.on('exit', () => { rmSync(rec, { recursive: true, force: true }); resolve(); });
    child.kill('SIGTERM');
  });
}

async function post(base, p, body, type = 'application/json') {
  const r = await fetch(base + p, { method: 'POST', headers: { 'Content-Type': type }, body: typeof body === 'string' ? body : JSON.stringify(body) });
  let j = null;
  try { j = await r.json(); } catch { /* not JSON */ }
  return { status: r.status, json: j };
}

async function launch() {
  // playwright's launch() gives the browser a fresh, temporary user-data dir of its own each time.
  const userDir = mkdtempSync(path.join(os.tmpdir(), 'imulab-chromium-'));
  const args = ['--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--no-first-run', '--disable-default-apps', '--use-gl=swiftshader', '--enable-unsafe-swiftshader'];
  if (process.getuid && process.getuid() === 0) args.push('--no-sandbox');
  const browser = await chromium.launch({ executablePath: CHROMIUM, headless: true, args });
  return { browser, userDir };
}

async function shot(page, name) {
  const file = path.resolve(artefacts, `${name}.png`);
  await page.screenshot({ path: file, fullPage: true });
  console.log(`  screenshot: ${file}`);
  return file;
}

const state = (page) => page.evaluate(() => {
  const s = window.__imulab;
  return { frames: s.perf.frames, samples: s.perf.samples, lastT: s.perf.lastT, fps: s.perf.fps, latency: s.perf.latencyMs.slice(),
    accPoints: s.plots.acc?.w.t.length ?? 0, anglePoints: s.plots.angle?.w.t.length ?? 0, last: s.last };
});

async function pageTests(browser) {
  // The simulated board's pty is reached through a link the server is told of: the page may open
  // only the serial ports the machine lists and the paths the command line names.
  const boardLink = path.join(mkdtempSync(path.join(os.tmpdir(), 'imulab-board-')), 'board');
  const srv = await startServer(['--rate', '200', '--allow-port', boardLink]);
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 }, acceptDownloads: true });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  try {
    console.log('page loads and plots move');
    await page.goto(srv.base + '/');
    await page.waitForFunction(() => window.__imulab && window.__imulab.perf.samples > 100, null, { timeout: 15000 });
    const a = await state(page);
    const acc1 = await page.locator('#plot-acc canvas').screenshot();
    await sleep(1500);
    const b = await state(page);
    const acc2 = await page.locator('#plot-acc canvas').screenshot();
    check(b.lastT > a.lastT + 1.0, `stream time advanced ${a.lastT.toFixed(2)} → ${b.lastT.toFixed(2)} s in 1.5 s`);
    check(b.accPoints > a.accPoints, `accelerometer plot grew ${a.accPoints} → ${b.accPoints} points`);
    check(b.anglePoints > 0, 'angle plot has points');
    check(!acc1.equals(acc2), 'accelerometer plot pixels changed');
    const rate = b.last.status.rate_hz;
    check(Math.abs(rate - 200) < 10, `link status reports the board's rate (${rate} Hz, expected 200 ± 10)`);
    const shown = /(\d+) Hz/.exec(await page.textContent('#link'));
    check(shown && Math.abs(Number(shown[1]) - 200) <= 10, `link status shows the rate (${shown?.[0]})`);
    check((await page.textContent('#numbers')).includes('acc (m/s²)'), 'the numbers table is filled');
    await shot(page, 'dashboard-live');

    console.log('estimator switch and a live parameter change change the plotted angles');
    // Two copies of the same estimator agree; after a parameter change on one they differ.
    let r = await post(srv.base, '/api/estimators', { estimators: [{ name: 'madgwick', params: { beta: 0.05 } }] });
    check(r.status === 200 && r.json.estimators[0].name === 'madgwick', 'switched to madgwick (POST /api/estimators)');
    await page.waitForFunction(() => window.__imulab.last.est.length === 1 && window.__imulab.last.est[0].name === 'madgwick');
    await page.waitForSelector('#est-add');
    await page.selectOption('#est-add', 'madgwick');
    await page.click('#est-add-btn');
    await page.waitForFunction(() => window.__imulab.last.est.length === 2 && window.__imulab.last.n > 0, null, { timeout: 10000 });
    check(true, 'added a second estimator from the page');
    // Restart both together, so that they run from the same first sample on.
    r = await post(srv.base, '/api/estimators', { estimators: [{ name: 'madgwick', params: { beta: 0.05 } }, { name: 'madgwick', params: { beta: 0.05 } }] });
    const ids = r.json.estimators.map((e) => e.id);
    await page.waitForFunction((id) => window.__imulab.last.est[1]?.id === id && window.__imulab.status?.estimators?.[1]?.id === id, ids[1], { timeout: 10000 });
    await page.waitForSelector(`.estimator[data-id="${ids[1]}"]`);
    await sleep(1500);
    let f = (await state(page)).last;
    const diff = (fr) => Math.max(...fr.est[0].roll.map((v, i) => Math.abs(v - fr.est[1].roll[i])), ...fr.est[0].pitch.map((v, i) => Math.abs(v - fr.est[1].pitch[i])));
    const before = diff(f);
    // Change beta on the second one through its number field in the panel.
    const second = page.locator('.estimator').nth(1).locator('input.param-value[data-key="beta"]');
    await second.fill('0.9');
    await second.dispatchEvent('change');
    await page.waitForFunction(() => window.__imulab.status?.estimators?.[1]?.params?.beta === 0.9, null, { timeout: 5000 });
    await sleep(3000);
    f = (await state(page)).last;
    const after = diff(f);
    check(before < 1e-6, `two madgwick copies agree before the change (max |Δ| ${before.toExponential(2)}°)`);
    check(after > 0.05, `after beta 0.05 → 0.9 on one copy their angles differ (max |Δ| ${after.toFixed(3)}°)`);
    // Another estimator by name from the page's list.
    const names = await page.$$eval('.estimator select.est-name option', (o) => o.map((x) => x.value));
    const other = names.find((n) => n !== 'madgwick');
    await page.locator('.estimator').nth(0).locator('select.est-name').selectOption(other);
    await page.waitForFunction((n) => window.__imulab.last.est[0]?.name === n, other, { timeout: 5000 });
    check(true, `switched the first estimator to ${other} from the page`);
    await shot(page, 'dashboard-estimators');

    console.log('a parameter box sends only a number in range; a 0/1 flag is a checkbox');
    const getStatus = async () => (await fetch(srv.base + '/api/status')).json();
    try {  // a failure here is counted, and the tests below still run
      const estId = (await getStatus()).estimators[1].id;
      const box = () => page.locator(`.estimator[data-id="${estId}"] input.param-value[data-key="beta"]`);
      await box().waitFor();
      const held = (await getStatus()).estimators[1].params.beta;
      for (const bad of ['abc', 'NaN', '1e400', '--1', '', '25']) {
        await box().fill(bad);
        await box().dispatchEvent('change');
        await sleep(300);
        const now = (await getStatus()).estimators[1].params.beta;
        const msg = await page.locator('#message').evaluate((m) => ({ text: m.textContent, error: m.classList.contains('error') }));
        check(now === held && (await box().inputValue()) === String(held) && msg.error && msg.text.includes('beta'),
          `beta box '${bad}': nothing sent (server ${now}), the box back at ${await box().inputValue()}, "${msg.text}"`);
      }
      const slider = page.locator(`.estimator[data-id="${estId}"] input.param-slider`).first();
      const sliderBefore = Number(await slider.inputValue());
      await box().fill('0,2');
      await box().dispatchEvent('change');
      await page.waitForFunction(() => window.__imulab.status?.estimators?.[1]?.params?.beta === 0.2, null, { timeout: 5000 }).catch(() => {});
      const sliderAfter = Number(await slider.inputValue());
      check((await getStatus()).estimators[1].params.beta === 0.2, `'0,2' (a decimal comma) sets beta = 0.2, not 2`);
      check(sliderAfter !== sliderBefore, `typing moves the slider (${sliderBefore.toFixed(3)} → ${sliderAfter.toFixed(3)})`);
      const flag = page.locator(`.estimator[data-id="${estId}"] input[data-key="init_from_acc"]`);
      check((await flag.getAttribute('type')) === 'checkbox', `init_from_acc (unit 0/1) is a checkbox, not a slider (${await flag.getAttribute('type')})`);
      await flag.check();
      await page.waitForFunction(() => window.__imulab.status?.estimators?.[1]?.params?.init_from_acc === 1, null, { timeout: 5000 }).catch(() => {});
      check((await getStatus()).estimators[1].params.init_from_acc === 1, 'ticking it sets init_from_acc = 1');
    } catch (e) {
      check(false, `parameter boxes: ${String(e.message).split('\n')[0]}`);
    }

    console.log('the plots go on drawing when the angle plot is rebuilt on a slow source');
    const kept = (await getStatus()).estimators.map((e) => ({ name: e.name, params: e.params }));
    await post(srv.base, '/api/source', { kind: 'sim', rate_hz: 20 });
    const errorsBefore = errors.length;
    for (let k = 0; k < 3; k++) {
      const count = (await getStatus()).estimators.length;
      await page.selectOption('#est-add', 'mahony');
      await page.click('#est-add-btn');
      await page.waitForFunction((c) => window.__imulab.last.est.length === c + 1, count, { timeout: 10000 }).catch(() => {});
      await sleep(400);
    }
    const d0 = await page.evaluate(() => window.__imulab.perf.draws);
    await sleep(2000);
    const d1 = await page.evaluate(() => ({ draws: window.__imulab.perf.draws, errors: window.__imulab.perf.errors }));
    check(d1.draws > d0 + 10, `draws go on after three adds at 20 Hz (${d0} → ${d1.draws} in 2 s)`);
    check(errors.length === errorsBefore && d1.errors === 0, `no error in the page (${errors.slice(errorsBefore).join('; ') || 'none'}, ${d1.errors} caught)`);
    await post(srv.base, '/api/source', { kind: 'sim', rate_hz: 200 });
    await post(srv.base, '/api/estimators', { estimators: kept });
    await page.waitForFunction((n) => window.__imulab.last.est.length === n && window.__imulab.last.status.rate_hz > 150, kept.length, { timeout: 10000 });

    console.log('record → stop → download gives a CSV that imulab info accepts');
    await page.click('#rec-start');
    await page.waitForFunction(() => window.__imulab.last.status.recording.active && window.__imulab.last.status.recording.rows > 200, null, { timeout: 10000 });
    await page.click('#rec-stop');
    await page.waitForSelector('#recordings a.recording');
    const dl = page.waitForEvent('download');
    await page.locator('#recordings a.recording').first().click();
    const d = await dl;
    const csv = path.resolve(artefacts, 'recording.csv');
    await d.saveAs(csv);
    let infoOut = '';
    try { infoOut = execFileSync(bin, ['info', csv, '--json'], { encoding: 'utf8' }); } catch (e) { infoOut = ''; }
    const info = infoOut ? JSON.parse(infoOut) : null;
    check(info !== null, `imulab info accepts ${csv}`);
    if (info) {
      const n = info.samples ?? info.sample_count ?? 0;
      check(n > 200, `the recording holds ${n} samples`);
    }
    await shot(page, 'dashboard-recorded');

    console.log('calibration: hold still (gyro bias) on a resting simulated board');
    r = await post(srv.base, '/api/source', { kind: 'sim', scenario: 'static-tilt', rate_hz: 200 });
    check(r.status === 200, 'switched to the static-tilt simulated board');
    await sleep(500);
    await page.click('#cal-gyro');
    await page.waitForFunction(() => window.__imulab.last.status.calibration.startsWith('gyro bias'), null, { timeout: 10000 });
    const cal = (await state(page)).last.status.calibration;
    check(true, `applied: ${cal}`);
    await shot(page, 'dashboard-calibrated');

    console.log('guided multi-position accelerometer calibration on the simulated board (14 poses, 2× real time)');
    r = await post(srv.base, '/api/calibration/clear', {});
    r = await post(srv.base, '/api/source', { kind: 'sim', scenario: 'multi-position', rate_hz: 200, speed: 2 });
    check(r.status === 200, `switched to the multi-position board (${r.json?.source?.description})`);
    await page.click('#cal-acc-start');
    await page.waitForFunction(() => window.__calibration?.active, null, { timeout: 5000 });
    // Follow the page's progress: faces shown missing while the board turns, then all done.
    let mostMissing = 0, cov = null;
    for (const t0 = Date.now(); Date.now() - t0 < 60000;) {
      cov = await page.evaluate(() => window.__calibration);
      mostMissing = Math.max(mostMissing, await page.locator('#cal-faces .face.missing').count());
      // 12 poses before fitting: with 9 (the minimum) the 9 parameters fit exactly and the residual says nothing.
      if (cov?.enough && cov.distinct_poses >= 12) break;
      await sleep(250);
    }
    check(cov?.enough && cov.distinct_poses >= 12, `12 poses within 60 s (${cov?.message})`);
    check(mostMissing >= 3, `the page showed the missing faces while the board turned (up to ${mostMissing} of 6)`);
    check(cov.distinct_poses >= 12, `${cov.distinct_poses} distinct poses collected (≥ 12)`);
    check((await page.locator('#cal-faces .face.done').count()) === 6, 'all six faces shown done');
    await shot(page, 'dashboard-calibration-poses');
    await page.click('#cal-acc-fit');
    await page.waitForFunction(() => (window.__imulab.last?.status?.calibration ?? '').includes('accelerometer multi-position'), null, { timeout: 15000 });
    const applied = (await state(page)).last.status.calibration;
    check(true, `applied: ${applied}`);
    // The mpu6050 model's accelerometer biases are tens of mg; the fit leaves |a| = g within ~1 mg.
    // Residual: |a| − g over the poses after the fit. Each pose mean averages ≥ 1 s of 4 mg rms noise
    // (400 µg/√Hz at 200 Hz) to ~0.2 mg, so a right fit leaves well under 1 mg (the raw chip: tens of mg).
    const calSt = await (await fetch(srv.base + '/api/calibration')).json();
    check(calSt.accelerometer && calSt.accelerometer !== null, 'GET /api/calibration returns the applied calibration file');
    const rep = calSt.report?.accelerometer ?? {};  // the file's report by section, as `calibrate accel` writes it
    check(rep.residual_rms_mps2 < 9.80665e-3 && rep.raw_residual_rms_mps2 > rep.residual_rms_mps2,
      `fit residual ${(rep.residual_rms_mps2 / 9.80665 * 1000).toFixed(2)} mg rms (< 1 mg; raw ${(rep.raw_residual_rms_mps2 / 9.80665 * 1000).toFixed(1)} mg)`);
    await page.fill('#cal-name', 'browser-test');
    await page.click('#cal-save');
    await page.waitForFunction(() => [...document.querySelectorAll('#cal-load-name option')].some((o) => o.value === 'browser-test'), null, { timeout: 5000 });
    check(true, 'saved as browser-test and listed');
    r = await post(srv.base, '/api/calibration/clear', {});
    check(r.status === 200 && !r.json.calibration, 'cleared');
    await page.selectOption('#cal-load-name', 'browser-test');
    await page.click('#cal-load');
    await page.waitForFunction(() => (window.__imulab.last?.status?.calibration ?? '').includes('from browser-test'), null, { timeout: 10000 });
    check(true, 'loaded browser-test back from the page');
    await shot(page, 'dashboard-calibration-applied');

    console.log('serial source: the simulated board on a pseudo-terminal, connected from the page');
    const board = spawn(bin, ['simulate', '--pty', '--link', boardLink, '--rate', '200', '--baud', '115200', '--scenario', 'random-motion'], { stdio: ['ignore', 'pipe', 'pipe'] });
    try {
      const ptyPath = await new Promise((resolve, reject) => {
        let out = '';
        const timer = setTimeout(() => reject(new Error(`simulate --pty printed no path: ${out}`)), 10000);
        board.stdout.on('data', (d) => {
          out += d;
          const m = /pty: (\S+)/.exec(out);
          if (m) { clearTimeout(timer); resolve(m[1]); }
        });
      });
      // A pty the command line did not name is refused (another program's or user's terminal).
      const foreign = await post(srv.base, '/api/source', { kind: 'serial', port: ptyPath });
      check(foreign.status === 403 && String(foreign.json?.error).includes('--allow-port'), `a pty the command line did not name → ${foreign.status} ${foreign.json?.error}`);
      await page.fill('#port-path', boardLink);
      await page.selectOption('#baud', '115200');
      await page.click('#port-connect');
      await page.waitForFunction(() => window.__imulab.last.status.source.kind === 'serial' && window.__imulab.last.status.samples > 0, null, { timeout: 10000 });
      const s0 = (await state(page)).last.status.samples;
      await sleep(2000);
      const sp = (await state(page)).last.status;
      check(sp.source.kind === 'serial' && sp.source.description.includes(boardLink), `connected to ${sp.source.description}`);
      check(sp.samples > s0 + 300, `samples arrive over the pty (${s0} → ${sp.samples} in 2 s at 200 Hz)`);
      check(Math.abs(sp.rate_hz - 200) < 15, `the link runs at the board's rate (${sp.rate_hz} Hz, expected 200 ± 15)`);
      await shot(page, 'dashboard-serial');
      await page.click('#disconnect');
      let gone = false;
      for (let i = 0; i < 50 && !gone; i++) {
        gone = !(await (await fetch(srv.base + '/api/status')).json()).source.kind;
        if (!gone) await sleep(100);
      }
      check(gone, 'disconnected from the page');
    } finally {
      board.kill('SIGTERM');
    }
    r = await post(srv.base, '/api/source', { kind: 'serial', port: '/dev/ttyIMULAB-absent' });
    check(r.status === 404 && String(r.json?.error).includes('no such serial device'), `a port that does not exist → ${r.status} ${r.json?.error}`);

    console.log('Kalman playground');
    await page.click('button.tab[data-tab="kalman"]');
    await page.selectOption('#kf-preset', 'fig22');
    const k22 = await page.evaluate(() => window.__kalman);
    // The measurement noise variance is 5 °²: its RMS error is √5 ≈ 2.24° (±15 % for 451 samples).
    check(Math.abs(k22.rms.meas - Math.sqrt(5)) < 0.15 * Math.sqrt(5), `measurement RMS ${k22.rms.meas.toFixed(3)}° ≈ √5`);
    check(k22.rms.kf < k22.rms.meas, `the Kalman estimate (${k22.rms.kf.toFixed(3)}°) beats the raw measurement`);
    // Steady-state gain of the scalar filter: P⁻ = (Q + √(Q² + 4QR))/2, K = P⁻/(P⁻ + R).
    const Pm = (0.1 + Math.sqrt(0.01 + 4 * 0.1 * 5)) / 2;
    check(Math.abs(k22.gain - Pm / (Pm + 5)) < 1e-6, `final gain ${k22.gain.toFixed(5)} = steady state ${(Pm / (Pm + 5)).toFixed(5)}`);
    check(k22.rms.integ < k22.rms.kf, `without a gyro bias the integrated rate (${k22.rms.integ.toFixed(3)}°) beats the filter (${k22.rms.kf.toFixed(3)}°), as in the thesis' figure 22`);
    check(k22.plots.err === 4 && k22.plots.gain === 3 && Math.abs(k22.firstGain - 1000 / 1005) < 1e-9,
      `the error and gain plots are drawn (${k22.plots.err - 1} errors, K and P⁺); K starts at P₀/(P₀+R) = ${k22.firstGain.toFixed(4)}`);
    await shot(page, 'kalman-fig22');
    // A 0.2 °/s gyro bias: integrating drifts 0.2 · 45 = 9° (± 2°: three times the integrated noise's
    // √(0.1 · 45 · 0.1) = 0.67°); the filter's steady-state error is b·dt·(1 − K)/K ≈ 0.13°.
    await page.locator('#kf-bias').fill('0.2');
    const kb = await page.evaluate(() => window.__kalman);
    check(Math.abs(kb.endError.integ - 9) < 2 && Math.abs(kb.endError.kf) < 2 && kb.rms.kf < kb.rms.integ,
      `with a 0.2 °/s gyro bias the integration ends ${kb.endError.integ.toFixed(2)}° off (9 ± 2), the filter ${kb.endError.kf.toFixed(2)}° (RMS ${kb.rms.kf.toFixed(3)}° < ${kb.rms.integ.toFixed(3)}°)`);
    await shot(page, 'kalman-bias');
    for (const fig of ['fig23', 'fig24', 'fig25']) {
      await page.selectOption('#kf-preset', fig);
      await shot(page, `kalman-${fig}`);
    }
    check(errors.length === 0, `no errors in the page${errors.length ? ': ' + errors.join('; ') : ''}`);
  } finally {
    await page.close();
    await srv.stop();
  }
}

// The first line a child process prints.
function firstLine(child, what) {
  return new Promise((resolve, reject) => {
    let out = '';
    const timer = setTimeout(() => reject(new Error(`${what} printed nothing: ${out}`)), 10000);
    child.stdout.on('data', (d) => {
      out += d;
      const nl = out.indexOf('\n');
      if (nl >= 0) { clearTimeout(timer); resolve(out.slice(0, nl).trim()); }
    });
  });
}

// The plots, the estimators, the link line and the layout as a user meets them: each section is one
// defect users hit, checked through the page's controls.
async function viewTests(browser) {
  const boardLink = path.join(mkdtempSync(path.join(os.tmpdir(), 'imulab-board-')), 'board');
  const srv = await startServer(['--rate', '200', '--allow-port', boardLink, '--allow-port', `${boardLink}-sketch`]);
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 }, acceptDownloads: true });
  const errors = [], missing = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('response', (r) => { if (r.status() === 404) missing.push(r.url()); });
  const getStatus = async () => (await fetch(srv.base + '/api/status')).json();
  // A section that throws is one failure; the next sections still run.
  const section = async (what, fn) => {
    console.log(what);
    try { await fn(); } catch (e) { check(false, `${what}: ${String(e.message).split('\n')[0]}`); }
  };
  // Samples of the angle plot's series `label` kept from before time `t0` (s).
  const keptBefore = (label, t0) => page.evaluate(([l, t]) => {
    const p = window.__imulab.plots.angle;
    const j = p.u.series.findIndex((s) => s.label === l) - 1;
    if (j < 0) return 0;
    let n = 0;
    p.w.t.forEach((x, i) => { if (x < t && p.w.cols[j][i] != null) n++; });
    return n;
  }, [label, t0]);
  const board = [];
  try {
    await page.goto(srv.base + '/');
    await page.waitForFunction(() => window.__imulab && window.__imulab.perf.samples > 100, null, { timeout: 15000 });

    await section('adding, switching or removing one estimator leaves the others running', async () => {
      const r = await post(srv.base, '/api/estimators', { estimators: [{ name: 'madgwick' }, { name: 'mahony' }] });
      const [a, b] = r.json.estimators.map((e) => e.id);
      await post(srv.base, '/api/estimators/param', { id: a, key: 'beta', value: 0.3 });
      await page.waitForFunction((id) => window.__imulab.last.est[0]?.id === id && window.__imulab.last.n > 0, a, { timeout: 10000 });
      await page.waitForSelector(`.estimator[data-id="${b}"] select.est-name`);
      await sleep(1500);
      const t0 = (await state(page)).lastT;
      const label = `madgwick#${a} roll`;
      const before = await keptBefore(label, t0);
      await page.selectOption('#est-add', 'complementary');
      await page.click('#est-add-btn');
      await page.waitForFunction(() => window.__imulab.status?.estimators?.length === 3, null, { timeout: 5000 });
      await page.locator(`.estimator[data-id="${b}"] select.est-name`).selectOption('eskf');
      await page.waitForFunction(() => window.__imulab.status?.estimators?.some((e) => e.name === 'eskf'), null, { timeout: 5000 });
      const c = (await getStatus()).estimators.find((e) => e.name === 'complementary')?.id;
      await page.locator(`.estimator[data-id="${c}"] .est-head button`).click();
      await page.waitForFunction(() => window.__imulab.status?.estimators?.length === 2, null, { timeout: 5000 });
      await page.waitForFunction(() => window.__imulab.last.est.length === 2 && window.__imulab.last.n > 0, null, { timeout: 5000 });
      await sleep(300);
      const st = await getStatus();
      check(st.estimators[0].id === a && st.estimators[0].params.beta === 0.3,
        `after add, switch and remove from the page, madgwick keeps id ${a} and its tuned beta 0.3 (id ${st.estimators[0].id}, beta ${st.estimators[0].params.beta})`);
      check(st.estimators[1].name === 'eskf' && st.estimators.length === 2, `mahony was switched to eskf in its place (${st.estimators.map((e) => e.name)})`);
      const after = await keptBefore(label, t0);
      check(before > 200 && after >= before, `madgwick's plotted history stays (${before} → ${after} samples from before the changes)`);
      // Colours: two estimators and the reference are nine series, none sharing a colour.
      const colours = await page.evaluate(() => { const u = window.__imulab.plots.angle.u; return u.series.slice(1).map((s, i) => (typeof s.stroke === 'function' ? s.stroke(u, i + 1) : s.stroke)); });
      check(colours.length === 9 && new Set(colours).size === colours.length, `the angle plot's ${colours.length} series have ${new Set(colours).size} distinct colours`);
    });

    await section('a zoom holds every plot on one time range and keeps its samples; a double-click goes back live', async () => {
      await page.selectOption('#window', '2');
      await sleep(2500);
      const box = await page.locator('#plot-acc .u-over').boundingBox();
      await page.mouse.move(box.x + box.width * 0.3, box.y + box.height / 2);
      await page.mouse.down();
      await page.mouse.move(box.x + box.width * 0.6, box.y + box.height / 2, { steps: 6 });
      await page.mouse.up();
      await sleep(3500);  // longer than the 2 s window
      const z = await page.evaluate(() => Object.entries(window.__imulab.plots).map(([k, p]) => {
        const x = p.u.scales.x;
        let n = 0;
        for (const t of p.u.data[0]) if (t >= x.min && t <= x.max) n++;
        return { k, min: x.min, max: x.max, n };
      }));
      check(z.every((p) => Math.abs(p.min - z[0].min) < 1e-9 && Math.abs(p.max - z[0].max) < 1e-9),
        `every plot shows the zoomed range (${z.map((p) => `${p.k} ${p.min?.toFixed(2)}–${p.max?.toFixed(2)}`).join(', ')})`);
      check(z.every((p) => p.n >= 20), `a window later the zoomed range still holds its samples (${z.map((p) => `${p.k} ${p.n}`).join(', ')})`);
      // The held range as CSV: one row per 5 ms sample inside it, SI units in the column names.
      const dl = page.waitForEvent('download');
      await page.click('#plot-export');
      const file = path.resolve(artefacts, 'zoom-export.csv');
      await (await dl).saveAs(file);
      const rows = readFileSync(file, 'utf8').trim().split('\n');
      const head = rows[0].split(','), ts = rows.slice(1).map((r) => Number(r.split(',')[0]));
      const accZ = rows.slice(1).map((r) => Number(r.split(',')[head.indexOf('acc_z_mps2')]));
      const span = z[0].max - z[0].min;
      check(head[0] === 'time_s' && head.includes('gyr_z_radps') && head.some((h) => h.endsWith('_roll_deg')), `the export's columns: ${head.slice(0, 9).join(', ')}…`);
      check(Math.abs(ts.length - span * 200) <= 2 && ts.every((t) => t >= z[0].min && t <= z[0].max) && accZ.every(Number.isFinite),
        `the export holds ${ts.length} samples of the ${span.toFixed(3)} s range (${(span * 200).toFixed(0)} ± 2 at 200 Hz), all inside it`);
      await page.dblclick('#plot-acc .u-over');
      const t1 = (await state(page)).lastT;
      await sleep(1000);
      const xmax = await page.evaluate(() => window.__imulab.plots.acc.u.scales.x.max);
      check(xmax > t1, `after a double-click the plots follow the stream again (x max ${xmax.toFixed(2)} s > ${t1.toFixed(2)} s)`);
    });

    await section('a pause keeps the samples that arrive meanwhile; Live shows them, no straight line across', async () => {
      await page.click('#pause');
      await sleep(1500);
      const label = await page.textContent('#pause');
      await page.click('#pause');
      await sleep(600);
      const step = await page.evaluate(() => { const t = window.__imulab.plots.acc.w.t; let m = 0; for (let i = 1; i < t.length; i++) m = Math.max(m, t[i] - t[i - 1]); return m; });
      check(step < 0.05, `the largest time step in the plots after a 1.5 s pause is ${(step * 1e3).toFixed(1)} ms (5 ms at 200 Hz; < 50 ms)`);
      check(label === 'Live', `while paused the button offers Live ("${label}")`);
    });

    await section('angles that wrap at ±180° break the line, never draw a vertical one', async () => {
      const spin = path.join(srv.rec, 'spin.json');
      writeFileSync(spin, JSON.stringify({ name: 'spin', segments: [{ type: 'rotate', duration: 12, axis: [0, 0, 1], rate_dps: 90 }] }));
      execFileSync(bin, ['simulate', '--scenario', spin, '--rate', '200', '--model', 'ideal', '--out', path.join(srv.rec, 'spin.csv')]);
      await page.selectOption('#window', '10');
      const r = await post(srv.base, '/api/source', { kind: 'replay', file: 'spin.csv', speed: 1, loop: false });
      check(r.status === 200, `replaying a 90 °/s yaw spin (${r.status} ${r.json?.error ?? ''})`);
      await page.waitForFunction(() => window.__imulab.last?.status?.replay?.position_s > 6, null, { timeout: 15000 });
      const w = await page.evaluate(() => {
        const u = window.__imulab.plots.angle.u;
        let jumps = 0, hi = 0, lo = 0;
        for (let s = 1; s < u.data.length; s++) {
          const d = u.data[s];
          for (let i = 1; i < d.length; i++) {
            if (d[i] != null && d[i - 1] != null && Math.abs(d[i] - d[i - 1]) > 180) jumps++;
            if (d[i] != null && u.series[s].label.endsWith('yaw')) { hi = Math.max(hi, d[i]); lo = Math.min(lo, d[i]); }
          }
        }
        return { jumps, hi, lo };
      });
      check(w.hi > 170 && w.lo < -170, `the yaw wrapped in the window (${w.lo.toFixed(1)}…${w.hi.toFixed(1)}°)`);
      check(w.jumps === 0, `no line joins −180° and +180° (${w.jumps} such segments drawn)`);
      // The same spin unwrapped: yaw runs on through ±180°; as quaternions: unit norm; in rad and g.
      await page.selectOption('#angle-mode', 'unwrapped');
      await sleep(300);
      const unw = await page.evaluate(() => {
        const p = window.__imulab.plots.angle, j = p.labels.findIndex((l) => l.startsWith('truth') && l.endsWith('yaw'));
        const v = p.w.cols[j].filter((x) => x != null);
        let back = 0;
        for (let i = 1; i < v.length; i++) if (v[i] < v[i - 1] - 1e-9) back++;
        return { span: Math.max(...v) - Math.min(...v), back };
      });
      check(unw.span > 540 && unw.back === 0, `unwrapped, the reference yaw rises through ${unw.span.toFixed(0)}° without stepping back (${unw.back} steps back)`);
      await page.selectOption('#angle-mode', 'quat');
      await sleep(300);
      const qn = await page.evaluate(() => {
        const p = window.__imulab.plots.angle;
        let worst = 0;
        for (let g = 0; g < p.w.cols.length / 4; g++) {
          for (let i = 0; i < p.w.t.length; i++) {
            const q = [0, 1, 2, 3].map((c) => p.w.cols[4 * g + c][i]);
            if (q.some((x) => x == null)) continue;
            worst = Math.max(worst, Math.abs(Math.hypot(...q) - 1));
          }
        }
        return { worst, series: p.labels.length };
      });
      check(qn.series % 4 === 0 && qn.worst < 1e-6, `as quaternions: ${qn.series} series, |q| = 1 within ${qn.worst.toExponential(1)}`);
      await page.selectOption('#angle-mode', 'wrapped');
      await page.selectOption('#unit-acc', 'g');
      await page.selectOption('#unit-angle', 'rad');
      await sleep(400);
      const units = await page.evaluate(() => {
        const last = (p, c) => { const d = p.u.data[c + 1]; for (let i = d.length - 1; i >= 0; i--) if (d[i] != null) return d[i]; return NaN; };
        const ps = window.__imulab.plots;
        return { accZ: last(ps.acc, 2), gyrZ: last(ps.gyr, 2), accTitle: ps.acc.u.root.querySelector('.u-title').textContent, gyrTitle: ps.gyr.u.root.querySelector('.u-title').textContent };
      });
      // A level board (ideal model) reads 1 g up and the spin's 90 °/s = π/2 rad/s.
      check(Math.abs(units.accZ - 1) < 0.01 && Math.abs(units.gyrZ - Math.PI / 2) < 0.01,
        `in g and rad/s: acc z ${units.accZ.toFixed(4)} g, gyro z ${units.gyrZ.toFixed(4)} rad/s ("${units.accTitle}", "${units.gyrTitle}")`);
      await page.selectOption('#unit-acc', 'm/s²');
      await page.selectOption('#unit-angle', 'deg');
      const btn = await page.textContent('#replay-pause');
      await page.click('#replay-pause');
      await page.waitForFunction(() => window.__imulab.status?.replay?.paused === true, null, { timeout: 5000 });
      await sleep(300);
      const btn2 = await page.textContent('#replay-pause');
      check(btn === 'Pause replay' && btn2 === 'Play replay', `the replay's button says what it does ("${btn}" → "${btn2}")`);
      // The timeline: released at 3 s, the replay plays on from there and the plots start again there.
      await page.locator('#replay-seek').evaluate((el) => { el.value = '3'; el.dispatchEvent(new Event('input')); el.dispatchEvent(new Event('change')); });
      await page.waitForFunction(() => Math.abs((window.__imulab.status?.replay?.position_s ?? -1) - 3) < 0.5, null, { timeout: 5000 }).catch(() => {});
      await page.click('#replay-pause');
      await sleep(1000);
      const sk = await page.evaluate(() => ({ pos: window.__imulab.status.replay.position_s, t0: window.__imulab.plots.acc.w.t[0] }));
      check(sk.pos > 3 && sk.pos < 5.5 && sk.t0 >= 2.99 && sk.t0 < 3.5, `seeking to 3 s on the timeline: the replay is at ${sk.pos.toFixed(2)} s a second later, the plots start at ${sk.t0?.toFixed(3)} s`);
    });

    await section('the plots draw fewer points than samples, yet a one-sample spike shows and a gap breaks the line', async () => {
      // A level board at 200 Hz for 11 s (2200 samples: more than 2 per pixel column, so the plots
      // decimate): one sample at 5 s reads acc x = 30 m/s² (the others 0), and 7.0–7.3 s are missing.
      const still = path.join(srv.rec, 'still.json');
      writeFileSync(still, JSON.stringify({ name: 'still', segments: [{ type: 'hold', duration: 11 }] }));
      const csv = path.join(srv.rec, 'spike.csv');
      execFileSync(bin, ['simulate', '--scenario', still, '--rate', '200', '--model', 'ideal', '--out', csv]);
      const lines = readFileSync(csv, 'utf8').split('\n');
      const h = lines.findIndex((l) => l.startsWith('time_s'));
      const cols = lines[h].split(','), it = cols.indexOf('time_s'), ia = cols.indexOf('acc_x_mps2');
      const out = lines.slice(0, h + 1);
      let spikeT = NaN;
      for (const l of lines.slice(h + 1)) {
        if (!l) continue;
        const c = l.split(','), t = Number(c[it]);
        if (t > 7.0 && t < 7.3) continue;  // the gap
        if (Number.isNaN(spikeT) && t >= 5.0) { spikeT = t; c[ia] = '30'; }
        out.push(c.join(','));
      }
      writeFileSync(csv, out.join('\n') + '\n');
      await page.selectOption('#window', '10');
      await page.selectOption('#unit-acc', 'm/s²');
      const r = await post(srv.base, '/api/source', { kind: 'replay', file: 'spike.csv', speed: 4, loop: false });
      check(r.status === 200, `replaying a level board with a spike and a gap at 4× (${r.status} ${r.json?.error ?? ''})`);
      await page.waitForFunction(() => window.__imulab.plots.acc.w.t.at(-1) > 10.9, null, { timeout: 15000 });
      await sleep(300);
      const v = await page.evaluate(([ts]) => {
        const p = window.__imulab.plots.acc, u = p.u, t = u.data[0], x = u.data[1];
        let max = -Infinity, nullInGap = false, inGap = 0;
        for (let i = 0; i < t.length; i++) {
          if (x[i] != null) max = Math.max(max, x[i]);
          if (t[i] > 7.0 && t[i] < 7.3) { if (x[i] == null) nullInGap = true; else inGap++; }
        }
        // The canvas itself: the acc x colour (#d62728, or its antialiased edge) near the spike's
        // column between 15 and 25 m/s², where no other sample reaches.
        const ctx = u.ctx, dpr = devicePixelRatio;
        const cx = Math.round(u.valToPos(ts, 'x', true)), y0 = Math.round(u.valToPos(25, 'y', true)), y1 = Math.round(u.valToPos(15, 'y', true));
        const img = ctx.getImageData(cx - 3 * dpr, y0, 6 * dpr + 1, Math.max(1, y1 - y0)).data;
        let red = 0;
        for (let i = 0; i < img.length; i += 4) if (img[i + 3] > 60 && img[i] - img[i + 1] > 30 && img[i] - img[i + 2] > 30) red++;
        return { drawn: t.length, samples: p.w.t.length, max, yMax: u.scales.y.max, nullInGap, inGap, red };
      }, [spikeT]);
      check(v.drawn < v.samples / 2, `the accelerometer plot draws ${v.drawn} points for ${v.samples} samples`);
      check(v.max === 30 && v.yMax >= 30, `the one-sample spike of 30 m/s² at ${spikeT} s is among them (max ${v.max}, y axis to ${v.yMax?.toFixed(1)})`);
      check(v.red >= 5, `and on the canvas: ${v.red} pixels of its colour between 15 and 25 m/s² at its time (≥ 5)`);
      check(v.nullInGap && v.inGap === 0, `the 0.3 s gap breaks the line (a break inside it: ${v.nullInGap}, points inside it: ${v.inGap})`);
    });

    await section('a silent port says "no data", not a healthy 0 Hz, and leaves no old plots on screen', async () => {
      const py = spawn('python3', ['-c', 'import os, pty, time\nm, s = pty.openpty()\nprint(os.ttyname(s), flush=True)\ntime.sleep(120)'], { stdio: ['ignore', 'pipe', 'inherit'] });
      board.push(py);
      symlinkSync(await firstLine(py, 'the silent pty'), boardLink);
      const r = await post(srv.base, '/api/source', { kind: 'serial', port: boardLink });
      check(r.status === 200, `connected to a port that sends nothing (${r.status} ${r.json?.error ?? ''})`);
      await sleep(3500);
      const link = await page.locator('#link').evaluate((e) => ({ text: e.textContent, bad: e.classList.contains('bad') }));
      check(/no data for [3-9] s/.test(link.text) && link.bad, `the link line: "${link.text}" (marked bad: ${link.bad})`);
      const plots = await page.evaluate(() => ({ points: window.__imulab.plots.acc.w.t.length, stale: document.getElementById('plot-grid')?.classList.contains('stale') }));
      check(plots.points === 0 && plots.stale, `the replay's plots are gone (${plots.points} points) and the plots are marked stale (${plots.stale})`);
      await shot(page, 'dashboard-no-data');
      py.kill('SIGTERM');
      rmSync(boardLink, { force: true });
    });

    await section('a board that drops says "board lost, reconnecting" without its old rate', async () => {
      const sim = spawn(bin, ['simulate', '--pty', '--link', boardLink, '--rate', '200', '--scenario', 'random-motion'], { stdio: ['ignore', 'pipe', 'pipe'] });
      board.push(sim);
      await firstLine(sim, 'simulate --pty');
      await post(srv.base, '/api/source', { kind: 'serial', port: boardLink });
      await page.waitForFunction(() => window.__imulab.last.status.source.kind === 'serial' && window.__imulab.last.status.rate_hz > 150, null, { timeout: 10000 });
      // The device panel: the board's own device info (its firmware, ranges and rate) and the link.
      await page.waitForFunction(() => document.getElementById('device-table')?.textContent.includes('firmware'), null, { timeout: 6000 }).catch(() => {});
      const dev = await page.evaluate(() => Object.fromEntries([...document.querySelectorAll('#device-table tr')].map((r) => [r.cells[0].textContent, r.cells[1].textContent])));
      check(dev.firmware && dev.rate === '200 Hz' && dev['accelerometer range'] === '±2 g' && dev['gyroscope range'] === '±250 °/s' && dev.port === boardLink,
        `the device panel: firmware ${dev.firmware}, board ${dev.board}, rate ${dev.rate}, ${dev['accelerometer range']}, ${dev['gyroscope range']}, port ${dev.port}`);
      const truth = await page.evaluate(() => window.__imulab.board3d.truthShown);
      check(truth === false, `a board without a reference shows no reference wireframe in the 3-D view (${truth})`);
      sim.kill('SIGKILL');
      await sleep(2500);
      const link = await page.textContent('#link');
      check(link.includes('board lost, reconnecting') && !/\b(1\d\d|200) Hz/.test(link), `the link line: "${link}"`);
    });

    await section('the serial console: a binary board\'s frames and commands, a sketch\'s lines in the dialect chosen in the page', async () => {
      const sim = spawn(bin, ['simulate', '--pty', '--link', boardLink, '--rate', '200', '--scenario', 'random-motion'], { stdio: ['ignore', 'pipe', 'pipe'] });
      board.push(sim);
      await firstLine(sim, 'simulate --pty');
      await post(srv.base, '/api/source', { kind: 'serial', port: boardLink });
      await page.waitForFunction(() => window.__imulab.last.status.source.kind === 'serial' && window.__imulab.last.status.rate_hz > 150, null, { timeout: 10000 });
      await page.check('#console-open');
      // Polled from here (not on the page's animation frames, which a loaded machine slows down).
      const consoleHas = async (re, what, timeout = 5000) => {
        let text = '';
        for (const t0 = Date.now(); Date.now() - t0 < timeout; await sleep(200)) {
          text = await page.evaluate(() => window.__imulab.console.text);
          if (re.test(text)) return true;
        }
        check(false, `the console shows ${what} (it ends: ${JSON.stringify(text.slice(-300))})`);
        return false;
      };
      // The board's status frame, once a second; raw samples only when asked for.
      if (await consoleHas(/status #\d+: flags 0x[0-9a-f]{2}, I2C errors \d+/, "the board's status frame")) check(true, 'the console shows the board\'s status frames');
      check(!/raw #/.test(await page.evaluate(() => window.__imulab.console.text)), 'the raw sample frames stay out of it until asked for');
      await page.check('#console-samples');
      if (await consoleHas(/raw #\d+ t \d+ µs {2}acc -?\d+ -?\d+ -?\d+/, 'the raw sample frames')) check(true, 'asked for, the raw sample frames show with their words');
      await page.uncheck('#console-samples');
      // A command typed in the console: sent, acknowledged, and the device info it asks for.
      await page.fill('#console-line', 'rate 100');
      await page.click('#console-send');
      if (await consoleHas(/> rate 100[\s\S]*ack of command #\d+ \(rate\): ok[\s\S]*info #\d+: .*100\.000 Hz/, "'rate 100', its ack and the device info at 100 Hz"))
        check(true, 'a command typed in the console is sent, acknowledged, and the board answers with its device info at the new rate');
      await page.waitForFunction(() => Math.abs(window.__imulab.last.status.rate_hz - 100) < 15, null, { timeout: 5000 }).catch(() => {});
      const hz = await page.evaluate(() => window.__imulab.last.status.rate_hz);
      check(Math.abs(hz - 100) < 15, `the board streams at the rate set from the console: ${hz.toFixed(1)} Hz`);
      await page.fill('#console-line', 'rate fast');
      await page.click('#console-send');
      await page.waitForFunction(() => /whole number of Hz/.test(document.getElementById('message').textContent), null, { timeout: 3000 }).catch(() => {});
      const msg = await page.textContent('#message');
      check(/400: .*rate 'fast': expected a whole number of Hz/.test(msg), `a line that is no command is refused, saying what is accepted: "${msg}"`);
      await shot(page, 'dashboard-console-binary');
      sim.kill('SIGTERM');
      rmSync(boardLink, { force: true });

      // A sketch that prints I2Cdev's raw lines at ±4 g and ±500 °/s, a banner now and then, and answers
      // what it is sent: chosen in the page as dialect i2cdev with those ranges, 8192 LSB is 1 g and
      // 131 LSB is 2 °/s (the datasheet's 8192 LSB/g and 65.5 LSB/(°/s)).
      const sketch = [
        'import os, pty, select, time',
        'm, s = pty.openpty()',
        'import tty; tty.setraw(s)',
        'print(os.ttyname(s), flush=True)',
        'got = b""; k = 0; t0 = time.time()',
        'while time.time() - t0 < 120:',
        '    if k % 50 == 0: os.write(m, b"MPU6050 connection successful\\r\\n")',
        '    os.write(m, b"a/g:\\t8192\\t0\\t0\\t0\\t0\\t131\\r\\n"); k += 1',
        '    r, _, _ = select.select([m], [], [], 0.02)',
        '    if r:',
        '        got += os.read(m, 256)',
        '        while b"\\n" in got:',
        '            line, got = got.split(b"\\n", 1); os.write(m, b"got " + line.strip() + b"\\r\\n")',
      ].join('\n');
      const py = spawn('python3', ['-c', sketch], { stdio: ['ignore', 'pipe', 'inherit'] });
      board.push(py);
      // At a path of its own: the binary board's source, still attached, reopens the board's path.
      const sketchLink = `${boardLink}-sketch`;
      symlinkSync(await firstLine(py, 'the text sketch pty'), sketchLink);
      await page.click('#serial-text summary');
      await page.selectOption('#link-mode', 'text');
      await page.selectOption('#text-dialect', 'i2cdev');
      await page.selectOption('#text-acc-range', '4');
      await page.selectOption('#text-gyr-range', '500');
      await page.fill('#port-path', sketchLink);
      await page.click('#port-connect');
      await page.waitForFunction(() => window.__imulab.last.status.source.kind === 'serial' && window.__imulab.last.n > 0 && window.__imulab.last.status.samples > 20, null, { timeout: 10000 });
      const v = await page.waitForFunction(() => { const f = window.__imulab.last; return f.n > 0 && { ax: f.acc[0][f.n - 1], gz: f.gyr[2][f.n - 1] }; }, null, { timeout: 5000 }).then((h) => h.jsonValue());
      check(Math.abs(v.ax - 9.80665) < 1e-3 && Math.abs(v.gz - (2 * Math.PI) / 180) < 1e-4,
        `the sketch's raw words read at the ranges chosen in the page: acc x ${v.ax.toFixed(4)} m/s² (1 g), gyro z ${(v.gz * 180 / Math.PI).toFixed(3)} °/s (2)`);
      if (await consoleHas(/< a\/g:\\x098192\\x090\\x090\\x090\\x090\\x09131/, "the sketch's lines (tabs as \\x09)", 5000) && await consoleHas(/· MPU6050 connection successful/, 'the banner, marked as no sample'))
        check(true, "the console shows the sketch's lines as they came, the banner marked as no sample");
      await page.fill('#console-line', 'hello board');
      await page.click('#console-send');
      if (await consoleHas(/> hello board[\s\S]*got hello board/, "the line sent and the sketch's answer"))
        check(true, 'a line typed in the console reaches the sketch (it answers "got hello board")');
      await shot(page, 'dashboard-console-text');
      const consolePicture = path.resolve(artefacts, 'panel-console.png');
      await page.locator('#console-panel').screenshot({ path: consolePicture });
      console.log(`  screenshot: ${consolePicture}`);
      await page.uncheck('#console-open');
      py.kill('SIGTERM');
      rmSync(sketchLink, { force: true });
    });

    await section('the spectrum reads the simulated chip\'s noise density; the page keeps its settings across a reload', async () => {
      // The mpu6050 model's white noise: 0.005 °/s/√Hz and 400 µg/√Hz (datasheet, one-sided), on a board
      // at rest, 200 Hz (its low-pass filter is off: 256 Hz is above the Nyquist rate), 4× real time.
      // The scenario's 10 s are 2000 samples in 15 Welch segments: the median over the 39 bins of
      // 10–40 Hz is within ~3 % (one standard deviation) of the density; ±15 % allowed.
      await page.check('#spectrum-open');
      await page.selectOption('#spectrum-channel', 'gyr x');
      await post(srv.base, '/api/source', { kind: 'sim', scenario: 'static-tilt', rate_hz: 200, speed: 4 });
      await page.waitForFunction(() => window.__imulab.last.status.source.description.includes('static-tilt'), null, { timeout: 5000 });
      // Until the scenario ends (a loaded machine can make the paced board drop a backlog: a gap, after
      // which the spectrum starts again with fewer samples; 1000 still give ±5 %).
      await page.waitForFunction(() => window.__imulab.spectrum.samples >= 1990 || !window.__imulab.last.status.source.running, null, { timeout: 15000 });
      await sleep(700);
      const g = await page.evaluate(() => window.__imulab.spectrum);
      check(g.samples >= 1000 && Math.abs(g.density / 0.005 - 1) < 0.15, `gyro x noise density ${g.density.toPrecision(3)} ${g.unit} at ${g.fs.toFixed(1)} Hz from ${g.samples} samples (model 0.005, ±15 %)`);
      await page.selectOption('#spectrum-channel', 'acc x');
      await sleep(800);
      const a = await page.evaluate(() => window.__imulab.spectrum);
      const ug = (a.density / 9.80665) * 1e6;
      check(Math.abs(ug / 400 - 1) < 0.15, `accelerometer x noise density ${ug.toFixed(0)} µg/√Hz (model 400, ±15 %)`);
      check(Math.abs(a.fs - 200) < 2, `the spectrum's rate from the sample times: ${a.fs.toFixed(2)} Hz`);
      await shot(page, 'dashboard-spectrum');
      await page.selectOption('#window', '5');
      await post(srv.base, '/api/source', { kind: 'sim', rate_hz: 200 });
      await page.reload();
      await page.waitForFunction(() => window.__imulab && window.__imulab.perf.samples > 10, null, { timeout: 15000 });
      const kept = await page.evaluate(() => ({ open: document.getElementById('spectrum-open').checked,
        channel: document.getElementById('spectrum-channel').value, window: document.getElementById('window').value }));
      check(kept.open && kept.channel === 'acc x' && kept.window === '5', `after a reload the spectrum is open on acc x and the window is 5 s (${JSON.stringify(kept)})`);
      await page.uncheck('#spectrum-open');
      await page.selectOption('#window', '10');
    });

    await section('a plot composed of the channels the user picks, kept across a reload', async () => {
      await post(srv.base, '/api/estimators', { estimators: [{ name: 'eskf' }] });
      await post(srv.base, '/api/source', { kind: 'sim', scenario: 'random-motion', rate_hz: 200 });
      await page.waitForFunction(() => window.__imulab.last.status.source.description.includes('random-motion') && window.__imulab.last.est.length === 1 && window.__imulab.last.n > 0, null, { timeout: 5000 });
      const est = await page.evaluate(() => { const e = window.__imulab.last.est[0]; return `${e.name}#${e.id}`; });
      await page.click('#plot-add');
      const box = page.locator('.plot.composed').last();
      const offered = await box.locator('.composed-list input').evaluateAll((xs) => xs.map((x) => x.value));
      check(['acc z', 'gyr z', 'temperature', `${est} yaw`, `${est} gyro bias z`, `${est} rest`].every((c) => offered.includes(c)),
        `the new plot offers every channel of the stream (${offered.length}: ${offered.slice(0, 8).join(', ')}, …)`);
      for (const c of ['gyr z', `${est} gyro bias z`, 'acc z']) await box.locator(`.composed-list input[value="${c}"]`).check();
      await sleep(1500);
      const r = await page.evaluate(() => {
        const ps = window.__imulab.plots;
        const key = window.__imulab.composed.at(-1).key;
        const c = ps[key], g = ps.gyr, a = ps.acc;
        // The same sample on both plots: the composed plot's last time, found on the gyroscope's.
        const i = c.w.t.length - 1, t = c.w.t[i];
        const gi = g.w.t.lastIndexOf(t), ai = a.w.t.lastIndexOf(t);
        return { n: c.w.t.length, gz: c.w.cols[0][i], gzRef: g.w.cols[2][gi] * 180 / Math.PI, az: c.w.cols[2][i], azRef: a.w.cols[2][ai],
          bias: c.w.cols[1][i], axes: c.u.axes.length, labels: c.labels };
      });
      check(r.n > 100 && Math.abs(r.gz - r.gzRef) < 1e-9 && Math.abs(r.az - r.azRef) < 1e-12 && Number.isFinite(r.bias),
        `the composed plot holds ${r.n} samples of ${r.labels.join(', ')}: gyr z ${r.gz?.toFixed(4)} °/s as the gyroscope plot's, acc z ${r.az?.toFixed(4)} m/s² as the accelerometer's, the bias ${r.bias?.toFixed(4)} °/s`);
      check(r.axes === 3, `one y axis per unit (°/s and m/s²) beside the time axis: ${r.axes} axes`);
      await page.reload();
      await page.waitForFunction(() => window.__imulab && window.__imulab.perf.samples > 10, null, { timeout: 15000 });
      const back = await page.evaluate(() => window.__imulab.composed.map((c) => c.channels));
      check(back.length === 1 && back[0].join('|') === ['gyr z', `${est} gyro bias z`, 'acc z'].join('|'), `after a reload the composed plot is back with its channels (${JSON.stringify(back)})`);
      await shot(page, 'dashboard-composed');
      const composedPicture = path.resolve(artefacts, 'panel-composed.png');
      await page.locator('.plot.composed').last().screenshot({ path: composedPicture });
      console.log(`  screenshot: ${composedPicture}`);
      await page.locator('.plot.composed .composed-remove').click();
      const gone = await page.evaluate(() => ({ n: window.__imulab.composed.length, dom: document.querySelectorAll('.plot.composed').length, stored: JSON.parse(localStorage.getItem('imulab.prefs')).composed }));
      check(gone.n === 0 && gone.dom === 0, `removed: ${gone.n} composed plots, ${gone.dom} on the page`);
    });

    await section('the estimators\' diagnostics live: the bias estimate, the rest flag, the counters', async () => {
      // eskf with a rest threshold above the simulated chip's gyro offset (up to 20 °/s by the
      // datasheet), beside madgwick, which keeps no bias, on a resting board at 4×.
      await post(srv.base, '/api/estimators', { estimators: [{ name: 'eskf', params: { rest_th_gyr: 0.6 } }, { name: 'madgwick' }] });
      await page.check('#diag-open');
      await post(srv.base, '/api/source', { kind: 'sim', scenario: 'static-tilt', rate_hz: 200, speed: 4 });
      await page.waitForFunction(() => window.__imulab.last.status.source.description.includes('static-tilt'), null, { timeout: 5000 });
      await page.waitForFunction(() => !window.__imulab.last.status.source.running || window.__imulab.last.status.samples >= 1990, null, { timeout: 10000 });
      await sleep(500);
      const d = await page.evaluate(() => {
        const g = window.__imulab.plots.gyr.w;
        const n = g.t.length, from = Math.max(0, n - 400);
        const mean = g.cols.map((c) => { let s = 0, k = 0; for (let i = from; i < n; i++) if (c[i] != null) { s += c[i]; k++; } return (s / k) * 180 / Math.PI; });
        const l = window.__imulab.diag.latest;
        const e = Object.entries(l).find(([k]) => k.startsWith('eskf'))?.[1], m = Object.entries(l).find(([k]) => k.startsWith('madgwick'))?.[1];
        return { mean, eskf: e, madgwick: m, counters: document.getElementById('diag-counters').textContent, series: window.__imulab.diag.labels.length };
      });
      const err = Math.hypot(...d.eskf.bias_dps.map((b, i) => b - d.mean[i])), size = Math.hypot(...d.mean);
      check(d.series === 10 && d.eskf.rest === 1 && d.madgwick.bias_dps.every((b) => b === 0),
        `10 series; eskf at rest (${d.eskf.rest}); madgwick keeps no bias (${d.madgwick.bias_dps.join(', ')})`);
      check(err < 0.3 * size, `eskf's bias estimate (${d.eskf.bias_dps.map((b) => b.toFixed(3)).join(', ')}) °/s against the resting gyro's mean (${d.mean.map((b) => b.toFixed(3)).join(', ')}) °/s: off by ${err.toFixed(3)} °/s (< 30 % of ${size.toFixed(3)})`);
      check(/eskf#\d+: bias .* °\/s, at rest · \d+ samples, skipped 0 NaN, 0 gaps, 0 impossible/.test(d.counters), `the counters: "${d.counters.slice(0, 160)}…"`);
      const cs = [d.eskf.counters, d.madgwick.counters];
      check(cs.every((c) => c && c.samples > 1000 && c.acc_rejected <= c.samples && c.skipped_range === 0),
        `each estimator's counters add up: ${cs.map((c) => JSON.stringify(c)).join(' ')}`);
      await page.uncheck('#diag-open');
    });

    await section('the source panel shows the running board\'s rate; a simulated board runs faster than real time', async () => {
      await post(srv.base, '/api/source', { kind: 'sim', rate_hz: 50 });
      await sleep(500);
      check((await page.inputValue('#sim-rate')) === '50', `a board started at 50 Hz elsewhere: the rate box reads ${await page.inputValue('#sim-rate')}`);
      await page.fill('#sim-rate', '100');
      await page.selectOption('#sim-speed', '4');
      await page.click('#sim-start');
      await page.waitForFunction(() => window.__imulab.last.status.source.nominal_rate_hz === 100, null, { timeout: 5000 });
      await sleep(2500);
      const st = await getStatus();
      // 100 samples per simulated second at 4 simulated seconds per second.
      check(Math.abs(st.rate_hz - 400) < 40, `a 100 Hz board at 4×: ${st.rate_hz.toFixed(0)} samples/s (400 ± 40)`);
    });

    await section('the layout: nothing off-screen at a laptop\'s, a desktop\'s and a phone\'s size', async () => {
      await post(srv.base, '/api/source', { kind: 'sim', rate_hz: 200 });
      for (const [w, h] of [[1920, 1080], [1400, 1000], [1280, 720], [390, 844]]) {
        await page.setViewportSize({ width: w, height: h });
        await sleep(1200);
        const box = page.locator('.estimator').first().locator('input.param-value').first();
        await box.scrollIntoViewIfNeeded();
        await box.fill('abc');
        await box.dispatchEvent('change');
        await sleep(300);
        const m = await page.evaluate(() => {
          const r = (el) => el.getBoundingClientRect();
          const msg = r(document.getElementById('message'));
          return { sw: document.documentElement.scrollWidth, sh: document.documentElement.scrollHeight,
            plotW: Math.min(...[...document.querySelectorAll('.plot')].map((p) => r(p).width)),
            msgIn: msg.height > 0 && msg.top >= 0 && msg.bottom <= innerHeight && msg.left >= 0 && msg.right <= innerWidth,
            headerTop: r(document.querySelector('header')).top };
        });
        check(m.sw <= w, `${w}×${h}: the page is ${m.sw} px wide (≤ ${w})`);
        if (w >= 1000) check(m.sh <= h && m.headerTop === 0, `${w}×${h}: the page itself does not scroll (${m.sh} px tall), the header stays on top`);
        check(m.plotW >= Math.min(400, w - 60), `${w}×${h}: the narrowest plot is ${Math.round(m.plotW)} px wide`);
        check(m.msgIn, `${w}×${h}: the message about the refused value is on screen`);
        const file = path.resolve(artefacts, `dashboard-${w}x${h}.png`);
        await page.screenshot({ path: file });
        console.log(`  screenshot: ${file}`);
      }
      await page.setViewportSize({ width: 1400, height: 1000 });
    });

    await section('a picture of each panel (docs/images/ holds a copy)', async () => {
      await post(srv.base, '/api/source', { kind: 'sim', rate_hz: 200 });
      await post(srv.base, '/api/estimators', { estimators: [{ name: 'eskf' }, { name: 'madgwick' }] });
      await page.check('#spectrum-open');
      await page.check('#diag-open');
      await page.selectOption('#spectrum-channel', 'gyr z');
      await sleep(4000);
      const panels = [['link', '#link'], ['plots', '#plot-grid'], ['toolbar', '.toolbar'], ['spectrum', '#spectrum-panel'], ['diagnostics', '#diag-panel'],
        ['numbers', '#numbers'], ['view3d', '#view3d-box'], ['source', '#source-panel'], ['device', '#device-panel'],
        ['estimators', '#estimator-panel'], ['recording', '#record-panel'], ['calibration', '#cal-panel']];
      for (const [name, sel] of panels) {
        const el = page.locator(sel).first();
        await el.scrollIntoViewIfNeeded();
        const file = path.resolve(artefacts, `panel-${name}.png`);
        await el.screenshot({ path: file });
        console.log(`  screenshot: ${file}`);
      }
      await page.uncheck('#spectrum-open');
      await page.uncheck('#diag-open');
      await page.click('button.tab[data-tab="kalman"]');
      await page.selectOption('#kf-preset', 'fig22');
      await page.locator('#kalman section').screenshot({ path: path.resolve(artefacts, 'panel-kalman.png') });
      console.log(`  screenshot: ${path.resolve(artefacts, 'panel-kalman.png')}`);
      await page.click('button.tab[data-tab="live"]');
      check(true, `${panels.length + 1} panels pictured`);
    });

    check(missing.length === 0, `no request of the page got a 404 (${missing.join(', ') || 'none'})`);
    const icon = await fetch(srv.base + '/favicon.ico');
    check(icon.status === 200 && (icon.headers.get('content-type') ?? '').startsWith('image/'), `GET /favicon.ico → ${icon.status} ${icon.headers.get('content-type')}`);
    check(errors.length === 0, `no errors in the page${errors.length ? ': ' + errors.join('; ') : ''}`);
  } finally {
    for (const b of board) b.kill('SIGKILL');
    await page.close();
    await srv.stop();
  }
}

async function badRequests() {
  console.log('bad requests get 400 with a message');
  const srv = await startServer();
  try {
    const cases = [
      ['/api/source', '{"kind":', 'application/json', 'not valid JSON'],
      ['/api/source', '[1,2]', 'application/json', 'JSON object'],
      ['/api/source', { kind: 'bogus' }, 'application/json', "'kind'"],
      ['/api/source', { kind: 'sim', rate_hz: -5 }, 'application/json', 'rate_hz'],
      ['/api/source', { kind: 'sim', rate_hz: 'fast' }, 'application/json', 'number'],
      ['/api/source', { kind: 'replay', file: '../../etc/passwd' }, 'application/json', 'not a recording name'],
      ['/api/source', { kind: 'sim', extra: 1 }, 'application/json', "unknown field 'extra'"],
      ['/api/estimators', { estimators: [{ name: 'no-such-filter' }] }, 'application/json', 'no-such-filter'],
      ['/api/estimators', { estimators: [] }, 'application/json', 'at least one'],
      ['/api/estimators/param', { id: 1, key: 'nope', value: 1 }, 'application/json', 'nope'],
      ['/api/estimators/param', { id: 1, key: 'beta', value: 'x' }, 'application/json', 'value'],
      ['/api/estimators/add', { name: 'no-such-filter' }, 'application/json', 'no-such-filter'],
      ['/api/estimators/switch', { id: 1, name: 'madgwick', extra: 1 }, 'application/json', "unknown field 'extra'"],
      ['/api/estimators/remove', { id: 999 }, 'application/json', 'no running estimator has id 999'],
      ['/api/estimators/remove', { id: 1 }, 'application/json', 'at least one'],
      ['/api/recording/start', { name: '../evil' }, 'application/json', 'not a valid recording name'],
      ['/api/calibration/gyro-bias', { seconds: 1e9 }, 'application/json', 'seconds'],
      ['/api/replay', { speed: 0 }, 'application/json', 'speed'],
      ['/api/source', { kind: 'serial', port: '/etc/passwd' }, 'application/json', 'device path under /dev/'],
      ['/api/source', { kind: 'serial', port: '/dev/../etc/passwd' }, 'application/json', 'device path under /dev/'],
      ['/api/source', { kind: 'serial', port: '/dev/null', baud: 12345 }, 'application/json', "'baud'"],
      ['/api/source', { kind: 'serial', port: '/dev/null', mode: 'morse' }, 'application/json', "'mode'"],
      ['/api/source', { kind: 'sim', speed: 1e6 }, 'application/json', 'speed'],
      ['/api/calibration/save', { name: '../../etc/x' }, 'application/json', 'not a valid calibration name'],
      ['/api/calibration/load', { name: 'a/b' }, 'application/json', 'not a valid calibration name'],
      ['/api/calibration/accel/fit', { method: 'guess' }, 'application/json', "'method'"],
    ];
    for (const [p, body, type, needle] of cases) {
      const r = await post(srv.base, p, body, type);
      check(r.status === 400 && r.json && String(r.json.error).includes(needle),
        `POST ${p} ${typeof body === 'string' ? body : JSON.stringify(body)} → ${r.status} ${r.json?.error ?? ''}`);
    }
    let r = await fetch(srv.base + '/api/stream?rate=1000');
    check(r.status === 400, `GET /api/stream?rate=1000 → ${r.status}`);
    r = await fetch(srv.base + '/api/recordings/..%2F..%2Fetc%2Fpasswd');
    check(r.status === 400 || r.status === 404, `GET /api/recordings/../../etc/passwd → ${r.status}`);
    r = await fetch(srv.base + '/../../etc/passwd');
    check(r.status === 404, `GET /../../etc/passwd → ${r.status} (only the page's own files are served)`);
    const u = new URL(srv.base);
    const hostStatus = await new Promise((resolve) => {
      http.get({ host: u.hostname, port: u.port, path: '/api/status', headers: { Host: 'evil.example:8080' } }, (res) => { res.resume(); resolve(res.statusCode); })
        .on('error', () => resolve(0));
    });
    check(hostStatus === 400, `a foreign Host header (DNS rebinding) → ${hostStatus}`);
  } finally {
    await srv.stop();
  }
}

// 50 stream clients, one of which never reads: the pipeline keeps its rate and records every sample.
async function stalledClients() {
  console.log('50 stream clients, one stalled, at 1 kHz');
  const srv = await startServer(['--rate', '1000']);
  const url = new URL(srv.base + '/api/stream');
  const sockets = [];
  const counts = new Array(50).fill(0);
  try {
    for (let i = 0; i < 50; i++) {
      const req = http.get({ host: url.hostname, port: url.port, path: '/api/stream' }, (res) => {
        if (i === 0) { res.pause(); res.socket.pause(); return; }  // stalled: never reads
        res.on('data', (d) => { counts[i] += d.length; });
      });
      req.on('error', () => {});
      sockets.push(req);
    }
    await sleep(1000);
    let r = await post(srv.base, '/api/recording/start', { name: 'stall-test' });
    check(r.status === 200, 'recording started');
    await sleep(12000);
    const st = await (await fetch(srv.base + '/api/status')).json();
    r = await post(srv.base, '/api/recording/stop', {});
    check(st.stream.clients === 49, `${st.stream.clients} stream clients left: the stalled one was cut off once its socket stayed full`);
    check(Math.abs(st.rate_hz - 1000) < 30, `pipeline rate ${st.rate_hz.toFixed(1)} Hz with a stalled client (1000 ± 30)`);
    const readers = counts.slice(1).filter((c) => c > 0).length;
    check(readers === 49, `${readers} of 49 reading clients received data`);
    const csv = path.join(srv.rec, 'stall-test.csv');
    const info = JSON.parse(execFileSync(bin, ['info', csv, '--json'], { encoding: 'utf8' }));
    const text = readFileSync(csv, 'utf8');
    writeFileSync(path.resolve(artefacts, 'stall-test-info.json'), JSON.stringify(info, null, 2));
    const rows = text.split('\n').filter((l) => l && !l.startsWith('#')).slice(1);
    const seq = rows.map((l) => Number(l.split(',')[1]));
    let gaps = 0;
    for (let i = 1; i < seq.length; i++) if (seq[i] !== seq[i - 1] + 1) gaps++;
    check(rows.length > 11500, `${rows.length} rows recorded in ~12 s at 1 kHz`);
    check(gaps === 0, `no sequence gaps in the recording (${gaps})`);
  } finally {
    for (const s of sockets) s.destroy();
    await srv.stop();
  }
}

// CPU time (ms) of the page's renderer main thread per plot draw over `ms`, from a Chromium trace:
// all its tasks, the animation frames' callbacks (the panels' draws), style and layout.
async function mainThreadCost(page, ms) {
  const cdp = await page.context().newCDPSession(page);
  const events = [];
  cdp.on('Tracing.dataCollected', (d) => events.push(...d.value));
  const done = new Promise((r) => cdp.once('Tracing.tracingComplete', r));
  // The draws counted between two marks the page puts in the trace (console.timeStamp), and the tasks
  // that started between the marks.
  const mark = (name) => page.evaluate((n) => { console.timeStamp(n); return window.__imulab.perf.draws; }, name);
  await cdp.send('Tracing.start', { traceConfig: { includedCategories: ['toplevel', 'devtools.timeline'] }, transferMode: 'ReportEvents' });
  const d0 = await mark('imulab-from');
  await sleep(ms);
  const draws = (await mark('imulab-to')) - d0;
  await cdp.send('Tracing.end');
  await done;
  await cdp.detach();
  const at = (n) => events.find((e) => e.name === 'TimeStamp' && e.args?.data?.message === n);
  const from = at('imulab-from'), to = at('imulab-to');
  if (!from || !to) return null;
  // The renderer's main thread: the one the marks were made on.
  const thread = `${from.pid}:${from.tid}`;
  const evs = events.filter((e) => e.ph === 'X' && `${e.pid}:${e.tid}` === thread && e.tdur !== undefined && e.ts >= from.ts && e.ts < to.ts)
    .sort((a, b) => a.ts - b.ts || b.dur - a.dur);
  let total = 0, end = -Infinity;
  const by = {};
  for (const e of evs) {
    if (e.ts >= end) { total += e.tdur; end = e.ts + e.dur; }  // a top-level task
    by[e.name] = (by[e.name] ?? 0) + e.tdur;
  }
  const span = (to.ts - from.ts) / 1e6;  // s
  const per = (x) => Math.round((x / 1000 / Math.max(1, draws)) * 100) / 100;
  return { draws_per_s: Math.round((draws / span) * 10) / 10, cpu_ms: per(total), animation_frame_ms: per(by.FireAnimationFrame ?? 0),
    style_layout_ms: per((by.UpdateLayoutTree ?? 0) + (by.Layout ?? 0)), paint_ms: per(by.Paint ?? 0) };
}

// The performance figures at 1 kHz input: server CPU from /proc, the page's frames per second from its
// animation frames and performance.now(), and the latency of each frame's oldest sample from its arrival
// in the pipeline to the page (and to the draw that first shows it), over 10 s once the four plots hold a
// full 10 s window. The page's start (its first second: code compiled, shaders built, layout) is not
// steady state and is left out of the latency: its worst frame is printed beside the figures.
async function measurements(browser) {
  console.log('measurements at 1 kHz: server CPU, page fps with four 10 s plots, two estimators and the spectrum, latency');
  const srv = await startServer(['--rate', '1000']);
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  try {
    await post(srv.base, '/api/estimators/add', { name: 'madgwick' });
    await page.goto(srv.base + '/');
    await page.check('#spectrum-open');
    await page.waitForFunction(() => window.__imulab && window.__imulab.perf.lastT > 11, null, { timeout: 30000 });
    const startMax = await page.evaluate(() => Math.max(...window.__imulab.perf.latencyMs));
    const ticks = 100;  // USER_HZ: /proc/PID/stat counts CPU time in 1/100 s
    const cpu = () => { const f = readFileSync(`/proc/${srv.child.pid}/stat`, 'utf8').split(') ')[1].split(' '); return Number(f[11]) + Number(f[12]); };
    const q = (a, p) => { const b = a.slice().sort((x, y) => x - y); return b[Math.min(b.length - 1, Math.floor(p * b.length))]; };
    const r1 = (x) => Math.round(x * 10) / 10;
    const once = async () => {
      const p0 = await page.evaluate(() => { const p = window.__imulab.perf; p.reset(); return { renders: p.renders, draws: p.draws, t: performance.now() }; });
      const c0 = cpu(), t0 = Date.now();
      await sleep(10000);
      const c1 = cpu(), t1 = Date.now();
      const s = await page.evaluate(() => { const p = window.__imulab.perf; return {
        renders: p.renders, draws: p.draws, t: performance.now(), latency: p.latencyMs.slice(), drawn: p.drawnLatencyMs.slice(),
        drawMs: p.drawMs.slice(), accPoints: window.__imulab.plots.acc.w.t.length, drawnPoints: window.__imulab.plots.acc.u.data[0].length, board: window.__imulab.board3d }; });
      const dt = (s.t - p0.t) / 1000;
      return { load_average_1min: os.loadavg()[0], server_cpu_percent_of_one_core: r1(((c1 - c0) / ticks) / ((t1 - t0) / 1000) * 100),
        page_fps: r1((s.renders - p0.renders) / dt), plot_draws_per_s: r1((s.draws - p0.draws) / dt), plot_draw_ms_median: r1(q(s.drawMs, 0.5)),
        points_per_plot: s.accPoints, points_drawn_per_series: s.drawnPoints, frames: s.latency.length,
        latency_ms_median: r1(q(s.latency, 0.5)), latency_ms_p95: r1(q(s.latency, 0.95)), latency_ms_max: r1(Math.max(...s.latency)),
        drawn_latency_ms_median: r1(q(s.drawn, 0.5)), drawn_latency_ms_p95: r1(q(s.drawn, 0.95)),
        start_latency_ms_max: r1(startMax), webgl_antialiased: s.board?.antialiased ?? null };
    };
    const ok = (f) => f.server_cpu_percent_of_one_core <= 10 && f.page_fps >= 50 && f.points_per_plot >= 9900 && f.latency_ms_p95 <= 50;
    // A machine loaded beyond its cores can keep Chromium off the CPU for most of a second, enough for
    // 5 % of the 10 s; then the measurement is taken once more (both are printed and written).
    const figs = [await once()];
    console.log(`  ${JSON.stringify(figs[0])}`);
    if (!ok(figs[0])) {
      console.log('  (a target missed: measuring once more)');
      figs.push(await once());
      console.log(`  ${JSON.stringify(figs[1])}`);
    }
    // What a frame costs in CPU, which a loaded machine changes far less than frames/s: a 3 s trace
    // of the page's main thread (thread time of its tasks, not wall time), per plot draw, and of it the
    // animation frame's script (the panels' draws: uPlot's paths and canvas calls), style and layout.
    const main = await mainThreadCost(page, 3000);
    figs[figs.length - 1].main_thread = main;
    console.log(`  main thread, CPU per plot draw: ${JSON.stringify(main)}`);
    writeFileSync(path.resolve(artefacts, 'measurements.json'), JSON.stringify(figs, null, 2));
    const fig = figs[figs.length - 1];
    target(fig.server_cpu_percent_of_one_core <= 10, `server CPU ${fig.server_cpu_percent_of_one_core} % of one core at 1 kHz with a page connected (≤ 10 %)`);
    target(fig.page_fps >= 50, `page ${fig.page_fps} frames/s with four plots of a 10 s window, two estimators and the spectrum (≥ 50)`);
    check(fig.points_per_plot >= 9900, `the plots hold a 10 s window at 1 kHz (${fig.points_per_plot} samples)`);
    target(fig.latency_ms_p95 <= 50, `95 % of frames reach the page within ${fig.latency_ms_p95} ms of their oldest sample's arrival (≤ 50 ms)`);
    console.log(`  (drawn: 95 % of samples are on a plot within ${fig.drawn_latency_ms_p95} ms; at the page's start the worst frame took ${fig.start_latency_ms_max} ms)`);
    await shot(page, 'dashboard-1khz');
  } finally {
    await page.close();
    await srv.stop();
  }
}

// The magnetometer on the page: hidden for a board without one; for a simulated MPU-9250 the 6-D/9-D
// switch, the calibration's live sphere filling as the board tumbles, the fit applied.
async function magnetometerTests(browser) {
  console.log('magnetometer: 9-D switch, calibration sphere');
  const srv = await startServer(['--rate', '200']);
  const page = await browser.newPage({ viewport: { width: 1366, height: 768 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  try {
    await page.goto(srv.base + '/');
    await page.waitForFunction(() => window.__imulab?.perf.frames > 5, null, { timeout: 15000 });
    check(await page.locator('#mag-panel').isHidden(), 'the magnetometer panel is hidden for an MPU6050 (no magnetometer)');
    const refused = await post(srv.base, '/api/magnetometer', { use: true });
    check(refused.status === 409, `9-D refused without a magnetometer (${refused.status}: ${refused.json?.error})`);
    // The tumbling MPU-9250 (AK8963 at 100 Hz, datasheet hard and soft iron), four times as fast.
    const src = await post(srv.base, '/api/source', { kind: 'sim', scenario: 'mag-tumble', model: 'mpu9250-datasheet', rate_hz: 200, speed: 4 });
    check(src.status === 200 && src.json.magnetometer.available, 'a simulated MPU-9250 has a magnetometer');
    await page.locator('#mag-panel').waitFor({ state: 'visible', timeout: 5000 });
    await page.waitForFunction(() => /µT/.test(document.getElementById('mag-reading').textContent), null, { timeout: 5000 });
    const reading = await page.locator('#mag-reading').textContent();
    const norm = Number(/\|m\| ([\d.]+)/.exec(reading)?.[1]);
    // The simulated field at 50° N (WMM2025 dipole, 49.5 µT) plus up to ~15 µT of hard iron.
    check(norm > 25 && norm < 80, `the latest reading shows (${reading})`);
    await page.locator('#mag-use').check();
    await page.waitForFunction(async () => (await (await fetch('/api/status')).json()).magnetometer.used, null, { timeout: 5000 });
    check(true, '9-D switched on from the page (status magnetometer.used)');
    await page.click('#mag-start');
    const t0 = Date.now();
    await page.waitForFunction((aim) => {
      const m = window.__imulab.magnetometer;
      return m.progress.fit_ok && m.progress.coverage_percent >= aim;
    }, 70, { timeout: 60000, polling: 250 });
    const m = await page.evaluate(() => window.__imulab.magnetometer);
    check(m.points > 100 && m.binsHit === Math.round(m.progress.coverage_percent),
      `the sphere shows ${m.points} points and ${m.binsHit} bins hit (coverage ${m.progress.coverage_percent} %) after ${((Date.now() - t0) / 1000).toFixed(1)} s`);
    // The datasheet chip's ellipsoid is within a few % of a sphere: corrected, the readings' spread
    // about the field (variance) and the fit error stay within MotionCal's good range (< 5 %).
    check(m.progress.variance_percent < 5 && m.progress.fit_error_percent < 5,
      `variance ${m.progress.variance_percent.toFixed(2)} %, fit error ${m.progress.fit_error_percent.toFixed(2)} % (< 5 %)`);
    if (m.ok) {
      // Pixels of the bins' green and the points' blue on the canvas (WebGL, preserveDrawingBuffer).
      const px = await page.evaluate(() => {
        const c = document.querySelector('#mag-sphere canvas');
        const g = document.createElement('canvas');
        g.width = c.width; g.height = c.height;
        const x = g.getContext('2d');
        x.drawImage(c, 0, 0);
        const d = x.getImageData(0, 0, g.width, g.height).data;
        let green = 0, blue = 0;
        for (let i = 0; i < d.length; i += 4) {
          if (d[i + 1] > 130 && d[i] < 90 && d[i + 2] < 130) green++;
          if (d[i + 2] > 140 && d[i] < 70 && d[i + 1] < 130) blue++;
        }
        return { green, blue };
      });
      check(px.green > 200 && px.blue > 50, `the sphere is drawn: ${px.green} green (bins hit) and ${px.blue} blue (points) pixels`);
    }
    const file = path.resolve(artefacts, 'panel-magnetometer.png');
    await page.locator('#mag-panel').screenshot({ path: file });
    console.log(`  screenshot: ${file}`);
    await page.click('#mag-fit');
    await page.waitForFunction(async () => /magnetometer ellipsoid/.test((await (await fetch('/api/status')).json()).calibration), null, { timeout: 10000 });
    const st = await (await fetch(srv.base + '/api/status')).json();
    check(true, `the fit is applied: ${st.calibration}`);
    const cal = await (await fetch(srv.base + '/api/calibration')).json();
    check(cal.magnetometer && Math.abs(cal.magnetometer.field_uT - 49.5) < 49.5 * 0.03,
      `the calibration file's field ${cal.magnetometer?.field_uT?.toFixed(2)} µT is the simulated 49.5 µT within 3 %`);
    check(errors.length === 0, `no page errors (${errors.join('; ')})`);
  } finally {
    await page.close();
    await srv.stop();
  }
}

const { browser, userDir } = await launch();
try {
  if (part('page')) await pageTests(browser);
  if (part('views')) await viewTests(browser);
  if (part('magnetometer')) await magnetometerTests(browser);
  if (part('requests')) await badRequests();
  if (part('clients')) await stalledClients();
  if (measure && part('measure')) await measurements(browser);
} catch (e) {
  failures++;
  console.log(`  FAIL ${e.stack || e}`);
} finally {
  await browser.close();
  rmSync(userDir, { recursive: true, force: true });
}
console.log(failures ? `browser tests: ${failures} failed` : 'browser tests: all passed');
process.exit(failures ? 1 : 0);
