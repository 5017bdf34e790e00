// The timeline and transport: the replay clock (state.t, playing, speed),
// the timeline bar (click or drag to seek; ticks: detections above, lost
// fixes below), play/pause and steps, and the filtered pose at an instant.
// What a seek redraws besides the bar is the entry's (app.js) `afterSeek`.
import { state } from "./store.js";
import { $ } from "./ui.js";

let afterSeek = () => {};

export function drawTimeline() {
  const canvas = $("timeline");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const info = state.info;
  if (!info) return;
  const t0 = info.start, t1 = Math.max(info.end, t0 + 1e-3);
  const tx = (t) => ((t - t0) / (t1 - t0)) * canvas.width;
  ctx.fillStyle = "#eef";
  ctx.fillRect(0, 10, canvas.width, 16);
  const tl = state.timeline;
  if (tl) {
    ctx.fillStyle = "#16a085";
    for (const f of tl.frames) if (f.detections.length) ctx.fillRect(tx(f.stamp_secs), 2, 1, 8);
    ctx.fillStyle = "#c0392b";
    for (const f of tl.fixes) if (f.status !== "Used") ctx.fillRect(tx(f.stamp_secs), 26, 1, 8);
  }
  ctx.fillStyle = "#1d6f99";
  ctx.fillRect(tx(state.t) - 1, 6, 3, 24);
  $("clock").textContent = `${(state.t - t0).toFixed(2)} / ${(t1 - t0).toFixed(2)} s`;
}
export function seek(t) {
  if (!state.info) return;
  state.t = Math.min(Math.max(t, state.info.start), state.info.end);
  drawTimeline();
  afterSeek();
}
let lastTick = null;
function tick(now) {
  if (!state.playing) return;
  if (lastTick !== null) {
    const next = state.t + ((now - lastTick) / 1000) * state.speed;
    if (next >= state.info.end) {
      seek(state.info.end);
      return setPlaying(false);
    }
    seek(next);
  }
  lastTick = now;
  requestAnimationFrame(tick);
}
export function setPlaying(on) {
  state.playing = on && Boolean(state.info);
  $("play").textContent = state.playing ? "pause" : "play";
  lastTick = null;
  if (state.playing) requestAnimationFrame(tick);
}
export function step(seconds) {
  setPlaying(false);
  seek(state.t + seconds);
}

/// The filtered pose at `t`: {index, state: the trajectory row at or before t}, or null.
export function poseAt(t) {
  const tr = state.timeline?.trajectory;
  if (!tr?.length) return null;
  let lo = 0, hi = tr.length - 1;
  if (tr[0][0] > t) return null;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (tr[mid][0] <= t) lo = mid; else hi = mid - 1;
  }
  return { index: lo, state: tr[lo] };
}

/// The transport's buttons and the timeline's pointer; `afterSeek()` redraws
/// the rest of the page at the new state.t.
export function installTimeline(hooks) {
  afterSeek = hooks.afterSeek;
  $("play").addEventListener("click", () => setPlaying(!state.playing));
  $("back").addEventListener("click", () => step(-0.1));
  $("forward").addEventListener("click", () => step(0.1));
  $("speed").addEventListener("change", (e) => (state.speed = Number(e.target.value)));
  const timeline = $("timeline");
  let dragging = false;
  const at = (e) => {
    const r = timeline.getBoundingClientRect();
    seek(state.info.start + ((e.clientX - r.left) / r.width) * (state.info.end - state.info.start));
  };
  timeline.addEventListener("pointerdown", (e) => { if (state.info) { dragging = true; timeline.setPointerCapture(e.pointerId); at(e); } });
  timeline.addEventListener("pointermove", (e) => dragging && at(e));
  timeline.addEventListener("pointerup", () => (dragging = false));
}
