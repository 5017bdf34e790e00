// The RMSE panel: the report (state.report: both maps evaluated against the
// labels or the recording's ground truth, the pose RMSE), the ROV check
// points' RMSE (state.checkpointRmse), the matched pairs and their error
// bars, the final position; the exports (map JSON/CSV, trajectory TUM,
// report JSON).
import { state } from "./store.js";
import { $, download, extent, replaceAll, row, showMessage, stem } from "./ui.js";
import { call } from "./workers.js";
import { checkpoints, litter } from "./labels.js";
import { chosenMap, drawMap } from "./map.js";

/// The user's litter labels as ground-truth items (null: none, use the recording's).
function labelsTruth() {
  const items = litter();
  return items.length ? items.map(({ id, class: c, x, y }) => ({ id, class: c ?? null, x, y })) : null;
}

/// Evaluates the replay against the labels (or the recording's ground truth).
export async function refreshReport() {
  if (!state.timeline || !state.timeline.frames) return;
  const truth = labelsTruth();
  try {
    state.report = await call("report", [truth]);
    const points = checkpoints();
    state.checkpointRmse = points.length ? await call("checkpoints", [points.map(({ t, x, y }) => ({ stamp_secs: t, x, y }))]) : null;
  } catch (e) {
    showMessage(`evaluation: ${e.message}`, "error", "rmse-panel");
    return;
  }
  showReport();
  drawMap();
}
let reportTimer = null;
/// refreshReport soon (label edits in a burst are evaluated once).
export function scheduleReport() {
  clearTimeout(reportTimer);
  reportTimer = setTimeout(refreshReport, 50);
}
const cm = (m) => (m * 100).toFixed(2);
function showReport() {
  const r = state.report;
  const body = $("rmse-table").querySelector("tbody");
  const c = state.checkpointRmse;
  $("checkpoint-rmse").textContent = c
    ? `ROV check points: ${c.points} inside the replay${c.outside ? ` (${c.outside} outside)` : ""}, RMSE x ${cm(c.x_m)} cm, y ${cm(c.y_m)} cm`
    : "ROV check points: none (label the ROV's position at chosen instants to compare the trajectory with them)";
  $("truth-source").textContent = litter().length
    ? `against your ${litter().length} label(s)`
    : r.ground_truth.length ? `against the recording's ground truth (${r.ground_truth.length} items); label to use your own` : "no ground truth: label litter on the overhead frame or the map";
  const rows = [];
  const pr = r.pose_rmse;
  const poseText = (p) => `x ${cm(p.x_m)} cm, y ${cm(p.y_m)} cm, z ${cm(p.z_m)} cm, yaw ${((p.yaw_rad * 180) / Math.PI).toFixed(2)}°, worst horizontal ${cm(p.max_horizontal_m)} cm`;
  if (pr && pr.samples) {
    const sm = r.smoothed_pose_rmse;
    const evo = r.pose_ape_evo;
    const evoText = evo ? `. As evo_ape computes it (nearest stamps within 10 ms, ${evo.filtered.pairs} pairs, 3D): filtered ${cm(evo.filtered.rmse_m)} cm` +
      (evo.smoothed ? `, smoothed ${cm(evo.smoothed.rmse_m)} cm` : "") : "";
    $("rmse").textContent = `pose RMSE vs ground truth (${pr.samples} samples): filtered ${poseText(pr)}` + (sm ? `; smoothed ${poseText(sm)}` : "") + evoText;
  } else $("rmse").textContent = "no ground-truth pose in this recording";
  $("estimates").textContent = estimatesText(r);
  // Short names in the table; what each map is, in its row's tooltip.
  const rule = ["30 cm rule", "the paper's rule: an item within 30 cm of a mapped one is the same (live, filtered pose)", r.nearest_rule];
  const final = ["fused, final", "fused: smoothed trajectory, items triangulated", r.fused];
  const live = ["fused, live", "fused with the filtered pose on the profile's floor, as the replay went", r.fused_live];
  const [first, ...others] = r.mode === "nearest_rule" ? [rule, final, live] : [final, live, rule];
  const head = row(["map", "items", "RMSE x", "y", "all (cm)", "prec.", "recall", "dup."]);
  head.title = "RMSE in x, y and overall, centimetres; precision, recall; duplicates (mapped twice)";
  head.className = "head";
  rows.push(head);
  for (const [[name, about, map], k] of [first, ...others].map((m, i) => [m, i])) {
    const e = map.evaluation;
    const label = k === 0 ? `${name} (selected)` : name;
    const tr = e
      ? row([label, String(map.objects.length), cm(e.rmse_x_m), cm(e.rmse_y_m), cm(e.rmse_m), e.precision.toFixed(3), e.recall.toFixed(3), String(e.duplicates.length)], [1, 2, 3, 4, 5, 6, 7])
      : row([label, String(map.objects.length), "not evaluated"]);
    tr.title = about;
    rows.push(tr);
  }
  rows[1].id = "rmse-selected";
  body.replaceChildren(...rows);
  const e = chosenMap(r).evaluation;
  replaceAll($("pairs").querySelector("tbody"), (e?.pairs ?? []).map((p) => {
    const tr = row([p.truth_id, p.map_id, cm(p.dx_m), cm(p.dy_m), cm(p.distance_m), p.class_correct ? "right" : "wrong"], [2, 3, 4]);
    tr.dataset.truth = String(p.truth_id);
    return tr;
  }));
  markSelectedPair();
  drawErrors(e);
}
/// The selected label's pair in the pairs table, highlighted (as it is ringed on the map).
export function markSelectedPair() {
  for (const tr of $("pairs").querySelectorAll("tbody tr")) tr.classList.toggle("selected", tr.dataset.truth === String(state.selected));
}
/// What the replay estimated that the profile did not say: the IMU's yaw
/// offset and the floor's height.
export function estimatesText(r) {
  const y = r.yaw_offset;
  const source = { profile: "the profile's", estimated: "estimated from the recording", undetermined: "unset, and the recording does not determine it" }[y.source];
  const e = y.estimate;
  let text = `IMU yaw offset ${y.applied_deg.toFixed(2)}° (${source})`;
  if (e) text += `; the recording says ${e.offset_deg.toFixed(2)}° ± ${e.std_deg.toFixed(2)}° (${e.windows} windows)`;
  const f = r.floor;
  if (f) {
    text += `. Floor height ${f.z_m.toFixed(3)} m ± ${(f.std_m * 100).toFixed(1)} cm at the origin`;
    text += f.slope[0] || f.slope[1] ? `, rising ${(f.slope[0] * 100).toFixed(1)} cm/m along x and ${(f.slope[1] * 100).toFixed(1)} cm/m along y` : ", flat";
    text += f.measured_z_m === null ? " (no item triangulated: the profile's)" : ` (${f.items} items triangulated; the profile's ${f.prior_z_m.toFixed(3)} m as a prior)`;
  }
  return `${text}. Set imu.yaw_offset_deg or mapping.floor_z_m in the profile to override.`;
}
function drawErrors(e) {
  const canvas = $("errors");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!e || !e.pairs.length) return;
  const max = Math.max(extent(e.pairs.map((p) => p.distance_m))[1], 0.01);
  const w = (canvas.width - 60) / e.pairs.length;
  ctx.font = "11px sans-serif";
  e.pairs.forEach((p, i) => {
    const h = (p.distance_m / max) * (canvas.height - 40);
    ctx.fillStyle = p.class_correct ? "#1d6f99" : "#c0392b";
    ctx.fillRect(50 + i * w + 2, canvas.height - 20 - h, w - 4, h);
    ctx.fillStyle = "#333";
    ctx.fillText(p.truth_id, 50 + i * w + 2, canvas.height - 6);
  });
  ctx.fillText(`${cm(max)} cm`, 2, 14);
  ctx.fillText("error per item", 2, canvas.height / 2);
}
/// The replay's final position (the smoke test compares it with the CLI's).
export function showFinal() {
  const tr = state.timeline?.trajectory ?? [];
  const last = tr.at(-1);
  $("final").textContent = last ? `final position x ${last[1].toFixed(4)} m, y ${last[2].toFixed(4)} m, z ${last[3].toFixed(4)} m (${tr.length} poses)` : "";
}

/// The panel's export buttons.
export function installReport() {
  const needsReplay = (fn) => async () => {
    if (!state.timeline) return showMessage("nothing replayed yet", "warning", "rmse-panel");
    try { await fn(); } catch (e) { showMessage(e.message, "error", "rmse-panel"); }
  };
  $("export-map-json").addEventListener("click", needsReplay(async () => download(`${stem()}_map.json`, await call("mapJson"), "application/json")));
  $("export-map-csv").addEventListener("click", needsReplay(async () => download(`${stem()}_map.csv`, await call("mapCsv"), "text/csv")));
  $("export-tum").addEventListener("click", needsReplay(async () => download(`${stem()}_pose.tum`, await call("trajectoryTum", [false]))));
  $("export-tum-smoothed").addEventListener("click", needsReplay(async () => download(`${stem()}_pose_smoothed.tum`, await call("trajectoryTum", [true]))));
  $("export-mcap").addEventListener("click", needsReplay(async () => download(`${stem()}_results.mcap`, await call("resultsMcap", [labelsTruth(), false]), "application/octet-stream")));
  $("export-layout").addEventListener("click", needsReplay(async () => download(`${stem()}_results.layout.json`, await call("foxgloveLayout"), "application/json")));
  $("export-report").addEventListener("click", needsReplay(() => download(`${stem()}_report.json`, JSON.stringify(state.report, null, 1), "application/json")));
}

/// The RMSE panel (js/panels.js's contract): drawn when the report changes.
export const panel = { id: "rmse-panel", install: installReport };
