// The running estimators: choose, add, remove, and every parameter as a slider and a number, applied
// live (the server changes it through the estimator's setter: no restart, no jump). Adding, switching or
// removing one leaves the others running: their states, ids, tuned parameters and plotted history stay.
import { api, type ParamDesc, type Status } from '../api';
import { $, type Page, type Panel } from '../page';

const MARKUP = `
  <section id="estimator-panel">
    <h2>Estimators</h2>
    <div id="estimators"></div>
    <label>add <select id="est-add"></select></label>
    <button id="est-add-btn">Add</button>
  </section>`;

// The text of a number box as a number, or why it is not one. A decimal comma is read as a point
// ("0,2" is 0.2); anything else that is not a plain finite number is refused, never sent as 0.
export function parseParamText(text: string, p: ParamDesc): { value: number } | { error: string } {
  let t = text.trim();
  if (/^[+-]?\d*,\d+(?:[eE][+-]?\d+)?$/.test(t)) t = t.replace(',', '.');
  if (!/^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$/.test(t))
    return { error: t ? `'${text}' is not a number` : 'the box is empty' };
  const v = Number(t);
  if (!Number.isFinite(v)) return { error: `'${text}' is beyond the numbers a double holds` };
  if (p.flag && v !== 0 && v !== 1) return { error: `${v}: a flag is 0 (off) or 1 (on)` };
  if (v < p.min || v > p.max) return { error: `${v} is outside [${p.min}, ${p.max}] ${p.unit}` };
  return { value: v };
}

export function estimatorsPanel(page: Page): Panel {
  page.mount('side', MARKUP);
  const info = page.info;
  let shown = '';  // the ids and names the panel was built for

  // One parameter: a checkbox for a 0/1 flag; otherwise a slider and a number box that follow each
  // other. A value is sent only when it is valid here; the box and the slider then show what the
  // server holds, the new value or, when it refused, the old one, and the messages line says which.
  function paramRow(id: number, name: string, p: ParamDesc, initial: number): HTMLElement {
    const row = document.createElement('label');
    row.className = 'param';
    row.title = p.meaning;
    let held = initial;  // what the server holds
    const what = `${name}.${p.name}`;
    const send = async (v: number, shown: (x: number) => void) => {
      try {
        const st = await api.setParam(id, p.name, v);
        held = st.estimators.find((x) => x.id === id)?.params[p.name] ?? v;
        page.setStatus(st);
        page.message(`${what} = ${held}`);
      } catch (err) {
        page.message(`${what}: ${(err as Error).message}; it stays ${held}`, true);
      }
      shown(held);
    };
    if (p.flag) {
      const box = document.createElement('input');
      box.type = 'checkbox';
      box.className = 'param-flag';
      box.dataset.key = p.name;
      box.checked = initial === 1;
      box.onchange = () => void send(box.checked ? 1 : 0, (x) => { box.checked = x === 1; });
      row.append(box, ` ${p.name}`);
      return row;
    }
    const num = document.createElement('input');
    num.type = 'text';
    num.inputMode = 'decimal';
    num.className = 'param-value';
    num.dataset.key = p.name;
    num.value = String(initial);
    const slider = document.createElement('input');
    slider.type = 'range';
    slider.className = 'param-slider';
    // Log scale for wide positive ranges (variances, gains), linear otherwise.
    const logScale = p.min > 0 ? p.max / p.min > 100 : p.max > 100 * Math.max(Math.abs(initial), 1e-9) && initial > 0;
    const lo = logScale ? Math.log10(Math.max(p.min, initial / 1e4, 1e-12)) : p.min;
    const hi = logScale ? Math.log10(Math.min(p.max, Math.max(initial, 1e-12) * 1e4)) : p.max;
    slider.min = String(lo);
    slider.max = String(hi);
    slider.step = String((hi - lo) / 200);
    const toSlider = (v: number) => String(logScale ? Math.log10(Math.max(v, 1e-12)) : v);
    slider.value = toSlider(initial);
    const show = (v: number) => { num.value = String(v); slider.value = toSlider(v); };
    slider.oninput = () => {
      const v = Number((logScale ? 10 ** Number(slider.value) : Number(slider.value)).toPrecision(4));
      num.value = String(v);
      void send(Math.min(p.max, Math.max(p.min, v)), show);
    };
    num.onchange = () => {
      const r = parseParamText(num.value, p);
      if ('error' in r) {
        page.message(`${what}: ${r.error}; it stays ${held}`, true);
        show(held);
        return;
      }
      slider.value = toSlider(r.value);
      void send(r.value, show);
    };
    row.append(`${p.name} (${p.unit}) `, slider, num);
    return row;
  }

  function render(st: Status) {
    shown = JSON.stringify(st.estimators.map((e) => [e.id, e.name]));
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
        const r = await page.act(`${e.name}#${e.id} → ${sel.value}`, () => api.switchEstimator(e.id, sel.value));
        if (r) page.setStatus(r);
        else sel.value = e.name;
      };
      head.appendChild(sel);
      if (st.estimators.length > 1) {
        const rm = document.createElement('button');
        rm.textContent = '✕';
        rm.title = 'remove';
        rm.onclick = async () => {
          const r = await page.act(`remove ${e.name}#${e.id}`, () => api.removeEstimator(e.id));
          if (r) page.setStatus(r);
        };
        head.appendChild(rm);
      }
      div.appendChild(head);
      for (const p of desc?.params ?? []) div.appendChild(paramRow(e.id, e.name, p, e.params[p.name] ?? p.default));
      box.appendChild(div);
    }
  }

  const add = $<HTMLSelectElement>('est-add');
  for (const d of info.estimators) add.add(new Option(d.name, d.name));
  $('est-add-btn').onclick = async () => {
    const r = await page.act(`add ${add.value}`, () => api.addEstimator(add.value));
    if (r) page.setStatus(r);
  };

  return {
    // Rebuilt only when the set of estimators changed: a parameter's value changing leaves its slider alone.
    status(st: Status) {
      if (JSON.stringify(st.estimators.map((e) => [e.id, e.name])) !== shown) render(st);
    },
  };
}
