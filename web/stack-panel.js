// @ts-check
// The stacking task's requests (stack_*, scan_*) and its panel: the plan, its
// confirmation and dispatch, the e-stop, the camera's frame and the scan.
import { CONFIRM_LOOK_MS, ESTOP_ELSEWHERE, STACK_COLORS, STACK_MOVABLE, STACK_MOVE_INTERVAL_MS } from './constants.js';
import { on, state } from './state.js';
import { requestFrame } from './frames.js';
import { planIsCurrent, refusedDrawn, releaseStackHold, stackObjects, stackTarget } from './stack-scene.js';
import { pageToken, round5, send } from './connection.js';
import { fitSplitPanels } from './panels.js';
import { elementOf, escapeHtml, reportError } from './dom.js';
import { BADGES, KINDS, kindClass, kindOf } from './words.js';
/** @import { CameraProps, ClientMessage, ServerMessage } from './protocol' */

// Sends a stack_* request; its answer (stack_ack or error) is shown in the panel.
/**
 * @param {ClientMessage} message
 * @returns {number | null} its id, or null when it was not sent
 */
function stackRequest(message) {
  const id = state.nextId++;
  if (!send({ ...message, id })) {
    noteStackAnswer({ type: 'error', id: null, revision: null, message: 'not connected: nothing was sent' }, message.type);
    return null;
  }
  state.stack.requests.set(id, message.type);
  state.stack.dirty = true;
  return id;
}

function noteStackAnswer(message, request) {
  state.stack.lastAnswer = {
    type: message.type,
    message: String(message.message ?? ''),
    revision: Number.isFinite(message.revision) ? message.revision : null,
    id: Number.isFinite(message.id) ? message.id : null,
    kind: message.kind ?? null, // the server's kind of an ack; an error is a refusal
    request,
  };
  state.stack.dirty = true;
  if (message.type === 'error') {
    state.lastError = message.message;
    // the panel says it; the toast says it too when the panel is folded away
    if (document.getElementById('stack-panel').classList.contains('collapsed')) reportError(`${request}: ${message.message}`);
  }
}

/** @param {Extract<ServerMessage, { type: 'stack_ack' | 'error' }>} message */
function onStackAnswer(message) {
  const request = state.stack.requests.get(message.id);
  state.stack.requests.delete(message.id);
  if (state.stack.awaiting === message.id) state.stack.awaiting = null;
  noteStackAnswer(message, request);
  const hold = state.holdFor;
  if (hold && hold.stack && message.id >= hold.id) {
    // a refused move puts the object back; an accepted one waits for the status of its revision
    if (message.type === 'error') releaseStackHold();
    else hold.revision = message.revision;
  }
}

on('stack-answer', onStackAnswer);

// stack_move's position: a cube's top face stays at its edge above the table; the cup's base and GOAL on it.
/** @returns {[number, number, number]} */
function stackMovePosition(o) {
  const p = o.mesh.position;
  return [round5(p.x), round5(p.y), o.kind === 'cube' ? round5(o.edge) : 0];
}

function sendStackMove(name) {
  const o = stackObjects.get(name);
  if (!o) return null;
  state.stack.lastMoveSent = performance.now();
  return stackRequest({ type: 'stack_move', object: name, position: stackMovePosition(o) });
}

// At most one stack_move per STACK_MOVE_INTERVAL_MS while dragging; the position is read when sent, so the latest wins.
function requestStackMove(name) {
  const wait = STACK_MOVE_INTERVAL_MS - (performance.now() - state.stack.lastMoveSent);
  if (wait <= 0) {
    clearTimeout(state.stack.moveTimer);
    state.stack.moveTimer = null;
    sendStackMove(name);
  } else if (state.stack.moveTimer === null) {
    state.stack.moveTimer = setTimeout(() => {
      state.stack.moveTimer = null;
      if (state.dragging) sendStackMove(name);
    }, Math.ceil(wait) + 1); // timers round: never under the interval
  }
}

export function sendFinalStackMove(name) {
  clearTimeout(state.stack.moveTimer);
  state.stack.moveTimer = null;
  const id = sendStackMove(name);
  if (id === null) {
    releaseStackHold();
    return;
  }
  state.holdFor = { name: stackTarget(name), id, until: performance.now() + 2000, stack: true, revision: null };
  setTimeout(() => {
    if (state.holdFor && state.holdFor.id === id) releaseStackHold();
  }, 2000);
}

export function onStackDrag(name) {
  const o = stackObjects.get(name);
  if (!o) return;
  if (o.serverPosition) o.mesh.position.z = o.serverPosition[2]; // on the table: x and y move
  if (state.dragging) {
    state.dragMoved = true;
    requestStackMove(name);
  }
}

// The plan revision whose six trajectories are all drawn now, if it is the board's current one.
export function drawnPlanRevision() {
  const s = state.stack.status;
  if (!s || s.plan_current !== true) return null;
  for (let i = 0; i < 6; i++) {
    const entry = state.nodes.get(`/stack/plan/${i}`);
    if (!entry || entry.props.revision !== s.plan_revision) return null;
  }
  return s.plan_revision;
}

// Why the confirm button is off, or null when it is on.
export function confirmBlocked() {
  const s = state.stack.status;
  if (!s) return 'no stacking scene';
  if (!state.connected) return 'not connected';
  if (!pageToken()) return 'needs the session token: open the URL the server printed (with ?token=…)';
  if (s.running) return 'a plan is running';
  if (s.plan_status !== 'pending') return `the plan is ${s.plan_status}: nothing to confirm`;
  if (!s.plan_current) return 'the plan is out of date: wait for the new one, or replan';
  if (s.refused > 0 || refusedDrawn() > 0) return 'a refused plan cannot be confirmed: move an object or replan';
  if (drawnPlanRevision() === null) return 'the plan is still arriving';
  const shown = state.stack.shown;
  if (shown.revision !== drawnPlanRevision() || performance.now() - shown.since < CONFIRM_LOOK_MS) {
    return `the plan of revision ${drawnPlanRevision()} just appeared: look at it a moment before confirming`;
  }
  if (state.stack.awaiting !== null) return 'waiting for the answer';
  return null;
}

// Since when the plan drawn now has been on screen; the panel is drawn again
// once it has been there long enough to be confirmed.
function noteShownPlan() {
  const drawn = drawnPlanRevision();
  if (state.stack.shown.revision === drawn) return;
  state.stack.shown = { revision: drawn, since: performance.now() };
  setTimeout(() => {
    state.stack.dirty = true;
    requestFrame();
  }, CONFIRM_LOOK_MS + 20);
}

function dispatchBlocked() {
  const s = state.stack.status;
  if (!s) return 'no stacking scene';
  if (!state.connected) return 'not connected';
  if (!pageToken()) return 'needs the session token: open the URL the server printed (with ?token=…)';
  if (s.running) return 'a plan is running';
  if (s.plan_status === 'done') return 'done: the cubes have moved; a new scene or camera frame first';
  if (s.plan_status !== 'confirmed') return s.plan_status === 'dispatched' ? 'dispatched: a new run needs a new confirmation' : 'confirm the plan first';
  if (!s.plan_current) return 'the plan is out of date';
  if (state.stack.awaiting !== null) return 'waiting for the answer';
  return null;
}

// Only ever on the operator's click: the revision is the one the panel shows and the view draws.
function confirmPlan() {
  if (confirmBlocked()) return;
  const revision = drawnPlanRevision();
  state.stack.awaiting = stackRequest({ type: 'stack_confirm', revision, token: pageToken() });
}

function dispatchPlan() {
  if (dispatchBlocked()) return;
  const revision = state.stack.status.plan_revision;
  state.stack.awaiting = stackRequest({ type: 'stack_dispatch', revision, token: pageToken() });
}

// Over the websocket, or without one over HTTP with the token (POST /estop).
export function sendEstop() {
  if (stackRequest({ type: 'stack_estop' }) !== null) return;
  const token = pageToken();
  const failed = (why) => noteStackAnswer({ type: 'error', message: `${why}: the e-stop was NOT sent; ${ESTOP_ELSEWHERE}` }, 'stack_estop');
  if (!token) {
    failed('not connected, and this page has no token to send it over HTTP');
    return;
  }
  noteStackAnswer({ type: 'stack_ack', message: 'not connected: sending the e-stop over HTTP…' }, 'stack_estop');
  fetch(`/estop?token=${encodeURIComponent(token)}`, { method: 'POST' })
    .then(async (r) => {
      const said = await r.text();
      if (r.ok) noteStackAnswer({ type: 'stack_ack', message: `${said} (over HTTP: the websocket is down)` }, 'stack_estop');
      else failed(`over HTTP: ${r.status} ${said}`);
    })
    .catch((err) => failed(`not connected, and the server did not answer over HTTP (${err})`));
}

const stackSeed = elementOf('stack-seed', HTMLInputElement);
// A refused seed is said beside its field, and nothing is sent.
function showSeedError(why) {
  const error = document.getElementById('stack-seed-error');
  error.textContent = why || '';
  error.hidden = !why;
  stackSeed.classList.toggle('refused', !!why);
}
document.getElementById('stack-new').addEventListener('click', () => {
  const seed = Number(stackSeed.value);
  if (stackSeed.value.trim() === '' || !Number.isInteger(seed) || seed < 0 || seed > Number.MAX_SAFE_INTEGER) {
    showSeedError(`seed "${stackSeed.value}": a whole number from 0 is expected; nothing was sent`);
    return;
  }
  showSeedError(null);
  if (stackRequest({ type: 'stack_generate', seed }) !== null) stackSeed.value = String(seed + 1);
});
stackSeed.addEventListener('input', () => showSeedError(null));
document.getElementById('stack-replan').addEventListener('click', () => stackRequest({ type: 'stack_replan' }));
document.getElementById('stack-confirm').addEventListener('click', confirmPlan);
document.getElementById('stack-dispatch').addEventListener('click', dispatchPlan);
document.getElementById('estop').addEventListener('click', sendEstop);

const REQUEST_NAMES = {
  stack_generate: 'new scene', stack_move: 'move', stack_replan: 'replan',
  stack_confirm: 'confirm', stack_dispatch: 'dispatch', stack_estop: 'e-stop',
  scan_check: 'scan check', scan_confirm: 'scan', scan_save: 'save pose',
};

// A badge: its `key` in words.js's BADGES gives its legend line; its tooltip says it and what is particular.
function badge(text, className, key, title = BADGES[key]) {
  return `<span class="badge ${className}" data-badge="${escapeHtml(key)}" title="${escapeHtml(title)}">${escapeHtml(text)}</span>`;
}

// What the core says, as { kind, text }: a message with its kind, or its text alone (an older server).
/** @returns {{ kind: import('./words.js').Kind, text: string }} */
function saidOf(value, kind = null) {
  if (value && typeof value === 'object') return { kind: kindOf(value.kind, String(value.text ?? '')), text: String(value.text ?? '') };
  const text = String(value ?? '');
  return { kind: kindOf(kind, text), text };
}

// The last gripper-camera frame (/stack/camera): the image with the detected
// outlines (green found, yellow doubtful, magenta ambiguous) and each object's finding.
/** @param {CameraProps | null} props */
export function renderCamera(props) {
  const figure = document.getElementById('stack-camera');
  figure.hidden = !props;
  if (!props) return;
  const image = elementOf('stack-camera-image', HTMLImageElement);
  image.hidden = !props.image;
  if (props.image && image.src !== props.image) image.src = props.image;
  const findings = Array.isArray(props.findings) ? props.findings : [];
  const lines = findings.map((f) => `<div class="finding ${escapeHtml(String(f.status))}">${escapeHtml(String(f.text))}</div>`);
  if (props.no_scene) lines.push(`<div class="finding missing">${escapeHtml(String(props.no_scene))}</div>`);
  document.getElementById('stack-camera-caption').innerHTML =
    `<div class="dim">${escapeHtml(String(props.source || ''))}</div>` +
    (props.pose ? `<div class="dim">tool at ${escapeHtml(String(props.pose))}</div>` : '') +
    lines.join('');
}

function renderStackPanel() {
  state.stack.dirty = false;
  noteShownPlan();
  const s = state.stack.status;
  const byId = (id) => document.getElementById(id);
  byId('stack-empty').hidden = !!s;
  byId('arm-state').innerHTML = armBadge(state.arm, s);
  byId('stack-body').hidden = !s;
  renderScan();
  // On a Gen3 the arm can move without a scene (a scan): the e-stop is always there.
  const gen3 = !!state.arm?.link && state.arm.link.state !== 'sim';
  const estop = byId('estop');
  estop.hidden = !s && !gen3;
  estop.classList.toggle('running', !!s?.running || !!state.scan?.running);
  document.body.classList.toggle('has-estop', !estop.hidden);
  byId('stack-revision').textContent = s ? `revision ${s.revision} · plan ${s.plan_revision} · ${s.planning ?? ''}` : '';
  if (s) {
    const running = s.running ? badge('running', 'running', 'running') : '';
    const current = s.plan_current ? badge('current', 'ok', 'current') : badge('out of date', 'stale', 'stale');
    byId('stack-state').innerHTML = `${badge(`plan ${s.plan_status}`, s.plan_status, s.plan_status)}${current}${running}`;

    byId('stack-objects').innerHTML = STACK_MOVABLE.map((name) => {
      const o = stackObjects.get(name);
      if (!o) return '';
      const color = o.kind === 'cube' ? `#${o.body.material.color.getHexString()}` : o.kind === 'cup' ? STACK_COLORS.cup : STACK_COLORS.goal;
      const text = o.kind === 'goal' ? 'GOAL' : name;
      return `<span class="chip ${escapeHtml(o.status)}" title="${escapeHtml(`${text}: ${o.status}; click it in the view to move it`)}">`
        + `<span class="swatch dot" style="background:${color}"></span>${escapeHtml(text)} · ${escapeHtml(o.status)}</span>`;
    }).join('');

    const said = saidOf(s.message, s.message_kind);
    const message = byId('stack-message');
    message.textContent = said.text;
    message.className = kindClass('stack-message', said.kind);
    message.dataset.kind = said.kind;

    renderTrajectories(s);
  }

  const confirm = elementOf('stack-confirm', HTMLButtonElement);
  const confirmWhy = confirmBlocked();
  confirm.disabled = confirmWhy !== null;
  confirm.textContent = s ? `confirm revision ${s.plan_revision}` : 'confirm';
  confirm.title = confirmWhy || `confirm the plan drawn at revision ${s.plan_revision}: nothing moves before dispatch`;
  const dispatch = elementOf('stack-dispatch', HTMLButtonElement);
  const dispatchWhy = dispatchBlocked();
  dispatch.disabled = dispatchWhy !== null;
  dispatch.title = dispatchWhy || `run the confirmed plan of revision ${s.plan_revision} on the arm`;
  const replan = elementOf('stack-replan', HTMLButtonElement);
  replan.disabled = !s || !!s.running || !state.connected;
  replan.title = !s ? 'no stacking scene' : s.running ? 'a plan is running' : 'a new revision of the same scene, planned again';
  const generate = elementOf('stack-new', HTMLButtonElement);
  generate.disabled = !!s?.running || !state.connected;
  generate.title = s?.running ? 'a plan is running: stop it first' : 'a generated scene of this seed, all pending (the seed goes up by one)';
  byId('stack-token').hidden = !!pageToken();
  renderNextStep(s);
  renderAnswer();
  noteBadges();
  fitSplitPanels(); // its foot may have grown: the buttons stay in the window
}

// The latest answer to this page's request, in its kind's style: a refusal is never ticked.
function renderAnswer() {
  const answer = document.getElementById('stack-answer');
  const a = state.stack.lastAnswer;
  answer.hidden = !a;
  if (!a) return;
  const what = REQUEST_NAMES[a.request] || a.request || 'answer';
  const kind = a.type === 'error' ? 'refusal' : kindOf(a.kind, a.message);
  answer.className = kindClass('stack-answer small', kind);
  answer.dataset.kind = kind;
  const mark = KINDS[kind].mark;
  answer.textContent = `${what}: ${mark ? `${mark} ` : ''}${a.message}`;
  answer.title = a.revision !== null ? `answered at revision ${a.revision}` : '';
}

// What the operator does next, in this page's buttons (the console says it in its keys):
// after an e-stop, a fault, a finished stack or a detection, and at every step between.
/** @returns {{ kind: import('./words.js').Kind, text: string } | null} */
export function nextStep(s) {
  if (!s) return null;
  const r = s.plan_revision;
  const planning = /planning/i.test(saidOf(s.message).text);
  if (s.running) return { kind: 'note', text: 'the arm is moving: E-STOP (or X) stops it' };
  if (!s.plan_current && planning) return { kind: 'note', text: `planning revision ${s.revision}…: look at it once drawn, then confirm, then dispatch` };
  if (!s.plan_current) {
    const stopped = s.report && s.report.status !== 'done' ? 'the run stopped; ' : 'the plan is out of date; ';
    return { kind: 'warning', text: `${stopped}next: replan (a fresh plan of this scene), then confirm it, then dispatch` };
  }
  if (s.refused > 0) return { kind: 'warning', text: 'next: a refused plan cannot run: click a cube, the cup or GOAL and drag it (a new revision), or replan' };
  if (s.plan_status === 'confirmed') return { kind: 'note', text: `next: dispatch runs revision ${r} on the arm; E-STOP stops it` };
  if (s.plan_status === 'done' || (s.report?.status === 'done' && s.plan_status === 'dispatched')) {
    return { kind: 'success', text: 'stacked. next: the cubes have moved: a new camera frame or new scene, then confirm, then dispatch' };
  }
  if (s.plan_status === 'pending') {
    const detected = document.getElementById('stack-camera').hidden ? '' : 'check the detected objects against the camera frame, ';
    return { kind: 'note', text: `next: ${detected}look at the plan drawn, then confirm revision ${r}, then dispatch` };
  }
  return null;
}

function renderNextStep(s) {
  const next = nextStep(s);
  const element = document.getElementById('stack-next');
  element.hidden = !next;
  if (!next) return;
  element.textContent = next.text;
  element.className = kindClass('stack-next small', next.kind);
  element.dataset.kind = next.kind;
}

// The legend explains the badges shown: it is drawn again when they change.
let badgesShown = '';
function noteBadges() {
  const key = [...document.querySelectorAll('#stack-panel [data-badge]')].map((b) => `${b.getAttribute('data-badge')} ${b.textContent}`).join('|');
  if (key === badgesShown) return;
  badgesShown = key;
  state.legendDirty = true;
  requestFrame();
}

on('frame', () => {
  if (state.stack.dirty) renderStackPanel();
});

// The camera's scan (/scan), on a Gen3 only (the simulated arm carries no camera): the pose
// chosen, "check move" shows the move (drawn in the view, /scan/path) and "move arm" sends
// the move shown, with the session's token.
function renderScan() {
  const byId = (id) => document.getElementById(id);
  const sc = state.scan;
  const shown = !!sc && !!state.arm?.link && state.arm.link.state !== 'sim';
  byId('scan-row').hidden = !shown;
  const message = byId('scan-message');
  message.hidden = !shown || !saidOf(sc.message).text;
  if (!shown) return;
  const select = elementOf('scan-pose', HTMLSelectElement);
  const names = (Array.isArray(sc.poses) ? sc.poses : []).map((p) => String(p.name));
  if (select.dataset.names !== names.join('\n')) {
    select.innerHTML = names.map((n) => `<option value="${escapeHtml(n)}">${escapeHtml(n)}</option>`).join('');
    select.dataset.names = names.join('\n');
  }
  if (document.activeElement !== select && names.includes(sc.selected)) select.value = sc.selected;
  const checked = sc.checked && sc.checked.pose === select.value ? sc.checked : null;
  const why = !state.connected ? 'not connected'
    : !pageToken() ? 'needs the session token: open the URL the server printed (with ?token=…)'
    : sc.running ? 'the arm is moving'
    : !checked ? 'check the move first: it is drawn in the view before anything moves'
    : state.stack.awaiting !== null ? 'waiting for the answer' : null;
  const confirm = elementOf('scan-confirm', HTMLButtonElement);
  confirm.disabled = why !== null;
  confirm.title = why || `move the arm: ${checked.text}`;
  elementOf('scan-check', HTMLButtonElement).disabled = !state.connected || !!sc.running;
  elementOf('scan-save', HTMLButtonElement).disabled = !state.connected || !!sc.running;
  const said = saidOf(sc.message, sc.message_kind);
  message.textContent = said.text;
  message.className = kindClass('stack-message', said.kind);
}

document.getElementById('scan-check').addEventListener('click', () => {
  stackRequest({ type: 'scan_check', pose: elementOf('scan-pose', HTMLSelectElement).value });
});
document.getElementById('scan-confirm').addEventListener('click', () => {
  const sc = state.scan;
  if (!sc?.checked || sc.checked.pose !== elementOf('scan-pose', HTMLSelectElement).value || !pageToken()) return;
  state.stack.awaiting = stackRequest({ type: 'scan_confirm', scan: sc.checked.id, token: pageToken() });
});
document.getElementById('scan-save').addEventListener('click', () => stackRequest({ type: 'scan_save' }));
document.getElementById('scan-pose').addEventListener('change', () => { state.stack.dirty = true; });

// The arm and its link (/arm), shown from the start, and the trajectory it is on (/stack/status):
// sim, connecting, up (what the arm last reported: session, state, firmware, tool position, and why
// a dispatch would be refused), busy (a plan runs
// on it) or down (why; when it is tried again).
function armBadge(a, s) {
  if (!a || !a.link) return '';
  const state = a.link.state;
  const d = a.link.detail;
  const on = Number.isInteger(s?.trajectory) ? `, trajectory ${s.trajectory + 1} of 6` : '';
  let text = `arm ${a.arm}: ${state}`;
  let tip = `${a.arm}: ${state}`;
  if (state === 'up') {
    const [x, y, z] = d.position.map((v) => v.toFixed(3));
    text = d.refusal === null ? `arm ${a.arm}: up, ${d.state}, tool at ${x} ${y} ${z} m` : `arm ${a.arm}: not ready, ${d.state}`;
    tip = `${a.arm}: session ${d.session} held; the arm reports ${d.state}, ${d.firmware}, tool at x ${x} y ${y} z ${z} m (read twice a second)`
      + (d.refusal === null ? '' : `; a dispatch is refused: ${d.refusal}`);
  } else if (state === 'down') {
    const again = d.retry_in === null ? 'not tried again: restart with the right credentials' : d.retry_in > 0 ? `trying again in ${d.retry_in.toFixed(1)} s` : 'trying again now';
    text = `arm ${a.arm}: down (${again})`;
    tip = `${a.arm}: down: ${d.why}; ${again}; a dispatch is refused until the link is up`;
  } else if (state === 'sim') {
    tip = `${a.arm}: the simulated arm`;
  }
  const kind = state === 'down' || (state === 'up' && d.refusal !== null) ? 'rejected' : state === 'connecting' ? 'pending' : 'ok';
  return badge(text + on, kind, 'arm', tip);
}

// The six trajectories: label, duration as executed, why a check refused it, how far the arm got,
// and the plan's notes (what the CLI prints too): refined, outside training.
function renderTrajectories(s) {
  const rows = [];
  let total = 0;
  const lastMeasured = lastMeasuredOf(s);
  for (let i = 0; i < 6; i++) {
    const entry = state.nodes.get(`/stack/plan/${i}`);
    if (!entry) continue;
    if (Number.isFinite(entry.props.duration)) total += entry.props.duration;
    rows.push(trajectoryRow(s, i, entry.props, progressOf(s, i, lastMeasured)));
  }
  const list = document.getElementById('stack-plan');
  list.innerHTML = rows.join('');
  document.getElementById('stack-total').textContent = rows.length
    ? `${rows.length} trajectories · ${total.toFixed(1)} s in all${s.refused ? ` · ${s.refused} refused` : ''}`
    : 'planning…';
}

// The last trajectory with a measured path of a run of the plan drawn (-1: none): a stopped
// run's paths tell nothing about another plan (the server drops them once another is drawn).
function lastMeasuredOf(s) {
  const ranThisPlan = s.measured_revision === undefined
    ? s.running || s.plan_status === 'dispatched' || !s.plan_current
    : s.measured_revision !== null && s.measured_revision === s.plan_revision;
  let last = -1;
  for (let i = 0; i < 6 && ranThisPlan; i++) if ((state.nodes.get(`/stack/measured/${i}`)?.points || 0) > 0) last = i;
  return last;
}

function progressOf(s, i, lastMeasured) {
  if (i < lastMeasured || (i === lastMeasured && !s.running && s.report?.status === 'done')) return '<span class="step done" title="ran to its end">✓</span>';
  if (i !== lastMeasured) return '';
  return s.running ? '<span class="step now" title="running">▶</span>' : '<span class="step stopped" title="stopped here">■</span>';
}

function trajectoryRow(s, i, p, progress) {
  const refused = p.refused != null;
  const outside = Array.isArray(p.outside_training) ? p.outside_training : [];
  const refined = Number.isFinite(p.refined);
  const policyPath = state.nodes.get(`/stack/policy_path/${i}`)?.props?.label;
  const notes = [];
  if (refused) notes.push(`<div class="why kind kind-refusal">refused: ${escapeHtml(p.refused)}</div>`);
  if (refined) {
    // the policy's own path, drawn faint, says why the checks refused it: "LABEL: the policy's path (refused: WHY)"
    const refusal = /\(refused: (.*)\)$/s.exec(String(policyPath ?? ''));
    const why = refusal ? `, which the checks refused: ${refusal[1]}` : '';
    notes.push(`<div class="note kind kind-note" data-note="refined">refined: moved up to ${(p.refined * 1000).toFixed(0)} mm from the policy's path${escapeHtml(why)}</div>`);
  }
  if (p.view) notes.push(`<div class="note kind kind-note" data-note="view" title="the policy's path in the view of this move that the arm runs quickest of those that pass the checks (docs/deviations.md, D20)">planned in ${escapeHtml(p.view)}</div>`);
  for (const o of outside) notes.push(`<div class="note kind kind-warning" data-note="outside">outside training: ${escapeHtml(o)}</div>`);
  const badges = (refined ? badge('refined', 'refined', 'refined') : '')
    + (outside.length ? badge(`⚠ untrained ×${outside.length}`, 'outside', 'untrained',
      `${BADGES.untrained}\n${outside.join('\n')}`) : '');
  return `<li class="${refused ? 'refused' : ''}${planIsCurrent(p) ? '' : ' stale'}">`
    + `<span class="n">${i + 1}</span>`
    + `<span class="what">${escapeHtml(String(p.label ?? '').replace(/->/g, '→'))}</span>`
    + badges
    + `<span class="dur">${Number.isFinite(p.duration) ? `${p.duration.toFixed(1)} s` : '–'}</span>`
    + progress
    + notes.join('')
    + '</li>';
}
