// @ts-check
// The camera presets (top, side, iso) framing the task shown, and the page's keys.
import * as THREE from 'three';
import { SCENE_HEIGHT } from './constants.js';
import { on, state } from './state.js';
import { camera, orbit } from './view.js';
import { region, workspace } from './markers.js';
import { requestFrame } from './frames.js';
import { TASKS, chooseTask, shownTask } from './task.js';
import { stackObjects } from './stack-scene.js';
import { sendEstop } from './stack-panel.js';
import { attachGizmo } from './probe-panel.js';

const VIEWS = {
  top: new THREE.Vector3(0, -0.001, 1),
  side: new THREE.Vector3(0, -1, 0.08),
  iso: new THREE.Vector3(-0.7, -1, 0.85),
};

// Places the camera along `direction` so that the region's box fills the part
// of the window between the side panels.
export function frameView(name, animate = true) {
  state.view = name;
  const direction = VIEWS[name].clone().normalize();
  const [x0, y0, x1, y1] = framedBox();
  const centre = new THREE.Vector3((x0 + x1) / 2, (y0 + y1) / 2, SCENE_HEIGHT / 2);
  const forward = direction.clone().negate();
  const right = new THREE.Vector3().crossVectors(forward, camera.up).normalize();
  const up = new THREE.Vector3().crossVectors(right, forward);
  const w = window.innerWidth;
  const usable = Math.min(1, Math.max(0.45, (w - 2 * 280) / w)); // the panels cover the sides
  const tanV = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2)) * 0.92;
  const tanH = tanV * camera.aspect * usable;
  let distance = 0.1;
  for (const x of [x0, x1]) for (const y of [y0, y1]) for (const z of [0, SCENE_HEIGHT]) {
    const c = new THREE.Vector3(x, y, z).sub(centre);
    const along = c.dot(direction);
    distance = Math.max(distance, along + Math.abs(c.dot(right)) / tanH, along + Math.abs(c.dot(up)) / tanV);
  }
  const to = centre.clone().addScaledVector(direction, distance);
  if (!animate) {
    camera.position.copy(to);
    orbit.target.copy(centre);
    orbit.update();
    return;
  }
  const from = { position: camera.position.clone(), target: orbit.target.clone() };
  const t0 = performance.now();
  cameraTween = (now) => {
    const t = Math.min(1, (now - t0) / 350);
    const s = t * t * (3 - 2 * t);
    camera.position.lerpVectors(from.position, to, s);
    orbit.target.lerpVectors(from.target, centre, s);
    if (t >= 1) cameraTween = null;
  };
}
export let cameraTween = null;

// The tween moves the camera at the start of each frame, and asks for the next until it ends.
on('frame', (now) => {
  if (!cameraTween) return;
  cameraTween(now);
  if (cameraTween) requestFrame();
});

// The stacking objects reach beyond the region: the preset shown takes them in
// (at once in the page's first snapshot: nothing has been seen to move yet).
on('stack-appeared', () => {
  if (state.view) frameView(state.view, state.snapshotSeen);
});
// So does a change of the task shown, or of the stacking workspace.
on('task-shown', () => {
  if (state.view) frameView(state.view, state.snapshotSeen);
});
on('region-shaped', (r) => {
  if (r === workspace && state.view) frameView(state.view, state.snapshotSeen);
});

// The task's region (the probe's table region, the stacking workspace, or both),
// and the stacking objects where they reach beyond it: x0, y0, x1, y1.
function framedBox() {
  const task = shownTask();
  const regions = [task !== 'stack' || !workspace.present ? region : null, task !== 'probe' && workspace.present ? workspace : null]
    .filter((r) => r !== null);
  let [x0, y0] = [Math.min(...regions.map((r) => r.min[0])), Math.min(...regions.map((r) => r.min[1]))];
  let [x1, y1] = [Math.max(...regions.map((r) => r.max[0])), Math.max(...regions.map((r) => r.max[1]))];
  for (const o of stackObjects.values()) {
    if (!o.mesh.visible) continue;
    const { x, y } = o.mesh.position;
    const r = o.extent + 0.02;
    x0 = Math.min(x0, x - r);
    y0 = Math.min(y0, y - r);
    x1 = Math.max(x1, x + r);
    y1 = Math.max(y1, y + r);
  }
  return [x0, y0, x1, y1];
}

document.getElementById('cam-top').addEventListener('click', () => frameView('top'));
document.getElementById('cam-side').addEventListener('click', () => frameView('side'));
document.getElementById('cam-iso').addEventListener('click', () => frameView('iso'));

window.addEventListener('keydown', (event) => {
  if (event.target instanceof HTMLInputElement || event.target instanceof HTMLSelectElement) return;
  if (event.ctrlKey || event.metaKey || event.altKey) return;
  const actions = {
    g: () => attachGizmo('goal'),
    o: () => attachGizmo('obstacle'),
    x: () => sendEstop(), // as on the console's every tab
    v: () => chooseTask(TASKS[(TASKS.indexOf(shownTask()) + 1) % TASKS.length]),
    1: () => frameView('top'),
    2: () => frameView('side'),
    3: () => frameView('iso'),
  };
  const action = actions[event.key.toLowerCase()];
  if (action) {
    action();
    event.preventDefault();
  }
});
