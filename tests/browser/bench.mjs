// The browser view's speed (a benchmark, not a test): frames per second with
// the demonstrations shown, with the camera still and while it orbits, and the
// time from sending a probe to its answer being drawn.
//
//   node tests/browser/bench.mjs URL [--json]
//
// Same browser as view.mjs. Prints one JSON line on stdout (and, without
// --json, a readable summary on stderr). Leaves the probe as it found it.

import { launch, open, READY_TIMEOUT_MS } from './view.mjs';

const FPS_SECONDS = 3;
const PROBES = 20;

// Frames the page renders per second when it draws continuously, over `seconds`
// (it draws on demand otherwise: a message, a drag, an orbit).
function countFrames(page, seconds) {
  return page.evaluate((ms) => window.__ibcdmp.measureFrames(ms), seconds * 1000);
}

function quantile(sorted, q) {
  if (sorted.length === 0) return null;
  const i = (sorted.length - 1) * q;
  const lo = Math.floor(i);
  const hi = Math.ceil(i);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (i - lo);
}

async function main() {
  const args = process.argv.slice(2);
  const json = args.includes('--json');
  const url = args.find((a) => !a.startsWith('--'));
  if (!url) throw new Error('usage: node tests/browser/bench.mjs URL [--json]');

  const { page, problems, close } = await launch();
  try {
    await open(page, url);
    const demos = await page.evaluate(() => window.__ibcdmp.hasNode('/demos/hand'));
    if (!(await page.isChecked('#show-demos'))) await page.check('#show-demos');
    await page.waitForFunction(() => window.__ibcdmp.groundSettled, null, { timeout: READY_TIMEOUT_MS });

    const fps = await countFrames(page, FPS_SECONDS);

    // Orbit: a real drag on an empty part of the view (above the scene).
    const from = { x: 640, y: 120 };
    await page.mouse.move(from.x, from.y);
    await page.mouse.down();
    const orbiting = countFrames(page, 2);
    for (let i = 1; i <= 40; i++) {
      await page.mouse.move(from.x + 6 * i, from.y + (i % 2), { steps: 2 });
      await page.waitForTimeout(40);
    }
    const fpsOrbit = await orbiting;
    await page.mouse.up();
    await page.keyboard.press('3'); // back to the iso view
    // Once the camera has come to rest and the ground is redrawn: probes are timed on a still view.
    await page.waitForFunction(() => window.__ibcdmp.groundSettled, null, { timeout: READY_TIMEOUT_MS });

    // Probes: each sent through the page's socket; the time runs until the frame that draws the answer.
    const before = await page.evaluate(() => ({
      goal: window.__ibcdmp.positionOf('goal'),
      obstacle: window.__ibcdmp.positionOf('obstacle'),
    }));
    if (!before.goal || !before.obstacle) throw new Error('the scene has no goal or obstacle to probe');
    const times = [];
    const received = [];
    const errors = [];
    for (let i = 0; i < PROBES; i++) {
      const angle = (2 * Math.PI * i) / PROBES;
      const goal = [before.goal[0] + 0.03 * Math.cos(angle), before.goal[1] + 0.03 * Math.sin(angle), before.goal[2]];
      const result = await page.evaluate(([g, o]) => window.__ibcdmp.probe(g, o), [goal, before.obstacle]);
      if (result.error) errors.push(result.error);
      else {
        times.push(result.ms);
        received.push(result.received_ms);
      }
    }
    await page.evaluate(([g, o]) => window.__ibcdmp.probe(g, o), [before.goal, before.obstacle]);
    if (times.length === 0) throw new Error(`every probe was refused: ${errors[0]}`);
    times.sort((a, b) => a - b);
    received.sort((a, b) => a - b);

    const after = await page.evaluate(() => ({ nodes: window.__ibcdmp.nodes, fps: window.__ibcdmp.fps }));
    const round = (v, d = 1) => (v === null ? null : Math.round(v * 10 ** d) / 10 ** d);
    const result = {
      url,
      viewport: '1280x800',
      demos_shown: demos,
      nodes: after.nodes,
      fps: round(fps),
      fps_orbit: round(fpsOrbit),
      probes: times.length,
      probe_errors: errors.length,
      probe_ms_median: round(quantile(times, 0.5)),
      probe_received_ms_median: round(quantile(received, 0.5)),
      probe_ms_p90: round(quantile(times, 0.9)),
      probe_ms_min: round(times[0]),
      probe_ms_max: round(times[times.length - 1]),
      page_problems: problems.length,
    };
    if (!json) {
      console.error(`view at ${url}: ${result.fps} frames/s still, ${result.fps_orbit} orbiting (demonstrations ${demos ? 'shown' : 'absent'}), `
        + `probe answered and drawn in ${result.probe_ms_median} ms median (p90 ${result.probe_ms_p90}) over ${result.probes} probes, ${result.nodes} nodes`);
      for (const p of problems) console.error(`  ${p}`);
    }
    console.log(JSON.stringify(result));
  } finally {
    await close();
  }
}

main().then(() => process.exit(0), (err) => {
  console.error(`bench.mjs: FAILED: ${err.message}`);
  process.exit(1);
});
