// @ts-check
// The probe's objects: the table region, the start, the goal and the obstacle; the stacking workspace.
import * as THREE from 'three';
import { DEFAULTS } from './constants.js';
import { emit } from './state.js';
import { cssColor, setMaterialColor } from './colors.js';
import { ground, groundColor, makeLabel, scene } from './view.js';
import { groundCache } from './ground.js';

// A region on the ground: an outline over a faint fill, its size as a label,
// and (the stacking workspace) a dashed outline as far out as the gripper may pass.
function makeRegion(color) {
  const group = new THREE.Group();
  const outline = new THREE.Line(closedSquare(), new THREE.LineBasicMaterial({ color, depthWrite: false }));
  outline.renderOrder = -1;
  const margin = new THREE.Line(closedSquare(), new THREE.LineDashedMaterial({
    color: groundColor(color, 0.7), depthWrite: false, dashSize: 0.012, gapSize: 0.008,
  }));
  margin.renderOrder = -1;
  margin.visible = false;
  const fill = new THREE.Mesh(new THREE.PlaneGeometry(1, 1), new THREE.MeshBasicMaterial({
    color: groundColor(0x24303f, 0.6), depthWrite: false, side: THREE.DoubleSide,
  }));
  fill.renderOrder = -4;
  group.add(outline, margin, fill);
  const sizeLabel = makeLabel('', 'region-size');
  sizeLabel.element.style.color = cssOf(color);
  sizeLabel.visible = false;
  scene.add(sizeLabel);
  group.visible = false;
  ground.add(group);
  // present: its node is in the scene (task.js shows it while its task is shown)
  return { group, outline, margin, fill, sizeLabel, min: DEFAULTS.region.min, max: DEFAULTS.region.max, present: false };
}

function closedSquare() {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(new Float32Array(15), 3));
  return geometry;
}

function cssOf(color) {
  return `#${new THREE.Color(color).getHexString()}`;
}

// The probe task's table region, and the stacking task's workspace.
export const region = makeRegion(0x8fa3bf);
export const workspace = makeRegion(0x7fc4a4);

function writeSquare(line, [x0, y0], [x1, y1], z) {
  const p = line.geometry.attributes.position;
  [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]].forEach(([x, y], i) => p.setXYZ(i, x, y, z));
  p.needsUpdate = true;
  line.geometry.computeBoundingSphere();
  if (line.isLine && line.material.isLineDashedMaterial) line.computeLineDistances();
}

// `margin` (m): how far beyond the region the dashed outline goes; none without.
export function shapeRegion(r, min, max, margin = null) {
  r.min = min;
  r.max = max;
  writeSquare(r.outline, min, max, 0.0006);
  r.margin.visible = Number.isFinite(margin) && margin > 0;
  if (r.margin.visible) writeSquare(r.margin, [min[0] - margin, min[1] - margin], [max[0] + margin, max[1] + margin], 0.0006);
  r.fill.position.set((min[0] + max[0]) / 2, (min[1] + max[1]) / 2, -0.0004);
  r.fill.scale.set(max[0] - min[0], max[1] - min[1], 1);
  r.sizeLabel.position.set((min[0] + max[0]) / 2, min[1] - 0.02, 0);
  const size = `${(max[0] - min[0]).toFixed(2)} × ${(max[1] - min[1]).toFixed(2)} m`;
  r.sizeLabel.element.textContent = r === workspace
    ? `stacking workspace ${size}${r.margin.visible ? ` (dashed: +${margin.toFixed(2)} m, the gripper's limit)` : ''}`
    : size;
  r.present = true;
  groundCache.dirty = true;
  emit('region-shaped', r);
}

export function setRegion(min, max) {
  shapeRegion(region, min, max);
}

// A sphere with a thin drop line to the ground (depth is hard to read otherwise).
export function makeMarker(radius, color, labelClass) {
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
  return { mesh: sphere, drop, label, name: labelClass, serverPosition: /** @type {number[] | null} */ (null) };
}

export const start = makeMarker(0.009, DEFAULTS.start, 'start');
export const goal = makeMarker(0.012, DEFAULTS.goal, 'goal');

// A circle of radius 1 about z, as a closed line (rings are scaled copies).
export const UNIT_CIRCLE = (() => {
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
export function makeColumn(color, labelClass) {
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

export const obstacle = { ...makeColumn(DEFAULTS.obstacle, 'obstacle'), name: 'obstacle', serverPosition: /** @type {number[] | null} */ (null) };

// The cylinder follows its top: called whenever the column moves or changes size.
export function shapeColumn(column) {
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

export function refreshMarker(marker) {
  const p = marker.mesh.position;
  if (marker === obstacle) {
    shapeColumn(obstacle);
    marker.label.element.textContent = `obstacle ${formatPoint(p)}`;
  } else {
    marker.drop.scale.set(1, 1, Math.max(1e-4, p.z));
    marker.label.element.textContent = `${marker.name} ${formatPoint(p)}`;
  }
  emit('marker-moved', marker);
}

// Where the server has the goal and the obstacle (a refused probe leaves them there).
export function restoreServerPositions() {
  for (const marker of [goal, obstacle]) {
    if (!marker.serverPosition) continue;
    marker.mesh.position.fromArray(marker.serverPosition);
    refreshMarker(marker);
  }
}

// A point the page has no role for (a later server's): a small sphere.
export function applyOtherPoint(entry, props) {
  if (!entry.object) {
    entry.object = new THREE.Mesh(new THREE.SphereGeometry(0.006, 16, 12), new THREE.MeshLambertMaterial());
    scene.add(entry.object);
  }
  setMaterialColor(entry.object.material, cssColor(props.color) || DEFAULTS.line);
  const p = props.position;
  if (Array.isArray(p) && p.length === 3) entry.object.position.set(p[0], p[1], p[2]);
}
