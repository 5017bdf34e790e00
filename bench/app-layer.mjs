// Times the page's application layer through the product worker's own
// protocol (www/worker.js ops), as the page drives it:
//   node bench/app-layer.mjs [WWW_DIR] [RECORDING_URL]
// - profile change: `setProfile` (the set-up re-resolved), ms per call;
// - scrubbing: `frame` on the overhead topic with its segmentation, as the
//   view worker serves a scrub, ms per frame (the worker's own timing), at
//   scattered instants and in playback (consecutive frames);
// Prints one JSON object. Chunks inflated per ROV frame in the split replay
// are counted natively: `cargo run --release -p rovmap-bench -- app-layer`.
import { spawn } from "node:child_process";
import { createServer } from "node:net";
import { createRequire } from "node:module";

const root = new URL("../", import.meta.url).pathname;
// The browser tests' driver (tests/browser/package.json).
const { chromium } = createRequire(`${root}tests/browser/`)("playwright-core");
const www = process.argv[2] ?? `${root}www`;
const recording = process.argv[3] ?? "data/demo.mcap";
const port = await new Promise((resolve) => {
  const s = createServer().listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => resolve(p)); });
});
const server = spawn("python3", [`${root}scripts/serve.py`, "--directory", www, "--port", String(port)], { stdio: "ignore" });
const browser = await chromium.launch({
  executablePath: "/usr/bin/chromium",
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync"],
});
try {
  const page = await browser.newPage();
  for (let attempt = 0; ; attempt++) {
    try { await page.goto(`http://127.0.0.1:${port}/style.css`); break; } catch (e) {
      if (attempt > 50) throw e;
      await new Promise((r) => setTimeout(r, 100));
    }
  }
  const result = await page.evaluate(async (recording) => {
    const worker = new Worker("/worker.js", { type: "module" });
    let next = 1;
    const call = (op, ...args) => new Promise((resolve, reject) => {
      const id = next++;
      const listen = ({ data }) => {
        if (data.id !== id || data.progress) return;
        worker.removeEventListener("message", listen);
        data.ok ? resolve(data.result) : reject(new Error(data.error));
      };
      worker.addEventListener("message", listen);
      worker.postMessage({ id, op, args });
    });
    const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
    const opened = await call("open", { url: recording });
    const toml = await call("defaults");
    const setup = await call("setProfile", toml);
    const profileMs = [];
    for (let i = 0; i < 15; i++) {
      const started = performance.now();
      await call("setProfile", toml);
      profileMs.push(performance.now() - started);
    }
    const topic = setup.roles.overhead_image;
    const { start, end } = opened.info;
    const seg = setup.segmentation;
    const bounds = [...seg.hue, ...seg.saturation, ...seg.value];
    const frameMs = [], frameOnlyMs = [];
    await call("frame", topic, start, { bounds, opening: seg.opening_radius_px });
    for (let i = 0; i < 40; i++) {
      const t = start + ((i * 7919) % 40 + 0.5) / 40 * (end - start); // scattered, as a scrub
      frameMs.push((await call("frame", topic, t, { bounds, opening: seg.opening_radius_px })).ms);
      frameOnlyMs.push((await call("frame", topic, t, null)).ms);
    }
    const playbackMs = [];
    for (let i = 0; i < 40; i++) playbackMs.push((await call("frame", topic, (start + end) / 2 + i * 0.1, { bounds, opening: seg.opening_radius_px })).ms);
    worker.terminate();
    return {
      playback_frame_ms: median(playbackMs),
      recording, profile_change_ms: median(profileMs), scrub_frame_ms: median(frameMs),
      scrub_frame_without_segmentation_ms: median(frameOnlyMs),
    };
  }, recording);
  console.log(JSON.stringify(result));
} finally {
  await browser.close();
  server.kill();
}
