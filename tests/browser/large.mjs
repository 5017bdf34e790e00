// A 2 GB+ indexed recording in the page (an MCAP, or a ROS 1 bag of 20 GB in
// the paper's lab's form): opens by its summary or index (byte ranges over
// HTTP), shows its first frames, seeks to its middle. Prints the open time,
// the seek time and the workers' and page's memory.
//   node tests/browser/large.mjs RECORDING.mcap|RECORDING.bag
import { statSync } from "node:fs";
import { pageHeapMiB, screenshot, verdict, withRecordingPage } from "./harness.mjs";

const recording = process.argv[2];
const size = statSync(recording).size;

const { fail, check, exit } = verdict();
await withRecordingPage(recording, "large", { fail, exit }, async (page) => {
  await page.waitForFunction(() => document.getElementById("summary").dataset.openMs || document.getElementById("status").classList.contains("error"), null, { timeout: 120000 });
  const summary = await page.textContent("#summary");
  const openMs = Number(await page.getAttribute("#summary", "data-open-ms"));
  console.log(`page: ${summary}`);
  check(summary.includes("indexed") && summary.includes("range requests"), `a ${(size / 1e9).toFixed(2)} GB recording is opened by its index over range requests`);
  check(openMs < 5000, `opened in ${openMs.toFixed(0)} ms (summary and indexes read in the worker)`);
  const firstStarted = Date.now();
  await page.waitForFunction(() => /^frame at/.test(document.getElementById("overhead-info").textContent), null, { timeout: 120000 });
  console.log(`first frame: ${await page.textContent("#overhead-info")} (${Date.now() - firstStarted} ms after opening)`);
  const duration = Number(/\/ ([\d.]+) s$/.exec(await page.textContent("#clock"))[1]);
  const bar = await (await page.$("#timeline")).boundingBox();
  const seekStarted = Date.now();
  await page.mouse.click(bar.x + bar.width / 2, bar.y + bar.height / 2);
  // The frame at the middle (a frame period, 0.1 s, either side of the pixel clicked).
  await page.waitForFunction((middle) => {
    const m = /^frame at ([\d.]+) s/.exec(document.getElementById("overhead-info").textContent);
    return m && Math.abs(Number(m[1]) - middle) < 0.1 + middle / 500;
  }, duration / 2, { timeout: 120000 });
  const seekMs = Date.now() - seekStarted;
  console.log(`after seeking to the middle: ${await page.textContent("#overhead-info")}`);
  check(seekMs < 10000, `seek to the middle shown in ${seekMs} ms (while the pipeline worker replays)`);
  const heapMiB = await pageHeapMiB(page);
  await page.waitForTimeout(1000); // the memory line follows the last frame shown
  await page.waitForFunction(() => document.getElementById("memory").dataset.bytes, null, { timeout: 60000 });
  const wasmBytes = Number(await page.getAttribute("#memory", "data-bytes"));
  console.log(`memory: page JS heap ${heapMiB.toFixed(1)} MiB, ${await page.textContent("#memory")}`);
  check(wasmBytes < size / 4, `memory stays bounded: ${(wasmBytes / 1048576).toFixed(0)} MiB of wasm memory for a ${(size / 1048576).toFixed(0)} MiB file`);
  await screenshot(page, "large");
  console.log(`RESULT large recording: ${(size / 1e9).toFixed(2)} GB, open ${openMs.toFixed(0)} ms, seek ${seekMs} ms, wasm memory ${(wasmBytes / 1048576).toFixed(0)} MiB, page heap ${heapMiB.toFixed(1)} MiB`);
});
