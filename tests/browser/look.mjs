// Dev helper: opens the page, waits for "done", prints console output and saves a screenshot.
//   node tests/browser/look.mjs [QUERY] [OUT.png]
import { screenshot, start, watch } from "./harness.mjs";
const { server, browser, close } = await start();
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1800 } });
  page.on("console", (m) => console.log("console:", m.text()));
  watch(page, { onPageError: (e) => console.log("pageerror:", e.message), onConsoleError: null });
  const t0 = Date.now();
  await page.goto(server.url(`/${process.argv[2] ? "?" + process.argv[2] : ""}`));
  let last = "";
  for (let i = 0; i < 600; i++) {
    const s = await page.textContent("#status");
    if (s !== last) { console.log(`${((Date.now() - t0) / 1000).toFixed(1)} s: ${s}`); last = s; }
    if (s.endsWith("done") || (await page.$("#status.error"))) break;
    await new Promise((r) => setTimeout(r, 500));
  }
  console.log("message:", await page.textContent("#message")); console.log("memory:", await page.textContent("#memory"));
  console.log("rmse:", await page.textContent("#rmse-table"));
  await screenshot(page, process.argv[3] ?? "/tmp/look.png", { fullPage: true });
} finally {
  await close();
}
