// The timeline and transport: the replay clock (state.t, playing, speed),
// the timeline bar (click or drag to seek; ticks: detections above, lost
// fixes below), play/pause and steps, and the filtered pose at an instant.
// What a seek redraws besides the bar is the entry's (app.js) `afterSeek`.
import { state } from "./store.js";
import { $, roundStep } from "./ui.js";

let afterSeek = () => {};

/// A replay's stamp (the filter's clock: header stamps unless the profile
/// says `clock = "log_time"`) on the timeline's log-time clock, and back. The
/// core measures the offset (Timeline.stamp_offset): the recorder's latency on
/// a synced recording, days on a re-recorded one.
export const logTimeOf = (stamp) => stamp + (state.timeline?.stamp_offset ?? 0);
export const stampOf = (t) => t - (state.timeline?.stamp_offset ?? 0);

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
    for (const f of tl.frames) if (f.detections.length) ctx.fillRect(tx(logTimeOf(f.stamp_secs)), 2, 1, 8);
    ctx.fillStyle = "#c0392b";
    for (const f of tl.fixes) if (f.status !== "Used") ctx.fillRect(tx(logTimeOf(f.stamp_secs)), 26, 1, 8);
  }
  // Time ticks: a round step giving about one label per 90 px.
  const span = t1 - t0;
  const stepSecs = roundStep((span * 90) / canvas.width);
  ctx.fillStyle = "#556";
  ctx.font = "10px sans-serif";
  for (let s = 0; s <= span + 1e-9; s += stepSecs) {
    const x = tx(t0 + s);
    ctx.fillRect(x, 10, 1, 5);
    ctx.fillText(`${+s.toFixed(3)} s`, Math.min(x + 2, canvas.width - 34), 23);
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
      if ($("loop").checked) {
        lastTick = now;
        seek(state.info.start);
        return requestAnimationFrame(tick);
      }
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
  // Play at the end plays again from the start.
  if (state.playing && state.t >= state.info.end - 1e-6) seek(state.info.start);
  $("play").textContent = state.playing ? "pause" : "play";
  lastTick = null;
  if (state.playing) requestAnimationFrame(tick);
}
export function step(seconds) {
  setPlaying(false);
  seek(state.t + seconds);
}
/// To the start (`to` < 0) or the end.
export function jump(to) {
  setPlaying(false);
  if (state.info) seek(to < 0 ? state.info.start : state.info.end);
}
/// The stamps of the chosen camera's frames (the transport's "frames of"):
/// the overhead camera's segmented frames (the fixes) or the ROV camera's
/// detector frames, in order; empty before a replay.
function frameStamps() {
  const tl = state.timeline;
  if (!tl) return [];
  return $("step-camera").value === "rov" ? tl.frames.map((f) => f.stamp_secs) : tl.fixes.map((f) => f.stamp_secs);
}
/// To the next (`direction` 1) or previous (-1) frame of the chosen camera;
/// 0.1 s when no replay has listed the frames yet.
export function stepFrame(direction) {
  const stamps = frameStamps();
  if (!stamps.length) return step(0.1 * direction);
  setPlaying(false);
  // The events carry header stamps and the clock is log time: the frame on
  // screen gives the difference (the recorder's latency), taken as constant.
  const shown = state[$("step-camera").value];
  const latency = shown && Number.isFinite(shown.logTime - shown.stamp) ? shown.logTime - shown.stamp : logTimeOf(0);
  const now = state.t - latency;
  const eps = 1e-6;
  const t = direction > 0 ? stamps.find((s) => s > now + eps) : stamps.findLast((s) => s < now - eps);
  if (t !== undefined) seek(t + latency + eps);
}

/// The filtered pose at stamp `t` (the replay's clock: `stampOf(state.t)` for
/// the timeline's instant): {index, state: the trajectory row at or before t}, or null.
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
  $("back-frame").addEventListener("click", () => stepFrame(-1));
  $("forward-frame").addEventListener("click", () => stepFrame(1));
  $("home").addEventListener("click", () => jump(-1));
  $("end").addEventListener("click", () => jump(1));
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
