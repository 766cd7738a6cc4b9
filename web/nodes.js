// @ts-check
// Node frames: decoded, kept by path, and applied by kind to what draws them;
// the snapshot and `remove` of the scene tree (connection.js says when they come).
import { isHeld, on, state } from './state.js';
import { cssColor, setMaterialColor } from './colors.js';
import { gizmo, setVisibleByLayer } from './view.js';
import { drawProbePath, flattenPositions, probePath, updateLineObject } from './lines.js';
import { GROUND_PATHS, groundCache, updateGroundNode } from './ground.js';
import { applyOtherPoint, goal, obstacle, refreshMarker, region, shapeRegion, start, workspace } from './markers.js';
import { showRegions } from './task.js';
import { drawMap, map } from './outcome-map.js';
import { applyStackObject, applyStackPath, applyStackStatus, forgetStackNode } from './stack-scene.js';
import { renderProbeResult, renderStatus, setDemoCount } from './panels.js';
import { renderCamera } from './stack-panel.js';
/** @import { NodeHeader, NodeProps } from './protocol' */
/** @typedef {NodeProps & { path: string, arrays: Record<string, Float32Array> }} SceneNode a node as the server last sent it */

// Decodes a node frame; the arrays are views over the frame's buffer.
/**
 * @param {ArrayBuffer} buffer a binary frame
 * @returns {SceneNode}
 */
function decodeNode(buffer) {
  const view = new DataView(buffer);
  if (buffer.byteLength < 4) throw new Error(`node frame of ${buffer.byteLength} bytes, expected at least 4`);
  const n = view.getUint32(0, true);
  if (4 + n > buffer.byteLength) throw new Error(`node header of ${n} bytes in a frame of ${buffer.byteLength}`);
  /** @type {NodeHeader} */
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
  /** @type {Record<string, Float32Array>} */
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
  return /** @type {SceneNode} */ ({ path: header.path, kind: header.kind, props: header.props || {}, arrays });
}

/** @param {SceneNode} node */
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
  const color = 'color' in props ? props.color : undefined;
  const label = 'label' in props ? props.label : undefined;
  if (!old || old.props?.color !== color || old.props?.label !== label) state.legendDirty = true;

  switch (kind) {
    case 'region':
      if (Array.isArray(props.min) && Array.isArray(props.max)) shapeRegion(regionOf(path), props.min, props.max, props.margin);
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

// The stacking workspace, or the probe's table region.
function regionOf(path) {
  return path === '/stack/workspace' ? workspace : region;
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
    case 'region': regionOf(path).present = false; showRegions(); break;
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

// While a snapshot is arriving its nodes are kept apart, and applied at its end.
on('node-frame', (frame) => {
  const node = decodeNode(frame);
  if (state.pendingSnapshot) state.pendingSnapshot.set(node.path, node);
  else applyNode(node);
});
on('snapshot', () => {
  state.pendingSnapshot = new Map();
});
// the snapshot is the whole scene: drop what it does not hold, apply what it does
on('snapshot-end', () => {
  const nodes = state.pendingSnapshot || new Map();
  state.pendingSnapshot = null;
  for (const p of [...state.nodes.keys()]) if (!nodes.has(p)) removeOne(p);
  for (const node of nodes.values()) applyNode(node);
  state.snapshotSeen = true;
});
on('remove', (path) => {
  if (state.pendingSnapshot) {
    for (const p of [...state.pendingSnapshot.keys()]) {
      if (p === path || p.startsWith(`${path}/`)) state.pendingSnapshot.delete(p);
    }
  } else removeSubtree(path);
});
on('new-session', clearScene);
