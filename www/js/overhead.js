// The overhead-camera panel: the frame on screen (state.overhead) with its
// segmentation mask, largest region and centroid, and the labels at their
// pixels; clicks add a label (labelling mode), drags move one; the HSV
// sliders that preview the segmentation (the entry's `showFrames`) and apply
// it to the profile (the entry's `editProfile`).
import { state } from "./store.js";
import { $, canvasPoint, fitCanvas, showMessage } from "./ui.js";
import { call } from "./workers.js";
import { addLabel, commitDrag, labelsChanged, labelsSnapshot, labellingHint, zOf } from "./labels.js";
import { poseAt } from "./timeline.js";
import { zoomable } from "./zoom.js";

let hooks = { showFrames: () => {}, editProfile: () => {} };
let zoom = null;

export function drawOverhead() {
  const canvas = $("overhead");
  const ctx = canvas.getContext("2d");
  const o = state.overhead;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  if (!o || !state.info) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    return;
  }
  if (canvas.width !== o.width || canvas.height !== o.height) {
    fitCanvas(canvas, o.width, o.height);
    zoom?.reset();
  }
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  zoom?.apply(ctx);
  // Pixels stay pixels when zoomed in: the point of zooming is to see them.
  ctx.imageSmoothingEnabled = (zoom?.view.zoom ?? 1) < 2;
  ctx.drawImage(o.canvas, 0, 0);
  if (o.mask && state.layers.mask) ctx.drawImage(o.mask, 0, 0);
  const s = o.segmentation;
  // Marks keep their size on screen at any zoom.
  const scale = o.width / 960 / (zoom?.view.zoom ?? 1);
  // The patch the replay takes (the largest region, if not under min_area_px); a
  // largest region too small for it dashed.
  const region = s?.patch ?? s?.largest;
  if (region && state.layers.region) {
    const [x0, y0, x1, y1] = region.bbox;
    ctx.strokeStyle = "#00e5ff";
    ctx.lineWidth = 2 * scale;
    if (!s.patch) ctx.setLineDash([6 * scale, 4 * scale]);
    ctx.strokeRect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
    ctx.setLineDash([]);
    if (s.patch) {
      const [cu, cv] = s.patch.centroid;
      ctx.strokeStyle = "#ff1744";
      ctx.beginPath();
      ctx.moveTo(cu - 8 * scale, cv); ctx.lineTo(cu + 8 * scale, cv);
      ctx.moveTo(cu, cv - 8 * scale); ctx.lineTo(cu, cv + 8 * scale);
      ctx.stroke();
    }
  }
  if (state.layers.labels) drawLabels(ctx, scale);
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  const info = $("overhead-info");
  const at = (r) => `${r.area_px} px at (${r.centroid[0].toFixed(1)}, ${r.centroid[1].toFixed(1)})`;
  const found = !s ? "" : s.patch ? `${s.region_count} region(s), patch ${at(s.patch)}`
    : s.largest ? `${s.region_count} region(s), no patch: largest ${at(s.largest)} < min_area_px ${s.settings.min_area_px}` : "no patch";
  // What the last replay took from this frame (its settings may differ from the sliders').
  const replayed = replayedSegmentation(o.stamp);
  const same = replayed && JSON.stringify(replayed.patch ?? null) === JSON.stringify(s?.patch ?? null);
  const replay = !replayed ? "" : same ? ", as replayed" : replayed.patch ? `; replayed: patch ${at(replayed.patch)}` : "; replayed: no patch";
  const zoomed = zoom.view.zoom > 1 ? `; zoom ${zoom.view.zoom.toFixed(1)}x (0: whole frame)` : "";
  info.dataset.patch = JSON.stringify(s?.patch ?? null);
  info.dataset.replayPatch = replayed ? JSON.stringify(replayed.patch ?? null) : "";
  info.textContent = `frame at ${(o.logTime - (state.info?.start ?? 0)).toFixed(2)} s: ${found}${replay}; ${o.ms.toFixed(0)} ms${zoomed}`;
}

/// The last replay's segmentation of the overhead frame stamped `stamp` (seconds), or null.
function replayedSegmentation(stamp) {
  const list = state.timeline?.segmentations;
  if (!list?.length) return null;
  let lo = 0, hi = list.length - 1;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (list[mid].stamp_secs < stamp - 1e-9) lo = mid + 1;
    else hi = mid;
  }
  return Math.abs(list[lo].stamp_secs - stamp) < 1e-6 ? list[lo] : null;
}

/// Above this many labels each is a dot, without its name: 100k circles
/// and names take the page seconds to draw (and would be unreadable).
const MANY_LABELS = 1000;
/// The labels at their pixels: circles (check points: squares) with their
/// names, the selected one yellow; when there are many, dots.
function drawLabels(ctx, scale) {
  const many = state.labels.length > MANY_LABELS;
  const r = 9 * scale;
  ctx.lineWidth = 2 * scale;
  ctx.font = `${Math.round(13 * scale)}px sans-serif`;
  ctx.fillStyle = "#ffffff";
  state.labels.forEach((l, i) => {
    const p = state.labelPixels[i];
    if (!p?.length) return;
    const selected = l.id === state.selected;
    if (many && !selected) return ctx.fillRect(p[0] - 2 * scale, p[1] - 2 * scale, 4 * scale, 4 * scale);
    ctx.strokeStyle = selected ? "#ffeb3b" : "#ffffff";
    ctx.beginPath();
    if (l.kind === "rov") ctx.rect(p[0] - r, p[1] - r, 2 * r, 2 * r);
    else ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
    ctx.stroke();
    if (!many) ctx.fillText(l.kind === "rov" ? `${l.id} ROV at ${(l.t - state.info.start).toFixed(1)} s` : `${l.id} ${l.class ?? ""}`, p[0] + 11 * scale, p[1] - 8 * scale);
  });
}

/// The HSV sliders, at the set-up's segmentation settings (state.hsv, state.opening).
export function buildHsvSliders() {
  const seg = state.setup.segmentation;
  state.hsv = [seg.hue[0], seg.hue[1], seg.saturation[0], seg.saturation[1], seg.value[0], seg.value[1]];
  state.opening = seg.opening_radius_px;
  const names = ["hue low", "hue high", "saturation low", "saturation high", "value low", "value high"];
  const box = $("hsv");
  box.replaceChildren(...names.map((name, i) => {
    const label = document.createElement("label");
    const input = document.createElement("input");
    Object.assign(input, { type: "range", min: 0, max: i < 2 ? 179 : 255, value: state.hsv[i] });
    input.dataset.index = i;
    const out = document.createElement("output");
    out.textContent = state.hsv[i];
    input.addEventListener("input", () => {
      state.hsv[i] = Number(input.value);
      out.textContent = input.value;
      hooks.showFrames(true, { rov: false });
    });
    label.append(`${name} `, input, out);
    return label;
  }));
  const apply = document.createElement("button");
  apply.textContent = "apply to the pipeline";
  apply.addEventListener("click", async () => {
    const h = state.hsv;
    await hooks.editProfile([
      { key: "segmentation.hue", value: [h[0], h[1]] },
      { key: "segmentation.saturation", value: [h[2], h[3]] },
      { key: "segmentation.value", value: [h[4], h[5]] },
    ], { near: "overhead-panel" });
  });
  box.append(apply);
}

/// The frame's pointer: click to add a label, drag one to move it.
/// `panelHooks`: {showFrames, editProfile} for the HSV sliders.
export function installOverhead(panelHooks) {
  hooks = panelHooks;
  const canvas = $("overhead");
  zoom = zoomable(canvas, drawOverhead);
  let drag = null;
  canvas.addEventListener("pointerdown", async (e) => {
    if (!state.overhead || e.button !== 0) return;
    const [u, v] = zoom.toContent(canvasPoint(canvas, e));
    const radius = (12 * (state.overhead.width / 960)) / zoom.view.zoom;
    const hit = state.layers.labels
      ? state.labels.findIndex((l, i) => state.labelPixels[i]?.length && Math.hypot(state.labelPixels[i][0] - u, state.labelPixels[i][1] - v) < radius)
      : -1;
    if (hit >= 0) {
      state.selected = state.labels[hit].id;
      drag = { index: hit, moved: false, before: labelsSnapshot() };
      canvas.setPointerCapture(e.pointerId);
      return labelsChanged({ evaluate: false });
    }
    if (!$("label-mode").checked) return zoom.pan(e, () => labellingHint("overhead-panel"));
    let z = null;
    if ($("label-kind").value === "rov") {
      z = poseAt(state.overhead.stamp)?.state[3];
      if (z === undefined) return showMessage("replay the recording first: an ROV check point needs the filtered height at that instant", "warning", "overhead-panel");
    }
    const p = await call("floorFromPixel", [u, v, state.overhead.width, state.overhead.height, z]);
    if (p.length) addLabel(p[0], p[1]);
    else showMessage("that pixel's ray does not reach the floor", "warning", "overhead-panel");
  });
  // Moves follow the pointer as fast as the worker answers; the release
  // commits the last position (one undo step per drag).
  const moveTo = async (d, [u, v]) => {
    const p = await call("floorFromPixel", [u, v, state.overhead.width, state.overhead.height, zOf(state.labels[d.index])]);
    if (p.length) Object.assign(state.labels[d.index], { x: p[0], y: p[1] });
  };
  canvas.addEventListener("pointermove", async (e) => {
    if (!drag) return;
    drag.last = zoom.toContent(canvasPoint(canvas, e));
    drag.moved = true;
    if (drag.busy) return;
    const d = drag;
    d.busy = true;
    await moveTo(d, d.last);
    d.busy = false;
    labelsChanged({ evaluate: false });
  });
  canvas.addEventListener("pointerup", async () => {
    const d = drag;
    drag = null;
    if (!d?.moved) return;
    await moveTo(d, d.last);
    commitDrag(d.before);
  });
}

/// The overhead-camera panel (js/panels.js's contract).
export const panel = { id: "overhead-panel", install: installOverhead, draw: drawOverhead };
