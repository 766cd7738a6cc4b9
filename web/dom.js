// @ts-check
// The page's elements, as index.html makes them; text for them; the toast that reports errors.
import { state } from './state.js';

/**
 * The element `#id`, which index.html makes a `type` (an error names the one it is not).
 * @template {typeof HTMLElement} T
 * @param {string} id
 * @param {T} type
 * @returns {InstanceType<T>}
 */
export function elementOf(id, type) {
  const element = document.getElementById(id);
  if (!(element instanceof type)) throw new Error(`index.html: #${id} is not a ${type.name}`);
  return /** @type {InstanceType<T>} */ (element);
}

/**
 * The inputs and other elements matching `selector`, as `type`s.
 * @template {typeof HTMLElement} T
 * @param {string} selector
 * @param {T} type
 * @returns {InstanceType<T>[]}
 */
export function elementsOf(selector, type) {
  return [...document.querySelectorAll(selector)].filter((e) => e instanceof type).map((e) => /** @type {InstanceType<T>} */ (e));
}

export function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);
}

const toast = document.getElementById('toast');
let toastTimer = null;
export function reportError(message) {
  state.lastError = message;
  console.warn(message);
  toast.textContent = message;
  toast.hidden = false;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => { toast.hidden = true; }, 5000);
}
