// @ts-check
// The websocket to the server (docs/protocol.md): connecting and reconnecting,
// sending requests, and saying what the server sent as events (state.js):
// the scene's to nodes.js, the answers to the panels that asked.
import { ESTOP_ELSEWHERE, RECONNECT_FIRST_MS, RECONNECT_MAX_MS, SUBPROTOCOL } from './constants.js';
import { emit, state } from './state.js';
import { requestFrame } from './frames.js';
import { reportError } from './dom.js';
/** @import { ClientRequest, ServerMessage } from './protocol' */

// The session's token, from the page's own URL (the one the server printed):
// a confirmation and a dispatch carry it, also on loopback.
export function pageToken() {
  return new URLSearchParams(location.search).get('token');
}

// What the banner says while the websocket is down.
function disconnectedText(reason) {
  const why = reason ? `: ${reason}` : '';
  const estop = pageToken()
    ? 'E-STOP still works here (over HTTP)'
    : 'this page cannot send the e-stop';
  return `disconnected${why} — reconnecting… ${estop}; ${ESTOP_ELSEWHERE}`;
}

// Positions go to the server in metres to 10 µm.
export function round5(v) {
  return Math.round(v * 1e5) / 1e5;
}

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
      else emit('node-frame', event.data);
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

/** @param {ServerMessage} message */
function onText(message) {
  switch (message.type) {
    case 'hello': {
      if (message.protocol !== 1) reportError(`server speaks protocol ${message.protocol}, this page 1`);
      if (state.session !== null && message.session !== state.session) emit('new-session');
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
      emit('snapshot');
      break;
    case 'snapshot_end':
      emit('snapshot-end');
      break;
    case 'remove':
      if (typeof message.path === 'string') emit('remove', message.path);
      break;
    case 'probe_result':
      emit('probe-result', message);
      break;
    case 'stack_ack':
      emit('stack-answer', message);
      break;
    case 'error':
      // a stack_* or scan_* request's error goes to the Stack panel, any other to the probe's
      if (state.stack.requests.has(message.id)) emit('stack-answer', message);
      else emit('request-error', message);
      break;
    default:
      break; // newer servers may say more; version 1 pages ignore it
  }
}
