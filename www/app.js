// rovmap page: every number here is computed by rovmap-core compiled to wasm.
import init, { WasmRecording } from "./pkg/rovmap_wasm.js";

const $ = (id) => document.getElementById(id);
const DEFAULT_RECORDING = "data/demo.mcap";
let paramsYaml = null;

function setStatus(text, isError = false) {
  $("status").textContent = text;
  $("status").classList.toggle("error", isError);
}

function showInfo(info) {
  const access = info.access.indexed ? "indexed" : `scanned (${info.access.reason}; ${info.access.recovered_bytes} of ${info.access.file_bytes} bytes recovered)`;
  $("summary").textContent = `${(info.size_bytes / 1e6).toFixed(1)} MB, ${info.duration_secs.toFixed(1)} s, ${info.message_count} messages, ${access}`;
  const body = $("topics").querySelector("tbody");
  body.replaceChildren(...info.channels.map((c) => {
    const row = document.createElement("tr");
    for (const [text, numeric] of [[c.topic], [c.type], [c.encoding], [c.count ?? "?", true], [c.roles.join(", ") || "-"]]) {
      const cell = document.createElement("td");
      cell.textContent = text;
      if (numeric) cell.className = "n";
      row.append(cell);
    }
    return row;
  }));
}

function plotTum(tum) {
  plotPoses(tum.split("\n").filter((l) => l && !l.startsWith("#")).map((l) => l.split(" ").map(Number)), []);
}

// poses and truth: [stamp, x, y, ...] rows.
function plotPoses(poses, truth) {
  const canvas = $("plot");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (poses.length === 0) return;
  const all = poses.concat(truth);
  const xs = all.map((p) => p[1]), ys = all.map((p) => p[2]);
  const [minX, maxX, minY, maxY] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const scale = Math.min((canvas.width - 40) / (maxX - minX || 1), (canvas.height - 40) / (maxY - minY || 1));
  const px = (x) => 20 + (x - minX) * scale, py = (y) => canvas.height - 20 - (y - minY) * scale;
  if (truth.length) {
    ctx.strokeStyle = "#999";
    ctx.setLineDash([4, 4]);
    ctx.beginPath();
    truth.forEach((p, i) => (i ? ctx.lineTo(px(p[1]), py(p[2])) : ctx.moveTo(px(p[1]), py(p[2]))));
    ctx.stroke();
    ctx.setLineDash([]);
  }
  ctx.strokeStyle = "#1d6f99";
  ctx.beginPath();
  poses.forEach((p, i) => (i ? ctx.lineTo(px(p[1]), py(p[2])) : ctx.moveTo(px(p[1]), py(p[2]))));
  ctx.stroke();
  const last = poses[poses.length - 1];
  ctx.fillStyle = "#c0392b";
  ctx.beginPath();
  ctx.arc(px(last[1]), py(last[2]), 4, 0, 2 * Math.PI);
  ctx.fill();
  $("final").textContent = `final position x ${last[1].toFixed(4)} m, y ${last[2].toFixed(4)} m, z ${last[3].toFixed(4)} m (${poses.length} poses)`;
}

async function openBytes(bytes, name) {
  setStatus(`opening ${name}…`);
  let recording;
  try {
    recording = new WasmRecording(new Uint8Array(bytes));
  } catch (e) {
    setStatus(`${name}: ${e.message ?? e}`, true);
    return;
  }
  const info = JSON.parse(recording.infoJson());
  showInfo(info);
  const posePipeline = info.channels.some((c) => c.roles.includes("overhead camera"));
  if (posePipeline && !paramsYaml) {
    try {
      setStatus(`${name}: replaying the pose pipeline…`);
      await new Promise((r) => setTimeout(r, 0));
      const result = JSON.parse(recording.replayPoseJson(""));
      plotPoses(result.trajectory, result.truth);
      const r = result.rmse;
      $("rmse").textContent = r.samples
        ? `pose RMSE vs ground truth: x ${(r.x_m * 100).toFixed(2)} cm, y ${(r.y_m * 100).toFixed(2)} cm, z ${(r.z_m * 100).toFixed(2)} cm, yaw ${(r.yaw_rad * 180 / Math.PI).toFixed(2)}° (${r.samples} samples)`
        : "no ground truth in this recording";
      setStatus(`${name}: done`);
    } catch (e) {
      setStatus(`${name}: pose pipeline: ${e.message ?? e}`, true);
    }
  } else if (paramsYaml) {
    try {
      plotTum(recording.runEkfTum(paramsYaml));
      setStatus(`${name}: done`);
    } catch (e) {
      setStatus(`${name}: EKF: ${e.message ?? e}`, true);
    }
  } else {
    setStatus(`${name}: opened (load robot_localization parameters to run the EKF)`);
  }
  recording.free();
}

$("file").addEventListener("change", async (event) => {
  const file = event.target.files[0];
  if (file) openBytes(await file.arrayBuffer(), file.name);
});
$("params").addEventListener("change", async (event) => {
  const file = event.target.files[0];
  if (file) paramsYaml = await file.text();
});
// ?recording=data/x.mcap&params=data/x.yaml opens another same-origin recording.
const query = new URLSearchParams(location.search);

await init();
const recordingUrl = query.get("recording") ?? DEFAULT_RECORDING;
if (query.get("params")) {
  const params = await fetch(query.get("params"));
  if (params.ok) paramsYaml = await params.text();
}
const recording = await fetch(recordingUrl);
if (recording.ok) openBytes(await recording.arrayBuffer(), recordingUrl.split("/").pop());
else setStatus("open a recording to start");
