// @ts-check
// One task at a time: the view shows the probe, the stacking task, or both; and
// the layer checkboxes, which the task sets and the user can change.
import * as THREE from 'three';
import { layerOf } from './constants.js';
import { emit, on, state } from './state.js';
import { gizmo, scene } from './view.js';
import { probePath } from './lines.js';
import { GROUND_PATHS, groundCache } from './ground.js';
import { goal, obstacle, region, start, workspace } from './markers.js';
import { map } from './outcome-map.js';
import { requestFrame } from './frames.js';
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
  // the page is the task's own view: the other task's panels and controls go (style.css, .probe-only, .stack-only)
  for (const t of TASKS) document.body.classList.toggle(`task-${t}`, t === task);
  placeLegend(task);
  showRegions();
  if (task === 'stack' && (gizmo.object === goal.mesh || gizmo.object === obstacle.mesh)) gizmo.detach();
  for (const b of elementsOf('.task-switch button', HTMLButtonElement)) b.classList.toggle('on', b.dataset.task === task);
  state.legendDirty = true;
  emit('task-shown', task); // the camera's preset frames the task's region
  requestFrame();
}

// The legend: under the Stack panel beside the probe's panels; in the right
// column, where the probe's panels were, while the stacking task has the view.
function placeLegend(task) {
  const legend = document.getElementById('legend-panel');
  const right = document.querySelector('.dock.right');
  if (task === 'stack') right.insertBefore(legend, document.getElementById('view-panel'));
  else document.querySelector('.dock.left').appendChild(legend);
}

// The probe's table region while the probe is shown; the stacking workspace
// while the stacking task is, and its layer is on.
export function showRegions() {
  const task = shownTask();
  region.group.visible = region.present && task !== 'stack';
  workspace.group.visible = workspace.present && task !== 'probe' && state.layers.stack !== false;
  for (const r of [region, workspace]) r.sizeLabel.visible = r.group.visible && state.layers.labels;
  groundCache.dirty = true;
  state.legendDirty = true;
}
on('region-shaped', showRegions);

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

// Layer checkboxes.
for (const box of elementsOf('input[data-layer]', HTMLInputElement)) {
  const apply = () => setLayer(box.dataset.layer, box.checked);
  box.addEventListener('change', apply);
  state.layers[box.dataset.layer] = box.checked;
}

export function setLayer(layer, visible) {
  state.layers[layer] = visible;
  state.legendDirty = true;
  if (layer === 'labels') {
    scene.traverse((o) => { if (o.userData.isLabel) o.visible = visible; });
    showRegions();
    return;
  }
  for (const [path, entry] of state.nodes) {
    if (entry.object && layerOf(path) === layer && !GROUND_PATHS.has(path)) entry.object.visible = visible;
  }
  groundCache.dirty = true;
  if (layer === 'map') map.group.visible = visible && map.props !== null;
  if (layer === 'stack') showRegions();
  emit('layer', layer, visible); // the stacking scene's gripper and gizmo follow its layer
}
