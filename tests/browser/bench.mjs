// The browser benchmark: runs www/bench.html in headless Chromium and
// `rovmap bench` natively on the same recording, and prints both with their
// ratio (wasm / native; > 1 means the browser is slower). Figures are
// printed, not asserted.
//   node tests/browser/bench.mjs [FRAMES]
import { spawn, execFileSync } from "node:child_process";
import { createServer } from "node:net";
import { chromium } from "playwright-core";

const root = new URL("../../", import.meta.url).pathname;
const frames = process.argv[2] ?? "20";
const port = await new Promise((resolve) => {
  const s = createServer().listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => resolve(p)); });
});
const server = spawn("python3", [`${root}scripts/serve.py`, "--directory", `${root}www`, "--port", String(port)], { stdio: "ignore" });
const browser = await chromium.launch({
  executablePath: "/usr/bin/chromium",
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});
let code = 0;
try {
  const page = await browser.newPage();
  for (let attempt = 0; attempt < 50; attempt++) {
    try { await page.goto(`http://127.0.0.1:${port}/bench.html?frames=${frames}`); break; } catch { await new Promise((r) => setTimeout(r, 200)); }
  }
  await page.waitForFunction(() => /^(done|failed)/.test(document.getElementById("status").textContent), null, { timeout: 900000 });
  const status = await page.textContent("#status");
  if (status !== "done") throw new Error(`bench page: ${status}`);
  const wasm = JSON.parse(await page.textContent("#json"));
  await browser.close();
  // Native after the browser, so the two do not share the 2 cores.
  const native = JSON.parse(execFileSync(`${root}target/release/rovmap`, ["bench", `${root}fixtures/demo.mcap`, "--frames", frames]).toString());
  const rows = [
    ["frame read + decode (ms)", wasm.frame_read_decode.median_ms, native.frame_read_decode.median_ms],
    ["HSV segmentation 960x540 (ms)", wasm.segmentation.median_ms, native.segmentation.median_ms],
    ["detection 640x360 -> 320x320 (ms)", wasm.detection.median_ms, native.detection.median_ms],
    ["replay of the 60 s demo (s)", wasm.replay_s, native.replay_s],
  ];
  console.log(`${"stage (median)".padEnd(36)} ${"wasm".padStart(10)} ${"native".padStart(10)} ${"wasm/native".padStart(12)}`);
  for (const [name, w, n] of rows) console.log(`${name.padEnd(36)} ${w.toFixed(2).padStart(10)} ${n.toFixed(2).padStart(10)} ${(w / n).toFixed(2).padStart(12)}`);
  console.log(`segmentation: ${(1000 / wasm.segmentation.median_ms).toFixed(0)} frames/s in wasm, ${(1000 / native.segmentation.median_ms).toFixed(0)} native`);
  console.log(`detection: ${(1000 / wasm.detection.median_ms).toFixed(1)} frames/s in wasm, ${(1000 / native.detection.median_ms).toFixed(1)} native`);
  console.log(`replay: ${wasm.replay_x_realtime.toFixed(2)}x real time in wasm, ${native.replay_x_realtime.toFixed(2)}x native (detection on all ${native.rov_frames} ROV frames)`);
} catch (e) {
  console.error(`FAIL: ${e.message}`);
  code = 1;
  await browser.close().catch(() => {});
} finally {
  server.kill();
}
process.exit(code);
