// The browser view of an ibc-dmp session (docs/protocol.md, version 1).
//
// The server owns the scene tree; this page only draws it. Nodes arrive as
// binary frames and replace whatever was at their path; the page's own state
// is just what it needs to draw them and to let the user probe.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { TransformControls } from 'three/addons/controls/TransformControls.js';
import { CSS2DRenderer, CSS2DObject } from 'three/addons/renderers/CSS2DRenderer.js';

// The paper's frame: z up, metres. Must be set before any object is made.
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);

// ---------------------------------------------------------------- constants

const SUBPROTOCOL = 'ibcdmp.v1';
const PROBE_INTERVAL_MS = 50; // the protocol's limit while dragging
const RECONNECT_FIRST_MS = 500;
const RECONNECT_MAX_MS = 5000;
const BACKGROUND = '#0f1218';

// The outcome map's fixed L-AR scale (clamped): the paper's baseline -8 is the
// bottom, a good path is around -4.
const LAR_MIN = -8;
const LAR_MAX = -3.5;
const LAR_TICKS = [-8, -7, -6, -5, -4, -3.5];
// Viridis-like from t = 0.2 to about 0.95, the bad end lifted: viridis' own dark purple
// is lost on the dark background. Violet (bad) to teal and yellow-green (good).
const LAR_STOPS = ['#6b4fbb', '#3f6fb5', '#2a8f8e', '#27ad81', '#7ad151', '#d2e21b'];
const COLLIDED_TILE = '#b3262e';
const COLLIDED_MARK = '#ffc9c9';

// Used until a node says otherwise.
const DEFAULTS = {
  region: { min: [0, 0], max: [0.6, 0.5] },
  start: '#7fd88f',
  goal: '#ffcf40',
  obstacle: '#d9623f',
  probePath: '#ff9a1f',
  line: '#9ecbff',
  pickedHand: '#ff77c8',
  pickedDmp: '#4fe0ff',
};
const SCENE_HEIGHT = 0.4; // the framed box: the region, z from 0 to this

// The stacking task (docs/protocol.md, "Stacking").
const STACK_MOVE_INTERVAL_MS = 100; // stack_move while dragging: each one is a new revision, planned again
const STACK_MOVABLE = ['red', 'orange', 'blue', 'cup', 'goal']; // the names stack_move takes
const STACK_COLORS = {
  plan: '#b0bec5',
  refused: '#ff1744',
  measured: '#76ff03',
  goal: '#00e676',
  home: '#ffd600',
  cup: '#eeeeee',
};
// A proposal's status as the objects show it: pending ones are see-through with a dashed outline.
const STACK_STATUS_OPACITY = { pending: 0.42, confirmed: 1, dispatched: 1, rejected: 0.22 };

// Which checkbox a path belongs to; everything else is always drawn.
function layerOf(path) {
  if (path === '/demos/hand') return 'demos';
  if (path.startsWith('/demos/picked')) return 'picked';
  if (path === '/tests') return 'tests';
  if (path.startsWith('/train/')) return 'train';
  if (path === '/probe/map') return 'map';
  if (path.startsWith('/stack/') || path === '/scan/path') return 'stack';
  return 'core';
}

// ---------------------------------------------------------------- state

const state = {
  socket: null,
  connected: false,
  reconnectDelay: RECONNECT_FIRST_MS,
  session: null,
  server: '',
  // /arm: the arm stacking plans run on and its link; /scan: the camera's scan
  arm: null,
  scan: null,
  // which task the view shows: 'auto' (the probe, then the stacking task once it has a scene), 'probe', 'stack', 'both'
  task: 'auto',
  taskApplied: null,
  // path -> { kind, props, arrays, object } of the scene as the server last sent it
  nodes: new Map(),
  // while a snapshot is arriving: path -> node, applied at snapshot_end
  pendingSnapshot: null,
  snapshotSeen: false,
  ready: false,
  nextId: 1,
  lastProbeId: 0, // the latest probe sent
  lastAnsweredId: 0, // the latest probe answered (result or error)
  probeRevision: 0,
  pathPoints: 0,
  lastError: null,
  layers: { core: true, demos: true, tests: true, train: true, map: true, picked: true, stack: true, labels: true },
  gizmoTarget: 'goal', // 'goal' | 'obstacle' | 'stack:<name>' (a stacking object, by its stack_move name)
  view: null, // the camera preset shown, until the user orbits
  dragging: false,
  dragMoved: false,
  // after a drag, ignore the server's echo of the dragged object until the final probe is answered
  holdFor: null, // { name, id, until }
  lastProbeSent: -Infinity,
  probeTimer: null,
  formDirty: false,
  fps: 0,
  legendDirty: true,
  runHistory: new Map(), // run name -> [{ episode, l_ar }]
  probeWaiters: new Map(), // id -> { t0, resolve } for the test hook
  afterRender: [],
  probePathColor: DEFAULTS.probePath,
  stack: {
    status: null, // the props of /stack/status, or null without a scene
    requests: new Map(), // id -> type of each stack_* request not answered yet
    lastAnswer: null, // { type, message, revision, id, request } of the latest stack_ack or error
    awaiting: null, // the id of a confirm or dispatch not answered yet (the e-stop never waits)
    lastMoveSent: -Infinity,
    moveTimer: null,
    dirty: true, // the panel needs drawing
  },
};

// ---------------------------------------------------------------- renderer, camera, controls

const container = document.getElementById('viewport');
// Two canvases, one over the other (see "the ground canvas" below): the ground
// one is drawn only when it changes, the top one every frame, transparent
// where nothing is drawn. preserveDrawingBuffer lets the screenshot read both.
const pixelRatio = Math.min(window.devicePixelRatio || 1, 2);
const groundRenderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
const renderer = new THREE.WebGLRenderer({ antialias: false, alpha: true, preserveDrawingBuffer: true });
for (const r of [groundRenderer, renderer]) {
  r.setPixelRatio(pixelRatio);
  r.setSize(window.innerWidth, window.innerHeight);
  Object.assign(r.domElement.style, { position: 'absolute', top: '0', left: '0' });
  container.appendChild(r.domElement);
}
groundRenderer.domElement.style.pointerEvents = 'none';
renderer.setClearColor(0x000000, 0);

const labelRenderer = new CSS2DRenderer();
labelRenderer.setSize(window.innerWidth, window.innerHeight);
labelRenderer.domElement.classList.add('label-layer');
Object.assign(labelRenderer.domElement.style, { position: 'absolute', top: '0', left: '0' });
container.appendChild(labelRenderer.domElement);

// Two scenes. `ground` holds what changes only with the view or with rare
// data: the background, grid, region, axes, outcome map, demonstrations and
// test rollouts; it is drawn on its own canvas when one of those changes.
// `scene` holds the rest and is drawn every frame on the canvas over it.
const ground = new THREE.Scene();
ground.background = new THREE.Color(BACKGROUND);
const scene = new THREE.Scene();

const camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, 0.005, 50);
camera.up.set(0, 0, 1);

// The gizmo is made before the orbit controls so that its pointerdown runs
// first and can switch the orbit off before the orbit sees the press.
const gizmo = new TransformControls(camera, renderer.domElement);
gizmo.setSize(0.75);
scene.add(gizmo.getHelper());

const orbit = new OrbitControls(camera, renderer.domElement);
orbit.enableDamping = true;
orbit.addEventListener('change', () => requestFrame());
orbit.addEventListener('start', () => { state.view = null; }); // the user's own view: presets no longer follow the scene
orbit.dampingFactor = 0.12;
orbit.screenSpacePanning = true;
orbit.minDistance = 0.05;
orbit.maxDistance = 10;

scene.add(new THREE.HemisphereLight(0xffffff, 0x2a3240, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(0.6, -0.8, 1.4);
scene.add(sun);

// ---------------------------------------------------------------- colour helpers

const _color = new THREE.Color();

function srgbToLinear(c) {
  return c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
}

const larStopColors = LAR_STOPS.map((s) => new THREE.Color(s));

// L-AR on the map's fixed scale, written (in the working colour space) into `out`.
function larColor(l, out) {
  const t = Number.isFinite(l) ? Math.min(1, Math.max(0, (l - LAR_MIN) / (LAR_MAX - LAR_MIN))) : 0;
  const x = t * (larStopColors.length - 1);
  const i = Math.min(larStopColors.length - 2, Math.floor(x));
  return out.copy(larStopColors[i]).lerp(larStopColors[i + 1], x - i);
}

function cssColor(c) {
  return typeof c === 'string' && /^#[0-9a-fA-F]{6}$/.test(c) ? c : null;
}

// ---------------------------------------------------------------- the static ground: grid and axes

// The ground's layers (region, grid, map) are opaque, drawn first in a fixed
// order and without depth: blending them would cost a software renderer a
// full-screen pass each. A colour at `opacity` over the background:
function groundColor(color, opacity) {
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

function makeLabel(text, className) {
  const element = document.createElement('div');
  element.className = `label ${className}`;
  element.textContent = text;
  const label = new CSS2DObject(element);
  label.userData.isLabel = true;
  label.visible = state.layers.labels;
  return label;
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

// ---------------------------------------------------------------- the fixed objects: region, start, goal, obstacle

const region = (() => {
  const group = new THREE.Group();
  const outlineGeometry = new THREE.BufferGeometry();
  outlineGeometry.setAttribute('position', new THREE.Float32BufferAttribute(new Float32Array(15), 3));
  const outline = new THREE.Line(outlineGeometry, new THREE.LineBasicMaterial({ color: 0x8fa3bf, depthWrite: false }));
  outline.renderOrder = -1;
  const fill = new THREE.Mesh(new THREE.PlaneGeometry(1, 1), new THREE.MeshBasicMaterial({
    color: groundColor(0x24303f, 0.6), depthWrite: false, side: THREE.DoubleSide,
  }));
  fill.renderOrder = -4;
  group.add(outline, fill);
  const sizeLabel = makeLabel('', 'axis');
  sizeLabel.element.style.color = '#8fa3bf';
  sizeLabel.element.style.fontWeight = 'normal';
  sizeLabel.visible = false;
  scene.add(sizeLabel);
  group.visible = false;
  ground.add(group);
  return { group, outline, fill, sizeLabel, min: DEFAULTS.region.min, max: DEFAULTS.region.max };
})();

function setRegion(min, max) {
  region.min = min;
  region.max = max;
  const z = 0.0006;
  const p = region.outline.geometry.attributes.position;
  const corners = [[min[0], min[1]], [max[0], min[1]], [max[0], max[1]], [min[0], max[1]], [min[0], min[1]]];
  corners.forEach(([x, y], i) => p.setXYZ(i, x, y, z));
  p.needsUpdate = true;
  region.outline.geometry.computeBoundingSphere();
  region.fill.position.set((min[0] + max[0]) / 2, (min[1] + max[1]) / 2, -0.0004);
  region.fill.scale.set(max[0] - min[0], max[1] - min[1], 1);
  region.sizeLabel.position.set((min[0] + max[0]) / 2, min[1] - 0.02, 0);
  region.sizeLabel.element.textContent = `${(max[0] - min[0]).toFixed(2)} × ${(max[1] - min[1]).toFixed(2)} m`;
  region.sizeLabel.visible = state.layers.labels;
  region.group.visible = true;
  groundCache.dirty = true;
}

// A sphere with a thin drop line to the ground (depth is hard to read otherwise).
function makeMarker(radius, color, labelClass) {
  const sphere = new THREE.Mesh(
    new THREE.SphereGeometry(radius, 24, 16),
    new THREE.MeshLambertMaterial({ color, emissive: color, emissiveIntensity: 0.3 }),
  );
  const dropGeometry = new THREE.BufferGeometry();
  dropGeometry.setAttribute('position', new THREE.Float32BufferAttribute([0, 0, 0, 0, 0, -1], 3));
  const drop = new THREE.Line(dropGeometry, new THREE.LineBasicMaterial({ color, transparent: true, opacity: 0.45 }));
  sphere.add(drop);
  const label = makeLabel('', labelClass);
  label.position.set(0, 0, radius * 1.6);
  label.center.set(0.5, 1);
  sphere.add(label);
  sphere.visible = false;
  scene.add(sphere);
  return { mesh: sphere, drop, label, name: labelClass };
}

const start = makeMarker(0.009, DEFAULTS.start, 'start');
const goal = makeMarker(0.012, DEFAULTS.goal, 'goal');

// A circle of radius 1 about z, as a closed line (rings are scaled copies).
const UNIT_CIRCLE = (() => {
  const points = [];
  for (let i = 0; i <= 64; i++) {
    const a = (i / 64) * Math.PI * 2;
    points.push(Math.cos(a), Math.sin(a), 0);
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(points, 3));
  return geometry;
})();

// A column standing on the ground: the probe's obstacle and the stacking cup.
// The group's origin is the centre of the cylinder's top (the obstacle x_b);
// the body reaches down to the ground, inside a faint shell of the band's radius.
function makeColumn(color, labelClass) {
  const group = new THREE.Group();
  const bodyMaterial = new THREE.MeshLambertMaterial({ color });
  const body = new THREE.Mesh(new THREE.CylinderGeometry(1, 1, 1, 48, 1), bodyMaterial);
  body.rotation.x = Math.PI / 2; // the cylinder's axis from y to z
  const band = new THREE.Mesh(new THREE.CylinderGeometry(1, 1, 1, 48, 1, true), new THREE.MeshBasicMaterial({
    color, transparent: true, opacity: 0.1, depthWrite: false, side: THREE.DoubleSide,
    forceSinglePass: true, // a faint shell: the order of its two sides does not show
  }));
  band.rotation.x = Math.PI / 2;
  const ringMaterial = new THREE.LineDashedMaterial({
    color, transparent: true, opacity: 0.55, dashSize: 0.12, gapSize: 0.08,
  });
  const topRing = new THREE.Line(UNIT_CIRCLE, ringMaterial);
  const groundRing = new THREE.Line(UNIT_CIRCLE, ringMaterial);
  topRing.computeLineDistances();
  groundRing.computeLineDistances();
  group.add(body, band, topRing, groundRing);
  const label = makeLabel('', labelClass);
  label.center.set(0, 0.5); // beside the top, so that it rarely covers the goal's label above the goal
  group.add(label);
  group.visible = false;
  scene.add(group);
  return { mesh: group, body, band, topRing, groundRing, label, radius: 0.03, bandRadius: 0.06 };
}

const obstacle = { ...makeColumn(DEFAULTS.obstacle, 'obstacle'), name: 'obstacle' };

// The cylinder follows its top: called whenever the column moves or changes size.
function shapeColumn(column) {
  const top = Math.max(0.002, column.mesh.position.z);
  const { radius, bandRadius } = column;
  column.body.scale.set(radius, top, radius);
  column.body.position.z = -top / 2;
  column.band.scale.set(bandRadius, top, bandRadius);
  column.band.position.z = -top / 2;
  column.topRing.scale.set(bandRadius, bandRadius, 1);
  column.groundRing.scale.set(bandRadius, bandRadius, 1);
  column.groundRing.position.z = -top + 0.001;
  column.label.position.set(0, 0, 0);
}

function formatPoint(p) {
  return `(${p.x.toFixed(3)}, ${p.y.toFixed(3)}, ${p.z.toFixed(3)})`;
}

function refreshMarker(marker) {
  const p = marker.mesh.position;
  if (marker === obstacle) {
    shapeColumn(obstacle);
    marker.label.element.textContent = `obstacle ${formatPoint(p)}`;
  } else {
    marker.drop.scale.set(1, 1, Math.max(1e-4, p.z));
    marker.label.element.textContent = `${marker.name} ${formatPoint(p)}`;
  }
  if (marker !== start && !state.formDirty) fillForm();
}

function setMaterialColor(material, color) {
  material.color.set(color);
  if (material.emissive) material.emissive.set(color);
}

// ---------------------------------------------------------------- drawn nodes: lines, segments, tiles

// Writes float arrays (3 per vertex) into an object's geometry, reusing its
// buffers while the data fits; larger data gets a new geometry (25 % spare)
// and the old one is disposed.
function writeGeometry(object, data) {
  let geometry = object.geometry;
  const fits = Object.entries(data).every(([name, a]) => geometry.getAttribute(name)?.array.length >= a.length);
  if (!fits) {
    const fresh = new THREE.BufferGeometry();
    for (const [name, a] of Object.entries(data)) {
      const attribute = new THREE.BufferAttribute(new Float32Array(Math.ceil((a.length * 1.25) / 3) * 3), 3);
      attribute.setUsage(THREE.DynamicDrawUsage);
      fresh.setAttribute(name, attribute);
    }
    if (geometry.index) fresh.setIndex(geometry.index);
    geometry.dispose();
    object.geometry = geometry = fresh;
  }
  for (const [name, a] of Object.entries(data)) {
    const attribute = geometry.getAttribute(name);
    attribute.array.set(a);
    attribute.clearUpdateRanges();
    attribute.addUpdateRange(0, a.length);
    attribute.needsUpdate = true;
  }
  return geometry;
}

// A line or segments object whose geometry is kept across updates of its path.
function makeLineObject(kind, opacity) {
  const geometry = new THREE.BufferGeometry();
  const material = new THREE.LineBasicMaterial({
    vertexColors: kind === 'segments',
    transparent: opacity < 1,
    opacity,
    depthWrite: opacity >= 1,
  });
  const object = kind === 'segments' ? new THREE.LineSegments(geometry, material) : new THREE.Line(geometry, material);
  object.frustumCulled = false; // the data changes under it; bounds are not worth recomputing
  return object;
}

function segmentOpacity(path, props) {
  if (Number.isFinite(props.opacity)) return props.opacity;
  if (path === '/demos/hand') return 0.16;
  if (path.endsWith('/history')) return 0.75;
  return 0.9;
}

function lineOpacity(props) {
  return Number.isFinite(props.opacity) ? props.opacity : 1;
}

// Large segment sets (the demonstrations, a run's previous episodes, the test
// rollouts) are drawn simplified: each polyline (segments joined end to start)
// by Douglas-Peucker within SIMPLIFY_TOLERANCE. A software renderer pays per
// segment; the DMP's paths are smooth and the shipped hand paths are resampled
// by linear interpolation, so most of their points lie on a line.
const SIMPLIFY_ABOVE_SEGMENTS = 2000;
const SIMPLIFY_TOLERANCE = 0.0004; // m: under a pixel when the region fills the window

function simplifySegments(positions, colors, tolerance) {
  const segments = Math.floor(positions.length / 6);
  const outPositions = new Float32Array(positions.length);
  const outColors = colors ? new Float32Array(positions.length) : null;
  const keep = new Uint8Array(segments + 1);
  const stack = [];
  let written = 0;
  const tol2 = tolerance * tolerance;
  let first = 0;
  while (first < segments) {
    // a chain: segments first..last-1, each starting where the previous one ended
    let last = first + 1;
    while (last < segments) {
      const a = (last - 1) * 6 + 3;
      const b = last * 6;
      if (positions[a] !== positions[b] || positions[a + 1] !== positions[b + 1] || positions[a + 2] !== positions[b + 2]) break;
      last++;
    }
    // chain vertices: starts of segments first..last-1, then the end of segment last-1
    const vertexAt = (k) => (k < last ? k * 6 : (last - 1) * 6 + 3);
    keep.fill(0, first, last + 1);
    keep[first] = 1;
    keep[last] = 1;
    stack.push(first, last);
    while (stack.length) {
      const j = stack.pop();
      const i = stack.pop();
      const pi = vertexAt(i);
      const pj = vertexAt(j);
      const dx = positions[pj] - positions[pi];
      const dy = positions[pj + 1] - positions[pi + 1];
      const dz = positions[pj + 2] - positions[pi + 2];
      const len2 = dx * dx + dy * dy + dz * dz;
      let worst = -1;
      let worstD2 = tol2;
      for (let k = i + 1; k < j; k++) {
        const pk = vertexAt(k);
        let ex = positions[pk] - positions[pi];
        let ey = positions[pk + 1] - positions[pi + 1];
        let ez = positions[pk + 2] - positions[pi + 2];
        if (len2 > 0) {
          const t = Math.min(1, Math.max(0, (ex * dx + ey * dy + ez * dz) / len2));
          ex -= t * dx;
          ey -= t * dy;
          ez -= t * dz;
        }
        const d2 = ex * ex + ey * ey + ez * ez;
        if (d2 > worstD2) {
          worstD2 = d2;
          worst = k;
        }
      }
      if (worst >= 0) {
        keep[worst] = 1;
        stack.push(i, worst, worst, j);
      }
    }
    let previous = first;
    for (let k = first + 1; k <= last; k++) {
      if (!keep[k]) continue;
      const a = vertexAt(previous);
      const b = vertexAt(k);
      outPositions.set(positions.subarray(a, a + 3), written);
      outPositions.set(positions.subarray(b, b + 3), written + 3);
      if (outColors) {
        outColors.set(colors.subarray(a, a + 3), written);
        outColors.set(colors.subarray(b, b + 3), written + 3);
      }
      written += 6;
      previous = k;
    }
    first = last;
  }
  return {
    positions: outPositions.subarray(0, written),
    colors: outColors ? outColors.subarray(0, written) : null,
  };
}

function updateLineObject(entry, node, parent = scene) {
  let positions = node.arrays.positions || new Float32Array(0);
  let colors = node.arrays.colors || null;
  if (node.kind === 'segments' && positions.length / 6 > SIMPLIFY_ABOVE_SEGMENTS) {
    const hasColors = colors && colors.length >= positions.length;
    const simple = simplifySegments(positions, hasColors ? colors : null, SIMPLIFY_TOLERANCE);
    positions = simple.positions;
    colors = simple.colors;
  }
  const count = Math.floor(positions.length / 3);
  const kind = node.kind;
  const opacity = kind === 'segments' ? segmentOpacity(node.path, node.props) : lineOpacity(node.props);
  if (!entry.object) {
    entry.object = makeLineObject(kind, opacity);
    parent.add(entry.object);
  }
  const object = entry.object;
  const data = { position: positions.subarray(0, count * 3) };
  if (kind === 'segments') {
    // the node's colours are sRGB; three.js blends vertex colours in linear space
    const linear = new Float32Array(count * 3);
    if (colors && colors.length >= count * 3) {
      for (let i = 0; i < count * 3; i++) linear[i] = srgbToLinear(colors[i]);
    } else {
      _color.set(cssColor(node.props.color) || DEFAULTS.line);
      for (let i = 0; i < count; i++) _color.toArray(linear, i * 3);
    }
    data.color = linear;
  } else {
    object.material.color.set(cssColor(node.props.color) || defaultLineColor(node.path));
  }
  writeGeometry(object, data).setDrawRange(0, count);
  object.material.opacity = opacity;
  object.material.transparent = opacity < 1;
  object.material.depthWrite = opacity >= 1;
}

function defaultLineColor(path) {
  if (path === '/demos/picked/hand') return DEFAULTS.pickedHand;
  if (path === '/demos/picked/dmp') return DEFAULTS.pickedDmp;
  return DEFAULTS.line;
}

// The probe path: a tube, so that it reads as the main thing in the scene.
const probePath = (() => {
  const material = new THREE.MeshLambertMaterial({
    color: DEFAULTS.probePath, emissive: DEFAULTS.probePath, emissiveIntensity: 0.3,
  });
  const mesh = new THREE.Mesh(new THREE.BufferGeometry(), material);
  mesh.visible = false;
  mesh.frustumCulled = false;
  scene.add(mesh);
  return { mesh };
})();

// positions: a flat Float32Array (x, y, z, ...) or an array of [x, y, z].
function flattenPositions(positions) {
  if (!positions) return new Float32Array(0);
  if (positions instanceof Float32Array) return positions;
  if (positions.length && Array.isArray(positions[0])) {
    const flat = new Float32Array(positions.length * 3);
    positions.forEach((p, i) => flat.set([p[0], p[1], p[2]], i * 3));
    return flat;
  }
  return Float32Array.from(positions);
}

// A tube along a path of flat x, y, z points, or null for fewer than two distinct points.
function tubeGeometry(flat, radius) {
  const points = [];
  for (let i = 0; i + 2 < flat.length; i += 3) {
    const p = new THREE.Vector3(flat[i], flat[i + 1], flat[i + 2]);
    if (!p.toArray().every(Number.isFinite)) continue;
    // repeated points (the DMP at rest) would give the tube no direction
    if (points.length && points[points.length - 1].distanceToSquared(p) < 1e-12) continue;
    points.push(p);
  }
  if (points.length < 2) return null;
  const curve = new THREE.CatmullRomCurve3(points, false, 'centripetal');
  const segments = Math.min(240, Math.max(16, points.length));
  return new THREE.TubeGeometry(curve, segments, radius, 6, false);
}

function drawProbePath(flat, color) {
  state.pathPoints = Math.floor(flat.length / 3);
  probePath.mesh.geometry.dispose();
  const tube = tubeGeometry(flat, 0.0035);
  if (!tube) {
    probePath.mesh.geometry = new THREE.BufferGeometry();
    probePath.mesh.visible = false;
    return;
  }
  probePath.mesh.geometry = tube;
  setMaterialColor(probePath.mesh.material, color || state.probePathColor);
  probePath.mesh.visible = true;
}

// The outcome map: one mesh of nx * ny quads on the ground, plus one set of
// crosses over the collided tiles.
const map = (() => {
  const tiles = new THREE.Mesh(new THREE.BufferGeometry(), new THREE.MeshBasicMaterial({
    vertexColors: true, depthWrite: false, side: THREE.DoubleSide,
  }));
  tiles.renderOrder = -2;
  tiles.frustumCulled = false;
  const marks = new THREE.LineSegments(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({
    color: COLLIDED_MARK, depthWrite: false,
  }));
  marks.renderOrder = -1;
  marks.frustumCulled = false;
  const group = new THREE.Group();
  group.add(tiles, marks);
  group.visible = false;
  group.userData.layer = 'map';
  ground.add(group);
  return { group, tiles, marks, nx: 0, ny: 0, props: null };
})();

function drawMap(node) {
  const { nx, ny, min, max } = node.props;
  const lar = node.arrays.l_ar || new Float32Array(0);
  const collided = node.arrays.collided || new Float32Array(0);
  if (!(nx > 0 && ny > 0 && Array.isArray(min) && Array.isArray(max)) || lar.length < nx * ny) {
    map.group.visible = false;
    return;
  }
  // min..max is the goal box the tiles cover; each tile's goal is its centre
  const n = nx * ny;
  const dx = (max[0] - min[0]) / nx;
  const dy = (max[1] - min[1]) / ny;
  const hx = dx * 0.46;
  const hy = dy * 0.46; // a hairline gap between tiles
  const z = 0.0012;
  if (map.nx !== nx || map.ny !== ny) {
    const index = new Uint32Array(n * 6);
    for (let t = 0; t < n; t++) index.set([t * 4, t * 4 + 1, t * 4 + 2, t * 4, t * 4 + 2, t * 4 + 3], t * 6);
    map.tiles.geometry.dispose();
    map.tiles.geometry = new THREE.BufferGeometry();
    map.tiles.geometry.setIndex(new THREE.BufferAttribute(index, 1));
    map.nx = nx;
    map.ny = ny;
  }
  const positions = new Float32Array(n * 12);
  const colors = new Float32Array(n * 12);
  const marks = [];
  const collidedColor = new THREE.Color(COLLIDED_TILE);
  const background = new THREE.Color(BACKGROUND);
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const t = j * nx + i; // row by row, x fastest
      const cx = min[0] + (i + 0.5) * dx;
      const cy = min[1] + (j + 0.5) * dy;
      positions.set([cx - hx, cy - hy, z, cx + hx, cy - hy, z, cx + hx, cy + hy, z, cx - hx, cy + hy, z], t * 12);
      const hit = collided[t] > 0.5;
      const c = hit ? collidedColor : larColor(lar[t], _color).lerp(background, 0.12); // a little below the lines drawn over it
      for (let k = 0; k < 4; k++) c.toArray(colors, t * 12 + k * 3);
      if (hit) {
        const mx = hx * 0.7;
        const my = hy * 0.7;
        marks.push(cx - mx, cy - my, z, cx + mx, cy + my, z, cx - mx, cy + my, z, cx + mx, cy - my, z);
      }
    }
  }
  writeGeometry(map.tiles, { position: positions, color: colors }).setDrawRange(0, n * 6);
  writeGeometry(map.marks, { position: new Float32Array(marks) }).setDrawRange(0, marks.length / 3);
  map.props = node.props;
  map.group.visible = state.layers.map;
  groundCache.dirty = true;
  const o = node.props.obstacle;
  const info = [];
  if (Number.isFinite(node.props.z)) info.push(`goals at z ${node.props.z.toFixed(3)}`);
  if (node.props.policy) info.push(node.props.policy);
  if (Array.isArray(o)) info.push(`obstacle (${o.map((v) => Number(v).toFixed(2)).join(', ')})`);
  document.getElementById('map-info').textContent = info.join(' · ');
}

// ---------------------------------------------------------------- the ground canvas

// A software renderer (no GPU) pays for every segment and every pixel: the
// 544 demonstrations alone take longer than a frame, and so does any
// full-window copy. So the ground scene has its own canvas, drawn only when
// the view or its data change; the browser lays the top canvas over it.
// While it changes often (the camera moves, a drag updates the map) it is
// drawn at half resolution with a coarser copy of the demonstrations, and in
// full once it rests.
const GROUND_PATHS = new Set(['/demos/hand', '/tests']);
const COARSE_ABOVE_SEGMENTS = 5000; // (after the first simplification)
const COARSE_TOLERANCE = 0.003; // m
const SETTLE_MS = 200;

const groundCache = {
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

function drawFrame(now) {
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
function updateGroundNode(entry, node) {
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

// ---------------------------------------------------------------- the stacking scene

// The cubes, the cup, GOAL and HOME of the stacking task, by the names the
// protocol gives them (stack_move's `object`; "home" does not move). Each
// one's group sits at its node's `position`: a cube's top-face centre, the
// cup's top centre, GOAL and HOME themselves. The gizmo calls them
// `stack:<name>`, apart from the probe's goal.
const stackObjects = new Map();

function stackTarget(name) {
  return `stack:${name}`;
}

function stackNameOf(target) {
  return typeof target === 'string' && target.startsWith('stack:') ? target.slice('stack:'.length) : null;
}

const UNIT_BOX = new THREE.BoxGeometry(1, 1, 1);
const UNIT_BOX_EDGES = new THREE.EdgesGeometry(UNIT_BOX);
const SHARED_GEOMETRIES = new Set([UNIT_BOX, UNIT_BOX_EDGES, UNIT_CIRCLE]);
const STATUS_COLORS = { pending: '#ffd27a', confirmed: '#5ed18a', dispatched: '#4fb3ff', rejected: '#ff5a5a' };

// An outline drawn dashed while its object's proposal waits for the operator, solid once confirmed.
function makeOutline(LineClass, geometry, dashSize, gapSize) {
  const solid = new LineClass(geometry, new THREE.LineBasicMaterial({ transparent: true, opacity: 0.9 }));
  const dashed = new LineClass(geometry, new THREE.LineDashedMaterial({ transparent: true, opacity: 0.95, dashSize, gapSize }));
  dashed.computeLineDistances();
  return { solid, dashed };
}

function statusOf(props) {
  return typeof props.status === 'string' ? props.status : 'pending';
}

// What a proposal's status looks like: see-through and dashed until the operator confirms.
function showStatus(o, status, text) {
  o.status = status;
  const dashed = status !== 'confirmed' && status !== 'dispatched';
  const color = STATUS_COLORS[status] || STATUS_COLORS.pending;
  for (const line of [o.outline.solid, o.outline.dashed]) line.material.color.set(color);
  o.outline.dashed.visible = dashed;
  o.outline.solid.visible = !dashed;
  if (o.body) {
    const opacity = STACK_STATUS_OPACITY[status] ?? 1;
    o.body.material.opacity = opacity;
    o.body.material.transparent = opacity < 1;
    o.body.material.depthWrite = opacity >= 1;
  }
  o.label.element.textContent = `${text} · ${status}`;
  o.label.element.className = `label stack-object ${o.kind} ${status}`;
}

function makeStackCube(name) {
  const mesh = new THREE.Group();
  // the unit cube, scaled to the edge and turned by the yaw, hangs below the top face
  const shape = new THREE.Group();
  const body = new THREE.Mesh(UNIT_BOX, new THREE.MeshLambertMaterial());
  const outline = makeOutline(THREE.LineSegments, UNIT_BOX_EDGES, 0.16, 0.1);
  shape.add(body, outline.solid, outline.dashed);
  const label = makeLabel('', 'stack-object');
  label.center.set(0.5, 1);
  label.position.z = 0.012;
  mesh.add(shape, label);
  return { name, kind: 'cube', mesh, shape, body, outline, label, pick: [body], edge: 0.05, extent: 0.05 };
}

function makeStackCup(name) {
  const column = makeColumn(STACK_COLORS.cup, 'stack-object');
  column.mesh.visible = true;
  const rim = new THREE.Group(); // the cup's own radius at its top, over the band's rings
  const outline = makeOutline(THREE.Line, UNIT_CIRCLE, 0.14, 0.09);
  rim.add(outline.solid, outline.dashed);
  column.mesh.add(rim);
  return { ...column, name, kind: 'cup', rim, outline, pick: [column.body], extent: 0.06 };
}

function makeStackGoal(name) {
  const mesh = new THREE.Group();
  const radius = 0.032; // about the bottom cube's footprint
  const disc = new THREE.Mesh(new THREE.CircleGeometry(1, 48), new THREE.MeshBasicMaterial({
    color: STACK_COLORS.goal, transparent: true, opacity: 0.2, depthWrite: false, side: THREE.DoubleSide,
  }));
  const outline = makeOutline(THREE.Line, UNIT_CIRCLE, 0.12, 0.08);
  const ring = new THREE.Group();
  ring.add(disc, outline.solid, outline.dashed);
  ring.scale.set(radius, radius, 1);
  ring.position.z = 0.001;
  const dot = new THREE.Mesh(new THREE.SphereGeometry(0.007, 20, 12), new THREE.MeshLambertMaterial({
    color: STACK_COLORS.goal, emissive: STACK_COLORS.goal, emissiveIntensity: 0.35,
  }));
  dot.position.z = 0.007;
  const label = makeLabel('', 'stack-object');
  label.center.set(0.5, 1);
  label.position.z = 0.018;
  mesh.add(ring, dot, label);
  return { name, kind: 'goal', mesh, disc, dot, outline, label, pick: [disc, dot], extent: radius };
}

function makeStackHome(name) {
  const marker = makeMarker(0.008, STACK_COLORS.home, 'stack-home');
  marker.mesh.visible = true;
  marker.label.element.textContent = 'HOME';
  return { name, kind: 'home', mesh: marker.mesh, drop: marker.drop, label: marker.label, pick: [], extent: 0.01 };
}

// The object drawn for a node, made on its first arrival.
function stackObjectFor(entry, path, name, make) {
  let o = entry.stackObject;
  if (!o || o.name !== name) {
    o = make(name);
    if (!o.mesh.parent) scene.add(o.mesh);
    setVisibleByLayer(o.mesh, path);
    stackObjects.set(name, o);
    for (const pick of o.pick) pick.userData.stackName = name;
    entry.stackObject = o;
    entry.object = o.mesh;
  }
  return o;
}

// The server's position, unless the operator's drag of it is still on its way.
function placeStackObject(o, p) {
  if (!(Array.isArray(p) && p.length === 3 && p.every(Number.isFinite))) return;
  o.serverPosition = p;
  if (!isHeld(stackTarget(o.name))) o.mesh.position.set(p[0], p[1], p[2]);
  shapeStackObject(o);
}

// What follows the object's height.
function shapeStackObject(o) {
  if (o.kind === 'cup') {
    shapeColumn(o);
    o.rim.scale.set(o.radius, o.radius, 1);
  } else if (o.kind === 'home') {
    o.drop.scale.set(1, 1, Math.max(1e-4, o.mesh.position.z));
  }
}

function applyStackObject(entry, node) {
  const { path, kind, props } = node;
  const color = cssColor(props.color);
  let o;
  if (kind === 'box') {
    o = stackObjectFor(entry, path, props.object || path.split('/').pop(), makeStackCube);
    if (Number.isFinite(props.edge) && props.edge > 0) o.edge = props.edge;
    o.shape.scale.setScalar(o.edge);
    o.shape.position.z = -o.edge / 2;
    o.shape.rotation.z = Number.isFinite(props.yaw) ? props.yaw : 0;
    o.extent = o.edge * Math.SQRT1_2;
    o.body.material.color.set(color || '#888888');
    showStatus(o, statusOf(props), props.label || `${o.name} cube`);
  } else if (kind === 'cylinder') {
    o = stackObjectFor(entry, path, props.object || 'cup', makeStackCup);
    if (Number.isFinite(props.radius)) o.radius = props.radius;
    if (Number.isFinite(props.band)) o.bandRadius = props.band;
    o.extent = o.bandRadius;
    if (color) {
      o.body.material.color.set(color);
      o.band.material.color.set(color);
      o.topRing.material.color.set(color);
    }
    showStatus(o, statusOf(props), props.label || 'cup');
  } else if (props.role === 'home' || path === '/stack/home') {
    o = stackObjectFor(entry, path, 'home', makeStackHome);
    if (color) setMaterialColor(o.mesh.material, color);
    o.label.element.textContent = props.label || 'HOME';
  } else if (props.role === 'stack_goal' || path === '/stack/goal') {
    o = stackObjectFor(entry, path, 'goal', makeStackGoal);
    if (color) {
      o.disc.material.color.set(color);
      setMaterialColor(o.dot.material, color);
    }
    showStatus(o, statusOf(props), props.label || 'GOAL');
  } else {
    applyOtherPoint(entry, props); // a point of a later server's
    return;
  }
  placeStackObject(o, props.position);
  syncStackGizmo();
}

// The six planned paths and the measured ones: tubes, so that they read at any zoom.
function applyStackPath(entry, node) {
  const { path, props } = node;
  const measured = path.startsWith('/stack/measured/');
  // the policy's own path where the refinement replaced it: faint, unlabelled
  const replaced = path.startsWith('/stack/policy_path/');
  if (!entry.object) {
    entry.object = new THREE.Mesh(new THREE.BufferGeometry(), new THREE.MeshLambertMaterial());
    entry.object.frustumCulled = false;
    if (!measured && !replaced) {
      entry.label = makeLabel('', 'plan-index');
      entry.label.center.set(0.5, 1);
      entry.object.add(entry.label);
    }
    scene.add(entry.object);
    setVisibleByLayer(entry.object, path);
  }
  const flat = flattenPositions(node.arrays.positions);
  entry.points = Math.floor(flat.length / 3);
  const refused = !measured && props.refused != null;
  const tube = tubeGeometry(flat, measured ? 0.0032 : refused ? 0.0026 : 0.0017);
  entry.object.geometry.dispose();
  entry.object.geometry = tube || new THREE.BufferGeometry();
  if (replaced) {
    const material = entry.object.material;
    setMaterialColor(material, cssColor(props.color) || STACK_COLORS.refused);
    material.opacity = Number.isFinite(props.opacity) ? props.opacity : 0.3;
    material.transparent = true;
    material.depthWrite = false;
  } else if (measured) {
    const color = cssColor(props.color) || STACK_COLORS.measured;
    setMaterialColor(entry.object.material, color);
    entry.object.material.emissiveIntensity = 0.75;
    entry.object.renderOrder = 1; // over the planned path it follows
    updateGripper();
  } else {
    const mid = Math.floor(entry.points / 2) * 3;
    if (entry.points > 0) entry.label.position.set(flat[mid], flat[mid + 1], flat[mid + 2] + 0.006);
    stylePlanPath(path, entry);
  }
}

// Drawn at the plan revision the status names, and that plan is the board's.
function planIsCurrent(props) {
  const s = state.stack.status;
  return !!s && s.plan_current === true && props.revision === s.plan_revision;
}

// Red when refused, faint when out of date: restyled whenever the status changes.
function stylePlanPath(path, entry) {
  const props = entry.props;
  const refused = props.refused != null;
  const current = planIsCurrent(props);
  const material = entry.object.material;
  setMaterialColor(material, refused ? STACK_COLORS.refused : cssColor(props.color) || STACK_COLORS.plan);
  material.emissiveIntensity = refused ? 0.55 : 0.25;
  const opacity = current ? 1 : 0.28;
  material.opacity = opacity;
  material.transparent = opacity < 1;
  material.depthWrite = opacity >= 1;
  const index = Number(path.split('/').pop()) + 1;
  entry.label.element.textContent = refused ? `${index} refused` : String(index);
  entry.label.element.className = `label plan-index${refused ? ' refused' : ''}${current ? '' : ' stale'}`;
}

// Where the arm is: the last measured pose.
const stackGripper = (() => {
  const mesh = new THREE.Mesh(new THREE.SphereGeometry(0.0075, 20, 12), new THREE.MeshLambertMaterial({
    color: STACK_COLORS.measured, emissive: STACK_COLORS.measured, emissiveIntensity: 0.6,
  }));
  mesh.visible = false;
  scene.add(mesh);
  return mesh;
})();

function measuredPaths() {
  const paths = [];
  for (const [path, entry] of state.nodes) if (path.startsWith('/stack/measured/')) paths.push(entry);
  return paths;
}

function updateGripper() {
  let last = null;
  let lastIndex = -1;
  for (const [path, entry] of state.nodes) {
    const m = /^\/stack\/measured\/(\d+)$/.exec(path);
    if (m && entry.points > 0 && Number(m[1]) > lastIndex) {
      last = entry;
      lastIndex = Number(m[1]);
    }
  }
  stackGripper.visible = !!last && state.layers.stack;
  if (last) {
    const a = last.arrays.positions;
    const i = (last.points - 1) * 3;
    stackGripper.position.set(a[i], a[i + 1], a[i + 2]);
  }
}

function applyStackStatus(props) {
  const appeared = state.stack.status === null;
  state.stack.status = props;
  applyTask();
  // the stacking objects reach beyond the region: the preset shown takes them in
  // (at once in the page's first snapshot: nothing has been seen to move yet)
  if (appeared && state.view) frameView(state.view, state.snapshotSeen);
  for (const [path, entry] of state.nodes) {
    if (path.startsWith('/stack/plan/') && entry.object) stylePlanPath(path, entry);
  }
  const hold = state.holdFor;
  if (hold && hold.stack && hold.revision !== null && props.revision >= hold.revision) releaseStackHold();
  syncStackGizmo();
  updateGripper();
  state.stack.dirty = true;
}

// Nothing moves while the arm runs: the gizmo leaves a stacking object then, and comes back after.
function syncStackGizmo() {
  const o = stackObjects.get(stackNameOf(state.gizmoTarget));
  if (!o) return;
  const running = !!state.stack.status?.running;
  if (running && gizmo.object === o.mesh && !state.dragging) gizmo.detach();
  if (!running && gizmo.object !== o.mesh && o.mesh.visible) gizmo.attach(o.mesh);
}

// A /stack node removed: its object, its labels' elements (CSS2D leaves those of children behind).
function forgetStackNode(path, entry) {
  const o = entry.stackObject;
  if (entry.object) {
    if (gizmo.object === entry.object) gizmo.detach();
    entry.object.traverse((child) => {
      if (child.isCSS2DObject) child.element.remove();
      if (child.geometry && !SHARED_GEOMETRIES.has(child.geometry)) child.geometry.dispose();
      child.material?.dispose();
    });
  }
  if (o && stackObjects.get(o.name) === o) {
    stackObjects.delete(o.name);
    if (state.gizmoTarget === stackTarget(o.name)) attachGizmo('goal'); // the probe's goal has it again
  }
  if (path === '/stack/status') {
    state.stack.status = null;
    applyTask();
  }
  if (path.startsWith('/stack/measured/')) updateGripper();
  state.stack.dirty = true;
}

// ---------------------------------------------------------------- applying nodes

// Decodes a node frame; the arrays are views over the frame's buffer.
function decodeNode(buffer) {
  const view = new DataView(buffer);
  if (buffer.byteLength < 4) throw new Error(`node frame of ${buffer.byteLength} bytes, expected at least 4`);
  const n = view.getUint32(0, true);
  if (4 + n > buffer.byteLength) throw new Error(`node header of ${n} bytes in a frame of ${buffer.byteLength}`);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
  const arrays = {};
  let offset = 4 + n;
  for (const [name, count] of header.arrays || []) {
    if (offset + count * 4 > buffer.byteLength) {
      throw new Error(`node ${header.path}: array ${name} of ${count} floats runs past the frame`);
    }
    // an unpadded header would misalign the view; copy rather than fail
    arrays[name] = offset % 4 === 0
      ? new Float32Array(buffer, offset, count)
      : new Float32Array(buffer.slice(offset, offset + count * 4));
    offset += count * 4;
  }
  return { path: header.path, kind: header.kind, props: header.props || {}, arrays };
}

function setVisibleByLayer(object, path) {
  const layer = layerOf(path);
  object.userData.layer = layer;
  object.visible = state.layers[layer] !== false;
}

function applyNode(node) {
  const { path, kind, props } = node;
  if (typeof path !== 'string') return;
  const old = state.nodes.get(path);
  const entry = old && old.kind === kind ? old : { object: null };
  if (old && old !== entry) removeOne(path);
  entry.kind = kind;
  entry.props = props;
  entry.arrays = node.arrays;
  state.nodes.set(path, entry);
  if (!old || old.props?.color !== props.color || old.props?.label !== props.label) state.legendDirty = true;

  switch (kind) {
    case 'region':
      if (Array.isArray(props.min) && Array.isArray(props.max)) setRegion(props.min, props.max);
      break;
    case 'point': {
      const marker = markerOf(path, kind, props);
      if (marker) applyMarker(marker, props);
      else if (path.startsWith('/stack/')) applyStackObject(entry, node);
      else applyOtherPoint(entry, props);
      break;
    }
    case 'box':
      applyStackObject(entry, node);
      break;
    case 'cylinder':
      if (props.role === 'cup' || path === '/stack/cup') applyStackObject(entry, node);
      else if (markerOf(path, kind, props) === obstacle) {
        if (Number.isFinite(props.radius)) obstacle.radius = props.radius;
        if (Number.isFinite(props.band)) obstacle.bandRadius = props.band;
        applyMarker(obstacle, props);
      }
      break;
    case 'line':
      if (path === '/probe/path') applyProbePathNode(props, node.arrays);
      else if (path.startsWith('/stack/')) applyStackPath(entry, node);
      else {
        updateLineObject(entry, node);
        setVisibleByLayer(entry.object, path);
      }
      break;
    case 'segments':
      if (GROUND_PATHS.has(path)) updateGroundNode(entry, node);
      else {
        updateLineObject(entry, node);
        setVisibleByLayer(entry.object, path);
      }
      if (path === '/demos/hand' && Number.isFinite(props.count)) setDemoCount(props.count);
      break;
    case 'tiles':
      drawMap(node);
      break;
    case 'status':
      renderStatus(props);
      break;
    case 'stack':
      applyStackStatus(props);
      break;
    case 'arm':
      state.arm = props;
      state.stack.dirty = true;
      break;
    case 'scan':
      state.scan = props;
      state.stack.dirty = true;
      break;
    case 'camera':
      renderCamera(props);
      break;
    default:
      break; // a kind this page does not know: kept in the tree, not drawn
  }
  if (path.startsWith('/stack/')) state.stack.dirty = true;
}

// The start, the goal and the obstacle, by their role (or their path).
function markerOf(path, kind, props) {
  if (kind === 'point' && (props.role === 'goal' || path === '/probe/goal')) return goal;
  if (kind === 'point' && (props.role === 'start' || path === '/world/start')) return start;
  if (kind === 'cylinder' && (props.role === 'obstacle' || path === '/probe/obstacle')) return obstacle;
  return null;
}

function applyMarker(marker, props) {
  const color = cssColor(props.color);
  if (color && marker !== obstacle) setMaterialColor(marker.mesh.material, color);
  if (color && marker === obstacle) {
    obstacle.body.material.color.set(color);
    obstacle.band.material.color.set(color);
    obstacle.topRing.material.color.set(color);
  }
  const p = props.position;
  if (Array.isArray(p) && p.length === 3 && p.every(Number.isFinite)) {
    marker.serverPosition = p;
    if (!isHeld(marker.name)) marker.mesh.position.set(p[0], p[1], p[2]);
  }
  marker.mesh.visible = true;
  refreshMarker(marker);
  if (marker.name === state.gizmoTarget && gizmo.object !== marker.mesh) gizmo.attach(marker.mesh);
}

function restoreServerPositions() {
  for (const marker of [goal, obstacle]) {
    if (!marker.serverPosition) continue;
    marker.mesh.position.fromArray(marker.serverPosition);
    refreshMarker(marker);
  }
}

// A point the page has no role for (a later server's): a small sphere.
function applyOtherPoint(entry, props) {
  if (!entry.object) {
    entry.object = new THREE.Mesh(new THREE.SphereGeometry(0.006, 16, 12), new THREE.MeshLambertMaterial());
    scene.add(entry.object);
  }
  setMaterialColor(entry.object.material, cssColor(props.color) || DEFAULTS.line);
  const p = props.position;
  if (Array.isArray(p) && p.length === 3) entry.object.position.set(p[0], p[1], p[2]);
}

// The user's drag wins over the server's echo of it.
function isHeld(name) {
  if (state.dragging && state.gizmoTarget === name) return true;
  const hold = state.holdFor;
  if (hold && hold.name === name) {
    if (performance.now() < hold.until) return true;
    state.holdFor = null;
  }
  return false;
}

function applyProbePathNode(props, arrays) {
  const revision = Number.isFinite(props.revision) ? props.revision : null;
  if (revision !== null && revision < state.probeRevision) return; // an older probe than the one shown
  if (cssColor(props.color)) state.probePathColor = props.color;
  if (revision !== null) state.probeRevision = revision;
  drawProbePath(flattenPositions(arrays.positions), state.probePathColor);
  renderProbeResult(props);
}

function removeOne(path) {
  const entry = state.nodes.get(path);
  if (!entry) return;
  state.nodes.delete(path);
  state.legendDirty = true;
  if (entry.object) {
    entry.object.removeFromParent();
    entry.object.geometry?.dispose();
    entry.object.material?.dispose();
  }
  if (entry.coarse) {
    entry.coarse.removeFromParent();
    entry.coarse.geometry.dispose();
  }
  if (GROUND_PATHS.has(path) || entry.kind === 'region' || entry.kind === 'tiles') groundCache.dirty = true;
  switch (entry.kind) {
    case 'region': region.group.visible = false; region.sizeLabel.visible = false; break;
    case 'point':
    case 'cylinder': {
      const marker = markerOf(path, entry.kind, entry.props);
      if (marker) {
        marker.mesh.visible = false;
        if (gizmo.object === marker.mesh) gizmo.detach();
      }
      break;
    }
    case 'line':
      if (path === '/probe/path') {
        probePath.mesh.visible = false;
        state.pathPoints = 0;
      }
      break;
    case 'tiles': map.group.visible = false; map.props = null; break;
    case 'status': renderStatus({ runs: [], policies: [], notices: [] }); break;
    case 'camera': renderCamera(null); break;
    case 'arm': state.arm = null; state.stack.dirty = true; break;
    case 'scan': state.scan = null; state.stack.dirty = true; break;
    default: break;
  }
  if (path.startsWith('/stack/')) forgetStackNode(path, entry);
}

// `remove` takes the node at the path and every node below it.
function removeSubtree(path) {
  const prefix = path.endsWith('/') ? path : `${path}/`;
  for (const p of [...state.nodes.keys()]) {
    if (p === path || p.startsWith(prefix)) removeOne(p);
  }
}

function clearScene() {
  for (const p of [...state.nodes.keys()]) removeOne(p);
  state.probeRevision = 0;
  state.pathPoints = 0;
  state.runHistory.clear();
}

// ---------------------------------------------------------------- the connection

const banner = document.getElementById('banner');
const connBadge = document.getElementById('conn');

function socketUrl() {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const token = pageToken();
  const query = token ? `?token=${encodeURIComponent(token)}` : '';
  return `${scheme}//${location.host}/ws${query}`;
}

function setConnected(up) {
  state.connected = up;
  connBadge.textContent = up ? 'live' : 'offline';
  connBadge.className = `conn ${up ? 'up' : 'down'}`;
  banner.hidden = up;
  state.stack.dirty = true; // its buttons need the connection
  requestFrame();
}

function connect() {
  let socket;
  try {
    socket = new WebSocket(socketUrl(), SUBPROTOCOL);
  } catch (err) {
    state.lastError = String(err);
    scheduleReconnect();
    return;
  }
  socket.binaryType = 'arraybuffer';
  state.socket = socket;
  socket.onmessage = (event) => {
    try {
      if (typeof event.data === 'string') onText(JSON.parse(event.data));
      else applyOrBuffer(decodeNode(event.data));
    } catch (err) {
      reportError(`bad message from the server: ${err.message}`);
    }
    requestFrame();
  };
  socket.onclose = () => {
    if (state.socket !== socket) return;
    state.socket = null;
    state.pendingSnapshot = null;
    // nothing is queued for the next connection: an answer lost with this one is not waited for
    clearTimeout(state.stack.moveTimer);
    state.stack.moveTimer = null;
    state.stack.requests.clear();
    state.stack.awaiting = null;
    setConnected(false);
    banner.textContent = 'disconnected — reconnecting…';
    scheduleReconnect();
  };
  socket.onerror = () => {}; // onclose follows and reconnects
}

function scheduleReconnect() {
  const delay = state.reconnectDelay;
  state.reconnectDelay = Math.min(RECONNECT_MAX_MS, delay * 2);
  setTimeout(connect, delay);
}

function send(message) {
  if (!state.socket || state.socket.readyState !== WebSocket.OPEN) return false;
  state.socket.send(JSON.stringify(message));
  return true;
}

function applyOrBuffer(node) {
  if (state.pendingSnapshot) state.pendingSnapshot.set(node.path, node);
  else applyNode(node);
}

function onText(message) {
  switch (message.type) {
    case 'hello': {
      if (message.protocol !== 1) reportError(`server speaks protocol ${message.protocol}, this page 1`);
      if (state.session !== null && message.session !== state.session) clearScene();
      state.session = message.session;
      state.server = message.server || '';
      state.reconnectDelay = RECONNECT_FIRST_MS;
      const sessionLine = document.getElementById('session');
      sessionLine.textContent = `${state.server} · session ${message.session}`;
      sessionLine.title = message.frame ? `frame: ${message.frame}` : '';
      setConnected(true);
      break;
    }
    case 'snapshot':
      state.pendingSnapshot = new Map();
      break;
    case 'snapshot_end': {
      // the snapshot is the whole scene: drop what it does not hold, apply what it does
      const nodes = state.pendingSnapshot || new Map();
      state.pendingSnapshot = null;
      for (const p of [...state.nodes.keys()]) if (!nodes.has(p)) removeOne(p);
      for (const node of nodes.values()) applyNode(node);
      state.snapshotSeen = true;
      break;
    }
    case 'remove':
      if (typeof message.path !== 'string') break;
      if (state.pendingSnapshot) {
        for (const p of [...state.pendingSnapshot.keys()]) {
          if (p === message.path || p.startsWith(`${message.path}/`)) state.pendingSnapshot.delete(p);
        }
      } else removeSubtree(message.path);
      break;
    case 'probe_result':
      onProbeResult(message);
      break;
    case 'stack_ack':
      onStackAnswer(message);
      break;
    case 'error':
      if (state.stack.requests.has(message.id)) {
        onStackAnswer(message);
        break;
      }
      if (Number.isFinite(message.id)) state.lastAnsweredId = Math.max(state.lastAnsweredId, message.id);
      if (state.holdFor && state.holdFor.id === message.id) state.holdFor = null;
      // a refused probe leaves the server's goal and obstacle where they were
      if (message.id !== null && message.id === state.lastProbeId && !state.dragging) restoreServerPositions();
      settleWaiter(message.id, { error: message.message });
      reportError(`server: ${message.message}`);
      break;
    default:
      break; // newer servers may say more; version 1 pages ignore it
  }
}

function onProbeResult(message) {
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

// ---------------------------------------------------------------- probing

function round5(v) {
  return Math.round(v * 1e5) / 1e5;
}

function sendProbe(policy) {
  const id = state.nextId++;
  const message = {
    type: 'probe',
    id,
    goal: goal.mesh.position.toArray().map(round5),
    obstacle: obstacle.mesh.position.toArray().map(round5),
  };
  if (policy) message.policy = policy;
  state.lastProbeSent = performance.now();
  if (!send(message)) return null;
  state.lastProbeId = id;
  return id;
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

const markers = { goal, obstacle };

function attachGizmo(name) {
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
const form = document.getElementById('probe-form');
const fields = ['gx', 'gy', 'gz', 'ox', 'oy', 'oz'].map((n) => form.elements[n]);

function fillForm() {
  const values = [...goal.mesh.position.toArray(), ...obstacle.mesh.position.toArray()];
  fields.forEach((field, i) => { field.value = values[i].toFixed(3); });
}

form.addEventListener('input', (event) => {
  if (event.target !== form.elements.policy) state.formDirty = true;
});
form.addEventListener('keydown', (event) => {
  if (event.key === 'Escape') {
    state.formDirty = false;
    fillForm();
  }
});
form.addEventListener('submit', (event) => {
  event.preventDefault();
  const values = fields.map((f) => Number(f.value));
  const bad = fields.find((f, i) => f.value.trim() === '' || !Number.isFinite(values[i]));
  if (bad) {
    reportError(`${bad.getAttribute('aria-label')}: "${bad.value}" is not a number`);
    return;
  }
  goal.mesh.position.set(values[0], values[1], values[2]);
  obstacle.mesh.position.set(values[3], values[4], values[5]);
  state.formDirty = false;
  refreshMarker(goal);
  refreshMarker(obstacle);
  sendProbe();
});

const policySelect = document.getElementById('policy');
policySelect.addEventListener('change', () => {
  if (policySelect.value) sendProbe(policySelect.value);
});

document.getElementById('move-goal').addEventListener('click', () => attachGizmo('goal'));
document.getElementById('move-obstacle').addEventListener('click', () => attachGizmo('obstacle'));
document.getElementById('pick-demo').addEventListener('click', () => {
  const index = Number(document.getElementById('demo-index').value);
  if (!Number.isInteger(index) || index < 0) {
    reportError('demo index: a whole number from 0 is expected');
    return;
  }
  send({ type: 'pick_demo', id: state.nextId++, index });
});
document.getElementById('clear-demo').addEventListener('click', () => {
  send({ type: 'pick_demo', id: state.nextId++, index: null });
});

// ---------------------------------------------------------------- stacking: requests and the panel

// The session's token, from the page's own URL (the one the server printed):
// a confirmation and a dispatch carry it, also on loopback.
function pageToken() {
  return new URLSearchParams(location.search).get('token');
}

// Sends a stack_* request; its answer (stack_ack or error) is shown in the panel.
function stackRequest(message) {
  const id = state.nextId++;
  if (!send({ ...message, id })) {
    noteStackAnswer({ type: 'error', id: null, revision: null, message: 'not connected: nothing was sent' }, message.type);
    return null;
  }
  state.stack.requests.set(id, message.type);
  state.stack.dirty = true;
  return id;
}

function noteStackAnswer(message, request) {
  state.stack.lastAnswer = {
    type: message.type,
    message: String(message.message ?? ''),
    revision: Number.isFinite(message.revision) ? message.revision : null,
    id: Number.isFinite(message.id) ? message.id : null,
    request,
  };
  state.stack.dirty = true;
  if (message.type === 'error') {
    state.lastError = message.message;
    // the panel says it; the toast says it too when the panel is folded away
    if (document.getElementById('stack-panel').classList.contains('collapsed')) reportError(`${request}: ${message.message}`);
  }
}

function onStackAnswer(message) {
  const request = state.stack.requests.get(message.id);
  state.stack.requests.delete(message.id);
  if (state.stack.awaiting === message.id) state.stack.awaiting = null;
  noteStackAnswer(message, request);
  const hold = state.holdFor;
  if (hold && hold.stack && message.id >= hold.id) {
    // a refused move puts the object back; an accepted one waits for the status of its revision
    if (message.type === 'error') releaseStackHold();
    else hold.revision = message.revision;
  }
}

// stack_move's position: a cube's top face stays at its edge above the table; the cup's base and GOAL on it.
function stackMovePosition(o) {
  const p = o.mesh.position;
  return [round5(p.x), round5(p.y), o.kind === 'cube' ? round5(o.edge) : 0];
}

function sendStackMove(name) {
  const o = stackObjects.get(name);
  if (!o) return null;
  state.stack.lastMoveSent = performance.now();
  return stackRequest({ type: 'stack_move', object: name, position: stackMovePosition(o) });
}

// At most one stack_move per STACK_MOVE_INTERVAL_MS while dragging; the position is read when sent, so the latest wins.
function requestStackMove(name) {
  const wait = STACK_MOVE_INTERVAL_MS - (performance.now() - state.stack.lastMoveSent);
  if (wait <= 0) {
    clearTimeout(state.stack.moveTimer);
    state.stack.moveTimer = null;
    sendStackMove(name);
  } else if (state.stack.moveTimer === null) {
    state.stack.moveTimer = setTimeout(() => {
      state.stack.moveTimer = null;
      if (state.dragging) sendStackMove(name);
    }, Math.ceil(wait) + 1); // timers round: never under the interval
  }
}

function sendFinalStackMove(name) {
  clearTimeout(state.stack.moveTimer);
  state.stack.moveTimer = null;
  const id = sendStackMove(name);
  if (id === null) {
    releaseStackHold();
    return;
  }
  state.holdFor = { name: stackTarget(name), id, until: performance.now() + 2000, stack: true, revision: null };
  setTimeout(() => {
    if (state.holdFor && state.holdFor.id === id) releaseStackHold();
  }, 2000);
}

// The drag's hold ends: the object goes where the server has it (the dragged place, or back when refused).
function releaseStackHold() {
  const hold = state.holdFor;
  if (hold && !hold.stack) return;
  state.holdFor = null;
  const name = stackNameOf(hold ? hold.name : state.gizmoTarget);
  const o = stackObjects.get(name);
  if (!o || !o.serverPosition || (state.dragging && state.gizmoTarget === stackTarget(name))) return;
  o.mesh.position.fromArray(o.serverPosition);
  shapeStackObject(o);
  requestFrame();
}

function onStackDrag(name) {
  const o = stackObjects.get(name);
  if (!o) return;
  if (o.serverPosition) o.mesh.position.z = o.serverPosition[2]; // on the table: x and y move
  if (state.dragging) {
    state.dragMoved = true;
    requestStackMove(name);
  }
}

// The plan revision whose six trajectories are all drawn now, if it is the board's current one.
function drawnPlanRevision() {
  const s = state.stack.status;
  if (!s || s.plan_current !== true) return null;
  for (let i = 0; i < 6; i++) {
    const entry = state.nodes.get(`/stack/plan/${i}`);
    if (!entry || entry.props.revision !== s.plan_revision) return null;
  }
  return s.plan_revision;
}

// Why the confirm button is off, or null when it is on.
function confirmBlocked() {
  const s = state.stack.status;
  if (!s) return 'no stacking scene';
  if (!state.connected) return 'not connected';
  if (!pageToken()) return 'needs the session token: open the URL the server printed (with ?token=…)';
  if (s.running) return 'a plan is running';
  if (s.plan_status !== 'pending') return `the plan is ${s.plan_status}: nothing to confirm`;
  if (!s.plan_current) return 'the plan is out of date: wait for the new one, or replan';
  if (s.refused > 0 || refusedDrawn() > 0) return 'a refused plan cannot be confirmed: move an object or replan';
  if (drawnPlanRevision() === null) return 'the plan is still arriving';
  if (state.stack.awaiting !== null) return 'waiting for the answer';
  return null;
}

function dispatchBlocked() {
  const s = state.stack.status;
  if (!s) return 'no stacking scene';
  if (!state.connected) return 'not connected';
  if (!pageToken()) return 'needs the session token: open the URL the server printed (with ?token=…)';
  if (s.running) return 'a plan is running';
  if (s.plan_status !== 'confirmed') return s.plan_status === 'dispatched' ? 'dispatched: a new run needs a new confirmation' : 'confirm the plan first';
  if (!s.plan_current) return 'the plan is out of date';
  if (state.stack.awaiting !== null) return 'waiting for the answer';
  return null;
}

function refusedDrawn() {
  let n = 0;
  for (const [path, entry] of state.nodes) if (path.startsWith('/stack/plan/') && entry.props.refused != null) n++;
  return n;
}

// Only ever on the operator's click: the revision is the one the panel shows and the view draws.
function confirmPlan() {
  if (confirmBlocked()) return;
  const revision = drawnPlanRevision();
  state.stack.awaiting = stackRequest({ type: 'stack_confirm', revision, token: pageToken() });
}

function dispatchPlan() {
  if (dispatchBlocked()) return;
  const revision = state.stack.status.plan_revision;
  state.stack.awaiting = stackRequest({ type: 'stack_dispatch', revision, token: pageToken() });
}

function sendEstop() {
  const id = stackRequest({ type: 'stack_estop' });
  if (id === null) noteStackAnswer({ type: 'error', message: 'not connected: the e-stop was NOT sent' }, 'stack_estop');
}

const stackSeed = document.getElementById('stack-seed');
document.getElementById('stack-new').addEventListener('click', () => {
  const seed = Number(stackSeed.value);
  if (!Number.isInteger(seed) || seed < 0) {
    noteStackAnswer({ type: 'error', message: `seed "${stackSeed.value}": a whole number from 0 is expected` }, 'stack_generate');
    return;
  }
  if (stackRequest({ type: 'stack_generate', seed }) !== null) stackSeed.value = String(seed + 1);
});
document.getElementById('stack-replan').addEventListener('click', () => stackRequest({ type: 'stack_replan' }));
document.getElementById('stack-confirm').addEventListener('click', confirmPlan);
document.getElementById('stack-dispatch').addEventListener('click', dispatchPlan);
document.getElementById('estop').addEventListener('click', sendEstop);

const REQUEST_NAMES = {
  stack_generate: 'new scene', stack_move: 'move', stack_replan: 'replan',
  stack_confirm: 'confirm', stack_dispatch: 'dispatch', stack_estop: 'e-stop',
  scan_check: 'scan check', scan_confirm: 'scan', scan_save: 'save pose',
};

function badge(text, className, title = '') {
  return `<span class="badge ${className}" title="${escapeHtml(title)}">${escapeHtml(text)}</span>`;
}

// The last gripper-camera frame (/stack/camera): the image with the detected
// outlines (green found, yellow doubtful, magenta ambiguous) and each object's finding.
function renderCamera(props) {
  const figure = document.getElementById('stack-camera');
  figure.hidden = !props;
  if (!props) return;
  const image = document.getElementById('stack-camera-image');
  image.hidden = !props.image;
  if (props.image && image.src !== props.image) image.src = props.image;
  const findings = Array.isArray(props.findings) ? props.findings : [];
  const lines = findings.map((f) => `<div class="finding ${escapeHtml(String(f.status))}">${escapeHtml(String(f.text))}</div>`);
  if (props.no_scene) lines.push(`<div class="finding missing">${escapeHtml(String(props.no_scene))}</div>`);
  document.getElementById('stack-camera-caption').innerHTML =
    `<div class="dim">${escapeHtml(String(props.source || ''))}</div>` +
    (props.pose ? `<div class="dim">tool at ${escapeHtml(String(props.pose))}</div>` : '') +
    lines.join('');
}

function renderStackPanel() {
  state.stack.dirty = false;
  const s = state.stack.status;
  const byId = (id) => document.getElementById(id);
  byId('stack-empty').hidden = !!s;
  byId('arm-state').innerHTML = armBadge(state.arm, s);
  byId('stack-body').hidden = !s;
  renderScan();
  // On a Gen3 the arm can move without a scene (a scan): the e-stop is always there.
  const gen3 = !!state.arm?.link && state.arm.link.state !== 'sim';
  const estop = byId('estop');
  estop.hidden = !s && !gen3;
  estop.classList.toggle('running', !!s?.running || !!state.scan?.running);
  document.body.classList.toggle('has-estop', !estop.hidden);
  byId('stack-revision').textContent = s ? `revision ${s.revision} · plan ${s.plan_revision} · ${s.planning ?? ''}` : '';
  if (s) {
    const running = s.running ? badge('running', 'running', 'the arm is moving: E-STOP (X) stops it') : '';
    const current = s.plan_current
      ? badge('current', 'ok', 'the plan drawn is the scene\'s current one')
      : badge('out of date', 'stale', 'the scene changed since this plan: a new one is coming, or replan');
    byId('stack-state').innerHTML = `${badge(`plan ${s.plan_status}`, s.plan_status, 'the plan\'s status on the board')}${current}${running}`;

    byId('stack-objects').innerHTML = STACK_MOVABLE.map((name) => {
      const o = stackObjects.get(name);
      if (!o) return '';
      const color = o.kind === 'cube' ? `#${o.body.material.color.getHexString()}` : o.kind === 'cup' ? STACK_COLORS.cup : STACK_COLORS.goal;
      const text = o.kind === 'goal' ? 'GOAL' : name;
      return `<span class="chip ${escapeHtml(o.status)}" title="${escapeHtml(`${text}: ${o.status}; click it in the view to move it`)}">`
        + `<span class="swatch dot" style="background:${color}"></span>${escapeHtml(text)} · ${escapeHtml(o.status)}</span>`;
    }).join('');

    const message = byId('stack-message');
    message.textContent = s.message || '';
    const bad = /^(refused|cannot|stack:|stopped|not started)/i.test(s.message || '') || s.report?.status === 'failed';
    message.className = `stack-message${bad ? ' bad' : /^(stacked|planned and checked|confirmed)/.test(s.message || '') ? ' good' : ''}`;

    renderTrajectories(s);
  }

  const confirm = byId('stack-confirm');
  const confirmWhy = confirmBlocked();
  confirm.disabled = confirmWhy !== null;
  confirm.textContent = s ? `confirm revision ${s.plan_revision}` : 'confirm';
  confirm.title = confirmWhy || `confirm the plan drawn at revision ${s.plan_revision}: nothing moves before dispatch`;
  const dispatch = byId('stack-dispatch');
  const dispatchWhy = dispatchBlocked();
  dispatch.disabled = dispatchWhy !== null;
  dispatch.title = dispatchWhy || `run the confirmed plan of revision ${s.plan_revision} on the arm`;
  const replan = byId('stack-replan');
  replan.disabled = !s || !!s.running || !state.connected;
  replan.title = !s ? 'no stacking scene' : s.running ? 'a plan is running' : 'a new revision of the same scene, planned again';
  const generate = byId('stack-new');
  generate.disabled = !!s?.running || !state.connected;
  generate.title = s?.running ? 'a plan is running: stop it first' : 'a generated scene of this seed, all pending (the seed goes up by one)';
  byId('stack-token').hidden = !!pageToken();

  const answer = byId('stack-answer');
  const a = state.stack.lastAnswer;
  answer.hidden = !a;
  if (a) {
    const what = REQUEST_NAMES[a.request] || a.request || 'answer';
    // taken, but the plan it led to refused: no tick
    const bad = a.type === 'error' || /^(refused|cannot)/.test(a.message);
    answer.className = `stack-answer small ${bad ? 'bad' : 'ok'}`;
    answer.textContent = `${what}: ${bad ? '' : '✓ '}${a.message}`;
    answer.title = a.revision !== null ? `answered at revision ${a.revision}` : '';
  }
}

// The camera's scan (/scan), on a Gen3 only (the simulated arm carries no camera): the pose
// chosen, "check move" shows the move (drawn in the view, /scan/path) and "move arm" sends
// the move shown, with the session's token.
function renderScan() {
  const byId = (id) => document.getElementById(id);
  const sc = state.scan;
  const shown = !!sc && !!state.arm?.link && state.arm.link.state !== 'sim';
  byId('scan-row').hidden = !shown;
  const message = byId('scan-message');
  message.hidden = !shown || !sc.message;
  if (!shown) return;
  const select = byId('scan-pose');
  const names = (Array.isArray(sc.poses) ? sc.poses : []).map((p) => String(p.name));
  if (select.dataset.names !== names.join('\n')) {
    select.innerHTML = names.map((n) => `<option value="${escapeHtml(n)}">${escapeHtml(n)}</option>`).join('');
    select.dataset.names = names.join('\n');
  }
  if (document.activeElement !== select && names.includes(sc.selected)) select.value = sc.selected;
  const checked = sc.checked && sc.checked.pose === select.value ? sc.checked : null;
  const why = !state.connected ? 'not connected'
    : !pageToken() ? 'needs the session token: open the URL the server printed (with ?token=…)'
    : sc.running ? 'the arm is moving'
    : !checked ? 'check the move first: it is drawn in the view before anything moves'
    : state.stack.awaiting !== null ? 'waiting for the answer' : null;
  const confirm = byId('scan-confirm');
  confirm.disabled = why !== null;
  confirm.title = why || `move the arm: ${checked.text}`;
  byId('scan-check').disabled = !state.connected || !!sc.running;
  byId('scan-save').disabled = !state.connected || !!sc.running;
  message.textContent = sc.message;
  const bad = /^(refused|the scan .* stopped)/.test(sc.message);
  message.className = `stack-message${bad ? ' bad' : sc.checked ? '' : ' good'}`;
}

document.getElementById('scan-check').addEventListener('click', () => {
  stackRequest({ type: 'scan_check', pose: document.getElementById('scan-pose').value });
});
document.getElementById('scan-confirm').addEventListener('click', () => {
  const sc = state.scan;
  if (!sc?.checked || sc.checked.pose !== document.getElementById('scan-pose').value || !pageToken()) return;
  state.stack.awaiting = stackRequest({ type: 'scan_confirm', scan: sc.checked.id, token: pageToken() });
});
document.getElementById('scan-save').addEventListener('click', () => stackRequest({ type: 'scan_save' }));
document.getElementById('scan-pose').addEventListener('change', () => { state.stack.dirty = true; });

// The arm and its link (/arm), shown from the start, and the trajectory it is on (/stack/status):
// sim, connecting, up (what the arm last reported: session, state, tool position), busy (a plan runs
// on it) or down (why; when it is tried again).
function armBadge(a, s) {
  if (!a || !a.link) return '';
  const state = a.link.state;
  const d = a.link.detail;
  const on = Number.isInteger(s?.trajectory) ? `, trajectory ${s.trajectory + 1} of 6` : '';
  let text = `arm ${a.arm}: ${state}`;
  let tip = `${a.arm}: ${state}`;
  if (state === 'up') {
    const [x, y, z] = d.position.map((v) => v.toFixed(3));
    text = `arm ${a.arm}: up, ${d.state}, tool at ${x} ${y} ${z} m`;
    tip = `${a.arm}: session ${d.session} held; the arm reports ${d.state}, tool at x ${x} y ${y} z ${z} m (read twice a second)`;
  } else if (state === 'down') {
    const again = d.retry_in === null ? 'not tried again: restart with the right credentials' : d.retry_in > 0 ? `trying again in ${d.retry_in.toFixed(1)} s` : 'trying again now';
    text = `arm ${a.arm}: down (${again})`;
    tip = `${a.arm}: down: ${d.why}; ${again}; a dispatch is refused until the link is up`;
  } else if (state === 'sim') {
    tip = `${a.arm}: the simulated arm`;
  }
  const kind = state === 'down' ? 'rejected' : state === 'connecting' ? 'pending' : 'ok';
  return badge(text + on, kind, tip);
}

// The six trajectories: label, duration as executed, why a check refused it, how far the arm got.
function renderTrajectories(s) {
  const rows = [];
  let total = 0;
  let lastMeasured = -1;
  // the measured paths are the last run's: they tell how far it got only while the plan drawn is the one it ran
  const ranThisPlan = s.running || s.plan_status === 'dispatched' || !s.plan_current;
  for (let i = 0; i < 6 && ranThisPlan; i++) if ((state.nodes.get(`/stack/measured/${i}`)?.points || 0) > 0) lastMeasured = i;
  for (let i = 0; i < 6; i++) {
    const entry = state.nodes.get(`/stack/plan/${i}`);
    if (!entry) continue;
    const p = entry.props;
    if (Number.isFinite(p.duration)) total += p.duration;
    const refused = p.refused != null;
    const outside = Array.isArray(p.outside_training) ? p.outside_training : [];
    let progress = '';
    if (i < lastMeasured || (i === lastMeasured && !s.running && s.report?.status === 'done')) progress = '<span class="step done" title="ran to its end">✓</span>';
    else if (i === lastMeasured) progress = s.running ? '<span class="step now" title="running">▶</span>' : '<span class="step stopped" title="stopped here">■</span>';
    rows.push(`<li class="${refused ? 'refused' : ''}${planIsCurrent(p) ? '' : ' stale'}">`
      + `<span class="n">${i + 1}</span>`
      + `<span class="what">${escapeHtml(String(p.label ?? '').replace(/->/g, '→'))}</span>`
      + (outside.length ? `<span class="outside" title="${escapeHtml(`the move is outside what the policy was trained on (the checks still passed it):\n${outside.join('\n')}`)}">⚠ untrained ×${outside.length}</span>` : '')
      + `<span class="dur">${Number.isFinite(p.duration) ? `${p.duration.toFixed(1)} s` : '–'}</span>`
      + progress
      + (refused ? `<div class="why">refused: ${escapeHtml(p.refused)}</div>` : '')
      + (Number.isFinite(p.refined) ? `<div class="why refined" title="the checks refused the policy's path (drawn faint); the refinement's passes every check">refined: moved up to ${(p.refined * 1000).toFixed(0)} mm</div>` : '')
      + '</li>');
  }
  const list = document.getElementById('stack-plan');
  list.innerHTML = rows.join('');
  document.getElementById('stack-total').textContent = rows.length
    ? `${rows.length} trajectories · ${total.toFixed(1)} s in all${s.refused ? ` · ${s.refused} refused` : ''}`
    : 'planning…';
}

// ---------------------------------------------------------------- panels

const fmt = (v, digits) => (Number.isFinite(v) ? v.toFixed(digits) : '–');

function renderProbeResult(r) {
  const lar = document.getElementById('r-lar');
  lar.textContent = fmt(r.l_ar, 3);
  lar.style.color = Number.isFinite(r.l_ar) ? `#${larColor(r.l_ar, _color).getHexString()}` : '';
  const collided = document.getElementById('r-collided');
  if (typeof r.collided === 'boolean' || typeof r.collided === 'number') {
    collided.textContent = r.collided ? 'yes' : 'no';
    collided.className = r.collided ? 'bad' : 'good';
  }
  document.getElementById('r-error').textContent = Number.isFinite(r.final_error) ? `${r.final_error.toFixed(4)} m` : '–';
  document.getElementById('r-length').textContent = Number.isFinite(r.length_ratio) ? `${r.length_ratio.toFixed(2)} ×` : '–';
  document.getElementById('r-height').textContent = Number.isFinite(r.highest_point) ? `${r.highest_point.toFixed(3)} m` : '–';
  document.getElementById('r-revision').textContent = state.probeRevision ? String(state.probeRevision) : '–';
  if (r.policy) document.getElementById('probe-policy-label').textContent = r.policy;
}

// How many demonstrations pick_demo can show.
function setDemoCount(count) {
  const input = document.getElementById('demo-index');
  input.max = String(Math.max(0, count - 1));
  input.placeholder = count > 0 ? `0–${count - 1}` : 'none';
}

function sparkline(points) {
  const w = 64;
  const h = 16;
  if (points.length < 2) return '';
  const xs = points.map((p) => p.episode);
  const ys = points.map((p) => p.l_ar);
  const [x0, x1] = [Math.min(...xs), Math.max(...xs)];
  const [y0, y1] = [Math.min(...ys), Math.max(...ys)];
  const sx = (x) => (x1 > x0 ? ((x - x0) / (x1 - x0)) * (w - 2) + 1 : w / 2);
  const sy = (y) => (y1 > y0 ? h - 1 - ((y - y0) / (y1 - y0)) * (h - 2) : h / 2);
  const d = points.map((p) => `${sx(p.episode).toFixed(1)},${sy(p.l_ar).toFixed(1)}`).join(' ');
  return `<svg class="spark" width="${w}" height="${h}" viewBox="0 0 ${w} ${h}">`
    + `<polyline points="${d}" fill="none" stroke="#4fb3ff" stroke-width="1.2"/></svg>`;
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);
}

let lastPolicies = '';
function renderStatus(props) {
  const runs = Array.isArray(props.runs) ? props.runs : [];
  for (const run of runs) {
    if (!Number.isFinite(run.episode) || !Number.isFinite(run.l_ar)) continue;
    const history = state.runHistory.get(run.name) || [];
    const last = history[history.length - 1];
    if (!last || run.episode > last.episode) history.push({ episode: run.episode, l_ar: run.l_ar });
    else if (run.episode < last.episode) history.splice(0, history.length, { episode: run.episode, l_ar: run.l_ar });
    if (history.length > 400) history.shift();
    state.runHistory.set(run.name, history);
  }
  const tbody = document.querySelector('#runs tbody');
  tbody.innerHTML = runs.map((run) => {
    const status = escapeHtml(run.status ?? '');
    const target = Number.isFinite(run.target) ? `/${run.target}` : '';
    return `<tr title="${escapeHtml(run.agent ?? '')}">`
      + `<td>${escapeHtml(run.name)}</td>`
      + `<td><span class="dot ${status}"></span>${status}</td>`
      + `<td class="num">${Number.isFinite(run.episode) ? run.episode : '–'}${target}</td>`
      + `<td class="num">${fmt(run.l_ar, 3)}</td>`
      + `<td class="num">${fmt(run.l_ar_avg10, 3)}</td>`
      + `<td>${sparkline(state.runHistory.get(run.name) || [])}</td></tr>`;
  }).join('');
  document.getElementById('runs').hidden = runs.length === 0;
  document.getElementById('no-runs').hidden = runs.length > 0;

  const probeError = document.getElementById('probe-error');
  probeError.textContent = props.probe_error ? `probe failed: ${props.probe_error}` : '';
  probeError.hidden = !props.probe_error;
  if (Number.isFinite(props.demos)) setDemoCount(props.demos);

  const notices = Array.isArray(props.notices) ? props.notices.slice(-5) : [];
  // refusals and errors in red, what was done in green (docs/protocol.md, /status)
  document.getElementById('notices').innerHTML = notices.map((n) => {
    const text = escapeHtml(String(n?.text ?? ''));
    return `<li class="${n?.error ? 'bad-text' : 'good-text'}" title="${text}">${text}</li>`;
  }).join('');

  const policies = Array.isArray(props.policies) ? props.policies : [];
  const key = JSON.stringify(policies);
  if (key !== lastPolicies) {
    lastPolicies = key;
    policySelect.innerHTML = policies.map((p) => `<option value="${escapeHtml(p)}">${escapeHtml(p)}</option>`).join('');
  }
  if (props.probe_policy && document.activeElement !== policySelect) policySelect.value = props.probe_policy;
}

// The legend lists what is in the scene now, in the colours it is drawn in.
const LEGEND = [
  ['/world/region', () => ({ swatch: 'line', color: '#8fa3bf', text: 'table region' })],
  ['/world/start', (p) => ({ swatch: 'dot', color: p.color || DEFAULTS.start, text: 'start' })],
  ['/probe/goal', (p) => ({ swatch: 'dot', color: p.color || DEFAULTS.goal, text: 'goal (drag to probe)' })],
  ['/probe/obstacle', (p) => ({ swatch: 'box', color: p.color || DEFAULTS.obstacle, text: 'obstacle; faint: penalty band' })],
  ['/probe/path', (p) => ({ swatch: 'line', color: p.color || state.probePathColor, text: 'probe path' })],
  ['/tests', () => ({ swatch: 'gradient', colors: ['#ff4040', '#4080ff'], text: 'test rollouts: red collided, blue not' })],
  ['/demos/hand', (p, e) => ({ swatch: 'gradient', colors: segmentEnds(e), text: `demonstrations${Number.isFinite(p.count) ? ` (${p.count})` : ''}` })],
  ['/demos/picked/hand', (p) => ({ swatch: 'line', color: p.color || DEFAULTS.pickedHand, text: 'picked demo: hand path' })],
  ['/demos/picked/dmp', (p) => ({ swatch: 'line', color: p.color || DEFAULTS.pickedDmp, text: 'picked demo: DMP path' })],
  ['/stack/cube/red', () => ({ swatch: 'gradient', colors: ['#e53935', '#fb8c00', '#1e88e5'], text: 'cubes; see-through, dashed: pending' })],
  ['/stack/cup', () => ({ swatch: 'box', color: STACK_COLORS.cup, text: 'cup; faint: its safety margin' })],
  ['/stack/goal', (p) => ({ swatch: 'dot', color: p.color || STACK_COLORS.goal, text: 'GOAL: where the column stands' })],
  ['/stack/home', (p) => ({ swatch: 'dot', color: p.color || STACK_COLORS.home, text: 'HOME: where the gripper starts' })],
  ['/stack/plan/0', (p) => ({ swatch: 'line', color: p.color || STACK_COLORS.plan, text: 'planned paths 1–6; faint: out of date' })],
  ['/stack/measured/0', (p) => ({ swatch: 'line', color: p.color || STACK_COLORS.measured, text: 'measured path of the arm' })],
];

function segmentEnds(entry) {
  const c = entry.arrays?.colors;
  if (!c || c.length < 3) return ['#888888', '#888888'];
  const hex = (i) => `#${_color.setRGB(c[i], c[i + 1], c[i + 2], THREE.SRGBColorSpace).getHexString()}`;
  return [hex(0), hex(c.length - 3)];
}

// Whether the view draws what is at `path` now: its layer on, and the probe's own
// objects only while the view shows the probe.
function drawnInView(path) {
  if (state.layers[layerOf(path)] === false) return false;
  const probeOnly = path === '/world/start' || path.startsWith('/probe/');
  return !probeOnly || shownTask() !== 'stack';
}

// What the view draws, and only that.
function renderLegend() {
  const items = [];
  for (const [path, describe] of LEGEND) {
    const entry = state.nodes.get(path);
    if (entry && drawnInView(path)) items.push(describe(entry.props, entry));
  }
  for (const [path, entry] of state.nodes) {
    const m = /^\/train\/([^/]+)\/(latest|history)$/.exec(path);
    if (!m || !drawnInView(path)) continue;
    items.push(m[2] === 'latest'
      ? { swatch: 'line', color: entry.props.color || DEFAULTS.line, text: `${m[1]}: latest episode` }
      : { swatch: 'gradient', colors: segmentEnds(entry), text: `${m[1]}: earlier episodes, fading` });
  }
  if (refusedDrawn() > 0) items.push({ swatch: 'line', color: STACK_COLORS.refused, text: 'refused planned path' });
  if (state.nodes.has('/probe/map') && drawnInView('/probe/map')) items.push({ swatch: 'gradient', colors: [LAR_STOPS[0], LAR_STOPS[5]], text: 'outcome map (bar, bottom right)' });
  document.getElementById('legend').innerHTML = items.map((it) => {
    const bg = it.swatch === 'gradient' ? `linear-gradient(90deg, ${it.colors.join(', ')})` : it.color;
    const cls = it.swatch === 'line' ? 'swatch line' : it.swatch === 'dot' ? 'swatch dot' : 'swatch';
    return `<li><span class="${cls}" style="background:${bg}"></span>${escapeHtml(it.text)}</li>`;
  }).join('');
  state.legendDirty = false;
}

function renderColorbar() {
  document.getElementById('colorbar-gradient').style.background =
    `linear-gradient(90deg, ${LAR_STOPS.map((c, i) => `${c} ${(i / (LAR_STOPS.length - 1)) * 100}%`).join(', ')})`;
  document.getElementById('colorbar-ticks').innerHTML = LAR_TICKS
    .map((t) => `<span style="left:${((t - LAR_MIN) / (LAR_MAX - LAR_MIN)) * 100}%">${t}</span>`).join('');
}
renderColorbar();

const toast = document.getElementById('toast');
let toastTimer = null;
function reportError(message) {
  state.lastError = message;
  console.warn(message);
  toast.textContent = message;
  toast.hidden = false;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => { toast.hidden = true; }, 5000);
}

// A click on a panel's title folds it away (and back).
for (const header of document.querySelectorAll('.panel header')) {
  header.addEventListener('click', () => header.parentElement.classList.toggle('collapsed'));
}

// Layer checkboxes.
for (const box of document.querySelectorAll('input[data-layer]')) {
  const apply = () => setLayer(box.dataset.layer, box.checked);
  box.addEventListener('change', apply);
  state.layers[box.dataset.layer] = box.checked;
}

function setLayer(layer, visible) {
  state.layers[layer] = visible;
  state.legendDirty = true;
  if (layer === 'labels') {
    scene.traverse((o) => { if (o.userData.isLabel) o.visible = visible; });
    region.sizeLabel.visible = visible && region.group.visible;
    return;
  }
  for (const [path, entry] of state.nodes) {
    if (entry.object && layerOf(path) === layer && !GROUND_PATHS.has(path)) entry.object.visible = visible;
  }
  groundCache.dirty = true;
  if (layer === 'map') map.group.visible = visible && map.props !== null;
  if (layer === 'stack') {
    updateGripper();
    if (!visible && stackNameOf(state.gizmoTarget)) gizmo.detach();
    else syncStackGizmo();
  }
}

// ---------------------------------------------------------------- one task at a time

// The probe's objects (start, goal, obstacle, the probe's path) live in one group, so that
// the stacking view hides them at once; the other layers by their checkboxes.
const probeGroup = new THREE.Group();
scene.add(probeGroup);
for (const o of [start.mesh, goal.mesh, obstacle.mesh, probePath.mesh]) probeGroup.add(o);
const PROBE_LAYERS = ['demos', 'tests', 'train', 'map', 'picked'];
const TASKS = ['probe', 'stack', 'both'];

// `auto`: the probe until a stacking scene exists, then the stacking task; a click or V chooses.
function shownTask() {
  if (state.task !== 'auto') return state.task;
  return state.stack.status ? 'stack' : 'probe';
}

function applyTask() {
  const task = shownTask();
  if (task === state.taskApplied) return;
  state.taskApplied = task;
  for (const layer of PROBE_LAYERS) setLayerBox(layer, task !== 'stack');
  setLayerBox('stack', task !== 'probe');
  probeGroup.visible = task !== 'stack';
  if (task === 'stack' && (gizmo.object === goal.mesh || gizmo.object === obstacle.mesh)) gizmo.detach();
  for (const b of document.querySelectorAll('.task-switch button')) b.classList.toggle('on', b.dataset.task === task);
  state.legendDirty = true;
  requestFrame();
}

function setLayerBox(layer, visible) {
  const box = document.querySelector(`input[data-layer="${layer}"]`);
  if (box) box.checked = visible;
  setLayer(layer, visible);
}

function chooseTask(task) {
  state.task = task;
  applyTask();
}

for (const b of document.querySelectorAll('.task-switch button')) b.addEventListener('click', () => chooseTask(b.dataset.task));

// ---------------------------------------------------------------- camera presets

const VIEWS = {
  top: new THREE.Vector3(0, -0.001, 1),
  side: new THREE.Vector3(0, -1, 0.08),
  iso: new THREE.Vector3(-0.7, -1, 0.85),
};

// Places the camera along `direction` so that the region's box fills the part
// of the window between the side panels.
function frameView(name, animate = true) {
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
let cameraTween = null;

// The region, and the stacking objects where they reach beyond it: x0, y0, x1, y1.
function framedBox() {
  let [x0, y0] = region.min;
  let [x1, y1] = region.max;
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

// ---------------------------------------------------------------- frames

window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  groundRenderer.setSize(window.innerWidth, window.innerHeight);
  groundCache.dirty = true;
  labelRenderer.setSize(window.innerWidth, window.innerHeight);
  requestFrame();
});

const fpsLabel = document.getElementById('fps');
let fpsFrames = 0;
let fpsSince = performance.now();

// Frames are drawn on demand (a message, a drag, an orbit, a click), not
// continuously: a software-rendered frame costs tens of milliseconds, and a
// page that is always drawing answers the server that much later.
let framePending = false;
// Until then, frames are drawn continuously (__ibcdmp.measureFrames).
let continuousUntil = 0;
let renderedFrames = 0;

function requestFrame() {
  if (framePending) return;
  framePending = true;
  requestAnimationFrame((now) => {
    framePending = false;
    const moving = frame(now);
    // Camera motion, damping and the ground canvas's refinement need more frames.
    if (moving || cameraTween || groundCache.dirty || groundCache.coarse || now < continuousUntil) requestFrame();
  });
}

for (const type of ['pointerdown', 'pointermove', 'pointerup', 'wheel', 'keydown', 'input', 'change', 'click']) {
  window.addEventListener(type, requestFrame, { capture: true, passive: true });
}

function frame(now) {
  if (cameraTween) cameraTween(now);
  const moving = orbit.update();
  if (state.legendDirty) renderLegend();
  if (state.stack.dirty) renderStackPanel();
  drawFrame(now);
  labelRenderer.render(scene, camera);
  if (state.snapshotSeen) state.ready = true;
  if (state.afterRender.length) {
    const done = state.afterRender;
    state.afterRender = [];
    for (const callback of done) callback();
  }
  fpsFrames++;
  renderedFrames++;
  if (now - fpsSince >= 500) {
    state.fps = (fpsFrames * 1000) / (now - fpsSince);
    fpsFrames = 0;
    fpsSince = now;
    fpsLabel.textContent = `${state.fps.toFixed(0)} fps · ${state.nodes.size} nodes`;
  }
  return moving;
}

function settleWaiter(id, result) {
  const waiter = state.probeWaiters.get(id);
  if (!waiter) return;
  state.probeWaiters.delete(id);
  const received = performance.now() - waiter.t0;
  // resolved once the frame that draws the result has been rendered
  state.afterRender.push(() => waiter.resolve({ ...result, received_ms: received, ms: performance.now() - waiter.t0 }));
}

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
    continuousUntil = t0 + ms;
    requestFrame();
    return new Promise((resolve) => setTimeout(() => {
      resolve(((renderedFrames - before) * 1000) / (performance.now() - t0));
    }, ms));
  },
  setLayer: setLayerBox,
  chooseTask,
};

// ---------------------------------------------------------------- start

setRegion(DEFAULTS.region.min, DEFAULTS.region.max); // frames the camera until the region node arrives
region.group.visible = false;
region.sizeLabel.visible = false;
frameView('iso', false);
applyTask();
setConnected(false);
banner.textContent = 'connecting…';
connect();
requestFrame();
