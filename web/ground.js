// @ts-check
// The ground canvas: the large static segment sets drawn apart from the live scene.
import * as THREE from 'three';
import { layerOf } from './constants.js';
import { state } from './state.js';
import { camera, ground, groundRenderer, pixelRatio, renderer, scene } from './view.js';
import { simplifySegments, updateLineObject, writeGeometry } from './lines.js';

// A software renderer (no GPU) pays for every segment and every pixel: the
// 544 demonstrations alone take longer than a frame, and so does any
// full-window copy. So the ground scene has its own canvas, drawn only when
// the view or its data change; the browser lays the top canvas over it.
// While it changes often (the camera moves, a drag updates the map) it is
// drawn at half resolution with a coarser copy of the demonstrations, and in
// full once it rests.
export const GROUND_PATHS = new Set(['/demos/hand', '/tests']);
const COARSE_ABOVE_SEGMENTS = 5000; // (after the first simplification)
const COARSE_TOLERANCE = 0.003; // m
const SETTLE_MS = 200;

export const groundCache = {
  dirty: true,
  coarse: false, // the canvas shows the coarse demonstrations
  drawnAt: -Infinity,
  view: new THREE.Matrix4(),
  projection: new THREE.Matrix4(),
  draws: 0,
};

// The orbit's damping leaves the camera moving by rounding errors; those are not a change of view.
function nearlyEqual(m, n) {
  for (let i = 0; i < 16; i++) if (Math.abs(m.elements[i] - n.elements[i]) > 1e-7) return false;
  return true;
}

export function drawFrame(now) {
  camera.updateMatrixWorld();
  if (!nearlyEqual(camera.matrixWorld, groundCache.view) || !nearlyEqual(camera.projectionMatrix, groundCache.projection)) {
    groundCache.view.copy(camera.matrixWorld);
    groundCache.projection.copy(camera.projectionMatrix);
    groundCache.dirty = true;
  }
  const busy = now - groundCache.drawnAt < SETTLE_MS;
  const refine = !groundCache.dirty && groundCache.coarse && !busy;
  if (groundCache.dirty || refine) {
    const coarse = groundCache.dirty && busy;
    showDemoDetail(coarse);
    const ratio = coarse ? pixelRatio / 2 : pixelRatio; // a moving picture can be blurred
    if (groundRenderer.getPixelRatio() !== ratio) groundRenderer.setPixelRatio(ratio);
    groundRenderer.render(ground, camera);
    groundCache.dirty = false;
    groundCache.coarse = coarse;
    if (!refine) groundCache.drawnAt = now;
    groundCache.draws++;
  }
  renderer.render(scene, camera);
}

function showDemoDetail(coarse) {
  for (const path of GROUND_PATHS) {
    const entry = state.nodes.get(path);
    if (!entry || !entry.object) continue;
    const visible = state.layers[layerOf(path)] !== false;
    entry.object.visible = visible && !(coarse && entry.coarse);
    if (entry.coarse) entry.coarse.visible = visible && coarse;
  }
}

// A ground node: its full line object and, when it was simplified, a coarse copy.
export function updateGroundNode(entry, node) {
  updateLineObject(entry, node, ground);
  groundCache.dirty = true;
  const fine = entry.object.geometry;
  const count = fine.drawRange.count;
  if (count / 2 <= COARSE_ABOVE_SEGMENTS) {
    if (entry.coarse) {
      entry.coarse.removeFromParent();
      entry.coarse.geometry.dispose();
      entry.coarse = null;
    }
    return;
  }
  const positions = fine.attributes.position.array.subarray(0, count * 3);
  const colors = fine.attributes.color ? fine.attributes.color.array.subarray(0, count * 3) : null;
  const simple = simplifySegments(positions, colors, COARSE_TOLERANCE);
  if (!entry.coarse) {
    entry.coarse = new THREE.LineSegments(new THREE.BufferGeometry(), entry.object.material);
    entry.coarse.frustumCulled = false;
    entry.coarse.visible = false;
    ground.add(entry.coarse);
  }
  const data = { position: simple.positions };
  if (simple.colors) data.color = simple.colors;
  writeGeometry(entry.coarse, data).setDrawRange(0, simple.positions.length / 3);
}
