// The ROV-camera panel: the frame on screen (state.rov) with the replay's
// detections of that frame (boxes, class, score, track id).
import { state } from "./store.js";
import { $, CLASS_COLOURS, fitCanvas } from "./ui.js";
import { zoomable } from "./zoom.js";

let zoom = null;
/// The panel's pointer: drag pans, the wheel zooms (there is nothing to click).
export function installRov() {
  const canvas = $("rov");
  zoom = zoomable(canvas, drawRov);
  canvas.addEventListener("pointerdown", (e) => e.button === 0 && zoom.pan(e));
}

/// The last of `frames` (the timeline's ROV frame events) at or before t.
function frameAt(frames, t) {
  let best = null;
  for (const f of frames) {
    if (f.stamp_secs <= t + 1e-6) best = f;
    else break;
  }
  return best;
}
export function drawRov() {
  const canvas = $("rov");
  const ctx = canvas.getContext("2d");
  const r = state.rov;
  if (!r || !state.info) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    return;
  }
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  if (canvas.width !== r.width || canvas.height !== r.height) {
    fitCanvas(canvas, r.width, r.height);
    zoom?.reset();
  }
  zoom?.apply(ctx);
  ctx.imageSmoothingEnabled = (zoom?.view.zoom ?? 1) < 2;
  ctx.drawImage(r.canvas, 0, 0);
  try {
    drawDetections(ctx, r);
  } finally {
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }
}
function drawDetections(ctx, r) {
  const event = state.timeline ? frameAt(state.timeline.frames, r.stamp) : null;
  if (!event || Math.abs(event.stamp_secs - r.stamp) > 1e-3) {
    $("rov-info").textContent = `frame at ${(r.logTime - state.info.start).toFixed(2)} s: not run through the detector`;
    return;
  }
  const trackOf = new Map(event.observations.map((o) => [o.detection, o]));
  const k = 1 / (zoom?.view.zoom ?? 1); // marks keep their size on screen
  ctx.font = `${13 * k}px sans-serif`;
  ctx.lineWidth = 2 * k;
  if (state.layers.boxes) event.detections.forEach((d, i) => {
    const [x0, y0, x1, y1] = d.bbox;
    ctx.strokeStyle = ctx.fillStyle = CLASS_COLOURS[d.class_id % CLASS_COLOURS.length];
    ctx.strokeRect(x0, y0, x1 - x0, y1 - y0);
    const o = state.layers.tracks ? trackOf.get(i) : null;
    const text = `${state.timeline.class_names[d.class_id] ?? d.class_id} ${d.score.toFixed(2)}${o ? ` #${o.track_id}` : ""}`;
    ctx.fillRect(x0, y0 - 16 * k, ctx.measureText(text).width + 6 * k, 16 * k);
    ctx.fillStyle = "#fff";
    ctx.fillText(text, x0 + 3 * k, y0 - 4 * k);
  });
  const mapped = event.observations.filter((o) => o.status === "mapped").length;
  $("rov-info").textContent = `frame at ${(r.logTime - state.info.start).toFixed(2)} s: ${event.detections.length} detection(s), ${event.tracks.filter((t) => t.confirmed).length} confirmed track(s), ${mapped} mapped; tilt ${event.tilt_deg.toFixed(1)}°`;
}

/// The ROV-camera panel (js/panels.js's contract).
export const panel = { id: "rov-panel", install: installRov, draw: drawRov };
