// @ts-check
// The page's state: what it needs to draw the server's nodes and to let the user probe and stack,
// and the events by which its modules tell one another what happened (no module imports one above it).
import { DEFAULTS, RECONNECT_FIRST_MS } from './constants.js';

export const state = {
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
    shown: { revision: null, since: 0 }, // the plan revision drawn now, since when (performance.now())
  },
};

// The user's drag wins over the server's echo of it.
export function isHeld(name) {
  if (state.dragging && state.gizmoTarget === name) return true;
  const hold = state.holdFor;
  if (hold && hold.name === name) {
    if (performance.now() < hold.until) return true;
    state.holdFor = null;
  }
  return false;
}

// ---------------------------------------------------------------- events

// Each event: what happened, who says it -> who listens. A lower module says;
// the modules above it that care listen, so that imports only run downward.
/** @import { ServerMessage } from './protocol' */
/**
 * @typedef {{
 *   'frame': [now: number],                 // frames -> camera-views (its tween), panels (legend), stack-panel (panel)
 *   'marker-moved': [marker: object],       // markers -> probe-panel (the probe form follows)
 *   'region-shaped': [region: object],      // markers -> task (the region of the task shown is drawn), camera-views
 *   'task-shown': [task: string],           // task -> camera-views (the preset frames the task's region)
 *   'layer': [layer: string, visible: boolean], // task -> stack-scene (its gripper and gizmo)
 *   'stack-appeared': [],                   // stack-scene -> camera-views (the preset takes the objects in)
 *   'gizmo-target-removed': [],             // stack-scene -> probe-panel (the goal has the gizmo again)
 *   'new-session': [],                      // connection -> nodes (the old scene goes)
 *   'node-frame': [frame: ArrayBuffer],     // connection -> nodes
 *   'snapshot': [],                         // connection -> nodes
 *   'snapshot-end': [],                     // connection -> nodes
 *   'remove': [path: string],               // connection -> nodes
 *   'probe-result': [message: Extract<ServerMessage, { type: 'probe_result' }>], // connection -> probe-panel
 *   'request-error': [message: Extract<ServerMessage, { type: 'error' }>],      // connection -> probe-panel
 *   'stack-answer': [message: Extract<ServerMessage, { type: 'stack_ack' | 'error' }>], // connection -> stack-panel
 * }} Events
 */

/** @type {Map<keyof Events, ((...args: any[]) => void)[]>} */
const listeners = new Map();

/**
 * Calls `listener` on every `event`, after the listeners before it.
 * @template {keyof Events} K
 * @param {K} event
 * @param {(...args: Events[K]) => void} listener
 */
export function on(event, listener) {
  const list = listeners.get(event) || [];
  list.push(listener);
  listeners.set(event, list);
}

/**
 * Tells `event`'s listeners at once, in order; what one throws reaches the caller.
 * @template {keyof Events} K
 * @param {K} event
 * @param {Events[K]} args
 */
export function emit(event, ...args) {
  for (const listener of listeners.get(event) || []) listener(...args);
}
