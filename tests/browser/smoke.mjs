// Opens the page in Debian's headless Chromium as a user would, waits for the
// bundled recording to be replayed, and checks the figures the page shows
// against the native CLI's on the same recording.
//   node tests/browser/smoke.mjs QUERY X Y Z [QUERY X Y Z ...]
// where QUERY is the page's query string ("" for the default demo) and X Y Z
// the final position the CLI printed for the same recording.
import { spawn } from "node:child_process";
import { mkdirSync } from "node:fs";
import { createServer } from "node:net";
import { chromium } from "playwright-core";

const cases = [];
for (let i = 2; i + 3 < process.argv.length; i += 4) {
  const [query, x, y, z] = process.argv.slice(i, i + 4);
  cases.push({ query, want: [x, y, z].map(Number) });
}
const root = new URL("../../", import.meta.url).pathname;
const shots = `${root}target/browser-screenshots`;
mkdirSync(shots, { recursive: true });

const port = await new Promise((resolve) => {
  const s = createServer().listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => resolve(p)); });
});
const server = spawn("python3", [`${root}scripts/serve.py`, "--directory", `${root}www`, "--port", String(port)], { stdio: "ignore" });
let failed = false;
const fail = (message) => { console.error(`FAIL: ${message}`); failed = true; };

const browser = await chromium.launch({
  executablePath: "/usr/bin/chromium",
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync"],
});
try {
  for (const [index, { query, want }] of cases.entries()) {
    const page = await browser.newPage({ viewport: { width: 1400, height: 800 } });
    const foreign = [];
    page.on("pageerror", (e) => fail(`page error: ${e.message}`));
    page.on("request", (r) => { if (!r.url().startsWith(`http://127.0.0.1:${port}/`) && !r.url().startsWith("data:")) foreign.push(r.url()); });
    page.on("response", (r) => { if (r.status() >= 400) fail(`${r.status()} for ${r.url()}`); });
    for (let attempt = 0; attempt < 50; attempt++) {
      try { await page.goto(`http://127.0.0.1:${port}/${query ? "?" + query : ""}`); break; } catch { await new Promise((r) => setTimeout(r, 200)); }
    }
    await page.waitForFunction(() => {
      const s = document.getElementById("status").textContent;
      return s.endsWith("done") || document.getElementById("status").classList.contains("error");
    }, null, { timeout: 300000 });
    const status = await page.textContent("#status");
    if (!status.endsWith("done")) fail(`status: ${status}`);
    const rows = await page.$$eval("#topics tbody tr", (trs) => trs.map((tr) => [...tr.cells].map((c) => c.textContent)));
    if (rows.length === 0) fail("no topics shown");
    const final = await page.textContent("#final");
    const m = final.match(/x (-?[\d.]+) m, y (-?[\d.]+) m, z (-?[\d.]+) m/);
    if (!m) fail(`final position not shown: ${final}`);
    else {
      const got = m.slice(1, 4).map(Number);
      const diff = Math.max(...got.map((g, i) => Math.abs(g - want[i])));
      console.log(`page (${query || "default demo"}): final position ${got.join(", ")}; CLI: ${want.join(", ")}; max difference ${diff.toExponential(2)} m`);
      if (!(diff <= 1e-4)) fail("page and CLI disagree");
    }
    const rmse = await page.textContent("#rmse");
    if (rmse) console.log(`page: ${rmse}`);
    if (foreign.length) fail(`requests outside the page's origin: ${foreign.join(", ")}`);
    await page.screenshot({ path: `${shots}/page-${index}.png` });
    console.log(`screenshot: ${shots}/page-${index}.png`);
    await page.close();
  }
} finally {
  await browser.close();
  server.kill();
}
process.exit(failed ? 1 : 0);
