// The link status line in the header: source, rate, samples, gaps, wire errors, clients, recording.
import type { Status } from '../api';
import { $, type Page, type Panel } from '../page';

export function linkPanel(page: Page): Panel {
  page.mount('header', '<div id="link" class="link" title="link status">connecting…</div>');
  const el = $('link');
  return {
    status(s: Status) {
      if (!s.source.running) {
        el.textContent = `no source${s.source.error ? ': ' + s.source.error : ''}`;
        el.className = 'link bad';
        return;
      }
      el.textContent = `${s.source.kind} · ${s.rate_hz.toFixed(0)} Hz · ${s.samples} samples · gaps ${s.sequence_gaps} (lost ${s.lost_samples}` +
        (s.dropped_backlog ? `, ${s.dropped_backlog} dropped: processing behind` : '') + `) · ` +
        `CRC errors ${s.wire.crc_errors} · dropped bytes ${s.wire.dropped_bytes} · clients ${s.stream.clients}` +
        (s.recording.active ? ` · ● REC ${s.recording.rows}` : '');
      el.className = s.sequence_gaps || s.wire.crc_errors ? 'link warn' : 'link ok';
    },
    lost() {
      el.textContent = 'stream lost: reconnecting…';
      el.className = 'link bad';
    },
  };
}
