// The pose-over-time panel: x, y, z and yaw against time, filtered (blue
// line), smoothed (green line), measured (dots) and ground truth (dashed),
// the stretches bridged with the IMU's track shaded, with a cursor at state.t.
import { state } from "./store.js";
import { $, extent } from "./ui.js";

export function drawPlots() {
  const canvas = $("plots");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const tl = state.timeline;
  if (!tl || !tl.trajectory.length) return;
  const t0 = tl.start, t1 = Math.max(tl.end, t0 + 1e-3);
  const rowH = canvas.height / 4;
  const left = 46, width = canvas.width - left - 8;
  const tx = (t) => left + ((t - t0) / (t1 - t0)) * width;
  const fixes = tl.fixes.filter((f) => f.position_m && f.status === "Used");
  const smoothed = tl.smoothed ?? [];
  const column = (rows, k) => rows.map((s) => [s[0], s[k]]);
  const series = [
    ["x (m)", column(tl.trajectory, 1), column(smoothed, 1), fixes.map((f) => [f.stamp_secs, f.position_m[0]]), column(tl.truth, 1)],
    ["y (m)", column(tl.trajectory, 2), column(smoothed, 2), fixes.map((f) => [f.stamp_secs, f.position_m[1]]), column(tl.truth, 2)],
    ["z (m)", column(tl.trajectory, 3), column(smoothed, 3), tl.depths.filter((d) => Number.isFinite(d[1])).map((d) => [d[0], d[1]]), column(tl.truth, 3)],
    ["yaw (°)", unwrapDegrees(column(tl.trajectory, 4)), unwrapDegrees(column(smoothed, 4)), [], unwrapDegrees(column(tl.truth, 4))],
  ];
  ctx.font = "11px sans-serif";
  series.forEach(([name, filtered, smooth, measured, truth], k) => {
    const top = k * rowH + 6, h = rowH - 14;
    ctx.fillStyle = "#f3ecd0";
    for (const [a, b] of tl.bridged_gaps ?? []) ctx.fillRect(tx(a), top, Math.max(tx(b) - tx(a), 1), h);
    const [lo, hi] = extent([filtered, smooth, measured, truth].flatMap((pts) => pts.map((p) => p[1])));
    const pad = (hi - lo) * 0.05 || 0.05;
    const vy = (v) => top + h - ((v - (lo - pad)) / (hi - lo + 2 * pad)) * h;
    ctx.strokeStyle = "#ddd";
    ctx.strokeRect(left, top, width, h);
    ctx.fillStyle = "#333";
    ctx.fillText(name, 2, top + 12);
    ctx.fillText((hi).toFixed(2), 2, top + 24);
    ctx.fillText((lo).toFixed(2), 2, top + h);
    if (truth.length) {
      ctx.strokeStyle = "#999";
      ctx.setLineDash([4, 3]);
      line(ctx, truth, tx, vy);
      ctx.setLineDash([]);
    }
    ctx.fillStyle = "#e67e22";
    for (let i = 0; i < measured.length; i += Math.ceil(measured.length / 400) || 1) ctx.fillRect(tx(measured[i][0]) - 1, vy(measured[i][1]) - 1, 2, 2);
    ctx.strokeStyle = "#1d6f99";
    line(ctx, filtered, tx, vy);
    if (smooth.length) {
      ctx.strokeStyle = "#27ae60";
      line(ctx, smooth, tx, vy);
    }
  });
  ctx.fillStyle = "#333";
  ctx.fillText("blue: filtered · green: smoothed · dots: measured · dashed: ground truth · shaded: out of view", left, canvas.height - 2);
  ctx.strokeStyle = "#c0392b";
  ctx.beginPath();
  ctx.moveTo(tx(state.t), 0);
  ctx.lineTo(tx(state.t), canvas.height);
  ctx.stroke();
}
/// Yaw in radians -> degrees without the jumps at ±180° (a plot, not a state).
function unwrapDegrees(rows) {
  let offset = 0, previous = null;
  return rows.map(([t, yaw]) => {
    if (previous !== null) offset -= 2 * Math.PI * Math.round((yaw + offset - previous) / (2 * Math.PI));
    previous = yaw + offset;
    return [t, (previous * 180) / Math.PI];
  });
}
function line(ctx, pts, tx, vy) {
  ctx.beginPath();
  const step = Math.ceil(pts.length / 1500) || 1;
  for (let i = 0; i < pts.length; i += step) (i ? ctx.lineTo(tx(pts[i][0]), vy(pts[i][1])) : ctx.moveTo(tx(pts[i][0]), vy(pts[i][1])));
  ctx.stroke();
}
