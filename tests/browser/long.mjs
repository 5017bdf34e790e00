// A long recording replayed whole in the page (issue 32: a two-hour
// recording within 1 GiB of wasm memory): opens it over range requests, waits
// for the replay (detection included, its frame stages on one worker a core),
// and prints the replay time and each worker's wasm memory at the end (wasm
// memory only grows: the end is its peak). Not in the test run (the
// recording is rendered by scripts/large-recording.sh long; the replay takes
// about half an hour on two cores).
//   node tests/browser/long.mjs RECORDING.mcap [LIMIT_MIB]
import { statSync } from "node:fs";
import { pageHeapMiB, screenshot, verdict, waitDone, withRecordingPage } from "./harness.mjs";

const [recording, limitArg] = process.argv.slice(2);
const limitMiB = Number(limitArg ?? 1024);
const size = statSync(recording).size;

const { fail, check, exit } = verdict();
const started = Date.now(); // (the browser's start-up included: a second of half an hour)
await withRecordingPage(recording, "long", { fail, exit }, async (page) => {
  await waitDone(page, check, "the long recording replayed", 4 * 3600 * 1000);
  const replayS = (Date.now() - started) / 1000;
  const duration = Number(/\/ ([\d.]+) s$/.exec(await page.textContent("#clock"))[1]);
  await page.waitForFunction(() => document.getElementById("memory").textContent.includes("frame worker"), null, { timeout: 60000 }).catch(() => {});
  await page.waitForTimeout(2000); // every worker's answer
  const memory = await page.textContent("#memory");
  const [pipelineBytes, allBytes] = [Number(await page.getAttribute("#memory", "data-pipeline-bytes")), Number(await page.getAttribute("#memory", "data-bytes"))];
  const heapMiB = await pageHeapMiB(page);
  console.log(`${memory}; page JS heap ${heapMiB.toFixed(0)} MiB`);
  check(pipelineBytes > 0 && pipelineBytes / 1048576 <= limitMiB,
    `the pipeline worker's wasm memory after replaying ${(duration / 3600).toFixed(2)} h: ${(pipelineBytes / 1048576).toFixed(0)} MiB (at most ${limitMiB})`);
  await screenshot(page, "long");
  console.log(`RESULT long recording: ${(size / 1e9).toFixed(2)} GB, ${duration.toFixed(0)} s, replayed in ${replayS.toFixed(0)} s (${(duration / replayS).toFixed(2)}x real time); ` +
    `wasm memory: pipeline worker ${(pipelineBytes / 1048576).toFixed(0)} MiB, all workers ${(allBytes / 1048576).toFixed(0)} MiB; page JS heap ${heapMiB.toFixed(0)} MiB`);
});
