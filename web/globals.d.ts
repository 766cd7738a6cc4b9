// What the page adds to the browser's globals.
interface Window {
  /** The test hooks (main.js), read by tests/browser/*.mjs. */
  __ibcdmp: object;
}
