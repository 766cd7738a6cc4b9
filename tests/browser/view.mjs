// The browser view, end to end in a real browser: the page loads, draws, and
// a real mouse drag of the goal's gizmo probes the server and draws the answer;
// a goal outside the preset's domains is warned of, naming them; a refused
// value is said beside its field.
//
//   node tests/browser/view.mjs URL SCREENSHOT.png
//
// Uses Debian's chromium ($CHROMIUM, default /usr/bin/chromium) through
// playwright-core from web/node_modules (`npm install` in web/). Prints one
// JSON line; exits 0 on success, 1 with a message on any failure.

import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const playwrightEntry = path.join(here, '../../web/node_modules/playwright-core/index.mjs');

const CHROMIUM_ARGS = [
  '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
];
export const READY_TIMEOUT_MS = 60_000;

// A fresh browser with its own throwaway profile. Collects page errors and
// console errors in `problems`; `close()` removes the profile.
export async function launch() {
  if (!fs.existsSync(playwrightEntry)) {
    throw new Error(`${playwrightEntry} is missing: run \`npm install\` in web/`);
  }
  const { chromium } = await import(pathToFileURL(playwrightEntry).href);
  const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
  if (!fs.existsSync(executablePath)) throw new Error(`no browser at ${executablePath} (set CHROMIUM)`);
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'ibcdmp-browser-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath,
    headless: true,
    // a page fulfilled from disk has no address space: let it reach the loopback server
    args: process.env.IBCDMP_WEB_DIR ? [...CHROMIUM_ARGS, '--disable-features=LocalNetworkAccessChecks'] : CHROMIUM_ARGS,
    viewport: { width: 1280, height: 800 },
    acceptDownloads: true,
  });
  const page = context.pages()[0] || (await context.newPage());
  if (process.env.IBCDMP_WEB_DIR) await servePageFrom(page, process.env.IBCDMP_WEB_DIR);
  const problems = [];
  page.on('pageerror', (err) => problems.push(`page error: ${err.message}`));
  page.on('console', (msg) => {
    if (msg.type() === 'error') problems.push(`console error: ${msg.text()}`);
  });
  const close = async () => {
    await context.close().catch(() => {});
    fs.rmSync(profile, { recursive: true, force: true });
  };
  return { page, problems, close };
}

// For working on the page without rebuilding the server: its own files (not
// three.js) are read from DIR (IBCDMP_WEB_DIR=web) instead of the binary's copy.
async function servePageFrom(page, dir) {
  const types = { '.js': 'text/javascript', '.css': 'text/css', '.html': 'text/html' };
  await page.route('**/*', async (route) => {
    const { pathname } = new URL(route.request().url());
    const file = path.join(dir, pathname === '/' ? 'index.html' : pathname);
    const type = types[path.extname(file)];
    if (!pathname.startsWith('/vendor/') && type && fs.existsSync(file)) {
      await route.fulfill({ status: 200, contentType: `${type}; charset=utf-8`, body: fs.readFileSync(file) });
    } else {
      await route.continue();
    }
  });
}

// Loads the page and waits for its first complete, drawn snapshot.
export async function open(page, url) {
  const response = await page.goto(url, { waitUntil: 'load', timeout: READY_TIMEOUT_MS });
  if (!response || !response.ok()) {
    throw new Error(`GET ${url}: HTTP ${response ? response.status() : 'no response'}`);
  }
  await page.waitForFunction(() => window.__ibcdmp && window.__ibcdmp.ready === true, null, {
    timeout: READY_TIMEOUT_MS,
  }).catch(async () => {
    const hook = await page.evaluate(() => (window.__ibcdmp
      ? { connected: window.__ibcdmp.connected, nodes: window.__ibcdmp.nodes, lastError: window.__ibcdmp.lastError }
      : null));
    throw new Error(`the page was not ready within ${READY_TIMEOUT_MS / 1000} s (hooks: ${JSON.stringify(hook)})`);
  });
}

// The share of the view's pixels that differ from their most common colour
// (the background): the WebGL canvases (the ground one and the one over it)
// drawn one over the other, without the HTML panels and labels.
async function drawnFraction(page) {
  return page.evaluate(() => {
    const sources = [...document.querySelectorAll('#viewport canvas')];
    if (sources.length === 0) throw new Error('no canvas in #viewport');
    const canvas = document.createElement('canvas');
    canvas.width = Math.max(...sources.map((c) => c.width));
    canvas.height = Math.max(...sources.map((c) => c.height));
    const ctx = canvas.getContext('2d', { willReadFrequently: true });
    for (const source of sources) ctx.drawImage(source, 0, 0, canvas.width, canvas.height);
    const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
    const counts = new Map();
    for (let i = 0; i < data.length; i += 4) {
      const key = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
      counts.set(key, (counts.get(key) || 0) + 1);
    }
    let background = 0;
    let most = -1;
    for (const [key, n] of counts) if (n > most) { most = n; background = key; }
    const [br, bg, bb] = [(background >> 16) & 255, (background >> 8) & 255, background & 255];
    let differing = 0;
    for (let i = 0; i < data.length; i += 4) {
      if (Math.abs(data[i] - br) + Math.abs(data[i + 1] - bg) + Math.abs(data[i + 2] - bb) > 12) differing++;
    }
    return { fraction: differing / (data.length / 4), background: `#${background.toString(16).padStart(6, '0')}` };
  });
}

async function main() {
  const [url, screenshotPath] = process.argv.slice(2);
  if (!url || !screenshotPath) {
    throw new Error('usage: node tests/browser/view.mjs URL SCREENSHOT.png');
  }
  const { page, problems, close } = await launch();
  try {
    await open(page, url);
    const checkProblems = () => {
      if (problems.length) throw new Error(problems.join('\n'));
    };
    checkProblems();

    const drawn = await drawnFraction(page);
    if (drawn.fraction <= 0.01) {
      throw new Error(`the canvas is nearly empty: ${(drawn.fraction * 100).toFixed(2)} % of its pixels differ from ${drawn.background}`);
    }

    const before = await page.evaluate(() => ({
      revision: window.__ibcdmp.probeRevision,
      goal: window.__ibcdmp.positionOf('goal'),
      at: window.__ibcdmp.screenOf('goal'),
      session: window.__ibcdmp.session,
      nodes: window.__ibcdmp.nodes,
    }));
    if (!before.at || !before.goal) throw new Error('the snapshot had no goal (/probe/goal) to drag');

    // A real drag of the gizmo's centre: press, ten moves, release.
    const drag = { dx: 70, dy: -40 };
    await page.mouse.move(before.at.x, before.at.y);
    await page.mouse.down();
    await page.mouse.move(before.at.x + drag.dx, before.at.y + drag.dy, { steps: 10 });
    await page.mouse.up();

    await page.waitForFunction(
      (revision) => window.__ibcdmp.probeRevision > revision && window.__ibcdmp.pathPoints > 0
        && window.__ibcdmp.probeSettled,
      before.revision,
      { timeout: READY_TIMEOUT_MS },
    ).catch(async () => {
      const now = await page.evaluate(() => ({
        revision: window.__ibcdmp.probeRevision, pathPoints: window.__ibcdmp.pathPoints,
        settled: window.__ibcdmp.probeSettled, lastError: window.__ibcdmp.lastError,
      }));
      throw new Error(`no probe answer drawn after the drag within ${READY_TIMEOUT_MS / 1000} s: ${JSON.stringify(now)}`);
    });
    // one more frame, so that the screenshot shows the answer
    await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve))));

    const after = await page.evaluate(() => ({
      revision: window.__ibcdmp.probeRevision,
      pathPoints: window.__ibcdmp.pathPoints,
      goal: window.__ibcdmp.positionOf('goal'),
      fps: window.__ibcdmp.fps,
      nodes: window.__ibcdmp.nodes,
      lastError: window.__ibcdmp.lastError,
    }));
    const moved = Math.hypot(...after.goal.map((v, i) => v - before.goal[i]));
    if (!(moved > 0.001)) {
      throw new Error(`the drag did not move the goal: ${JSON.stringify(before.goal)} -> ${JSON.stringify(after.goal)}`);
    }

    await page.screenshot({ path: screenshotPath });
    checkProblems();

    // Issue 23: a typed probe takes any number (0.325 was refused by the browser).
    const typedBefore = await page.evaluate(() => window.__ibcdmp.probeRevision);
    await page.fill('input[name="gx"]', '0.325');
    await page.fill('input[name="gy"]', '0.3125');
    await page.click('#probe-button');
    await page.waitForFunction(
      (revision) => window.__ibcdmp.probeRevision > revision && window.__ibcdmp.probeSettled,
      typedBefore,
      { timeout: READY_TIMEOUT_MS },
    );
    const typed = await page.evaluate(() => window.__ibcdmp.positionOf('goal'));
    if (Math.abs(typed[0] - 0.325) > 1e-6 || Math.abs(typed[1] - 0.3125) > 1e-6) {
      throw new Error(`the typed goal (0.325, 0.3125) was not probed: the goal is at ${JSON.stringify(typed)}`);
    }
    checkProblems();

    // Issue 32: a goal outside the preset's domains is probed with a warning naming them.
    const far = await page.evaluate(() => window.__ibcdmp.probe([5, 5, 0.09], null));
    if (far.error) throw new Error(`the probe of goal (5, 5, 0.09) was refused: ${far.error}`);
    const warned = await page.evaluate(() => {
      const list = document.getElementById('probe-outside');
      const r = list.getBoundingClientRect();
      return { lines: window.__ibcdmp.probeOutside, shown: r.width > 0 && r.bottom <= innerHeight, warning: list.classList.contains('kind-warning') };
    });
    if (!warned.shown || !warned.warning || !warned.lines.some((l) => /test domain/.test(l) && /goal x 5\.000 m/.test(l))
      || !warned.lines.some((l) => /training domain/.test(l))) {
      throw new Error(`no domain warning shown for goal (5, 5, 0.09): ${JSON.stringify(warned)}`);
    }
    const back = await page.evaluate(() => window.__ibcdmp.probe([0.32, 0.34, 0.09], [0.13, 0.14, 0.16]));
    if (back.error) throw new Error(`the probe of the fixed case was refused: ${back.error}`);
    const inside = await page.evaluate(() => window.__ibcdmp.probeOutside);
    if (inside.length) throw new Error(`a warning stays for the fixed case, inside both domains: ${JSON.stringify(inside)}`);

    // A refused value is said beside its field, and nothing is sent.
    const refusedBefore = await page.evaluate(() => window.__ibcdmp.probeRevision);
    await page.fill('input[name="ox"]', '20');
    await page.click('#probe-button');
    await page.waitForFunction(() => /obstacle x: 20 m is beyond 10 m/.test(window.__ibcdmp.fieldErrors.obstacle || ''),
      null, { timeout: READY_TIMEOUT_MS });
    const beside = await page.evaluate(() => ({
      text: window.__ibcdmp.fieldErrors.obstacle,
      marked: document.querySelector('input[name="ox"]').classList.contains('refused'),
      revision: window.__ibcdmp.probeRevision,
    }));
    if (!beside.marked || beside.revision !== refusedBefore) {
      throw new Error(`the refused obstacle x is not marked, or a probe went out: ${JSON.stringify(beside)}`);
    }
    checkProblems();

    const round = (v) => Math.round(v * 1e4) / 1e4;
    console.log(JSON.stringify({
      ok: true,
      url,
      session: before.session,
      nodes: after.nodes,
      drawn_fraction: round(drawn.fraction),
      probe_revision_before: before.revision,
      probe_revision_after: after.revision,
      path_points: after.pathPoints,
      goal_before: before.goal.map(round),
      goal_after: after.goal.map(round),
      goal_moved_m: round(moved),
      drag_px: [drag.dx, drag.dy],
      fps: Math.round(after.fps * 10) / 10,
      typed_goal: typed.map(round),
      domain_warning: warned.lines,
      refused_beside_field: beside.text,
      screenshot: screenshotPath,
    }));
  } finally {
    await close();
  }
}

if (import.meta.url === pathToFileURL(process.argv[1]).href) {
  main().then(() => process.exit(0), (err) => {
    console.error(`view.mjs: FAILED: ${err.message}`);
    process.exit(1);
  });
}
