// Opens the page in Debian's headless Chromium as a user would, waits for the
// recording its query names to be replayed, and checks the figures the page shows
// against the native CLI's on the same recording.
//   node tests/browser/smoke.mjs QUERY X Y Z [QUERY X Y Z ...]
// where QUERY is the page's query string ("" for the default demo: app.mjs
// checks it, in its own first replay) and X Y Z
// the final position the CLI printed for the same recording.
import { checkFinalPosition, screenshot, start, verdict, watch } from "./harness.mjs";

const cases = [];
for (let i = 2; i + 3 < process.argv.length; i += 4) {
  const [query, x, y, z] = process.argv.slice(i, i + 4);
  cases.push({ query, want: [x, y, z].map(Number) });
}
const { fail, check, exit } = verdict();

const { server, browser, close } = await start();
try {
  for (const [index, { query, want }] of cases.entries()) {
    const page = await browser.newPage({ viewport: { width: 1400, height: 800 } });
    const { foreign } = watch(page, { origin: server.origin, allow: ["data:"], onPageError: (e) => fail(`page error: ${e.message}`) });
    page.on("response", (r) => { if (r.status() >= 400) fail(`${r.status()} for ${r.url()}`); });
    await page.goto(server.url(`/${query ? "?" + query : ""}`));
    await page.waitForFunction(() => {
      const s = document.getElementById("status").textContent;
      return s.endsWith("done") || document.getElementById("status").classList.contains("error");
    }, null, { timeout: 300000 });
    const status = await page.textContent("#status");
    if (!status.endsWith("done")) fail(`status: ${status}`);
    const rows = await page.$$eval("#topics tbody tr", (trs) => trs.map((tr) => [...tr.cells].map((c) => c.textContent)));
    if (rows.length === 0) fail("no topics shown");
    await checkFinalPosition(page, want, query || "default demo", check);
    const rmse = await page.textContent("#rmse");
    if (rmse) console.log(`page: ${rmse}`);
    if (foreign.length) fail(`requests outside the page's origin: ${foreign.join(", ")}`);
    console.log(`screenshot: ${await screenshot(page, `smoke-${index}`)}`);
    await page.close();
  }
} finally {
  await close();
}
exit();
