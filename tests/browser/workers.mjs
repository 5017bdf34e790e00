// The replay's frame stages spread over workers change nothing: a recording
// (the demo scenario's first 15 s, rendered by scripts/test.sh; the bundled
// demo if none is given) replayed by a fresh page with one worker (`?workers=1`: the pipeline
// worker decodes, segments and detects every frame itself) and with three
// (`?workers=3`: two helper workers take two of three stretches, more than
// this machine's cores, so the shares' boundaries are not the default's),
// each from nothing (no caches kept). The two pages' exported reports are
// identical byte for byte, each page says every overhead frame was segmented
// and every ROV frame detected once in its replay, and with three the
// helpers were started.
//   node tests/browser/workers.mjs [RECORDING.mcap]
import { mkdirSync, readFileSync } from "node:fs";
import { linkedIntoData, root, screenshot, start, verdict, waitDone, watch } from "./harness.mjs";

const served = process.argv[2] ? linkedIntoData(process.argv[2], "workers") : null;
const recording = served ? `url=${served.url}&` : "";

const { fail, check, exit } = verdict();
const out = `${root}target/browser-workers`;
mkdirSync(out, { recursive: true });

const { browser, origin, close } = await start();
try {
  const reports = {};
  for (const workers of [1, 3]) {
    const context = await browser.newContext({ viewport: { width: 1400, height: 900 }, acceptDownloads: true });
    const page = await context.newPage();
    watch(page, { origin, onPageError: (e) => fail(`page error (workers=${workers}): ${e.message}`) });
    const started = [];
    page.on("worker", (w) => started.push(w.url()));
    await page.goto(`${origin}/?${recording}workers=${workers}`);
    await waitDone(page, check, `${served ? served.url : "the demo"} replayed with ${workers} worker(s)`);
    const title = await page.getAttribute("#status", "title");
    const [, ms, rov] = title.match(/replayed in ([\d.]+) s; (\d+) ROV frames/) ?? [];
    const [, segmented, overhead] = title.match(/(\d+) of (\d+) overhead frames decoded and segmented in this replay/) ?? [];
    check(Number(overhead) > 0 && segmented === overhead, `workers=${workers}: ${segmented} of ${overhead} overhead frames segmented in the replay`);
    check(Number(rov) > 0, `workers=${workers}: ${rov} ROV frames detected, replayed in ${ms} s`);
    // The pipeline and view workers, and the helpers.
    const workerScripts = started.filter((u) => u.endsWith("/worker.js")).length;
    check(workerScripts === workers + 1, `workers=${workers}: ${workerScripts} worker.js started (the view worker and ${workers})`);
    const [download] = await Promise.all([page.waitForEvent("download"), page.click("#export-report")]);
    await download.saveAs(`${out}/report_${workers}.json`);
    reports[workers] = readFileSync(`${out}/report_${workers}.json`, "utf8");
    await screenshot(page, `workers-${workers}`);
    await context.close();
  }
  const [one, three] = [JSON.parse(reports[1]), JSON.parse(reports[3])];
  check(one.fused?.evaluation && one.counts?.overhead_frames > 0, "the one-worker report has a fused map evaluation and counts");
  check(reports[1] === reports[3], `the report with three workers equals the one-worker report byte for byte (${reports[1].length} bytes)`);
  if (reports[1] !== reports[3]) {
    for (const key of Object.keys(one)) {
      if (JSON.stringify(one[key]) !== JSON.stringify(three[key])) console.log(`differs: ${key}`);
    }
  }
} finally {
  await close();
  served?.remove();
}
exit();
