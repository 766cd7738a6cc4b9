// @ts-check
// The page's state: what it needs to draw the server's nodes and to let the user probe and stack.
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
