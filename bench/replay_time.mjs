// How long the page takes to replay a recording (the demo by default): opens
// it N times in a fresh page each and prints the replay's own time (the status
// line's title) and the wall time to "done". A measurement, not a test.
//   node bench/replay_time.mjs [N] [QUERY]
import { start, watch } from "../tests/browser/harness.mjs";

const runs = Number(process.argv[2] ?? 1);
const query = process.argv[3] ?? "";
const { server, browser, close } = await start();
try {
  for (let i = 0; i < runs; i++) {
    const page = await browser.newPage();
    watch(page, { onPageError: (e) => console.error(`page error: ${e.message}`) });
    const started = Date.now();
    await page.goto(server.url(`/${query ? "?" + query : ""}`));
    await page.waitForFunction(() => {
      const s = document.getElementById("status");
      return s.textContent.endsWith("done") || s.classList.contains("error");
    }, null, { timeout: 600000 });
    console.log(`run ${i + 1}: ${await page.textContent("#status")}; ${await page.getAttribute("#status", "title")}; ${((Date.now() - started) / 1000).toFixed(1)} s to done`);
    await page.close();
  }
} finally {
  await close();
}
