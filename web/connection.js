// @ts-check
// The websocket to the server (docs/protocol.md): connecting and reconnecting,
// sending requests and taking the server's text messages (node frames go to nodes.js).
import { RECONNECT_FIRST_MS, RECONNECT_MAX_MS, SUBPROTOCOL } from './constants.js';
import { state } from './state.js';
import { drawProbePath, flattenPositions } from './lines.js';
import { requestFrame, settleWaiter } from './frames.js';
import { applyNode, clearScene, decodeNode, removeOne, removeSubtree, restoreServerPositions } from './nodes.js';
import { renderProbeResult, reportError } from './panels.js';
import { disconnectedText, onStackAnswer, pageToken } from './stack-panel.js';
/** @import { ClientRequest, ServerMessage } from './protocol' */

export const banner = document.getElementById('banner');
const connBadge = document.getElementById('conn');

function socketUrl() {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const token = pageToken();
  const query = token ? `?token=${encodeURIComponent(token)}` : '';
  return `${scheme}//${location.host}/ws${query}`;
}

export function setConnected(up) {
  state.connected = up;
  connBadge.textContent = up ? 'live' : 'offline';
  connBadge.className = `conn ${up ? 'up' : 'down'}`;
  banner.hidden = up;
  state.stack.dirty = true; // its buttons need the connection
  requestFrame();
}

export function connect() {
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
  socket.onclose = (event) => {
    if (state.socket !== socket) return;
    state.socket = null;
    state.pendingSnapshot = null;
    // nothing is queued for the next connection: an answer lost with this one is not waited for
    clearTimeout(state.stack.moveTimer);
    state.stack.moveTimer = null;
    state.stack.requests.clear();
    state.stack.awaiting = null;
    setConnected(false);
    banner.textContent = disconnectedText(event.reason);
    scheduleReconnect();
  };
  socket.onerror = () => {}; // onclose follows and reconnects
}

function scheduleReconnect() {
  const delay = state.reconnectDelay;
  state.reconnectDelay = Math.min(RECONNECT_MAX_MS, delay * 2);
  setTimeout(connect, delay);
}

/**
 * @param {ClientRequest} message
 * @returns {boolean} whether it was sent
 */
export function send(message) {
  if (!state.socket || state.socket.readyState !== WebSocket.OPEN) return false;
  state.socket.send(JSON.stringify(message));
  return true;
}

function applyOrBuffer(node) {
  if (state.pendingSnapshot) state.pendingSnapshot.set(node.path, node);
  else applyNode(node);
}

/** @param {ServerMessage} message */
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

/** @param {Extract<ServerMessage, { type: 'probe_result' }>} message */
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
