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

// ---------------------------------------------------------------- labels laid out on screen

// After every render each label is where its object is (the renderer sets its
// transform afresh, so a shift never accumulates); then, in order of
// importance, each one that would cover a label already placed (or a panel)
// moves to the nearest free place around its object, and a leader line joins
// it to the object. No two labels' boxes overlap. The axis letters stay put.
const LABEL_GAP_PX = 2;
const LABEL_RINGS = 14; // candidate places: this many rings around the object
const leaders = document.createElementNS('http://www.w3.org/2000/svg', 'svg');
leaders.classList.add('label-leaders');
container.appendChild(leaders);

// Stacking objects first, then the probe's, then the plan's numbers.
function labelRank(element) {
  if (element.classList.contains('stack-object') || element.classList.contains('stack-home')) return 0;
  if (element.classList.contains('plan-index')) return 2;
  if (element.classList.contains('region-size')) return 3;
  return 1;
}

// The places a label of `w` x `h` may take around its own box `r`, nearest first.
function candidates(r, w, h) {
  const out = [[0, 0]];
  for (let ring = 1; ring <= LABEL_RINGS; ring++) {
    const dy = ring * (h + LABEL_GAP_PX);
    const dx = ring * (w / 2 + LABEL_GAP_PX);
    out.push([0, -dy], [0, dy], [dx, 0], [-dx, 0], [dx, -dy], [-dx, -dy], [dx, dy], [-dx, dy]);
  }
  return out.map(([dx, dy]) => ({ left: r.left + dx, top: r.top + dy, right: r.left + dx + w, bottom: r.top + dy + h }));
}

const overlaps = (a, b) => a.left < b.right + LABEL_GAP_PX && a.right + LABEL_GAP_PX > b.left
  && a.top < b.bottom + LABEL_GAP_PX && a.bottom + LABEL_GAP_PX > b.top;

// What labels keep clear of besides one another: the panels and the E-STOP.
function coveredRects() {
  const rects = [];
  for (const e of document.querySelectorAll('.dock > .panel, #estop')) {
    const r = e.getBoundingClientRect();
    if (r.width > 0 && r.height > 0) rects.push(r);
  }
  return rects;
}

// The first free place: clear of labels and panels, inside the window; else clear of labels.
function freePlace(box, placed, panels) {
  const places = candidates(box.r, box.r.width, box.r.height);
  const inside = (p) => p.left >= 0 && p.top >= 0 && p.right <= window.innerWidth && p.bottom <= window.innerHeight;
  const clear = (p) => !placed.some((q) => overlaps(p, q));
  return places.find((p) => clear(p) && inside(p) && !panels.some((q) => overlaps(p, q)))
    || places.find((p) => clear(p) && inside(p))
    || places.find(clear)
    || places[places.length - 1];
}

// Where each label's object is on screen (client pixels), by the label's element.
function labelAnchors() {
  const anchors = new Map();
  const v = new THREE.Vector3();
  scene.traverseVisible((o) => {
    if (!o.isCSS2DObject) return;
    o.getWorldPosition(v).project(camera);
    anchors.set(o.element, { x: ((v.x + 1) / 2) * window.innerWidth, y: ((1 - v.y) / 2) * window.innerHeight });
  });
  return anchors;
}

export function layoutLabels() {
  const anchors = labelAnchors();
  const boxes = [];
  for (const element of /** @type {NodeListOf<HTMLElement>} */ (labelRenderer.domElement.querySelectorAll('.label'))) {
    if (element.style.display === 'none' || !element.textContent || element.classList.contains('axis')) continue;
    const r = element.getBoundingClientRect();
    if (r.width === 0) continue;
    boxes.push({ element, r, rank: labelRank(element) });
  }
  boxes.sort((a, b) => a.rank - b.rank || a.r.top - b.r.top || a.r.left - b.r.left);
  const panels = coveredRects();
  const placed = [];
  const lines = [];
  for (const box of boxes) {
    const p = freePlace(box, placed, panels);
    const dx = p.left - box.r.left;
    const dy = p.top - box.r.top;
    if (dx !== 0 || dy !== 0) {
      box.element.style.transform += ` translate(${dx}px, ${dy}px)`;
      lines.push(leaderLine(anchors.get(box.element) || { x: (box.r.left + box.r.right) / 2, y: box.r.bottom }, p));
    }
    placed.push(p);
  }
  leaders.setAttribute('width', String(window.innerWidth));
  leaders.setAttribute('height', String(window.innerHeight));
  leaders.innerHTML = lines.join('');
}

// From the label's object to the nearest point of where the label went.
function leaderLine(from, to) {
  const [x0, y0] = [from.x, from.y];
  const x1 = Math.min(Math.max(x0, to.left), to.right);
  const y1 = Math.min(Math.max(y0, to.top), to.bottom);
  const f = (v) => v.toFixed(1);
  return `<line x1="${f(x0)}" y1="${f(y0)}" x2="${f(x1)}" y2="${f(y1)}"/><circle cx="${f(x0)}" cy="${f(y0)}" r="1.6"/>`;
}

// The leader lines drawn now, for the screenshot: [x0, y0, x1, y1] in client pixels.
export function leaderSegments() {
  return [...leaders.querySelectorAll('line')].map((l) => ['x1', 'y1', 'x2', 'y2'].map((k) => Number(l.getAttribute(k))));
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
