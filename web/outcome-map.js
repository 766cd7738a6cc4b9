// @ts-check
import * as THREE from 'three';
import { BACKGROUND, COLLIDED_MARK, COLLIDED_TILE } from './constants.js';
import { state } from './state.js';
import { _color, larColor } from './colors.js';
import { ground } from './view.js';
import { writeGeometry } from './lines.js';
import { groundCache } from './ground.js';
/** @import { TilesProps } from './protocol' */

// The outcome map: one mesh of nx * ny quads on the ground, plus one set of
// crosses over the collided tiles.
export const map = (() => {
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

/** @param {{ path: string, props: TilesProps, arrays: Record<string, Float32Array> }} node */
export function drawMap(node) {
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
