// @ts-check
// The browser view of an ibc-dmp session (docs/protocol.md, version 1).
//
// The server owns the scene tree; this page only draws it. Nodes arrive as
// binary frames and replace whatever was at their path; the page's own state
// is just what it needs to draw them and to let the user probe. This module
// starts the page (constants.js first: it sets three.js's z-up frame) and
// holds the screenshot and the test hooks.
//
// The modules import only downward, in this order (tests/page_modules.rs checks
// that no import runs round); a lower one tells the ones above it what happened
// through state.js's events:
//   constants, state, dom, colors,      the page's state and events, its elements, colours,
//   words                               the message kinds and the badges' words
//   view, lines, ground, markers,       three.js: the renderers and scenes, lines, the
//   outcome-map                         ground canvas, the probe's objects, the outcome map
//   frames                              frames drawn on request
//   task                                the task shown and the layer checkboxes
//   stack-scene                         the stacking scene's objects and paths
//   panels, connection                  the side panels; the websocket
//   stack-panel, probe-panel            the stacking task's requests; the probe's
//   nodes                               the server's scene tree, applied to all of the above
//   camera-views                        the camera presets and the page's keys
import * as THREE from 'three';
import { DEFAULTS } from './constants.js';
import { state } from './state.js';
import { camera, groundRenderer, labelRenderer, leaderSegments, renderer } from './view.js';
import { groundCache } from './ground.js';
import { goal, obstacle, refreshMarker, region, setRegion, start, workspace } from './markers.js';
import { drawContinuouslyUntil, renderedFrames, requestFrame } from './frames.js';
import { applyTask, chooseTask, setLayerBox } from './task.js';
import { measuredPaths, stackObjects } from './stack-scene.js';
import { banner, connect, setConnected } from './connection.js';
import { confirmBlocked, drawnPlanRevision, nextStep } from './stack-panel.js';
import { markers, sendProbe } from './probe-panel.js';
import './nodes.js'; // takes the server's nodes (connection.js's events)
import { cameraTween, frameView } from './camera-views.js';

// ---------------------------------------------------------------- screenshot

// Both canvases with the coordinate labels drawn over them (the labels are HTML).
function screenshot() {
  const source = renderer.domElement;
  const canvas = document.createElement('canvas');
  canvas.width = source.width;
  canvas.height = source.height;
  const ctx = canvas.getContext('2d');
  ctx.drawImage(groundRenderer.domElement, 0, 0, canvas.width, canvas.height);
  ctx.drawImage(source, 0, 0);
  const ratio = source.width / source.clientWidth;
  const canvasRect = source.getBoundingClientRect();
  // the leader lines of the labels moved away from their objects
  ctx.strokeStyle = 'rgba(215, 220, 228, 0.6)';
  ctx.lineWidth = ratio;
  for (const [x0, y0, x1, y1] of leaderSegments()) {
    ctx.beginPath();
    ctx.moveTo((x0 - canvasRect.left) * ratio, (y0 - canvasRect.top) * ratio);
    ctx.lineTo((x1 - canvasRect.left) * ratio, (y1 - canvasRect.top) * ratio);
    ctx.stroke();
  }
  ctx.font = `${11 * ratio}px ui-monospace, "DejaVu Sans Mono", monospace`;
  ctx.textBaseline = 'middle';
  for (const element of labelRenderer.domElement.querySelectorAll('.label')) {
    if (element.style.display === 'none' || !element.textContent) continue;
    const r = element.getBoundingClientRect();
    const x = (r.left - canvasRect.left) * ratio;
    const y = (r.top - canvasRect.top) * ratio;
    if (!element.classList.contains('axis')) {
      ctx.fillStyle = 'rgba(10, 12, 16, 0.72)';
      ctx.fillRect(x, y, r.width * ratio, r.height * ratio);
    }
    ctx.fillStyle = getComputedStyle(element).color;
    ctx.fillText(element.textContent, x + 5 * ratio, y + (r.height * ratio) / 2);
  }
  canvas.toBlob((blob) => {
    if (!blob) return;
    const link = document.createElement('a');
    link.href = URL.createObjectURL(blob);
    link.download = 'ibcdmp-view.png';
    link.click();
    setTimeout(() => URL.revokeObjectURL(link.href), 1000);
  }, 'image/png');
}
document.getElementById('screenshot').addEventListener('click', screenshot);

// ---------------------------------------------------------------- test hooks

window.__ibcdmp = {
  get ready() { return state.ready; },
  get session() { return state.session; },
  get connected() { return state.connected; },
  get probeRevision() { return state.probeRevision; },
  get pathPoints() { return state.pathPoints; },
  get fps() { return state.fps; },
  get nodes() { return state.nodes.size; },
  get lastError() { return state.lastError; },
  get gizmoTarget() { return state.gizmoTarget; },
  get groundDraws() { return groundCache.draws; },
  // the ground canvas shows the current view and data in full detail
  get groundSettled() { return !groundCache.dirty && !groundCache.coarse; },
  // a camera preset has arrived and the ground canvas shows it in full
  get viewSettled() { return cameraTween === null && !groundCache.dirty && !groundCache.coarse; },
  // true when the latest probe this page sent has been answered
  get probeSettled() { return state.lastAnsweredId >= state.lastProbeId; },
  hasNode(path) { return state.nodes.has(path); },
  // the stacking task, as /stack/status says and the panel shows
  get stackRevision() { return state.stack.status?.revision ?? null; },
  get stackPlanRevision() { return state.stack.status?.plan_revision ?? null; },
  get stackPlanCurrent() { return state.stack.status?.plan_current === true; },
  get stackPlanStatus() { return state.stack.status?.plan_status ?? null; },
  get stackRefused() { return state.stack.status?.refused ?? 0; },
  get stackRunning() { return state.stack.status?.running === true; },
  get stackMessage() { return state.stack.status?.message ?? null; },
  // { type: 'stack_ack' | 'error', message, revision, id, request } of the latest answer
  get stackLastAnswer() { return state.stack.lastAnswer ? { ...state.stack.lastAnswer } : null; },
  get stackMeasuredPoints() { return measuredPaths().reduce((n, entry) => n + (entry.points || 0), 0); },
  // the plan revision the measured paths drawn were run at (null: none drawn)
  get stackMeasuredRevision() { return state.stack.status?.measured_revision ?? null; },
  // what the panel says to do next: { kind, text } or null
  get stackNext() { return nextStep(state.stack.status); },
  // the stacking workspace drawn: { min, max, visible } (null before its node)
  get stackWorkspace() { return workspace.present ? { min: workspace.min, max: workspace.max, visible: workspace.group.visible } : null; },
  // the domain warnings the probe panel shows, and the refused values beside their fields (row -> text)
  get probeOutside() {
    const list = document.getElementById('probe-outside');
    return list.hidden ? [] : [...list.querySelectorAll('li')].map((li) => li.textContent);
  },
  get fieldErrors() {
    const shown = [.../** @type {NodeListOf<HTMLElement>} */ (document.querySelectorAll('.field-error'))].filter((e) => !e.hidden && e.textContent);
    return Object.fromEntries(shown.map((e) => [e.dataset.for || e.id, e.textContent]));
  },
  // every label drawn (not the axis letters): its text and client box, after the layout
  labelBoxes() {
    return [...labelRenderer.domElement.querySelectorAll('.label')]
      .filter((e) => e.style.display !== 'none' && e.textContent && !e.classList.contains('axis'))
      .map((e) => ({ text: e.textContent, box: e.getBoundingClientRect().toJSON() }))
      .filter((l) => l.box.width > 0);
  },
  // the revision the confirm button would send, or null while it is off
  get stackConfirmable() { return confirmBlocked() === null ? drawnPlanRevision() : null; },
  // client pixel coordinates and position of a stacking object ('red', 'orange', 'blue', 'cup', 'goal', 'home')
  stackScreenOf(name) {
    const o = stackObjects.get(name);
    if (!o || !o.mesh.visible) return null;
    const v = o.mesh.getWorldPosition(new THREE.Vector3()).project(camera);
    const rect = renderer.domElement.getBoundingClientRect();
    return { x: rect.left + ((v.x + 1) / 2) * rect.width, y: rect.top + ((1 - v.y) / 2) * rect.height };
  },
  stackPositionOf(name) {
    const o = stackObjects.get(name);
    return o ? o.mesh.position.toArray() : null;
  },
  // client pixel coordinates of the goal's or the obstacle's gizmo centre
  screenOf(name) {
    const marker = markers[name];
    if (!marker || !marker.mesh.visible) return null;
    const v = marker.mesh.getWorldPosition(new THREE.Vector3()).project(camera);
    const rect = renderer.domElement.getBoundingClientRect();
    return { x: rect.left + ((v.x + 1) / 2) * rect.width, y: rect.top + ((1 - v.y) / 2) * rect.height };
  },
  positionOf(name) {
    const marker = markers[name] || (name === 'start' ? start : null);
    return marker && marker.mesh.visible ? marker.mesh.position.toArray() : null;
  },
  // sends a probe and resolves once its answer has been drawn:
  // { revision, received_ms, ms } or { error, received_ms, ms }, times from sending
  probe(goalAt, obstacleAt, policy) {
    if (goalAt) goal.mesh.position.fromArray(goalAt);
    if (obstacleAt) obstacle.mesh.position.fromArray(obstacleAt);
    refreshMarker(goal);
    refreshMarker(obstacle);
    const t0 = performance.now();
    const id = sendProbe(policy);
    if (id === null) return Promise.resolve({ error: 'not connected', ms: 0 });
    return new Promise((resolve) => state.probeWaiters.set(id, { t0, resolve }));
  },
  // draws continuously for `ms` and resolves with the frames rendered per second
  measureFrames(ms) {
    const t0 = performance.now();
    const before = renderedFrames;
    drawContinuouslyUntil(t0 + ms);
    return new Promise((resolve) => setTimeout(() => {
      resolve(((renderedFrames - before) * 1000) / (performance.now() - t0));
    }, ms));
  },
  setLayer: setLayerBox,
  chooseTask,
};

// ---------------------------------------------------------------- start

setRegion(DEFAULTS.region.min, DEFAULTS.region.max); // frames the camera until the region node arrives
region.present = false;
frameView('iso', false);
applyTask();
setConnected(false);
banner.textContent = 'connecting…';
connect();
requestFrame();
