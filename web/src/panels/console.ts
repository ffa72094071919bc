// The serial console: what a serial link's bytes became — a sketch's lines as they came (those that
// were no sample marked), a binary board's frames summarised, bytes the decoder dropped — and a line
// to send: to a sketch as typed, to a binary board as a command (start, stop, info, rate, ranges,
// dlpf). The server keeps the last 400 entries only while this panel looks.
import { api, type ConsoleEntry, type Status } from '../api';
import { $, type Page, type Panel } from '../page';

const POLL_MS = 250;
const SHOWN = 300;  // lines the panel keeps on screen
const HINT = {
  binary: 'a command: start, stop, info, rate HZ, ranges G DPS, dlpf N',
  text: 'a line to the sketch (a newline is added)',
  detecting: 'the link is telling binary from text…',
};

const MARKUP = `
  <section id="console-panel" class="spectrum">
    <h2><label><input type="checkbox" id="console-open" /> Serial console</label></h2>
    <div id="console-body" class="hidden">
      <div class="toolbar">
        <label><input type="checkbox" id="console-samples" /> every sample frame</label>
        <label><input type="checkbox" id="console-follow" checked /> follow</label>
        <button id="console-clear">Clear</button>
        <span id="console-state" class="muted"></span>
      </div>
      <pre id="console-log" class="console" tabindex="0"></pre>
      <form id="console-form" class="console-send">
        <input id="console-line" type="text" spellcheck="false" autocomplete="off" maxlength="160" />
        <button id="console-send" type="submit">Send</button>
      </form>
    </div>
  </section>`;

export function consolePanel(page: Page): Panel {
  page.mount('content', MARKUP);
  const open = $<HTMLInputElement>('console-open');
  const samples = $<HTMLInputElement>('console-samples');
  const follow = $<HTMLInputElement>('console-follow');
  const log = $('console-log');
  const line = $<HTMLInputElement>('console-line');
  open.checked = page.pref('console.open', false);
  samples.checked = page.pref('console.samples', false);
  let next = 0;           // the server's index to ask after
  let serial = false;     // the running source is a serial link
  let sourceKey = '';
  let timer = 0;
  let busy = false;
  const seen = { entries: 0, missed: 0, mode: '' };
  page.expose('console', () => ({ open: open.checked, lines: log.childElementCount, ...seen, text: log.textContent }));

  function add(e: ConsoleEntry) {
    seen.entries++;
    // A binary board's raw samples come hundreds a second: shown only when asked for.
    if (e.kind === 'frame' && !samples.checked && e.text.startsWith('raw #')) return;
    const div = document.createElement('div');
    div.className = `c-${e.kind}`;
    div.textContent = `${e.time_s.toFixed(3).padStart(9)} ${e.kind === 'sent' ? '>' : e.kind === 'skipped' ? '·' : e.kind === 'damaged' ? '!' : '<'} ${e.text}`;
    if (e.kind === 'skipped') div.title = 'not a sample in the dialect read (a banner, a header, a damaged line)';
    log.appendChild(div);
    while (log.childElementCount > SHOWN) log.firstElementChild!.remove();
  }

  async function poll() {
    if (busy || !open.checked || !serial) return;
    busy = true;
    try {
      const c = await api.console(next);
      if (c.missed > 0) {
        seen.missed += c.missed;
        add({ index: 0, time_s: c.entries[0]?.time_s ?? 0, kind: 'damaged', text: `(${c.missed} entries came and went between two looks)` });
      }
      for (const e of c.entries) add(e);
      next = c.next;
      seen.mode = c.mode;
      $('console-state').textContent = `${c.mode} link`;
      line.placeholder = HINT[c.mode as keyof typeof HINT] ?? '';
      if (follow.checked) log.scrollTop = log.scrollHeight;
    } catch (e) {
      $('console-state').textContent = (e as Error).message;
    } finally { busy = false; }
  }

  function show() {
    $('console-body').classList.toggle('hidden', !open.checked);
    window.clearInterval(timer);
    if (open.checked) timer = window.setInterval(() => void poll(), POLL_MS);
  }
  open.onchange = () => { page.setPref('console.open', open.checked); show(); };
  samples.onchange = () => page.setPref('console.samples', samples.checked);
  $('console-clear').onclick = () => { log.textContent = ''; };
  $('console-form').onsubmit = (ev) => {
    ev.preventDefault();
    const text = line.value;
    void page.act(`send '${text}'`, async () => {
      const e = await api.consoleSend(text);
      line.value = '';
      return e;
    }).then(() => poll());
  };
  show();

  return {
    status(s: Status) {
      serial = s.source.kind === 'serial' && s.source.running;
      const key = `${s.source.kind}|${s.source.description}`;
      if (key !== sourceKey) {
        // Another source: its console starts from its first entry.
        sourceKey = key;
        next = 0;
        log.textContent = '';
        $('console-state').textContent = serial ? '' : 'shows a serial link: connect a port (Source)';
      }
      line.disabled = !serial;
      $<HTMLButtonElement>('console-send').disabled = !serial;
    },
  };
}
