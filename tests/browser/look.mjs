// Dev helper: opens the page, waits for "done", prints console output and saves a screenshot.
//   node tests/browser/look.mjs [QUERY] [OUT.png]
import { spawn } from "node:child_process";
import { chromium } from "playwright-core";
const root = new URL("../../", import.meta.url).pathname;
const port = 8000 + Math.floor(Math.random() * 900);
const server = spawn("python3", [`${root}scripts/serve.py`, "--directory", `${root}www`, "--port", String(port)], { stdio: "ignore" });
await new Promise((r) => setTimeout(r, 500));
const browser = await chromium.launch({ executablePath: "/usr/bin/chromium", args: ["--headless", "--no-sandbox", "--disable-gpu"] });
const page = await browser.newPage({ viewport: { width: 1500, height: 1800 } });
page.on("console", (m) => console.log("console:", m.text()));
page.on("pageerror", (e) => console.log("pageerror:", e.message));
const t0 = Date.now();
await page.goto(`http://127.0.0.1:${port}/${process.argv[2] ? "?" + process.argv[2] : ""}`);
let last = "";
for (let i = 0; i < 600; i++) {
  const s = await page.textContent("#status");
  if (s !== last) { console.log(`${((Date.now() - t0) / 1000).toFixed(1)} s: ${s}`); last = s; }
  if (s.endsWith("done") || (await page.$("#status.error"))) break;
  await new Promise((r) => setTimeout(r, 500));
}
console.log("message:", await page.textContent("#message")); console.log("memory:", await page.textContent("#memory"));
console.log("rmse:", await page.textContent("#rmse-table"));
await page.screenshot({ path: process.argv[3] ?? "/tmp/look.png", fullPage: true });
await browser.close();
server.kill();
