// @ts-check
// The page's words for what the core says: one table of message kinds (the
// core's app::Kind) that styles every message the page shows, and one table of
// the Stack panel's badges that gives each its tooltip and its legend line.

/** @typedef {'success' | 'note' | 'warning' | 'refusal' | 'error'} Kind */

// Each kind's CSS class (style.css: .kind-*) and the mark before its text.
/** @type {Record<Kind, { className: string, mark: string, meaning: string }>} */
export const KINDS = {
  success: { className: 'kind-success', mark: '✓', meaning: 'done as asked' },
  note: { className: 'kind-note', mark: '', meaning: 'worth knowing' },
  warning: { className: 'kind-warning', mark: '⚠', meaning: 'done, but look at it' },
  refusal: { className: 'kind-refusal', mark: '✗', meaning: 'refused: nothing was done' },
  error: { className: 'kind-error', mark: '✗', meaning: 'something failed' },
};

/** @returns {value is Kind} */
export function isKind(value) {
  return typeof value === 'string' && Object.prototype.hasOwnProperty.call(KINDS, value);
}

// Until a server says each message's kind, its words tell it; a server that says it wins.
const GUESSES = [
  [/^(refused|cannot|not connected|a refused)/i, 'refusal'],
  [/(fault|failed|error|the arm stopped|stopped:|not started|stack:)/i, 'error'],
  [/(e-stop|stopped|withdrawn|outside|doubtful|not taken)/i, 'warning'],
  [/^(planned and checked|confirmed|stacked|dispatched|done|saved|running on the arm)/i, 'success'],
];

/**
 * The kind of a message: the one it carries, else the one its words tell, else a note.
 * @param {unknown} kind
 * @param {string} text
 * @returns {Kind}
 */
export function kindOf(kind, text) {
  if (isKind(kind)) return kind;
  for (const [pattern, guess] of GUESSES) if (/** @type {RegExp} */ (pattern).test(text)) return /** @type {Kind} */ (guess);
  return 'note';
}

/**
 * The class attribute of a message element of `base` styled as `kind`.
 * @param {string} base
 * @param {Kind} kind
 */
export function kindClass(base, kind) {
  return `${base} kind ${KINDS[kind].className}`.trim();
}

// The Stack panel's badges: what each says in its tooltip and in the legend.
export const BADGES = {
  pending: 'plan pending: planned and checked, waiting for the operator\'s confirm',
  confirmed: 'plan confirmed: the operator confirmed this revision; dispatch runs it',
  dispatched: 'plan dispatched: sent to the arm; a new run needs a new confirmation',
  done: 'plan done: it ran to its end; the cubes have moved, so a new camera frame or scene comes before another plan',
  rejected: 'plan rejected: a refused proposal; move an object or replan',
  current: 'current: the plan drawn is the scene\'s current revision',
  stale: 'out of date: the scene changed since this plan (faint in the view); replan or wait for the new one',
  running: 'running: the arm is moving; E-STOP (X) stops it',
  untrained: '⚠ untrained ×N: N things about this move (goal, cup) lie outside what the policy was trained on; the safety checks still passed it (hover the badge for which)',
  refined: 'refined: the checks refused the policy\'s own path (drawn faint); the refinement\'s path, which passes every check, replaces it',
  arm: 'arm: the arm plans run on, and its link (green: ready; red: a dispatch is refused)',
};
