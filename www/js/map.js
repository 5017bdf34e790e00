// The map panel: the floor the overhead camera sees, the filtered
// trajectory with yaw and its 2σ covariance ellipse, ground truth, the
// labels, the map as it was at state.t and the final evaluation's error
// lines; clicks add a label (labelling mode), drags move one. Also the data
// the map is drawn from: the overhead camera's floor footprint, the map a
// report selects. (Each trajectory row carries its covariance ellipse,
// computed in rovmap-core.)
import { state } from "./store.js";
import { $, CLASS_COLOURS, canvasPoint, extent, roundStep } from "./ui.js";
import { addLabel, checkpoints, commitDrag, labelsChanged, labelsSnapshot, labellingHint, litter } from "./labels.js";
import { poseAt, stampOf } from "./timeline.js";
import { zoomable } from "./zoom.js";

let zoom = null;

// ---------------------------------------------------------------- data
/// The map `mode` selects in a report or a timeline's map (`{mode, fused,
/// nearest_rule}`): the 30 cm rule's or the fused one. The page's one place
/// for the choice (rovmap-core's `ProcessReport::chosen`, for JS objects).
export function chosenMap(report) {
  return report.mode === "nearest_rule" ? report.nearest_rule : report.fused;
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
  // px, py, world: content pixels (zoom.js maps them to the canvas);
  // `k`: one screen pixel in content pixels, so marks keep their size.
  const k = 1 / (zoom?.view.zoom ?? 1);
  return {
    px: (x) => ox + (x - minX) * scale,
    py: (y) => canvas.height - oy - (y - minY) * scale,
    world: (u, v) => [minX + (u - ox) / scale, minY + (canvas.height - oy - v) / scale],
    scale,
    k,
  };
}
/// A round grid spacing (m) for `metresPerPixel`: lines about 60 px apart.
const gridStep = (metresPerPixel) => roundStep(60 * metresPerPixel);
/// The metre grid over what is in view, and a scale bar (screen space).
function drawGridAndScale(ctx, v, canvas) {
  const [u0, v0] = zoom.toContent([0, 0]), [u1, v1] = zoom.toContent([canvas.width, canvas.height]);
  const [xa, yb] = v.world(u0, v0), [xb, ya] = v.world(u1, v1);
  const step = gridStep(v.k / v.scale);
  ctx.strokeStyle = "#dde4ea";
  ctx.lineWidth = v.k;
  ctx.beginPath();
  for (let x = Math.ceil(xa / step) * step; x <= xb; x += step) { ctx.moveTo(v.px(x), v0); ctx.lineTo(v.px(x), v1); }
  for (let y = Math.ceil(ya / step) * step; y <= yb; y += step) { ctx.moveTo(u0, v.py(y)); ctx.lineTo(u1, v.py(y)); }
  ctx.stroke();
  ctx.save();
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  const barPx = (step * v.scale) / v.k;
  const [bx, by] = [12, canvas.height - 14];
  ctx.fillStyle = "rgba(255,255,255,0.8)";
  ctx.fillRect(bx - 6, by - 16, barPx + 70, 24);
  ctx.strokeStyle = ctx.fillStyle = "#333";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(bx, by - 4); ctx.lineTo(bx, by); ctx.lineTo(bx + barPx, by); ctx.lineTo(bx + barPx, by - 4);
  ctx.stroke();
  ctx.font = "12px sans-serif";
  const length = step >= 1 ? `${step} m` : `${Math.round(step * 100)} cm`;
  ctx.fillText(length, bx + barPx + 6, by + 2);
  ctx.fillText(`grid ${length}`, bx, by - 6);
  ctx.restore();
}
export function drawMap() {
  const canvas = $("map");
  // The map is drawn at its view's size (vector, not a picture to scale).
  const box = canvas.parentElement;
  const [w, h] = [Math.max(box.clientWidth, 100), Math.max(box.clientHeight, 100)];
  if (canvas.width !== w || canvas.height !== h) {
    [canvas.width, canvas.height] = [w, h];
    Object.assign(canvas.style, { width: `${w}px`, height: `${h}px` });
    if (zoom) return zoom.reset(); // redraws
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!zoom) return;
  zoom.apply(ctx);
  try {
    drawMapContent(ctx, canvas);
  } finally {
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }
}
function drawMapContent(ctx, canvas) {
  const tl = state.timeline;
  const v = mapView();
  const { px, py, k } = v;
  const L = state.layers;
  // The floor the overhead camera sees (the pool), and the world origin.
  if (state.footprint.length === 4) {
    ctx.fillStyle = "#e8f4fa";
    ctx.strokeStyle = "#7fb3cc";
    ctx.beginPath();
    state.footprint.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    ctx.closePath();
    ctx.lineWidth = k;
    ctx.fill();
    ctx.stroke();
  }
  drawGridAndScale(ctx, v, canvas);
  ctx.lineWidth = 2 * k;
  ctx.strokeStyle = "#c0392b";
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(0.25), py(0)); ctx.stroke();
  ctx.strokeStyle = "#27ae60";
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(0), py(0.25)); ctx.stroke();
  ctx.fillStyle = "#333";
  ctx.font = `${11 * k}px sans-serif`;
  ctx.fillText("x", px(0.27), py(0) + 4 * k);
  ctx.fillText("y", px(0) - 3 * k, py(0.27));
  if (!tl) return;
  const now = poseAt(stampOf(state.t));
  // Ground-truth trajectory (dashed) and the filtered history up to now (dotted).
  if (tl.truth.length && L.truth && L.trajectories) {
    ctx.strokeStyle = "#aaa";
    ctx.lineWidth = k;
    ctx.setLineDash([4 * k, 4 * k]);
    ctx.beginPath();
    tl.truth.forEach((g, i) => (i ? ctx.lineTo(px(g[1]), py(g[2])) : ctx.moveTo(px(g[1]), py(g[2]))));
    ctx.stroke();
    ctx.setLineDash([]);
  }
  ctx.fillStyle = "#1d6f99";
  const upto = L.allTime ? tl.trajectory.length - 1 : now ? now.index : -1;
  if (L.trajectories) for (let i = 0; i <= upto; i += 5) ctx.fillRect(px(tl.trajectory[i][1]) - k, py(tl.trajectory[i][2]) - k, 2 * k, 2 * k);
  if (now) {
    // The row's 2σ covariance ellipse of x, y (semi-axes, angle: rovmap-core's view).
    const [, x, y, , yaw, , , , major, minor, angle] = now.state;
    ctx.strokeStyle = "#1d6f99";
    ctx.lineWidth = 2 * k;
    if (L.ellipse) {
      ctx.beginPath();
      ctx.ellipse(px(x), py(y), Math.max(major * v.scale, k), Math.max(minor * v.scale, k), -angle, 0, 2 * Math.PI);
      ctx.stroke();
    }
    ctx.lineWidth = 3 * k;
    ctx.beginPath();
    ctx.moveTo(px(x), py(y));
    ctx.lineTo(px(x + 0.2 * Math.cos(yaw)), py(y + 0.2 * Math.sin(yaw)));
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(px(x), py(y), 4 * k, 0, 2 * Math.PI);
    ctx.fill();
  }
  // The smoothed path (what the ROV did), thin and green.
  const smoothed = tl.smoothed ?? [];
  if (smoothed.length && L.trajectories) {
    ctx.strokeStyle = "#27ae60";
    ctx.lineWidth = k;
    ctx.beginPath();
    smoothed.forEach((s, i) => (i ? ctx.lineTo(px(s[1]), py(s[2])) : ctx.moveTo(px(s[1]), py(s[2]))));
    ctx.stroke();
  }
  // The map as it was at t; at the end of the recording, the final map
  // (built from the whole trajectory once the replay is done).
  let map = null;
  for (const m of tl.maps) if (m.log_time_secs <= state.t + 1e-6) map = m; else break;
  const selectedIsRule = state.report?.mode === "nearest_rule";
  const atEnd = state.t >= tl.end - 1e-3 || L.allTime;
  const showFinal = atEnd && !selectedIsRule && state.report;
  if (L.allTime && !showFinal) map = tl.maps.at(-1) ?? null;
  const objects = showFinal ? state.report.fused.objects : map ? chosenMap({ ...map, mode: state.report?.mode }) : [];
  const classIndex = (c) => Math.max(state.classNames.indexOf(c), 0);
  const truth = litter().length ? litter() : state.report?.ground_truth ?? [];
  ctx.strokeStyle = "#d35400";
  ctx.lineWidth = 2 * k;
  if (L.labels) for (const c of checkpoints()) ctx.strokeRect(px(c.x) - 6 * k, py(c.y) - 6 * k, 12 * k, 12 * k);
  // Error lines of the final evaluation, for objects already mapped at t.
  // Centimetre errors are a pixel or less at the whole pool's scale: they
  // are drawn exaggerated (truth + N x error, N a round number making the
  // largest about 40 px), and the legend says by how much.
  const e = state.report ? chosenMap(state.report).evaluation : null;
  let exaggeration = 1;
  if (e && L.errors) {
    const byId = new Map(objects.map((o) => [String(o.id), o]));
    const truthById = new Map(truth.map((g) => [String(g.id), g]));
    const shown = e.pairs.map((p) => [byId.get(String(p.map_id)), truthById.get(String(p.truth_id)), p]).filter(([o, g]) => o && g);
    const largest = Math.max(...shown.map(([o, g]) => Math.hypot(o.x - g.x, o.y - g.y) * v.scale / k), 0);
    if (largest > 0 && largest < 40) exaggeration = [1, 2, 5, 10, 20, 50, 100, 200, 500].findLast((n) => n * largest <= 40) ?? 1;
    for (const [o, g, p] of shown) {
      const selected = String(p.truth_id) === String(state.selected);
      ctx.strokeStyle = "#c0392b";
      ctx.lineWidth = (selected ? 4 : 2) * k;
      const [ex, ey] = [g.x + exaggeration * (o.x - g.x), g.y + exaggeration * (o.y - g.y)];
      ctx.beginPath(); ctx.moveTo(px(g.x), py(g.y)); ctx.lineTo(px(ex), py(ey)); ctx.stroke();
      ctx.beginPath(); ctx.arc(px(ex), py(ey), 2.5 * k, 0, 2 * Math.PI); ctx.fillStyle = "#c0392b"; ctx.fill();
    }
  }
  // Crosses: the user's litter labels (layer "labels"), or else the recording's ground truth ("truth").
  if (litter().length ? L.labels : L.truth) drawCrosses(ctx, truth, px, py, classIndex, k);
  for (const o of objects) {
    ctx.fillStyle = CLASS_COLOURS[classIndex(o.class) % CLASS_COLOURS.length];
    ctx.beginPath();
    ctx.arc(px(o.x), py(o.y), 5 * k, 0, 2 * Math.PI);
    ctx.fill();
  }
  $("map-legend").replaceChildren(...state.classNames.map((c, i) => {
    const span = document.createElement("span");
    span.className = `legend c${i % CLASS_COLOURS.length}`;
    span.textContent = c;
    return span;
  }), ` ● mapped (${selectedIsRule ? "30 cm rule" : showFinal ? "fused, final" : "fused, live"}: ${objects.length} ${L.allTime ? "in the whole recording" : objects.length ? "at this time" : "yet; layers › whole recording"}) ✕ truth · red: errors${exaggeration > 1 ? ` ×${exaggeration}` : ""}${zoom.view.zoom > 1 ? ` · zoom ${zoom.view.zoom.toFixed(1)}x (0: fit)` : ""}`);
  $("map-legend").title = "● mapped items in their class's colour (fused, final: smoothed trajectory, items triangulated); ✕ ground truth; red lines: errors, drawn N times longer (×N) when they would be too short to see; dashed grey: ground-truth path; blue dots: filtered path; green: smoothed path; blue ellipse: 2σ of the filtered position";
  $("map").dataset.exaggeration = String(exaggeration);
}

/// Above this many ground-truth items each is a dot, not a cross: 100k
/// crosses take the page seconds to draw.
const MANY_ITEMS = 1000;
/// Ground truth as crosses in their class's colour, the selected one thicker.
function drawCrosses(ctx, truth, px, py, classIndex, k) {
  const many = truth.length > MANY_ITEMS;
  for (const g of truth) {
    const [u, v] = [px(g.x), py(g.y)];
    const colour = CLASS_COLOURS[classIndex(g.class) % CLASS_COLOURS.length];
    const selected = g.id === state.selected;
    if (many && !selected) {
      ctx.fillStyle = colour;
      ctx.fillRect(u - 1.5 * k, v - 1.5 * k, 3 * k, 3 * k);
      continue;
    }
    ctx.strokeStyle = colour;
    ctx.lineWidth = (selected ? 3 : 1.5) * k;
    ctx.beginPath();
    ctx.moveTo(u - 6 * k, v - 6 * k); ctx.lineTo(u + 6 * k, v + 6 * k);
    ctx.moveTo(u + 6 * k, v - 6 * k); ctx.lineTo(u - 6 * k, v + 6 * k);
    ctx.stroke();
    if (selected) {
      // The selected label, ringed on every panel (the overhead frame and the table too).
      ctx.strokeStyle = "#f1c40f";
      ctx.lineWidth = 3 * k;
      ctx.beginPath();
      ctx.arc(u, v, 11 * k, 0, 2 * Math.PI);
      ctx.stroke();
    }
  }
}

// ---------------------------------------------------------------- pointer
/// Click to add a label (labelling mode), drag a label to move it.
export function installMap() {
  const canvas = $("map");
  zoom = zoomable(canvas, drawMap);
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    if (e.button !== 0) return;
    const [u, v] = zoom.toContent(canvasPoint(canvas, e));
    const view = mapView();
    const hit = state.layers.labels ? state.labels.findIndex((l) => Math.hypot(view.px(l.x) - u, view.py(l.y) - v) < 8 * view.k) : -1;
    if (hit >= 0) {
      state.selected = state.labels[hit].id;
      drag = { index: hit, view, moved: false, before: labelsSnapshot() };
      canvas.setPointerCapture(e.pointerId);
      return labelsChanged({ evaluate: false });
    }
    if (!$("label-mode").checked) return zoom.pan(e, () => labellingHint("map-panel"));
    if (state.info) addLabel(...view.world(u, v));
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const [x, y] = drag.view.world(...zoom.toContent(canvasPoint(canvas, e)));
    drag.moved = true;
    Object.assign(state.labels[drag.index], { x, y });
    labelsChanged({ evaluate: false });
  });
  canvas.addEventListener("pointerup", () => {
    if (drag?.moved) commitDrag(drag.before);
    drag = null;
  });
}

/// The map panel (js/panels.js's contract).
export const panel = { id: "map-panel", install: installMap, draw: drawMap };
