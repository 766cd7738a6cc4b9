// The stacking task in a real browser, through the page's own buttons, with a
// camera frame in the Stack panel (serve --detect): the page in stack mode is
// the stacking task's own view (its workspace drawn, the probe's panels gone);
// a new scene until one plans with no refused trajectory; success in the
// success style, every badge explained; the operator's confirm of the revision
// drawn, dispatch, the simulated arm's measured path growing, the E-STOP
// stopping it and the panel saying what to do next; at 1280x800 and 1280x720,
// in the top and iso views, no two labels overlap and confirm, dispatch,
// E-STOP and the legend's checkboxes are in the window; a replan takes the
// stopped run's measured path away.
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

const SIZES = [{ width: 1280, height: 800 }, { width: 1280, height: 720 }];
// What must always be in the window and reachable (not covered, not cut by a scrolling panel).
const ALWAYS_THERE = ['stack-confirm', 'stack-dispatch', 'estop', 'stack-replan', 'show-stack', 'show-labels'];
const ERROR_KINDS = ['kind-error', 'kind-refusal'];

// Two frames drawn: the labels stand where the camera puts them, the panels are laid out.
const settle = (page) => page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve))));

// Pairs of labels whose boxes overlap, after the page's layout.
async function labelOverlaps(page) {
  return page.evaluate(() => {
    const boxes = window.__ibcdmp.labelBoxes();
    const pairs = [];
    for (let i = 0; i < boxes.length; i++) {
      for (let j = i + 1; j < boxes.length; j++) {
        const [a, b] = [boxes[i].box, boxes[j].box];
        if (a.left < b.right - 0.5 && b.left < a.right - 0.5 && a.top < b.bottom - 0.5 && b.top < a.bottom - 0.5) {
          pairs.push(`"${boxes[i].text}" / "${boxes[j].text}"`);
        }
      }
    }
    return { labels: boxes.length, pairs };
  });
}

// The elements of ALWAYS_THERE that are not wholly in the window or not the element at their centre.
async function outOfReach(page) {
  return page.evaluate((ids) => ids.map((id) => {
    const e = document.getElementById(id);
    const r = e.getBoundingClientRect();
    const inside = r.width > 0 && r.height > 0 && r.left >= 0 && r.top >= 0 && r.right <= innerWidth && r.bottom <= innerHeight;
    const hit = inside ? document.elementFromPoint((r.left + r.right) / 2, (r.top + r.bottom) / 2) : null;
    return { id, inside, reachable: !!hit && (hit === e || e.contains(hit)), rect: [r.left, r.top, r.right, r.bottom].map(Math.round) };
  }).filter((b) => !b.inside || !b.reachable), ALWAYS_THERE);
}

// At each size and in the top and iso views: no two labels overlap, the buttons and checkboxes are there.
async function checkLayout(page, when) {
  const seen = [];
  for (const size of SIZES) {
    await page.setViewportSize(size);
    for (const view of ['top', 'iso']) {
      await page.click(`#cam-${view}`);
      await waitFor(page, `the ${view} view at ${size.width}x${size.height}`, () => window.__ibcdmp.viewSettled);
      await settle(page);
      const where = `${when}, ${size.width}x${size.height}, ${view} view`;
      const overlaps = await labelOverlaps(page);
      if (overlaps.pairs.length) throw new Error(`${where}: labels overlap: ${overlaps.pairs.join('; ')}`);
      const missing = await outOfReach(page);
      if (missing.length) throw new Error(`${where}: not in the window or not reachable: ${JSON.stringify(missing)}`);
      seen.push({ size: `${size.width}x${size.height}`, view, labels: overlaps.labels });
    }
  }
  await page.setViewportSize(SIZES[0]);
  return seen;
}

// The page in stack mode is the stacking task's own view.
async function checkStackView(page) {
  const view = await page.evaluate(() => {
    const shown = (id) => { const r = document.getElementById(id).getBoundingClientRect(); return r.width > 0 && r.height > 0; };
    const h = window.__ibcdmp;
    const objects = ['red', 'orange', 'blue', 'cup', 'goal'].map((n) => [n, h.stackPositionOf(n)]);
    return {
      probe: shown('probe-panel'), map: shown('map-panel'), demos: shown('show-demos'),
      camera: shown('stack-camera'), workspace: h.stackWorkspace, objects,
      region: h.hasNode('/world/region'),
    };
  });
  if (view.probe || view.map || view.demos) throw new Error(`the probe's panels show in stack mode: ${JSON.stringify(view)}`);
  if (!view.camera) throw new Error('the camera frame is not in the stack panel (serve --detect)');
  const w = view.workspace;
  if (!w || !w.visible) throw new Error(`the stacking workspace is not drawn: ${JSON.stringify(w)}`);
  const outside = view.objects.filter(([, p]) => !p || p[0] < w.min[0] || p[0] > w.max[0] || p[1] < w.min[1] || p[1] > w.max[1]);
  if (outside.length) throw new Error(`outside the workspace drawn ${JSON.stringify(w)}: ${JSON.stringify(outside)}`);
  return view;
}

// Success is never in the error style; refined and outside-training notes are notes and warnings;
// every badge has its tooltip and its legend line.
async function checkKindsAndBadges(page) {
  const found = await page.evaluate((errorKinds) => {
    const classOf = (e) => [...e.classList];
    const successLike = [...document.querySelectorAll('.kind')]
      .filter((e) => /^(planned and checked|confirmed|stacked|refined)/i.test(e.textContent.trim()))
      .filter((e) => classOf(e).some((c) => errorKinds.includes(c)))
      .map((e) => e.textContent.trim());
    const message = document.getElementById('stack-message');
    const refinedWrong = [...document.querySelectorAll('[data-note="refined"]')].filter((e) => !e.classList.contains('kind-note')).length;
    const badges = [...document.querySelectorAll('#stack-panel [data-badge]')];
    const untitled = badges.filter((b) => !b.getAttribute('title')).map((b) => b.textContent);
    const unexplained = badges.map((b) => b.getAttribute('data-badge'))
      .filter((k) => !document.querySelector(`#badge-legend [data-badge-legend="${k}"]`));
    return {
      successLike, refinedWrong, untitled, unexplained: [...new Set(unexplained)],
      message: { text: message.textContent, kind: message.dataset.kind, color: getComputedStyle(message).color },
      badges: [...new Set(badges.map((b) => b.getAttribute('data-badge')))],
      refined: document.querySelectorAll('[data-note="refined"]').length,
      outside: document.querySelectorAll('[data-note="outside"]').length,
    };
  }, ERROR_KINDS);
  if (found.successLike.length) throw new Error(`success in the error style: ${found.successLike.join('; ')}`);
  if (found.message.kind !== 'success') throw new Error(`"${found.message.text}" is styled ${found.message.kind}, not success`);
  if (found.refinedWrong) throw new Error(`${found.refinedWrong} refined notes not in the note style`);
  if (found.untitled.length) throw new Error(`badges without a tooltip: ${found.untitled.join(', ')}`);
  if (found.unexplained.length) throw new Error(`badges the legend does not explain: ${found.unexplained.join(', ')}`);
  return found;
}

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
    // the camera's frame made the first scene: the page shows the stacking task, the frame in its panel
    await waitFor(page, 'the detected scene and its camera frame',
      () => window.__ibcdmp.stackRevision !== null && !document.getElementById('stack-camera').hidden
        && window.__ibcdmp.hasNode('/stack/workspace'), null, PLAN_TIMEOUT_MS);
    const stackView = await checkStackView(page);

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
    const planned = await checkKindsAndBadges(page);
    const plannedLayout = await checkLayout(page, 'planned');
    await waitFor(page, 'the confirm button again after the layout checks',
      (revision) => window.__ibcdmp.stackConfirmable === revision, generated.plan_revision, PLAN_TIMEOUT_MS);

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
    // ...and what to do next, in this page's buttons
    const next = await page.evaluate(() => window.__ibcdmp.stackNext);
    if (!next || !/replan/.test(next.text) || !/confirm/.test(next.text) || !/dispatch/.test(next.text)) {
      throw new Error(`after the e-stop the panel does not say the next step (replan, confirm, dispatch): ${JSON.stringify(next)}`);
    }
    if (stopped.measured_points === 0) throw new Error('the stopped run\'s measured path is not drawn beside its plan');

    // the stacking scene alone; no label covers another, the buttons stay, at both sizes and views
    const stoppedLayout = await checkLayout(page, 'stopped by the e-stop');
    await page.click('#cam-top');
    await waitFor(page, 'the top view', () => window.__ibcdmp.viewSettled);
    await settle(page);
    await page.screenshot({ path: screenshotPath });
    checkProblems();

    // Issue 23: the planning policy is named; after the e-stop the objects say
    // what is true (the plan is pending again, nothing dispatched).
    const header = (await page.textContent('#stack-revision')).trim();
    if (!/policy \S+, planner \S+/.test(header)) {
      throw new Error(`the stack panel does not name the planning policy: "${header}"`);
    }
    const objects = (await page.textContent('#stack-objects')).trim();
    if (/dispatched/.test(objects)) {
      throw new Error(`after the e-stop an object still says dispatched: "${objects}"`);
    }

    // Issue 32: replan; the new plan is drawn without the stopped run's measured path.
    await clickAndAnswer(page, '#stack-replan', 'stack_replan');
    await waitFor(page, 'the new plan drawn, the stopped run\'s measured path gone',
      (old) => window.__ibcdmp.stackPlanCurrent && window.__ibcdmp.stackPlanRevision > old
        && window.__ibcdmp.stackMeasuredPoints === 0 && !window.__ibcdmp.hasNode('/stack/measured/0')
        && window.__ibcdmp.stackMeasuredRevision === null
        && document.querySelectorAll('#stack-plan .step').length === 0,
      stopped.plan_revision ?? generated.plan_revision, PLAN_TIMEOUT_MS);
    const replanned = await hooks(page);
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
      next_after_estop: next.text,
      replanned_revision: replanned.plan_revision,
      header,
      objects_after_estop: objects,
      stack_view: { camera: stackView.camera, workspace: stackView.workspace },
      message_kind: planned.message.kind,
      badges: planned.badges,
      refined_notes: planned.refined,
      outside_notes: planned.outside,
      layout_planned: plannedLayout,
      layout_stopped: stoppedLayout,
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
