// The pose-over-time panel: x, y, z and yaw against time, as uPlot charts
// (bundled in vendor/, no network): filtered (blue), smoothed (green),
// measured (orange dots: the fixes, the depth) and ground truth (grey,
// dashed), or in "residuals" mode the estimates minus the ground truth. Each
// has a time axis, units, a legend whose values follow the pointer (each
// series at its own nearest sample; the time shown is the filtered
// sample's), a series toggled by clicking its legend entry, zoom by
// dragging across time or with the wheel, pan with shift-drag or the middle
// button, a double-click for the whole recording; the charts share their
// time range and cursor. Stretches bridged with the IMU's track are shaded;
// the playhead follows state.t.
import { state } from "./store.js";
import { $, loadPref, savePref } from "./ui.js";
import { stampOf } from "./timeline.js";
import { call } from "./workers.js";

const AXES = [
  // key, label, trajectory column, unit
  ["x", "x", 1, "m"],
  ["y", "y", 2, "m"],
  ["z", "z", 3, "m"],
  ["yaw", "yaw", 4, "°"],
];
const COLOURS = { filtered: "#1d6f99", smoothed: "#27ae60", measured: "#e67e22", truth: "#888" };

let charts = []; // the uPlot instances, one per axis
let builtFor = null; // what they show: {timeline, mode, yaw, width, height}
let syncing = false;

/// Draws the panel: builds the charts when the replay, the mode or the size
/// changed, else only moves the playhead.
export function drawPlots() {
  const box = $("plots");
  const tl = state.timeline;
  const mode = document.querySelector("input[name=plot-mode]:checked")?.value ?? "values";
  const yaw = $("yaw-mode").value;
  const axes = shownAxes().join(",");
  const [width, height] = [box.clientWidth, box.clientHeight];
  if (mode === "residuals" && tl?.truth.length && state.residuals?.timeline !== tl) return fetchResiduals(tl);
  const wanted = { timeline: tl, mode, yaw, axes, width, height, residuals: state.residuals };
  if (!builtFor || Object.keys(wanted).some((k) => wanted[k] !== builtFor[k])) build(wanted);
  movePlayhead();
}

/// The replay's residuals from rovmap-core (what its pose RMSE averages),
/// once per timeline; the charts are drawn when they arrive.
let residualsFor = null;
async function fetchResiduals(tl) {
  if (residualsFor === tl) return;
  residualsFor = tl;
  $("plots").textContent = "computing the residuals…";
  builtFor = null;
  try {
    const [filtered, smoothed] = await Promise.all([call("poseResiduals", [false]), call("poseResiduals", [true])]);
    if (state.timeline === tl) state.residuals = { timeline: tl, filtered, smoothed };
  } catch (e) {
    if (state.timeline === tl) state.residuals = { timeline: tl, error: e.message };
  }
  residualsFor = null;
  if (state.timeline === tl) drawPlots();
}

const axisBoxes = () => [...document.querySelectorAll("#plot-axes input")];
/// The axes ticked (at least one: x when none is).
function shownAxes() {
  const on = axisBoxes().filter((b) => b.checked).map((b) => b.value);
  return on.length ? on : ["x"];
}
/// The plot controls (axes, mode, yaw), remembered; the charts follow the panel's size.
export function installPlots() {
  const saved = loadPref("plots", {});
  if (saved.mode) for (const r of document.querySelectorAll("input[name=plot-mode]")) r.checked = r.value === saved.mode;
  if (saved.yaw) $("yaw-mode").value = saved.yaw;
  if (saved.axes) for (const b of axisBoxes()) b.checked = saved.axes.includes(b.value);
  const changed = () => {
    savePref("plots", { mode: document.querySelector("input[name=plot-mode]:checked").value, yaw: $("yaw-mode").value, axes: shownAxes() });
    drawPlots();
  };
  for (const r of document.querySelectorAll("input[name=plot-mode], #plot-axes input")) r.addEventListener("change", changed);
  $("yaw-mode").addEventListener("change", changed);
  new ResizeObserver(() => drawPlots()).observe($("plots"));
}

// ---------------------------------------------------------------- data
/// Yaw in radians -> degrees without the jumps at ±180° (a plot, not a state).
function unwrapDegrees(values) {
  let offset = 0, previous = null;
  return values.map((yaw) => {
    if (yaw === null) return null;
    if (previous !== null) offset -= 2 * Math.PI * Math.round((yaw + offset - previous) / (2 * Math.PI));
    previous = yaw + offset;
    return (previous * 180) / Math.PI;
  });
}
/// Yaw in radians -> degrees in (-180, 180] (the line jumps where it wraps).
function wrapDegrees(values) {
  return values.map((yaw) => {
    if (yaw === null) return null;
    let d = ((yaw * 180) / Math.PI) % 360;
    if (d > 180) d -= 360;
    if (d <= -180) d += 360;
    return d;
  });
}
/// One axis's series as uPlot tables ([times, values]), times in seconds
/// since the recording's start; for yaw, radians until `degrees()`.
function tables(tl, [key, , k], mode) {
  // Stamps onto the timeline's axis: seconds since the recording's first log time.
  const t0 = stampOf(state.info.start);
  const rel = (rows) => rows.map((r) => r[0] - t0);
  const smoothed = tl.smoothed ?? [];
  if (mode === "residuals") {
    // Estimate minus ground truth at the ground truth's stamps, from rovmap-core
    // (rows [t, x, y, z, yaw]: the trajectory's column k is the residuals' too).
    const { filtered, smoothed: smoothedResiduals } = state.residuals;
    return { filtered: [rel(filtered), filtered.map((r) => r[k])], smoothed: [rel(smoothedResiduals), smoothedResiduals.map((r) => r[k])] };
  }
  const out = {
    filtered: [rel(tl.trajectory), tl.trajectory.map((r) => r[k])],
    smoothed: [rel(smoothed), smoothed.map((r) => r[k])],
    truth: [rel(tl.truth), tl.truth.map((r) => r[k])],
  };
  if (key === "x" || key === "y") {
    const fixes = tl.fixes.filter((f) => f.position_m && f.status === "Used");
    out.measured = [fixes.map((f) => f.stamp_secs - t0), fixes.map((f) => f.position_m[key === "x" ? 0 : 1])];
  } else if (key === "z") {
    const depths = tl.depths.filter((d) => Number.isFinite(d[1]));
    out.measured = [depths.map((d) => d[0] - t0), depths.map((d) => d[1])];
  }
  return out;
}

// ---------------------------------------------------------------- charts
function build(wanted) {
  builtFor = wanted;
  for (const c of charts) c.destroy();
  charts = [];
  const box = $("plots");
  box.replaceChildren();
  const tl = wanted.timeline;
  if (!tl || !tl.trajectory.length || !state.info || typeof uPlot === "undefined") {
    if (typeof uPlot === "undefined") box.textContent = "the plotting library (vendor/uPlot.iife.min.js) did not load: rebuild the page with scripts/build-web.sh";
    return;
  }
  const residuals = wanted.mode === "residuals";
  if (residuals && !tl.truth.length) {
    box.textContent = "this recording has no ground-truth pose: there are no residuals to plot";
    return;
  }
  if (residuals && wanted.residuals?.error) {
    box.textContent = `no residuals: ${wanted.residuals.error}`;
    return;
  }
  const axes = AXES.filter(([key]) => wanted.axes.split(",").includes(key));
  // Each chart's legend (the read-out) takes up to two lines under it.
  const height = Math.max(Math.floor(wanted.height / axes.length) - 34, 60);
  for (const axis of axes) {
    const [key, label, , unit] = axis;
    const parts = tables(tl, axis, wanted.mode);
    // Drawn in this order: the dense measurements under the lines, the filtered estimate on top.
    const names = ["measured", "truth", "smoothed", "filtered"].filter((n) => parts[n]?.[0].length);
    const filteredSeries = names.indexOf("filtered") + 1;
    if (key === "yaw") for (const n of names) parts[n][1] = (wanted.yaw === "wrapped" ? wrapDegrees : unwrapDegrees)(parts[n][1]);
    const data = uPlot.join(names.map((n) => parts[n]));
    const digits = unit === "°" ? 2 : 4;
    const series = [
      { label: "t", value: (u, v) => (v == null ? "–" : `${v.toFixed(3)} s`) },
      ...names.map((n) => ({
        label: residuals ? `${n} − truth` : n,
        stroke: COLOURS[n],
        width: n === "filtered" ? 1.5 : 1,
        spanGaps: true, // join() leaves the other series' stamps undefined
        dash: n === "truth" ? [5, 4] : undefined,
        paths: n === "measured" ? () => null : undefined,
        points: n === "measured" ? { show: true, size: 2, width: 0, fill: COLOURS[n], stroke: COLOURS[n] } : { show: false },
        value: (u, v) => (v == null ? "–" : v.toFixed(digits)),
      })),
    ];
    const el = document.createElement("div");
    el.className = "plot";
    el.dataset.axis = key;
    // The time axis's extent, seconds on the timeline's clock (what a reader, or a test, compares with the timeline).
    el.dataset.span = `${data[0][0]},${data[0][data[0].length - 1]}`;
    box.append(el);
    const plot = new uPlot({
      width: wanted.width,
      height,
      series,
      legend: { live: true },
      padding: [8, 12, 0, 0],
      // The data's own range, 5% margin: uPlot's rounded ranges leave a short chart mostly empty.
      scales: { x: { time: false }, y: { range: (u, min, max) => (min == null || max == null ? [0, 1] : max > min ? [min - (max - min) * 0.05, max + (max - min) * 0.05] : [min - 1, max + 1]) } },
      axes: [
        // No label on the time axis (its ticks say "s"): a label, even "", takes 30 px.
        { size: 26, values: (u, ticks) => ticks.map((t) => `${+t.toFixed(3)} s`) },
        { label: `${residuals ? "Δ" : ""}${label} (${unit})`, size: 56, labelSize: 14, space: 18, values: (u, ticks) => ticks.map((t) => +t.toFixed(digits)) },
      ],
      cursor: {
        sync: { key: "rovmap-pose", setSeries: true },
        // The time shown is the filtered sample's, and each series' value
        // is its own nearest sample (join leaves `undefined` elsewhere).
        dataIdx: (u, si, idx) => nearestSample(u.data[si === 0 ? filteredSeries : si], idx),
        drag: { x: true, y: false },
      },
      hooks: {
        drawClear: [(u) => shadeGaps(u, tl)],
        setScale: [(u, key) => key === "x" && syncScale(u)],
        ready: [(u) => installPan(u)],
      },
    }, data, el);
    const head = document.createElement("div");
    head.className = "playhead";
    plot.over.append(head);
    charts.push(plot);
  }
  movePlayhead();
}
/// The index nearest `idx` where `values` has a sample (not undefined/null).
function nearestSample(values, idx) {
  if (!values || values[idx] != null) return idx;
  for (let d = 1; d < values.length; d++) {
    if (idx - d >= 0 && values[idx - d] != null) return idx - d;
    if (idx + d < values.length && values[idx + d] != null) return idx + d;
  }
  return null;
}
/// The stretches bridged with the IMU's track, shaded under the series.
function shadeGaps(u, tl) {
  const t0 = stampOf(state.info.start);
  const ctx = u.ctx;
  ctx.save();
  ctx.fillStyle = "#f3ecd0";
  for (const [a, b] of tl.bridged_gaps ?? []) {
    const x0 = u.valToPos(a - t0, "x", true), x1 = u.valToPos(b - t0, "x", true);
    ctx.fillRect(x0, u.bbox.top, Math.max(x1 - x0, 1), u.bbox.height);
  }
  ctx.restore();
}
/// One chart's time range, given to the others.
function syncScale(source) {
  if (syncing) return;
  syncing = true;
  const { min, max } = source.scales.x;
  for (const c of charts) if (c !== source) c.setScale("x", { min, max });
  syncing = false;
  movePlayhead();
}
/// Wheel zoom about the pointer; shift-drag or middle-drag pans.
function installPan(u) {
  const over = u.over;
  over.addEventListener("wheel", (e) => {
    e.preventDefault();
    const { min, max } = u.scales.x;
    const at = u.posToVal(e.offsetX, "x");
    const f = Math.pow(1.25, Math.sign(e.deltaY));
    const [all0, all1] = [u.data[0][0], u.data[0][u.data[0].length - 1]];
    const lo = Math.max(at - (at - min) * f, all0), hi = Math.min(at + (max - at) * f, all1);
    if (hi > lo) u.setScale("x", { min: lo, max: hi });
  }, { passive: false });
  // Capture: before uPlot's own mousedown (the zoom selection).
  over.addEventListener("mousedown", (e) => {
    if (!(e.shiftKey || e.button === 1)) return;
    e.stopPropagation();
    e.preventDefault();
    const { min, max } = u.scales.x;
    const perPx = (max - min) / u.bbox.width * devicePixelRatio;
    const x0 = e.clientX;
    const move = (m) => u.setScale("x", { min: min - (m.clientX - x0) * perPx, max: max - (m.clientX - x0) * perPx });
    const up = () => { removeEventListener("mousemove", move); removeEventListener("mouseup", up); };
    addEventListener("mousemove", move);
    addEventListener("mouseup", up);
  }, { capture: true });
}
function movePlayhead() {
  if (!state.info) return;
  const t = state.t - state.info.start;
  for (const c of charts) {
    const head = c.over.querySelector(".playhead");
    const x = c.valToPos(t, "x");
    head.hidden = !(x >= 0 && x <= c.over.clientWidth);
    head.style.left = `${x}px`;
  }
}

/// The pose-over-time panel (js/panels.js's contract).
export const panel = { id: "plots-panel", install: installPlots, draw: drawPlots };
