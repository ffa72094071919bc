// The imulab dashboard: the panels, in the order they appear, on the page that feeds them the stream
// (page.ts). A new panel is a module in panels/ and a line here.
import './style.css';
import { api } from './api';
import { createPage } from './page';
import { calibrationPanel } from './panels/calibration';
import { consolePanel } from './panels/console';
import { devicePanel } from './panels/device';
import { diagnosticsPanel } from './panels/diagnostics';
import { estimatorsPanel } from './panels/estimators';
import { kalmanPanel } from './panels/kalman';
import { linkPanel } from './panels/link';
import { magnetometerPanel } from './panels/magnetometer';
import { numbersPanel } from './panels/numbers';
import { plotsPanel } from './panels/plots';
import { recordingPanel } from './panels/recording';
import { replayPanel } from './panels/replay';
import { sourcePanel } from './panels/source';
import { spectrumPanel } from './panels/spectrum';
import { view3dPanel } from './panels/view3d';

function wireTabs() {
  for (const b of document.querySelectorAll<HTMLButtonElement>('button.tab')) {
    b.onclick = () => {
      for (const x of document.querySelectorAll('button.tab')) x.classList.toggle('active', x === b);
      for (const v of document.querySelectorAll('main.view')) v.classList.toggle('hidden', v.id !== b.dataset.tab);
    };
  }
}

async function main() {
  const { page, run } = createPage(await api.info());
  wireTabs();
  await run([
    linkPanel(page),
    plotsPanel(page),
    spectrumPanel(page),
    diagnosticsPanel(page),
    consolePanel(page),
    numbersPanel(page),
    view3dPanel(page),
    sourcePanel(page),
    replayPanel(page),
    devicePanel(page),
    estimatorsPanel(page),
    recordingPanel(page),
    calibrationPanel(page),
    magnetometerPanel(page),
    kalmanPanel(),
  ]);
}

void main();
