// @ts-check
// The side panels: the probe's numbers, runs and policies, the legend and the colour bar.
import * as THREE from 'three';
import { DEFAULTS, LAR_MAX, LAR_MIN, LAR_STOPS, LAR_TICKS, STACK_COLORS, layerOf } from './constants.js';
import { on, state } from './state.js';
import { _color, larColor } from './colors.js';
import { refusedDrawn } from './stack-scene.js';
import { shownTask } from './task.js';
import { elementOf, escapeHtml } from './dom.js';
import { BADGES, KINDS, isKind, kindClass, kindOf } from './words.js';
/** @import { ServerMessage, StatusProps } from './protocol' */

const fmt = (v, digits) => (Number.isFinite(v) ? v.toFixed(digits) : '–');

/**
 * The probe's numbers, from its answer or from the /probe/path node.
 * @param {Partial<Omit<Extract<ServerMessage, { type: 'probe_result' }>, 'type'>>} r
 */
export function renderProbeResult(r) {
  const lar = document.getElementById('r-lar');
  lar.textContent = fmt(r.l_ar, 3);
  lar.style.color = Number.isFinite(r.l_ar) ? `#${larColor(r.l_ar, _color).getHexString()}` : '';
  const collided = document.getElementById('r-collided');
  if (typeof r.collided === 'boolean' || typeof r.collided === 'number') {
    collided.textContent = r.collided ? 'yes' : 'no';
    collided.className = r.collided ? 'bad' : 'good';
  }
  document.getElementById('r-error').textContent = Number.isFinite(r.final_error) ? `${r.final_error.toFixed(4)} m` : '–';
  document.getElementById('r-length').textContent = Number.isFinite(r.length_ratio) ? `${r.length_ratio.toFixed(2)} ×` : '–';
  document.getElementById('r-height').textContent = Number.isFinite(r.highest_point) ? `${r.highest_point.toFixed(3)} m` : '–';
  document.getElementById('r-revision').textContent = state.probeRevision ? String(state.probeRevision) : '–';
  // the preset's domains the probed scene lies outside of: the policy was not trained (or tested) there
  if (Array.isArray(r.outside)) {
    const list = document.getElementById('probe-outside');
    list.innerHTML = r.outside.map((line) => `<li>⚠ ${escapeHtml(String(line))}</li>`).join('');
    list.hidden = r.outside.length === 0;
  }
  if (r.policy) document.getElementById('probe-policy-label').textContent = r.policy;
}

// How many demonstrations pick_demo can show.
export function setDemoCount(count) {
  const input = elementOf('demo-index', HTMLInputElement);
  input.max = String(Math.max(0, count - 1));
  input.placeholder = count > 0 ? `0–${count - 1}` : 'none';
}

function sparkline(points) {
  const w = 64;
  const h = 16;
  if (points.length < 2) return '';
  const xs = points.map((p) => p.episode);
  const ys = points.map((p) => p.l_ar);
  const [x0, x1] = [Math.min(...xs), Math.max(...xs)];
  const [y0, y1] = [Math.min(...ys), Math.max(...ys)];
  const sx = (x) => (x1 > x0 ? ((x - x0) / (x1 - x0)) * (w - 2) + 1 : w / 2);
  const sy = (y) => (y1 > y0 ? h - 1 - ((y - y0) / (y1 - y0)) * (h - 2) : h / 2);
  const d = points.map((p) => `${sx(p.episode).toFixed(1)},${sy(p.l_ar).toFixed(1)}`).join(' ');
  return `<svg class="spark" width="${w}" height="${h}" viewBox="0 0 ${w} ${h}">`
    + `<polyline points="${d}" fill="none" stroke="#4fb3ff" stroke-width="1.2"/></svg>`;
}

// The probe's policies, as /status lists them (probe-panel.js sends the one chosen).
export const policySelect = elementOf('policy', HTMLSelectElement);
let lastPolicies = '';
/** @param {Partial<StatusProps>} props (empty lists when /status goes) */
export function renderStatus(props) {
  const runs = Array.isArray(props.runs) ? props.runs : [];
  for (const run of runs) {
    if (!Number.isFinite(run.episode) || !Number.isFinite(run.l_ar)) continue;
    const history = state.runHistory.get(run.name) || [];
    const last = history[history.length - 1];
    if (!last || run.episode > last.episode) history.push({ episode: run.episode, l_ar: run.l_ar });
    else if (run.episode < last.episode) history.splice(0, history.length, { episode: run.episode, l_ar: run.l_ar });
    if (history.length > 400) history.shift();
    state.runHistory.set(run.name, history);
  }
  const tbody = document.querySelector('#runs tbody');
  tbody.innerHTML = runs.map((run) => {
    const status = escapeHtml(run.status ?? '');
    const target = Number.isFinite(run.target) ? `/${run.target}` : '';
    return `<tr title="${escapeHtml(run.agent ?? '')}">`
      + `<td>${escapeHtml(run.name)}</td>`
      + `<td><span class="dot ${status}"></span>${status}</td>`
      + `<td class="num">${Number.isFinite(run.episode) ? run.episode : '–'}${target}</td>`
      + `<td class="num">${fmt(run.l_ar, 3)}</td>`
      + `<td class="num">${fmt(run.l_ar_avg10, 3)}</td>`
      + `<td>${sparkline(state.runHistory.get(run.name) || [])}</td></tr>`;
  }).join('');
  document.getElementById('runs').hidden = runs.length === 0;
  document.getElementById('no-runs').hidden = runs.length > 0;

  const probeError = document.getElementById('probe-error');
  probeError.textContent = props.probe_error ? `probe failed: ${props.probe_error}` : '';
  probeError.hidden = !props.probe_error;
  if (Number.isFinite(props.demos)) setDemoCount(props.demos);

  const notices = Array.isArray(props.notices) ? props.notices.slice(-5) : [];
  // each in its kind's style (words.js), the whole text in its tooltip
  document.getElementById('notices').innerHTML = notices.map((n) => {
    const raw = String(n?.text ?? '');
    const kind = noticeKind(n, raw);
    const text = escapeHtml(raw);
    return `<li class="${kindClass('', kind)}" data-kind="${kind}" title="${escapeHtml(KINDS[kind].meaning)}: ${text}">${text}</li>`;
  }).join('');

  const policies = Array.isArray(props.policies) ? props.policies : [];
  const key = JSON.stringify(policies);
  if (key !== lastPolicies) {
    lastPolicies = key;
    policySelect.innerHTML = policies.map((p) => `<option value="${escapeHtml(p)}">${escapeHtml(p)}</option>`).join('');
  }
  if (props.probe_policy && document.activeElement !== policySelect) policySelect.value = props.probe_policy;
}

// A notice's kind: the one the server says; from an older server, refusal or what was done.
function noticeKind(n, text) {
  if (isKind(n?.kind)) return n.kind;
  if (n?.error) return 'refusal';
  return kindOf(null, text) === 'warning' ? 'warning' : 'success';
}

// The legend lists what is in the scene now, in the colours it is drawn in.
/** @type {[string, (props: any, entry: any) => object][]} */
const LEGEND = [
  ['/world/region', () => ({ swatch: 'line', color: '#8fa3bf', text: 'table region of the probe task' })],
  ['/stack/workspace', (p) => ({ swatch: 'line', color: '#7fc4a4', text: `stacking workspace${Number.isFinite(p.margin) ? `; dashed: the gripper's limit, ${p.margin.toFixed(2)} m beyond` : ''}` })],
  ['/world/start', (p) => ({ swatch: 'dot', color: p.color || DEFAULTS.start, text: 'start' })],
  ['/probe/goal', (p) => ({ swatch: 'dot', color: p.color || DEFAULTS.goal, text: 'goal (drag to probe)' })],
  ['/probe/obstacle', (p) => ({ swatch: 'box', color: p.color || DEFAULTS.obstacle, text: 'obstacle; faint: penalty band' })],
  ['/probe/path', (p) => ({ swatch: 'line', color: p.color || state.probePathColor, text: 'probe path' })],
  ['/tests', () => ({ swatch: 'gradient', colors: ['#ff4040', '#4080ff'], text: 'test rollouts: red collided, blue not' })],
  ['/demos/hand', (p, e) => ({ swatch: 'gradient', colors: segmentEnds(e), text: `demonstrations${Number.isFinite(p.count) ? ` (${p.count})` : ''}` })],
  ['/demos/picked/hand', (p) => ({ swatch: 'line', color: p.color || DEFAULTS.pickedHand, text: 'picked demo: hand path' })],
  ['/demos/picked/dmp', (p) => ({ swatch: 'line', color: p.color || DEFAULTS.pickedDmp, text: 'picked demo: DMP path' })],
  ['/stack/cube/red', () => ({ swatch: 'gradient', colors: ['#e53935', '#fb8c00', '#1e88e5'], text: 'cubes; see-through, dashed: pending' })],
  ['/stack/cup', () => ({ swatch: 'box', color: STACK_COLORS.cup, text: 'cup; faint: its safety margin' })],
  ['/stack/goal', (p) => ({ swatch: 'dot', color: p.color || STACK_COLORS.goal, text: 'GOAL: where the column stands' })],
  ['/stack/home', (p) => ({ swatch: 'dot', color: p.color || STACK_COLORS.home, text: 'HOME: where the gripper starts' })],
  ['/stack/plan/0', (p) => ({ swatch: 'line', color: p.color || STACK_COLORS.plan, text: 'planned paths 1–6; faint: out of date' })],
  ['/stack/measured/0', (p) => ({ swatch: 'line', color: p.color || STACK_COLORS.measured, text: 'measured path of the arm' })],
];

function segmentEnds(entry) {
  const c = entry.arrays?.colors;
  if (!c || c.length < 3) return ['#888888', '#888888'];
  const hex = (i) => `#${_color.setRGB(c[i], c[i + 1], c[i + 2], THREE.SRGBColorSpace).getHexString()}`;
  return [hex(0), hex(c.length - 3)];
}

// Whether the view draws what is at `path` now: its layer on, and the probe's own
// objects only while the view shows the probe.
function drawnInView(path) {
  if (state.layers[layerOf(path)] === false) return false;
  const probeOnly = path === '/world/start' || path === '/world/region' || path.startsWith('/probe/');
  if (probeOnly) return shownTask() !== 'stack';
  return !path.startsWith('/stack/') || shownTask() !== 'probe';
}

// What the view draws, and only that.
function renderLegend() {
  const items = [];
  for (const [path, describe] of LEGEND) {
    const entry = state.nodes.get(path);
    if (entry && drawnInView(path)) items.push(describe(entry.props, entry));
  }
  for (const [path, entry] of state.nodes) {
    const m = /^\/train\/([^/]+)\/(latest|history)$/.exec(path);
    if (!m || !drawnInView(path)) continue;
    items.push(m[2] === 'latest'
      ? { swatch: 'line', color: entry.props.color || DEFAULTS.line, text: `${m[1]}: latest episode` }
      : { swatch: 'gradient', colors: segmentEnds(entry), text: `${m[1]}: earlier episodes, fading` });
  }
  if (refusedDrawn() > 0) items.push({ swatch: 'line', color: STACK_COLORS.refused, text: 'refused planned path' });
  if (state.nodes.has('/probe/map') && drawnInView('/probe/map')) items.push({ swatch: 'gradient', colors: [LAR_STOPS[0], LAR_STOPS[5]], text: 'outcome map (bar, bottom right)' });
  document.getElementById('legend').innerHTML = items.map((it) => {
    const bg = it.swatch === 'gradient' ? `linear-gradient(90deg, ${it.colors.join(', ')})` : it.color;
    const cls = it.swatch === 'line' ? 'swatch line' : it.swatch === 'dot' ? 'swatch dot' : 'swatch';
    return `<li><span class="${cls}" style="background:${bg}"></span>${escapeHtml(it.text)}</li>`;
  }).join('');
  renderBadgeLegend();
  state.legendDirty = false;
}

// Every badge the Stack panel shows now, explained (words.js's table, as in its tooltip).
function renderBadgeLegend() {
  const list = document.getElementById('badge-legend');
  const shown = shownTask() !== 'probe' ? [.../** @type {NodeListOf<HTMLElement>} */ (document.querySelectorAll('#stack-panel [data-badge]'))] : [];
  const seen = new Map();
  for (const b of shown) if (!seen.has(b.dataset.badge) && BADGES[b.dataset.badge]) seen.set(b.dataset.badge, b);
  list.hidden = seen.size === 0;
  list.innerHTML = [...seen].map(([key, b]) => `<li data-badge-legend="${escapeHtml(key)}"><span class="${escapeHtml(b.className)}">${escapeHtml(b.textContent)}</span>`
    + `<span>${escapeHtml(BADGES[key].replace(/^[^:]*: /, ''))}</span></li>`).join('');
}

// A split panel (style.css) is never shorter than its header and foot: its
// buttons and checkboxes stay in the window, its body scrolls.
export function fitSplitPanels() {
  for (const panel of /** @type {NodeListOf<HTMLElement>} */ (document.querySelectorAll('.panel.split'))) {
    const header = /** @type {HTMLElement | null} */ (panel.querySelector(':scope > header'));
    const foot = /** @type {HTMLElement | null} */ (panel.querySelector(':scope > .panel-foot'));
    const style = getComputedStyle(panel);
    const frame = parseFloat(style.paddingTop) + parseFloat(style.paddingBottom) + parseFloat(style.borderTopWidth) + parseFloat(style.borderBottomWidth);
    const least = panel.classList.contains('collapsed') ? 0
      : Math.ceil(frame + (header?.offsetHeight ?? 0) + 5 + (foot?.offsetHeight ?? 0) + SPLIT_BODY_LEAST_PX);
    const value = least > 0 ? `${least}px` : '';
    if (panel.style.minHeight !== value) panel.style.minHeight = value;
  }
}
const SPLIT_BODY_LEAST_PX = 36; // a line or two of the body shows, with its scroll bar
on('frame', fitSplitPanels);
on('frame', () => {
  if (state.legendDirty) renderLegend();
});

function renderColorbar() {
  document.getElementById('colorbar-gradient').style.background =
    `linear-gradient(90deg, ${LAR_STOPS.map((c, i) => `${c} ${(i / (LAR_STOPS.length - 1)) * 100}%`).join(', ')})`;
  document.getElementById('colorbar-ticks').innerHTML = LAR_TICKS
    .map((t) => `<span style="left:${((t - LAR_MIN) / (LAR_MAX - LAR_MIN)) * 100}%">${t}</span>`).join('');
}
renderColorbar();

// A click on a panel's title folds it away (and back).
for (const header of document.querySelectorAll('.panel header')) {
  header.addEventListener('click', () => header.parentElement.classList.toggle('collapsed'));
}
