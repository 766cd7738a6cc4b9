// @ts-check
// One task at a time: the view shows the probe, the stacking task, or both.
import * as THREE from 'three';
import { state } from './state.js';
import { gizmo, scene } from './view.js';
import { probePath } from './lines.js';
import { goal, obstacle, start } from './markers.js';
import { requestFrame } from './frames.js';
import { setLayer } from './panels.js';
import { elementsOf } from './dom.js';

// The probe's objects (start, goal, obstacle, the probe's path) live in one group, so that
// the stacking view hides them at once; the other layers by their checkboxes.
export const probeGroup = new THREE.Group();
scene.add(probeGroup);
for (const o of [start.mesh, goal.mesh, obstacle.mesh, probePath.mesh]) probeGroup.add(o);
const PROBE_LAYERS = ['demos', 'tests', 'train', 'map', 'picked'];
export const TASKS = ['probe', 'stack', 'both'];

// `auto`: the probe until a stacking scene exists, then the stacking task; a click or V chooses.
export function shownTask() {
  if (state.task !== 'auto') return state.task;
  return state.stack.status ? 'stack' : 'probe';
}

export function applyTask() {
  const task = shownTask();
  if (task === state.taskApplied) return;
  state.taskApplied = task;
  for (const layer of PROBE_LAYERS) setLayerBox(layer, task !== 'stack');
  setLayerBox('stack', task !== 'probe');
  probeGroup.visible = task !== 'stack';
  if (task === 'stack' && (gizmo.object === goal.mesh || gizmo.object === obstacle.mesh)) gizmo.detach();
  for (const b of elementsOf('.task-switch button', HTMLButtonElement)) b.classList.toggle('on', b.dataset.task === task);
  state.legendDirty = true;
  requestFrame();
}

export function setLayerBox(layer, visible) {
  const box = /** @type {HTMLInputElement | null} */ (document.querySelector(`input[data-layer="${layer}"]`));
  if (box) box.checked = visible;
  setLayer(layer, visible);
}

export function chooseTask(task) {
  state.task = task;
  applyTask();
}

for (const b of elementsOf('.task-switch button', HTMLButtonElement)) b.addEventListener('click', () => chooseTask(b.dataset.task));
