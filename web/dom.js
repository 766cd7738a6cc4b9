// @ts-check
// The page's elements, as index.html makes them.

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
