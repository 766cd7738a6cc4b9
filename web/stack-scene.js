// @ts-check
// The stacking scene: cubes, cup, GOAL and HOME, the planned and measured paths, the gripper.
import * as THREE from 'three';
import { STACK_COLORS, STACK_STATUS_OPACITY } from './constants.js';
import { emit, isHeld, on, state } from './state.js';
import { cssColor, setMaterialColor } from './colors.js';
import { gizmo, makeLabel, scene, setVisibleByLayer } from './view.js';
import { flattenPositions, tubeGeometry } from './lines.js';
import { UNIT_CIRCLE, applyOtherPoint, makeColumn, makeMarker, shapeColumn } from './markers.js';
import { requestFrame } from './frames.js';
import { applyTask } from './task.js';
/** @import { StackProps } from './protocol' */

// The cubes, the cup, GOAL and HOME of the stacking task, by the names the
// protocol gives them (stack_move's `object`; "home" does not move). Each
// one's group sits at its node's `position`: a cube's top-face centre, the
// cup's top centre, GOAL and HOME themselves. The gizmo calls them
// `stack:<name>`, apart from the probe's goal.
export const stackObjects = new Map();

export function stackTarget(name) {
  return `stack:${name}`;
}

export function stackNameOf(target) {
  return typeof target === 'string' && target.startsWith('stack:') ? target.slice('stack:'.length) : null;
}

const UNIT_BOX = new THREE.BoxGeometry(1, 1, 1);
const UNIT_BOX_EDGES = new THREE.EdgesGeometry(UNIT_BOX);
const SHARED_GEOMETRIES = new Set([UNIT_BOX, UNIT_BOX_EDGES, UNIT_CIRCLE]);
const STATUS_COLORS = { pending: '#ffd27a', confirmed: '#5ed18a', dispatched: '#4fb3ff', done: '#9be7b4', rejected: '#ff5a5a' };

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
  const dashed = status !== 'confirmed' && status !== 'dispatched' && status !== 'done';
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

export function applyStackObject(entry, node) {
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
export function applyStackPath(entry, node) {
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

// How many planned paths a check refused.
export function refusedDrawn() {
  let n = 0;
  for (const [path, entry] of state.nodes) if (path.startsWith('/stack/plan/') && entry.props.refused != null) n++;
  return n;
}

// Drawn at the plan revision the status names, and that plan is the board's.
export function planIsCurrent(props) {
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

export function measuredPaths() {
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

/** @param {StackProps | null} props */
export function applyStackStatus(props) {
  const appeared = state.stack.status === null;
  state.stack.status = props;
  applyTask();
  if (appeared) emit('stack-appeared'); // the camera's preset takes the objects in
  for (const [path, entry] of state.nodes) {
    if (path.startsWith('/stack/plan/') && entry.object) stylePlanPath(path, entry);
  }
  const hold = state.holdFor;
  if (hold && hold.stack && hold.revision !== null && props.revision >= hold.revision) releaseStackHold();
  syncStackGizmo();
  updateGripper();
  state.stack.dirty = true;
}

// The drag's hold ends: the object goes where the server has it (the dragged place, or back when refused).
export function releaseStackHold() {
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

// Nothing moves while the arm runs: the gizmo leaves a stacking object then, and comes back after.
function syncStackGizmo() {
  const o = stackObjects.get(stackNameOf(state.gizmoTarget));
  if (!o) return;
  const running = !!state.stack.status?.running;
  if (running && gizmo.object === o.mesh && !state.dragging) gizmo.detach();
  if (!running && gizmo.object !== o.mesh && o.mesh.visible) gizmo.attach(o.mesh);
}

// The stacking layer's checkbox: the gripper and a stacking object's gizmo follow it.
on('layer', (layer, visible) => {
  if (layer !== 'stack') return;
  updateGripper();
  if (!visible && stackNameOf(state.gizmoTarget)) gizmo.detach();
  else syncStackGizmo();
});

// A /stack node removed: its object, its labels' elements (CSS2D leaves those of children behind).
export function forgetStackNode(path, entry) {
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
    if (state.gizmoTarget === stackTarget(o.name)) emit('gizmo-target-removed'); // the probe's goal has it again
  }
  if (path === '/stack/status') {
    state.stack.status = null;
    applyTask();
  }
  if (path.startsWith('/stack/measured/')) updateGripper();
  state.stack.dirty = true;
}
