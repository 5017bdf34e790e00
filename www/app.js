// rovmap page: every number here is computed by rovmap-core compiled to wasm.
import init, { WasmRecording } from "./pkg/rovmap_wasm.js";

const $ = (id) => document.getElementById(id);
const DEFAULT_RECORDING = "data/husky_bag1.mcap";
const DEFAULT_PARAMS = "data/husky_bag1_ekf.yaml";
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
  const poses = tum.split("\n").filter((l) => l && !l.startsWith("#")).map((l) => l.split(" ").map(Number));
  const canvas = $("plot");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (poses.length === 0) return;
  const xs = poses.map((p) => p[1]), ys = poses.map((p) => p[2]);
  const [minX, maxX, minY, maxY] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const scale = Math.min((canvas.width - 40) / (maxX - minX || 1), (canvas.height - 40) / (maxY - minY || 1));
  const px = (x) => 20 + (x - minX) * scale, py = (y) => canvas.height - 20 - (y - minY) * scale;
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
  showInfo(JSON.parse(recording.infoJson()));
  if (paramsYaml) {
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

await init();
const [recording, params] = await Promise.all([fetch(DEFAULT_RECORDING), fetch(DEFAULT_PARAMS)]);
if (params.ok) paramsYaml = await params.text();
if (recording.ok) openBytes(await recording.arrayBuffer(), DEFAULT_RECORDING.split("/").pop());
else setStatus("open a recording to start");
