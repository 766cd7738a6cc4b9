// @ts-check
// Probing: the goal and the obstacle, dragged with the gizmo or typed in the
// form, sent as `probe` requests, and their answers; which object has the gizmo.
import * as THREE from 'three';
import { PROBE_INTERVAL_MS, PROBE_LIMIT_M } from './constants.js';
import { on, state } from './state.js';
import { camera, gizmo, orbit, renderer } from './view.js';
import { drawProbePath, flattenPositions } from './lines.js';
import { goal, obstacle, refreshMarker, restoreServerPositions, start } from './markers.js';
import { settleWaiter } from './frames.js';
import { probeGroup } from './task.js';
import { stackNameOf, stackObjects, stackTarget } from './stack-scene.js';
import { policySelect, renderProbeResult } from './panels.js';
import { round5, send } from './connection.js';
import { onStackDrag, sendFinalStackMove } from './stack-panel.js';
import { elementOf, reportError } from './dom.js';
/** @import { ClientRequest, ServerMessage } from './protocol' */

/**
 * @param {string} [policy]
 * @returns {number | null} the probe's id, or null when it was not sent
 */
export function sendProbe(policy) {
  const id = state.nextId++;
  /** @type {ClientRequest} */
  const message = {
    type: 'probe',
    id,
    goal: goal.mesh.position.toArray().map(round5),
    obstacle: obstacle.mesh.position.toArray().map(round5),
    policy: policy || undefined, // absent: the probe's policy as it is
  };
  state.lastProbeSent = performance.now();
  if (!send(message)) return null;
  state.lastProbeId = id;
  return id;
}

/** @param {Extract<ServerMessage, { type: 'probe_result' }>} message */
function onProbeResult(message) {
  if (message.id !== null && message.id === state.lastProbeId) showFieldErrors(new Map());
  if (Number.isFinite(message.id)) state.lastAnsweredId = Math.max(state.lastAnsweredId, message.id);
  if (state.holdFor && message.id >= state.holdFor.id) state.holdFor = null;
  const revision = Number.isFinite(message.revision) ? message.revision : state.probeRevision;
  if (revision >= state.probeRevision) {
    state.probeRevision = revision;
    drawProbePath(flattenPositions(message.positions), state.probePathColor);
    renderProbeResult(message);
  }
  settleWaiter(message.id, { revision });
}
on('probe-result', onProbeResult);

// An error answering a probe or any other request that is not the Stack panel's.
on('request-error', (message) => {
  if (Number.isFinite(message.id)) state.lastAnsweredId = Math.max(state.lastAnsweredId, message.id);
  if (state.holdFor && state.holdFor.id === message.id) state.holdFor = null;
  // a refused probe leaves the server's goal and obstacle where they were
  if (message.id !== null && message.id === state.lastProbeId && !state.dragging) restoreServerPositions();
  settleWaiter(message.id, { error: message.message });
  // beside the field it names, when it is this page's probe or demo pick
  const row = message.id === null ? null
    : message.id === state.lastProbeId ? fieldNamedIn(message.message)
    : message.id === lastDemoId ? 'demo' : null;
  if (row) showFieldErrors(new Map([[row, `refused: ${message.message}`]]));
  else reportError(`server: ${message.message}`);
});

// The form's row a refusal is about: the field it names, else the policy's row.
function fieldNamedIn(text) {
  const quoted = /"(goal|obstacle|policy)"/.exec(text);
  if (quoted) return quoted[1];
  const named = /\b(goal|obstacle|policy)\b/.exec(text);
  return named ? named[1] : 'policy';
}

// At most one probe per PROBE_INTERVAL_MS; the value sent is read when it is sent, so the latest wins.
function requestProbe() {
  const wait = PROBE_INTERVAL_MS - (performance.now() - state.lastProbeSent);
  if (wait <= 0) {
    clearTimeout(state.probeTimer);
    state.probeTimer = null;
    sendProbe();
  } else if (state.probeTimer === null) {
    state.probeTimer = setTimeout(() => {
      state.probeTimer = null;
      sendProbe();
    }, wait);
  }
}

function sendFinalProbe() {
  clearTimeout(state.probeTimer);
  state.probeTimer = null;
  const id = sendProbe();
  if (id !== null) state.holdFor = { name: state.gizmoTarget, id, until: performance.now() + 2000 };
}

export const markers = { goal, obstacle };

export function attachGizmo(name) {
  const stackName = stackNameOf(name);
  const marker = stackName ? stackObjects.get(stackName) : markers[name];
  if (!marker) return;
  if (!stackName && !probeGroup.visible) {
    reportError('the probe is hidden while the view shows the stacking task: V (or "probe") shows it');
    return;
  }
  if (stackName && state.stack.status?.running) {
    reportError('the arm is running: nothing moves until it ends');
    return;
  }
  state.gizmoTarget = name;
  gizmo.showZ = !stackName; // the stacking objects stand on the table: x and y only
  if (marker.mesh.visible) gizmo.attach(marker.mesh);
  else gizmo.detach();
  document.getElementById('move-goal').classList.toggle('on', name === 'goal');
  document.getElementById('move-obstacle').classList.toggle('on', name === 'obstacle');
}
on('gizmo-target-removed', () => attachGizmo('goal'));

gizmo.addEventListener('dragging-changed', (event) => {
  orbit.enabled = !event.value;
  state.dragging = event.value;
  if (event.value) {
    state.dragMoved = false;
  } else if (state.dragMoved) {
    const stackName = stackNameOf(state.gizmoTarget);
    if (stackName) sendFinalStackMove(stackName);
    else sendFinalProbe();
  }
});

gizmo.addEventListener('objectChange', () => {
  const stackName = stackNameOf(state.gizmoTarget);
  if (stackName) {
    onStackDrag(stackName);
    return;
  }
  const marker = markers[state.gizmoTarget];
  if (marker === obstacle) obstacle.mesh.position.z = Math.max(0.005, obstacle.mesh.position.z);
  if (marker === goal) goal.mesh.position.z = Math.max(0, goal.mesh.position.z);
  if (marker) refreshMarker(marker);
  if (state.dragging) {
    state.dragMoved = true;
    requestProbe();
  }
});

// A click (not a drag, of the view or of the gizmo) on the goal, the
// obstacle or a stacking object gives it the gizmo. The gizmo's own listeners run first.
const raycaster = new THREE.Raycaster();
let pressAt = null;
renderer.domElement.addEventListener('pointerdown', (event) => {
  pressAt = { x: event.clientX, y: event.clientY };
  if (!state.dragging) state.dragMoved = false;
});
renderer.domElement.addEventListener('pointerup', (event) => {
  if (!pressAt) return;
  const moved = Math.hypot(event.clientX - pressAt.x, event.clientY - pressAt.y);
  pressAt = null;
  if (moved > 4 || state.dragMoved) return;
  const rect = renderer.domElement.getBoundingClientRect();
  const pointer = new THREE.Vector2(
    ((event.clientX - rect.left) / rect.width) * 2 - 1,
    -((event.clientY - rect.top) / rect.height) * 2 + 1,
  );
  raycaster.setFromCamera(pointer, camera);
  const probing = probeGroup.visible;
  const targets = [goal.mesh, obstacle.body].filter((o) => probing && o.visible && (o !== obstacle.body || obstacle.mesh.visible));
  for (const o of stackObjects.values()) if (o.mesh.visible) targets.push(...o.pick);
  const hit = raycaster.intersectObjects(targets, false)[0];
  if (!hit) return;
  const stackName = hit.object.userData.stackName;
  if (stackName) attachGizmo(stackTarget(stackName));
  else attachGizmo(hit.object === goal.mesh ? 'goal' : 'obstacle');
});

// The typed probe.
const form = elementOf('probe-form', HTMLFormElement);
const fields = ['gx', 'gy', 'gz', 'ox', 'oy', 'oz'].map((n) => /** @type {HTMLInputElement} */ (form.elements.namedItem(n)));

// The form follows the goal and the obstacle, unless the user is typing in it.
on('marker-moved', (marker) => {
  if (marker !== start && !state.formDirty) fillForm();
});

function fillForm() {
  const values = [...goal.mesh.position.toArray(), ...obstacle.mesh.position.toArray()];
  fields.forEach((field, i) => { field.value = values[i].toFixed(3); });
}

form.addEventListener('input', (event) => {
  if (event.target !== policySelect) state.formDirty = true;
  showFieldErrors(new Map());
});

// A refused value is said beside its field (row: goal, obstacle, policy, demo), the field marked.
const ROW_FIELDS = { goal: [0, 1, 2], obstacle: [3, 4, 5] };
/** @param {Map<string, string>} errors row -> what was refused */
function showFieldErrors(errors) {
  for (const slot of /** @type {NodeListOf<HTMLElement>} */ (document.querySelectorAll('#probe-panel .field-error'))) {
    const row = slot.dataset.for || 'demo';
    slot.textContent = errors.get(row) || '';
    slot.hidden = !errors.has(row);
  }
  for (const [row, indices] of Object.entries(ROW_FIELDS)) {
    // the values the page refused, else (the server named the row) all of the row's
    const own = indices.filter((i) => fields[i].dataset.refused === '1');
    const marked = own.length ? own : indices;
    for (const i of indices) {
      fields[i].classList.toggle('refused', errors.has(row) && marked.includes(i));
      if (!errors.size) fields[i].dataset.refused = '';
    }
  }
  elementOf('demo-index', HTMLInputElement).classList.toggle('refused', errors.has('demo'));
}

// Each typed value: a number within the protocol's limit of the origin; what is not, by its row.
function refusedFields(values) {
  const errors = new Map();
  fields.forEach((f, i) => {
    const row = i < 3 ? 'goal' : 'obstacle';
    const name = f.getAttribute('aria-label');
    let why = null;
    if (f.value.trim() === '' || !Number.isFinite(values[i])) why = `${name}: "${f.value}" is not a number`;
    else if (Math.abs(values[i]) > PROBE_LIMIT_M) why = `${name}: ${f.value} m is beyond ${PROBE_LIMIT_M} m of the origin (expected within ${PROBE_LIMIT_M} m)`;
    f.dataset.refused = why ? '1' : '';
    if (why) errors.set(row, errors.has(row) ? `${errors.get(row)}; ${why}` : why);
  });
  for (const row of errors.keys()) errors.set(row, `${errors.get(row)}: nothing was sent`);
  return errors;
}
form.addEventListener('keydown', (event) => {
  if (event.key === 'Escape') {
    state.formDirty = false;
    fillForm();
  }
});
form.addEventListener('submit', (event) => {
  event.preventDefault();
  const values = fields.map((f) => Number(f.value));
  const errors = refusedFields(values);
  showFieldErrors(errors);
  if (errors.size) {
    state.lastError = [...errors.values()].join('; ');
    return;
  }
  goal.mesh.position.set(values[0], values[1], values[2]);
  obstacle.mesh.position.set(values[3], values[4], values[5]);
  state.formDirty = false;
  refreshMarker(goal);
  refreshMarker(obstacle);
  sendProbe();
});

policySelect.addEventListener('change', () => {
  if (policySelect.value) sendProbe(policySelect.value);
});

document.getElementById('move-goal').addEventListener('click', () => attachGizmo('goal'));
document.getElementById('move-obstacle').addEventListener('click', () => attachGizmo('obstacle'));
let lastDemoId = 0; // this page's latest pick_demo: its refusal is said beside the field
document.getElementById('pick-demo').addEventListener('click', () => {
  const input = elementOf('demo-index', HTMLInputElement);
  const index = Number(input.value);
  if (input.value.trim() === '' || !Number.isInteger(index) || index < 0) {
    showFieldErrors(new Map([['demo', `demo index "${input.value}": a whole number from 0 is expected; nothing was sent`]]));
    return;
  }
  showFieldErrors(new Map());
  lastDemoId = state.nextId++;
  send({ type: 'pick_demo', id: lastDemoId, index });
});
elementOf('demo-index', HTMLInputElement).addEventListener('input', () => showFieldErrors(new Map()));
document.getElementById('clear-demo').addEventListener('click', () => {
  send({ type: 'pick_demo', id: state.nextId++, index: null });
});
