// The source: the simulated board (scenario, rate), a serial port (listed or typed, baud), disconnect;
// the replay controls go into its slot (replay.ts).
import { api, type Status } from '../api';
import { $, type Page, type Panel } from '../page';

const MARKUP = `
  <section id="source-panel">
    <h2>Source</h2>
    <div id="source-desc" class="muted"></div>
    <label>Simulated board
      <select id="sim-scenario"></select>
    </label>
    <label>rate <input id="sim-rate" type="number" min="1" max="4000" value="200" /> Hz</label>
    <label title="faster than real time: a guided calibration or a long scenario in less time">speed
      <select id="sim-speed"><option value="1">1×</option><option value="2">2×</option><option value="4">4×</option><option value="10">10×</option></select></label>
    <button id="sim-start">Simulate</button>
    <div id="source-replay"></div>
    <label>Port <select id="port"></select></label>
    <label>or path <input id="port-path" type="text" placeholder="/dev/pts/3" spellcheck="false" /></label>
    <label>Baud <select id="baud"></select></label>
    <button id="port-connect">Connect</button>
    <button id="disconnect">Disconnect</button>
  </section>`;

export function sourcePanel(page: Page): Panel {
  page.mount('side', MARKUP);
  const sc = $<HTMLSelectElement>('sim-scenario');
  for (const s of page.info.scenarios) sc.add(new Option(s, s, false, s === 'random-motion'));
  const rate = $<HTMLInputElement>('sim-rate');
  $('sim-start').onclick = () =>
    void page.act('simulated board', () => api.simulate(sc.value, Number(rate.value), Number($<HTMLSelectElement>('sim-speed').value)));
  $('port-connect').onclick = () => {
    // A typed path (a pseudo-terminal, a port the OS does not list) wins over the list's choice.
    const typed = $<HTMLInputElement>('port-path').value.trim();
    const port = typed || $<HTMLSelectElement>('port').value;
    if (!port) { page.message('choose a port or type its path', true); return; }
    void page.act(`connect ${port}`, () => api.serial(port, Number($<HTMLSelectElement>('baud').value)));
  };
  $('disconnect').onclick = () => void page.act('disconnect', () => api.disconnect());
  return {
    async start() {
      const p = await api.ports();
      const sel = $<HTMLSelectElement>('port');
      sel.innerHTML = '';
      if (!p.ports.length) sel.add(new Option('(no serial ports found)', ''));
      for (const x of p.ports) sel.add(new Option(x.description, x.path));
      const baud = $<HTMLSelectElement>('baud');
      baud.innerHTML = '';
      for (const b of p.bauds) baud.add(new Option(String(b), String(b), false, b === 115200));
    },
    status(s: Status) {
      $('source-desc').textContent = s.source.description;
      // The rate box shows the running board's rate, unless the user is typing a new one.
      if (s.source.kind === 'sim' && s.source.nominal_rate_hz && document.activeElement !== rate) {
        const r = String(s.source.nominal_rate_hz);
        if (rate.value !== r) rate.value = r;
      }
    },
  };
}
