// The map panel: the floor the overhead camera sees, the filtered
// trajectory with yaw and its 2σ covariance ellipse, ground truth, the
// labels, the map as it was at state.t and the final evaluation's error
// lines; clicks add a label (labelling mode), drags move one. Also the data
// the map is drawn from: the overhead camera's floor footprint, the map a
// report selects. (Each trajectory row carries its covariance ellipse,
// computed in rovmap-core.)
import { state } from "./store.js";
import { $, CLASS_COLOURS, canvasPoint, extent } from "./ui.js";
import { call } from "./workers.js";
import { addLabel, checkpoints, commitDrag, labelsChanged, labelsSnapshot, litter } from "./labels.js";
import { poseAt } from "./timeline.js";

// ---------------------------------------------------------------- data
/// The map `mode` selects in a report or a timeline's map (`{mode, fused,
/// nearest_rule}`): the 30 cm rule's or the fused one. The page's one place
/// for the choice (rovmap-core's `ProcessReport::chosen`, for JS objects).
export function chosenMap(report) {
  return report.mode === "nearest_rule" ? report.nearest_rule : report.fused;
}

/// The floor the overhead camera sees: its corners' rays on the floor.
export async function overheadFootprint() {
  const cam = state.setup.overhead_camera;
  if (!cam) return [];
  const corners = [[0, 0], [cam.width - 1, 0], [cam.width - 1, cam.height - 1], [0, cam.height - 1]];
  const out = [];
  for (const [u, v] of corners) {
    const p = await call("floorFromPixel", [u, v, cam.width, cam.height]);
    if (p.length) out.push(p);
  }
  return out;
}

// ---------------------------------------------------------------- drawing
/// World <-> canvas: everything there is to show, fitted.
function mapView() {
  const canvas = $("map");
  const pts = [...state.footprint];
  const tl = state.timeline;
  if (tl) {
    for (const s of tl.trajectory) pts.push([s[1], s[2]]);
    for (const g of tl.truth) pts.push([g[1], g[2]]);
  }
  for (const l of state.labels) pts.push([l.x, l.y]);
  for (const g of state.report?.ground_truth ?? []) pts.push([g.x, g.y]);
  let [minX, maxX] = extent(pts.map((p) => p[0])), [minY, maxY] = extent(pts.map((p) => p[1]));
  if (!(minX <= maxX && minY <= maxY)) [minX, maxX, minY, maxY] = [-1, 1, -1, 1]; // nothing (finite) to show
  [minX, maxX, minY, maxY] = [minX - 0.2, maxX + 0.2, minY - 0.2, maxY + 0.2];
  const scale = Math.min((canvas.width - 20) / (maxX - minX), (canvas.height - 20) / (maxY - minY));
  const ox = (canvas.width - (maxX - minX) * scale) / 2, oy = (canvas.height - (maxY - minY) * scale) / 2;
  return {
    px: (x) => ox + (x - minX) * scale,
    py: (y) => canvas.height - oy - (y - minY) * scale,
    world: (u, v) => [minX + (u - ox) / scale, minY + (canvas.height - oy - v) / scale],
    scale,
  };
}
export function drawMap() {
  const canvas = $("map");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const tl = state.timeline;
  const v = mapView();
  const { px, py } = v;
  // The floor the overhead camera sees (the pool), and the world origin.
  if (state.footprint.length === 4) {
    ctx.fillStyle = "#e8f4fa";
    ctx.strokeStyle = "#7fb3cc";
    ctx.beginPath();
    state.footprint.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    ctx.closePath();
    ctx.fill();
    ctx.stroke();
  }
  ctx.lineWidth = 2;
  ctx.strokeStyle = "#c0392b";
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(0.25), py(0)); ctx.stroke();
  ctx.strokeStyle = "#27ae60";
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(0), py(0.25)); ctx.stroke();
  ctx.fillStyle = "#333";
  ctx.font = "11px sans-serif";
  ctx.fillText("x", px(0.27), py(0) + 4);
  ctx.fillText("y", px(0) - 3, py(0.27));
  if (!tl) return;
  const now = poseAt(state.t);
  // Ground-truth trajectory (dashed) and the filtered history up to now (dotted).
  if (tl.truth.length) {
    ctx.strokeStyle = "#aaa";
    ctx.lineWidth = 1;
    ctx.setLineDash([4, 4]);
    ctx.beginPath();
    tl.truth.forEach((g, i) => (i ? ctx.lineTo(px(g[1]), py(g[2])) : ctx.moveTo(px(g[1]), py(g[2]))));
    ctx.stroke();
    ctx.setLineDash([]);
  }
  ctx.fillStyle = "#1d6f99";
  const upto = now ? now.index : -1;
  for (let i = 0; i <= upto; i += 5) ctx.fillRect(px(tl.trajectory[i][1]) - 1, py(tl.trajectory[i][2]) - 1, 2, 2);
  if (now) {
    // The row's 2σ covariance ellipse of x, y (semi-axes, angle: rovmap-core's view).
    const [, x, y, , yaw, , , , major, minor, angle] = now.state;
    ctx.strokeStyle = "#1d6f99";
    ctx.beginPath();
    ctx.ellipse(px(x), py(y), Math.max(major * v.scale, 1), Math.max(minor * v.scale, 1), -angle, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(px(x), py(y));
    ctx.lineTo(px(x + 0.2 * Math.cos(yaw)), py(y + 0.2 * Math.sin(yaw)));
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(px(x), py(y), 4, 0, 2 * Math.PI);
    ctx.fill();
  }
  // The smoothed path (what the ROV did), thin and green.
  const smoothed = tl.smoothed ?? [];
  if (smoothed.length) {
    ctx.strokeStyle = "#27ae60";
    ctx.lineWidth = 1;
    ctx.beginPath();
    smoothed.forEach((s, i) => (i ? ctx.lineTo(px(s[1]), py(s[2])) : ctx.moveTo(px(s[1]), py(s[2]))));
    ctx.stroke();
  }
  // The map as it was at t; at the end of the recording, the final map
  // (built from the whole trajectory once the replay is done).
  let map = null;
  for (const m of tl.maps) if (m.log_time_secs <= state.t + 1e-6) map = m; else break;
  const selectedIsRule = state.report?.mode === "nearest_rule";
  const atEnd = state.t >= tl.end - 1e-3;
  const showFinal = atEnd && !selectedIsRule && state.report;
  const objects = showFinal ? state.report.fused.objects : map ? chosenMap({ ...map, mode: state.report?.mode }) : [];
  const classIndex = (c) => Math.max(state.classNames.indexOf(c), 0);
  const truth = litter().length ? litter() : state.report?.ground_truth ?? [];
  ctx.strokeStyle = "#d35400";
  ctx.lineWidth = 2;
  for (const c of checkpoints()) ctx.strokeRect(px(c.x) - 6, py(c.y) - 6, 12, 12);
  // Error lines of the final evaluation, for objects already mapped at t.
  const e = state.report ? chosenMap(state.report).evaluation : null;
  if (e) {
    const byId = new Map(objects.map((o) => [String(o.id), o]));
    const truthById = new Map(truth.map((g) => [String(g.id), g]));
    ctx.strokeStyle = "#c0392b";
    ctx.lineWidth = 1;
    for (const p of e.pairs) {
      const o = byId.get(String(p.map_id)), g = truthById.get(String(p.truth_id));
      if (!o || !g) continue;
      ctx.beginPath(); ctx.moveTo(px(o.x), py(o.y)); ctx.lineTo(px(g.x), py(g.y)); ctx.stroke();
    }
  }
  drawCrosses(ctx, truth, px, py, classIndex);
  for (const o of objects) {
    ctx.fillStyle = CLASS_COLOURS[classIndex(o.class) % CLASS_COLOURS.length];
    ctx.beginPath();
    ctx.arc(px(o.x), py(o.y), 5, 0, 2 * Math.PI);
    ctx.fill();
  }
  $("map-legend").replaceChildren(...state.classNames.map((c, i) => {
    const span = document.createElement("span");
    span.className = `legend c${i % CLASS_COLOURS.length}`;
    span.textContent = c;
    return span;
  }), ` ● mapped (${selectedIsRule ? "30 cm rule" : showFinal ? "fused, final: smoothed trajectory, items triangulated" : "fused, live"}, ${objects.length} at this time) ✕ ground truth, red lines: errors; dashed: ground-truth path; dotted: filtered path; green: smoothed path; ellipse: 2σ`);
}

/// Above this many ground-truth items each is a dot, not a cross: 100k
/// crosses take the page seconds to draw.
const MANY_ITEMS = 1000;
/// Ground truth as crosses in their class's colour, the selected one thicker.
function drawCrosses(ctx, truth, px, py, classIndex) {
  const many = truth.length > MANY_ITEMS;
  for (const g of truth) {
    const [u, v] = [px(g.x), py(g.y)];
    const colour = CLASS_COLOURS[classIndex(g.class) % CLASS_COLOURS.length];
    const selected = g.id === state.selected;
    if (many && !selected) {
      ctx.fillStyle = colour;
      ctx.fillRect(u - 1.5, v - 1.5, 3, 3);
      continue;
    }
    ctx.strokeStyle = colour;
    ctx.lineWidth = selected ? 3 : 1.5;
    ctx.beginPath();
    ctx.moveTo(u - 6, v - 6); ctx.lineTo(u + 6, v + 6);
    ctx.moveTo(u + 6, v - 6); ctx.lineTo(u - 6, v + 6);
    ctx.stroke();
  }
}

// ---------------------------------------------------------------- pointer
/// Click to add a label (labelling mode), drag a label to move it.
export function installMap() {
  const canvas = $("map");
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    const [u, v] = canvasPoint(canvas, e);
    const view = mapView();
    const hit = state.labels.findIndex((l) => Math.hypot(view.px(l.x) - u, view.py(l.y) - v) < 8);
    if (hit >= 0) {
      state.selected = state.labels[hit].id;
      drag = { index: hit, view, moved: false, before: labelsSnapshot() };
      canvas.setPointerCapture(e.pointerId);
      return labelsChanged({ evaluate: false });
    }
    if ($("label-mode").checked && state.info) addLabel(...view.world(u, v));
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const [x, y] = drag.view.world(...canvasPoint(canvas, e));
    drag.moved = true;
    Object.assign(state.labels[drag.index], { x, y });
    labelsChanged({ evaluate: false });
  });
  canvas.addEventListener("pointerup", () => {
    if (drag?.moved) commitDrag(drag.before);
    drag = null;
  });
}
