// @ts-check
// Frames: one is drawn only when something asks for one (requestFrame); the FPS count.
import { state } from './state.js';
import { camera, declutterLabels, groundRenderer, labelRenderer, orbit, renderer, scene } from './view.js';
import { drawFrame, groundCache } from './ground.js';
import { renderLegend } from './panels.js';
import { renderStackPanel } from './stack-panel.js';
import { cameraTween } from './camera-views.js';

orbit.addEventListener('change', () => requestFrame());

window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  groundRenderer.setSize(window.innerWidth, window.innerHeight);
  groundCache.dirty = true;
  labelRenderer.setSize(window.innerWidth, window.innerHeight);
  requestFrame();
});

const fpsLabel = document.getElementById('fps');
let fpsFrames = 0;
let fpsSince = performance.now();

// Frames are drawn on demand (a message, a drag, an orbit, a click), not
// continuously: a software-rendered frame costs tens of milliseconds, and a
// page that is always drawing answers the server that much later.
let framePending = false;
// Until then, frames are drawn continuously (__ibcdmp.measureFrames).
let continuousUntil = 0;
// The test hook's measurement: draw every frame until `t` (performance.now()).
export function drawContinuouslyUntil(t) {
  continuousUntil = t;
  requestFrame();
}
export let renderedFrames = 0;

export function requestFrame() {
  if (framePending) return;
  framePending = true;
  requestAnimationFrame((now) => {
    framePending = false;
    const moving = frame(now);
    // Camera motion, damping and the ground canvas's refinement need more frames.
    if (moving || cameraTween || groundCache.dirty || groundCache.coarse || now < continuousUntil) requestFrame();
  });
}

for (const type of ['pointerdown', 'pointermove', 'pointerup', 'wheel', 'keydown', 'input', 'change', 'click']) {
  window.addEventListener(type, requestFrame, { capture: true, passive: true });
}

function frame(now) {
  if (cameraTween) cameraTween(now);
  const moving = orbit.update();
  if (state.legendDirty) renderLegend();
  if (state.stack.dirty) renderStackPanel();
  drawFrame(now);
  labelRenderer.render(scene, camera);
  declutterLabels();
  if (state.snapshotSeen) state.ready = true;
  if (state.afterRender.length) {
    const done = state.afterRender;
    state.afterRender = [];
    for (const callback of done) callback();
  }
  fpsFrames++;
  renderedFrames++;
  if (now - fpsSince >= 500) {
    state.fps = (fpsFrames * 1000) / (now - fpsSince);
    fpsFrames = 0;
    fpsSince = now;
    fpsLabel.textContent = `${state.fps.toFixed(0)} fps · ${state.nodes.size} nodes`;
  }
  return moving;
}

export function settleWaiter(id, result) {
  const waiter = state.probeWaiters.get(id);
  if (!waiter) return;
  state.probeWaiters.delete(id);
  const received = performance.now() - waiter.t0;
  // resolved once the frame that draws the result has been rendered
  state.afterRender.push(() => waiter.resolve({ ...result, received_ms: received, ms: performance.now() - waiter.t0 }));
}
