// The numbers: the latest sample's acceleration, rate, every estimator's angles, the reference,
// temperature, time and sequence number.
import type { Frame } from '../api';
import { $, type Page, type Panel } from '../page';

const RAD2DEG = 180 / Math.PI;

function fmt(v: number | null | undefined, d = 3) { return v == null || !isFinite(v) ? '—' : v.toFixed(d); }

export function numbersPanel(page: Page): Panel {
  page.mount('bottom', '<table id="numbers"></table>');
  const table = $('numbers');
  return {
    text(f: Frame) {
      const i = f.n - 1;
      const rows: string[] = [];
      rows.push(`<tr><th></th><th>x</th><th>y</th><th>z</th></tr>`);
      rows.push(`<tr><td>acc (m/s²)</td>${f.acc.map((c) => `<td>${fmt(c[i])}</td>`).join('')}</tr>`);
      rows.push(`<tr><td>gyro (°/s)</td>${f.gyr.map((c) => `<td>${fmt(c[i] == null ? null : c[i]! * RAD2DEG)}</td>`).join('')}</tr>`);
      rows.push(`<tr><th></th><th>roll</th><th>pitch</th><th>yaw</th></tr>`);
      for (const e of f.est)
        rows.push(`<tr><td>${e.name} (°)</td><td>${fmt(e.roll[i], 2)}</td><td>${fmt(e.pitch[i], 2)}</td><td>${fmt(e.yaw[i], 2)}</td></tr>`);
      if (f.truth)
        rows.push(`<tr><td>truth (°)</td><td>${fmt(f.truth.roll[i], 2)}</td><td>${fmt(f.truth.pitch[i], 2)}</td><td>${fmt(f.truth.yaw[i], 2)}</td></tr>`);
      rows.push(`<tr><td>temperature</td><td colspan="3">${fmt(f.temp[i], 2)} °C</td></tr>`);
      rows.push(`<tr><td>t, seq</td><td colspan="3">${fmt(f.t[i], 3)} s, #${f.seq[i]}</td></tr>`);
      table.innerHTML = rows.join('');
    },
  };
}
