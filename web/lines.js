// @ts-check
// Lines and segments, their geometry reused across updates, and the probe's path as a tube.
import * as THREE from 'three';
import { DEFAULTS } from './constants.js';
import { state } from './state.js';
import { _color, cssColor, setMaterialColor, srgbToLinear } from './colors.js';
import { scene } from './view.js';

// Writes float arrays (3 per vertex) into an object's geometry, reusing its
// buffers while the data fits; larger data gets a new geometry (25 % spare)
// and the old one is disposed.
export function writeGeometry(object, data) {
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

export function simplifySegments(positions, colors, tolerance) {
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

export function updateLineObject(entry, node, parent = scene) {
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
export const probePath = (() => {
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
export function flattenPositions(positions) {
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
export function tubeGeometry(flat, radius) {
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

export function drawProbePath(flat, color) {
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
