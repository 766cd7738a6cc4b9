// @ts-check
// The renderer, the camera and its controls, and the static ground (grid and axes).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { TransformControls } from 'three/addons/controls/TransformControls.js';
import { CSS2DRenderer, CSS2DObject } from 'three/addons/renderers/CSS2DRenderer.js';
import { BACKGROUND, layerOf } from './constants.js';
import { state } from './state.js';

const container = document.getElementById('viewport');
// Two canvases, one over the other (see ground.js): the ground
// one is drawn only when it changes, the top one every frame, transparent
// where nothing is drawn. preserveDrawingBuffer lets the screenshot read both.
export const pixelRatio = Math.min(window.devicePixelRatio || 1, 2);
export const groundRenderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
export const renderer = new THREE.WebGLRenderer({ antialias: false, alpha: true, preserveDrawingBuffer: true });
for (const r of [groundRenderer, renderer]) {
  r.setPixelRatio(pixelRatio);
  r.setSize(window.innerWidth, window.innerHeight);
  Object.assign(r.domElement.style, { position: 'absolute', top: '0', left: '0' });
  container.appendChild(r.domElement);
}
groundRenderer.domElement.style.pointerEvents = 'none';
renderer.setClearColor(0x000000, 0);

export const labelRenderer = new CSS2DRenderer();
labelRenderer.setSize(window.innerWidth, window.innerHeight);
labelRenderer.domElement.classList.add('label-layer');
Object.assign(labelRenderer.domElement.style, { position: 'absolute', top: '0', left: '0' });
container.appendChild(labelRenderer.domElement);

// Two scenes. `ground` holds what changes only with the view or with rare
// data: the background, grid, region, axes, outcome map, demonstrations and
// test rollouts; it is drawn on its own canvas when one of those changes.
// `scene` holds the rest and is drawn every frame on the canvas over it.
export const ground = new THREE.Scene();
ground.background = new THREE.Color(BACKGROUND);
export const scene = new THREE.Scene();

export const camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, 0.005, 50);
camera.up.set(0, 0, 1);

// The gizmo is made before the orbit controls so that its pointerdown runs
// first and can switch the orbit off before the orbit sees the press.
export const gizmo = new TransformControls(camera, renderer.domElement);
gizmo.setSize(0.75);
scene.add(gizmo.getHelper());

export const orbit = new OrbitControls(camera, renderer.domElement);
orbit.enableDamping = true;
orbit.addEventListener('start', () => { state.view = null; }); // the user's own view: presets no longer follow the scene
orbit.dampingFactor = 0.12;
orbit.screenSpacePanning = true;
orbit.minDistance = 0.05;
orbit.maxDistance = 10;

scene.add(new THREE.HemisphereLight(0xffffff, 0x2a3240, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(0.6, -0.8, 1.4);
scene.add(sun);

// ---------------------------------------------------------------- the static ground: grid and axes

// The ground's layers (region, grid, map) are opaque, drawn first in a fixed
// order and without depth: blending them would cost a software renderer a
// full-screen pass each. A colour at `opacity` over the background:
export function groundColor(color, opacity) {
  return new THREE.Color(BACKGROUND).lerp(new THREE.Color(color), opacity);
}

function makeGrid() {
  const minor = [];
  const major = [];
  const [x0, x1, y0, y1, step] = [-0.2, 0.8, -0.2, 0.7, 0.05];
  for (let i = 0; x0 + i * step <= x1 + 1e-9; i++) {
    const x = x0 + i * step;
    (i % 2 === 0 ? major : minor).push(x, y0, 0, x, y1, 0);
  }
  for (let i = 0; y0 + i * step <= y1 + 1e-9; i++) {
    const y = y0 + i * step;
    (i % 2 === 0 ? major : minor).push(x0, y, 0, x1, y, 0);
  }
  const group = new THREE.Group();
  for (const [points, color, opacity] of [[minor, 0x334050, 0.45], [major, 0x44546a, 0.7]]) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(points, 3));
    const lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({
      color: groundColor(color, opacity), depthWrite: false,
    }));
    lines.renderOrder = -3;
    group.add(lines);
  }
  return group;
}
ground.add(makeGrid());

export function makeLabel(text, className) {
  const element = document.createElement('div');
  element.className = `label ${className}`;
  element.textContent = text;
  const label = new CSS2DObject(element);
  label.userData.isLabel = true;
  label.visible = state.layers.labels;
  return label;
}

// An object of the scene shown as its layer's checkbox says.
export function setVisibleByLayer(object, path) {
  const layer = layerOf(path);
  object.userData.layer = layer;
  object.visible = state.layers[layer] !== false;
}

// Labels that would cover one another are moved down, each below the ones
// above it, after every render (the renderer sets each label's transform
// afresh, so the shift never accumulates). The axis letters stay put.
const LABEL_GAP_PX = 1;
export function declutterLabels() {
  const labels = /** @type {NodeListOf<HTMLElement>} */ (labelRenderer.domElement.querySelectorAll('.label'));
  const boxes = [];
  for (const element of labels) {
    if (element.style.display === 'none' || !element.textContent || element.classList.contains('axis')) continue;
    const r = element.getBoundingClientRect();
    if (r.width === 0) continue;
    boxes.push({ element, left: r.left, right: r.right, top: r.top, height: r.height });
  }
  boxes.sort((a, b) => a.top - b.top || a.left - b.left);
  const placed = [];
  for (const box of boxes) {
    let top = box.top;
    // Below every placed label it overlaps, until it overlaps none.
    for (let moved = true; moved;) {
      moved = false;
      for (const p of placed) {
        if (box.left < p.right && box.right > p.left && top < p.bottom && top + box.height > p.top) {
          top = p.bottom + LABEL_GAP_PX;
          moved = true;
        }
      }
    }
    if (top !== box.top) box.element.style.transform += ` translateY(${top - box.top}px)`;
    placed.push({ left: box.left, right: box.right, top, bottom: top + box.height });
  }
}

const axes = new THREE.AxesHelper(0.08);
ground.add(axes);
for (const [name, position, color] of [
  ['x', [0.095, 0, 0], '#ff6b6b'], ['y', [0, 0.095, 0], '#6bdc6b'], ['z', [0, 0, 0.095], '#6b9bff'],
]) {
  const label = makeLabel(name, 'axis');
  label.element.style.color = color;
  label.position.set(...position);
  scene.add(label);
}
