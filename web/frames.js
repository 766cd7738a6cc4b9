// @ts-check
// Frames: one is drawn only when something asks for one (requestFrame); the FPS count.
// Each frame starts with the 'frame' event: what moves or is drawn late (the camera's
// tween, the panels) listens, and asks for the next frame while it still moves.
import { emit, state } from './state.js';
import { camera, layoutLabels, groundRenderer, labelRenderer, orbit, renderer, scene } from './view.js';
import { drawFrame, groundCache } from './ground.js';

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
    // Damping and the ground canvas's refinement need more frames (the camera's tween asks for its own).
    if (moving || groundCache.dirty || groundCache.coarse || now < continuousUntil) requestFrame();
  });
}

for (const type of ['pointerdown', 'pointermove', 'pointerup', 'wheel', 'keydown', 'input', 'change', 'click']) {
  window.addEventListener(type, requestFrame, { capture: true, passive: true });
}

function frame(now) {
  emit('frame', now);
  const moving = orbit.update();
  drawFrame(now);
  labelRenderer.render(scene, camera);
  layoutLabels();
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
