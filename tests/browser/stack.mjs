// The stacking task in a real browser, through the page's own buttons: a new
// scene until one plans with no refused trajectory, the operator's confirm of
// the revision drawn, dispatch, the simulated arm's measured path growing, and
// the E-STOP stopping it.
//
//   node tests/browser/stack.mjs URL SCREENSHOT.png
//
// URL is the one the server printed, with its ?token= (confirm and dispatch
// need it). Same browser as view.mjs. Prints one JSON line; exits 0 on
// success, 1 with a message on any failure (page errors and console errors
// included).

import { pathToFileURL } from 'node:url';
import { launch, open, READY_TIMEOUT_MS } from './view.mjs';

const FIRST_SEED = 2; // clear with the shipped policy
const MAX_SCENES = 8;
const PLAN_TIMEOUT_MS = 60_000;
const RUN_TIMEOUT_MS = 60_000; // the arm moves in real time, 10 poses a second
const MEASURED_BEFORE_STOP = 20; // points: about two seconds of the run, a path that shows

// Waits for `predicate(arg)` in the page; on timeout, fails saying what it waited for and what the hooks said.
async function waitFor(page, what, predicate, arg, timeout = READY_TIMEOUT_MS) {
  try {
    await page.waitForFunction(predicate, arg, { timeout, polling: 50 });
  } catch (err) {
    const hooks = await page.evaluate(() => {
      const h = window.__ibcdmp;
      return h && {
        connected: h.connected, revision: h.stackRevision, plan_revision: h.stackPlanRevision,
        plan_current: h.stackPlanCurrent, plan_status: h.stackPlanStatus, refused: h.stackRefused,
        running: h.stackRunning, message: h.stackMessage, last_answer: h.stackLastAnswer,
        measured_points: h.stackMeasuredPoints, last_error: h.lastError,
      };
    }).catch(() => null);
    throw new Error(`${what}: not within ${timeout / 1000} s (${err.message.split('\n')[0]}); hooks: ${JSON.stringify(hooks)}`);
  }
}

// Clicks a stacking button and waits for the server's answer to it; a refusal fails the test.
async function clickAndAnswer(page, selector, request, timeout = READY_TIMEOUT_MS) {
  const before = await page.evaluate(() => window.__ibcdmp.stackLastAnswer?.id ?? 0);
  await page.click(selector, { timeout });
  await waitFor(page, `an answer to ${request} (${selector})`,
    ([id, type]) => {
      const a = window.__ibcdmp.stackLastAnswer;
      return !!a && a.request === type && (a.id === null || a.id > id);
    }, [before, request], timeout);
  const answer = await page.evaluate(() => window.__ibcdmp.stackLastAnswer);
  if (answer.type !== 'stack_ack') throw new Error(`${request} refused: ${answer.message}`);
  return answer;
}

const hooks = (page) => page.evaluate(() => {
  const h = window.__ibcdmp;
  return {
    revision: h.stackRevision, plan_revision: h.stackPlanRevision, plan_current: h.stackPlanCurrent,
    plan_status: h.stackPlanStatus, refused: h.stackRefused, running: h.stackRunning,
    message: h.stackMessage, measured_points: h.stackMeasuredPoints,
  };
});

async function main() {
  const [url, screenshotPath] = process.argv.slice(2);
  if (!url || !screenshotPath) throw new Error('usage: node tests/browser/stack.mjs URL SCREENSHOT.png');
  if (!new URL(url).searchParams.get('token')) {
    throw new Error(`${url}: no ?token= in the URL; confirm and dispatch need the URL the server printed`);
  }
  const { page, problems, close } = await launch();
  const checkProblems = () => {
    if (problems.length) throw new Error(problems.join('\n'));
  };
  try {
    await open(page, url);
    checkProblems();
    const session = await page.evaluate(() => window.__ibcdmp.session);

    // New scenes from FIRST_SEED on (the button counts the seed up) until one plans clear.
    await page.fill('#stack-seed', String(FIRST_SEED));
    const tried = [];
    let generated = null;
    for (let i = 0; i < MAX_SCENES && !generated; i++) {
      const seed = Number(await page.inputValue('#stack-seed'));
      const answer = await clickAndAnswer(page, '#stack-new', 'stack_generate');
      // the status that follows the answer is the new scene's, planned
      await waitFor(page, `the plan of seed ${seed}`,
        (message) => window.__ibcdmp.stackPlanCurrent && window.__ibcdmp.stackMessage === message,
        answer.message, PLAN_TIMEOUT_MS);
      const now = await hooks(page);
      tried.push({ seed, refused: now.refused });
      if (now.refused === 0) generated = { seed, ...now };
    }
    if (!generated) throw new Error(`no scene without a refused trajectory in seeds ${JSON.stringify(tried)}`);

    // The six planned paths, the cubes, the cup, GOAL and HOME are drawn; confirm is on for this revision.
    await waitFor(page, 'the confirm button for the plan drawn',
      (revision) => window.__ibcdmp.stackConfirmable === revision, generated.plan_revision, PLAN_TIMEOUT_MS);
    const paths = [0, 1, 2, 3, 4, 5].map((i) => `/stack/plan/${i}`)
      .concat(['red', 'orange', 'blue'].map((c) => `/stack/cube/${c}`), ['/stack/cup', '/stack/goal', '/stack/home']);
    const missing = await page.evaluate((list) => list.filter((p) => !window.__ibcdmp.hasNode(p)), paths);
    if (missing.length) throw new Error(`not in the scene: ${missing.join(', ')}`);
    const confirmText = (await page.textContent('#stack-confirm')).trim();
    if (confirmText !== `confirm revision ${generated.plan_revision}`) {
      throw new Error(`the confirm button says "${confirmText}", expected "confirm revision ${generated.plan_revision}"`);
    }
    const trajectories = await page.$$eval('#stack-plan li', (rows) => rows.map((li) => ({
      label: li.querySelector('.what')?.textContent, duration: li.querySelector('.dur')?.textContent,
    })));
    if (trajectories.length !== 6) throw new Error(`the panel lists ${trajectories.length} trajectories, expected 6`);

    // The operator's confirm, then dispatch.
    const confirmed = await clickAndAnswer(page, '#stack-confirm', 'stack_confirm');
    await waitFor(page, 'the plan confirmed', () => window.__ibcdmp.stackPlanStatus === 'confirmed');
    const dispatched = await clickAndAnswer(page, '#stack-dispatch', 'stack_dispatch');
    await waitFor(page, 'the arm running with measured poses drawn',
      () => window.__ibcdmp.stackRunning && window.__ibcdmp.stackMeasuredPoints > 0, null, RUN_TIMEOUT_MS);
    const firstPoints = (await hooks(page)).measured_points;
    await waitFor(page, `the measured path growing to ${MEASURED_BEFORE_STOP} points`,
      (n) => window.__ibcdmp.stackRunning && window.__ibcdmp.stackMeasuredPoints >= n, MEASURED_BEFORE_STOP, RUN_TIMEOUT_MS);
    const running = await hooks(page);

    // The E-STOP stops it; the panel says so.
    const estop = await clickAndAnswer(page, '#estop', 'stack_estop');
    await waitFor(page, 'the run stopped and the panel naming the e-stop',
      () => !window.__ibcdmp.stackRunning && /e-stop/i.test(document.getElementById('stack-message').textContent),
      null, RUN_TIMEOUT_MS);
    const stopped = await hooks(page);
    const panelMessage = (await page.textContent('#stack-message')).trim();

    // the stacking scene alone: the probe's demonstrations, test rollouts and outcome map hidden
    await page.evaluate(() => { for (const layer of ['demos', 'tests', 'map']) window.__ibcdmp.setLayer(layer, false); });
    await page.click('#cam-top');
    await waitFor(page, 'the top view', () => window.__ibcdmp.viewSettled);
    // one more frame, so that the labels stand where the camera now puts them
    await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve))));
    // No label covers another (the page moves them apart).
    const overlaps = await page.evaluate(() => {
      const boxes = [...document.querySelectorAll('.label')]
        .filter((e) => e.style.display !== 'none' && e.textContent && !e.classList.contains('axis'))
        .map((e) => ({ text: e.textContent, r: e.getBoundingClientRect() }))
        .filter((b) => b.r.width > 0);
      const pairs = [];
      for (let i = 0; i < boxes.length; i++) {
        for (let j = i + 1; j < boxes.length; j++) {
          const [a, b] = [boxes[i].r, boxes[j].r];
          if (a.left < b.right - 0.5 && b.left < a.right - 0.5 && a.top < b.bottom - 0.5 && b.top < a.bottom - 0.5) {
            pairs.push(`${boxes[i].text} / ${boxes[j].text}`);
          }
        }
      }
      return { labels: boxes.length, pairs };
    });
    if (overlaps.pairs.length) throw new Error(`labels overlap: ${overlaps.pairs.join('; ')}`);
    await page.screenshot({ path: screenshotPath });
    checkProblems();

    // Issue 23: the planning policy is named; after the e-stop the objects say
    // what is true (the plan is pending again, nothing dispatched); a new
    // scene takes the last one's measured path away.
    const header = (await page.textContent('#stack-revision')).trim();
    if (!/policy \S+, planner \S+/.test(header)) {
      throw new Error(`the stack panel does not name the planning policy: "${header}"`);
    }
    const objects = (await page.textContent('#stack-objects')).trim();
    if (/dispatched/.test(objects)) {
      throw new Error(`after the e-stop an object still says dispatched: "${objects}"`);
    }
    await page.fill('#stack-seed', String(generated.seed + 1000));
    await clickAndAnswer(page, '#stack-new', 'stack_generate');
    await waitFor(page, 'the last scene\'s measured path gone',
      () => window.__ibcdmp.stackMeasuredPoints === 0 && !window.__ibcdmp.hasNode('/stack/measured/0'));
    checkProblems();

    console.log(JSON.stringify({
      ok: true,
      url,
      session,
      seeds_tried: tried,
      seed: generated.seed,
      revision: generated.revision,
      plan_revision: generated.plan_revision,
      trajectories,
      confirm: confirmed.message,
      dispatch: dispatched.message,
      measured_points_first: firstPoints,
      measured_points_running: running.measured_points,
      estop: estop.message,
      measured_points_stopped: stopped.measured_points,
      revision_after_stop: stopped.revision,
      plan_current_after_stop: stopped.plan_current,
      message: panelMessage,
      header,
      objects_after_estop: objects,
      labels_drawn: overlaps.labels,
      screenshot: screenshotPath,
    }));
  } finally {
    await close();
  }
}

if (import.meta.url === pathToFileURL(process.argv[1]).href) {
  main().then(() => process.exit(0), (err) => {
    console.error(`stack.mjs: FAILED: ${err.message}`);
    process.exit(1);
  });
}
