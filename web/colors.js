// @ts-check
// Colours: CSS colours for three.js and its materials, and the outcome map's L-AR scale.
import * as THREE from 'three';
import { LAR_MAX, LAR_MIN, LAR_STOPS } from './constants.js';

export const _color = new THREE.Color();

export function srgbToLinear(c) {
  return c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
}

const larStopColors = LAR_STOPS.map((s) => new THREE.Color(s));

// L-AR on the map's fixed scale, written (in the working colour space) into `out`.
export function larColor(l, out) {
  const t = Number.isFinite(l) ? Math.min(1, Math.max(0, (l - LAR_MIN) / (LAR_MAX - LAR_MIN))) : 0;
  const x = t * (larStopColors.length - 1);
  const i = Math.min(larStopColors.length - 2, Math.floor(x));
  return out.copy(larStopColors[i]).lerp(larStopColors[i + 1], x - i);
}

export function cssColor(c) {
  return typeof c === 'string' && /^#[0-9a-fA-F]{6}$/.test(c) ? c : null;
}

export function setMaterialColor(material, color) {
  material.color.set(color);
  if (material.emissive) material.emissive.set(color);
}
