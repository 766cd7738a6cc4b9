// @ts-check
// The page's constants, and which layer (checkbox) a path belongs to.
import * as THREE from 'three';

// The paper's frame: z up, metres. Must be set before any object is made:
// main.js imports this module before any other of the page.
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);

export const SUBPROTOCOL = 'ibcdmp.v1';
export const PROBE_INTERVAL_MS = 50; // the protocol's limit while dragging
export const PROBE_LIMIT_M = 10; // a probe's goal and obstacle: within this of the origin (docs/protocol.md)
export const RECONNECT_FIRST_MS = 500;
export const RECONNECT_MAX_MS = 5000;
export const BACKGROUND = '#0f1218';

// The outcome map's fixed L-AR scale (clamped): the paper's baseline -8 is the
// bottom, a good path is around -4.
export const LAR_MIN = -8;
export const LAR_MAX = -3.5;
export const LAR_TICKS = [-8, -7, -6, -5, -4, -3.5];
// Viridis-like from t = 0.2 to about 0.95, the bad end lifted: viridis' own dark purple
// is lost on the dark background. Violet (bad) to teal and yellow-green (good).
export const LAR_STOPS = ['#6b4fbb', '#3f6fb5', '#2a8f8e', '#27ad81', '#7ad151', '#d2e21b'];
export const COLLIDED_TILE = '#b3262e';
export const COLLIDED_MARK = '#ffc9c9';

// Used until a node says otherwise (src/web/publish.rs has the scheme).
export const DEFAULTS = {
  region: { min: [0, 0], max: [0.6, 0.5] },
  start: '#ffffff',
  goal: '#e040fb',
  obstacle: '#9e9e9e',
  probePath: '#00e676',
  line: '#9ecbff',
  pickedHand: '#ff77c8',
  pickedDmp: '#4fe0ff',
};
export const SCENE_HEIGHT = 0.4; // the framed box: the region, z from 0 to this

// The stacking task (docs/protocol.md, "Stacking").
// a plan must have been on screen this long, unchanged, before it can be confirmed
export const CONFIRM_LOOK_MS = 1000;
export const STACK_MOVE_INTERVAL_MS = 100; // stack_move while dragging: each one is a new revision, planned again
// where else the arm can be stopped, when this page cannot send the e-stop
export const ESTOP_ELSEWHERE = 'use the console\'s X or the arm\'s own e-stop button';
export const STACK_MOVABLE = ['red', 'orange', 'blue', 'cup', 'goal']; // the names stack_move takes
// Fallbacks until a node says its colour (src/web/publish.rs has the scheme).
export const STACK_COLORS = {
  plan: '#b0bec5',
  refused: '#ff9100',
  measured: '#40c4ff',
  goal: '#00e676',
  home: '#ffd600',
  cup: '#eeeeee',
};
// A proposal's status as the objects show it: pending ones are see-through with a dashed outline.
export const STACK_STATUS_OPACITY = { pending: 0.42, confirmed: 1, dispatched: 1, done: 0.6, rejected: 0.22 };

// Which checkbox a path belongs to; everything else is always drawn.
export function layerOf(path) {
  if (path === '/demos/hand') return 'demos';
  if (path.startsWith('/demos/picked')) return 'picked';
  if (path === '/tests') return 'tests';
  if (path.startsWith('/train/')) return 'train';
  if (path === '/probe/map') return 'map';
  if (path.startsWith('/stack/') || path === '/scan/path') return 'stack';
  return 'core';
}
