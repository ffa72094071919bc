// The running estimators: choose, add, remove, and every parameter as a slider and a number, applied
// live (the server changes it through the estimator's setter: no restart, no jump).
import { api, type Status } from '../api';
import { $, type Page, type Panel } from '../page';

const MARKUP = `
  <section id="estimator-panel">
    <h2>Estimators</h2>
    <div id="estimators"></div>
    <label>add <select id="est-add"></select></label>
    <button id="est-add-btn">Add</button>
  </section>`;

export function estimatorsPanel(page: Page): Panel {
  page.mount('side', MARKUP);
  const info = page.info;
  let shown = '';  // the ids and names the panel was built for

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
        const list = st.estimators.map((x) => (x.id === e.id ? { name: sel.value } : { name: x.name, params: x.params }));
        const r = await page.act(`estimator ${sel.value}`, () => api.setEstimators(list));
        if (r) page.setStatus(r);
      };
      head.appendChild(sel);
      if (st.estimators.length > 1) {
        const rm = document.createElement('button');
        rm.textContent = '✕';
        rm.title = 'remove';
        rm.onclick = async () => {
          const list = st.estimators.filter((x) => x.id !== e.id).map((x) => ({ name: x.name, params: x.params }));
          const r = await page.act('remove estimator', () => api.setEstimators(list));
          if (r) page.setStatus(r);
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
            page.setStatus(await api.setParam(e.id, p.name, v));
            page.message(`${e.name}.${p.name} = ${v}`);
          } catch (err) { page.message((err as Error).message, true); }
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

  const add = $<HTMLSelectElement>('est-add');
  for (const d of info.estimators) add.add(new Option(d.name, d.name));
  $('est-add-btn').onclick = async () => {
    const st = await api.status();
    const list = st.estimators.map((x) => ({ name: x.name, params: x.params }));
    list.push({ name: add.value, params: {} });
    const r = await page.act(`add ${add.value}`, () => api.setEstimators(list));
    if (r) page.setStatus(r);
  };

  return {
    // Rebuilt only when the set of estimators changed: a parameter's value changing leaves its slider alone.
    status(st: Status) {
      if (JSON.stringify(st.estimators.map((e) => [e.id, e.name])) !== shown) render(st);
    },
  };
}
