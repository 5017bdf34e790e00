// What every browser test (and bench/run.mjs) needs around its own checks:
// scripts/serve.py (HTTP with byte ranges) on a free port of 127.0.0.1,
// Debian's headless Chromium through playwright-core, pages watched for
// errors, screenshots under target/browser-screenshots/, the FAIL/ok lines
// and exit status, and a clean shutdown (the browser, then the server; also
// on Ctrl-C).
//   const { browser, server, close } = await start();            // serves www/
//   const page = await browser.newPage({ viewport: ... });
//   const seen = watch(page, { origin: server.origin, onPageError: (e) => fail(`page error: ${e.message}`) });
//   await page.goto(server.url("/?recording=…"));
//   await screenshot(page, "page-0");
//   await close();
// Chromium gets a fresh profile per launch: playwright-core's launch() passes
// it `--user-data-dir=` a new temporary directory and deletes it on close.
import { spawn } from "node:child_process";
import { existsSync, mkdirSync, readFileSync, renameSync, rmSync, symlinkSync, writeFileSync } from "node:fs";
import { resolve } from "node:path";
import { createServer } from "node:net";
import { chromium } from "playwright-core";

export const root = new URL("../../", import.meta.url).pathname;
export const shots = `${root}target/browser-screenshots`;
export const CHROMIUM = "/usr/bin/chromium";
export const CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
  "--disable-component-update", "--disable-sync"];

/// The page's detections and overhead segmentations of a recording, shared
/// by the browser files of one run (scripts/test.sh names the file in
/// ROVMAP_SHARED_REPLAY_CACHES): the first file to replay the demo with
/// detection (app.mjs, on a fresh page) keeps the records of IndexedDB's
/// "detections" and "segmentations" stores, and files whose subject is not
/// detection start their contexts with them, as a page that replayed the
/// demo before would (no labels, profile or layout: those stores are kept
/// empty). The page keys them by its build and the recording's content (and
/// detections by the model and the profile), so stale ones are never used.
/// keepReplayCaches returns the state it kept (and writes it, in a run).
export async function keepReplayCaches(context) {
  const path = process.env.ROVMAP_SHARED_REPLAY_CACHES;
  // The page writes them to IndexedDB as the replay ends: wait for them.
  const kept = new Set(["detections", "segmentations"]);
  let state;
  for (let tries = 0; tries < 40; tries++) {
    state = await context.storageState({ indexedDB: true });
    const stores = state.origins.flatMap((o) => o.indexedDB ?? []).flatMap((db) => db.stores).filter((st) => kept.has(st.name) && st.records.length);
    if (stores.length === kept.size) break;
    await new Promise((r) => setTimeout(r, 250));
  }
  const caches = {
    cookies: [],
    origins: state.origins.map((o) => ({
      origin: o.origin,
      localStorage: [],
      // Every store kept (the page opens them all), only the caches' records.
      indexedDB: (o.indexedDB ?? []).map((db) => ({ ...db, stores: db.stores.map((st) => (kept.has(st.name) ? st : { ...st, records: [] })) })),
    })),
  };
  if (path) {
    writeFileSync(`${path}.partial`, JSON.stringify(caches));
    renameSync(`${path}.partial`, path);
  }
  return caches;
}
/// The caches keepReplayCaches() kept, as a context's `storageState`
/// for `origin` (waiting for them up to `waitMs`); undefined outside
/// scripts/test.sh or when none came.
export async function sharedReplayCaches(origin, waitMs = 600000) {
  const path = process.env.ROVMAP_SHARED_REPLAY_CACHES;
  if (!path) return undefined;
  for (const started = Date.now(); !existsSync(path); ) {
    if (Date.now() - started > waitMs) return undefined;
    await new Promise((r) => setTimeout(r, 500));
  }
  // Each file serves the page on its own port: the origin is this file's.
  const state = JSON.parse(readFileSync(path, "utf8"));
  return { ...state, origins: state.origins.map((o) => ({ ...o, origin })) };
}

/// A large file the page opens by `?url=`, linked into www/data as
/// `name` plus its extension (not copied): {url, remove()}.
export function linkedIntoData(file, name) {
  const target = resolve(file);
  const extension = target.slice(target.lastIndexOf("."));
  const served = `${root}www/data/${name}${extension}`;
  rmSync(served, { force: true });
  symlinkSync(target, served);
  return { url: `data/${name}${extension}`, remove: () => rmSync(served, { force: true }) };
}

/// A fresh page (1500x1000) of `browser` on a recording served from
/// www/data/ (`linkedIntoData`'s `served`), a page error failing the run.
async function recordingPage(browser, server, served, fail) {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1000 } });
  watch(page, { onPageError: (e) => fail(`page error: ${e.message}`) });
  await page.goto(server.url(`/?url=${served.url}`));
  return page;
}

/// The page's JS heap in use, MiB (Chromium's Performance metrics).
export async function pageHeapMiB(page) {
  const cdp = await page.context().newCDPSession(page);
  await cdp.send("Performance.enable");
  const metrics = Object.fromEntries((await cdp.send("Performance.getMetrics")).metrics.map((m) => [m.name, m.value]));
  return metrics.JSHeapUsedSize / 1048576;
}

/// Runs `body(page)` on a fresh page opened on `recording` (linked into
/// www/data/ as `name`), failing the run on any error; the link and the
/// browser are removed after, and the process exits with the verdict.
export async function withRecordingPage(recording, name, { fail, exit }, body) {
  const served = linkedIntoData(recording, name);
  const { server, browser, close } = await start();
  try {
    await body(await recordingPage(browser, server, served, fail));
  } catch (e) {
    fail(e.stack ?? String(e));
  } finally {
    await close();
    served.remove();
  }
  exit();
}

/// A port of 127.0.0.1 nothing listens on (now).
export function freePort() {
  return new Promise((resolve, reject) => {
    const s = createServer().on("error", reject).listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => resolve(p)); });
  });
}

/// scripts/serve.py serving `directory` (default www/) on a free port, once
/// it listens: {port, origin, url(path), close()}.
export async function serve(directory = `${root}www`) {
  for (let attempt = 1; ; attempt++) {
    const port = await freePort();
    const child = spawn("python3", [`${root}scripts/serve.py`, "--directory", directory, "--port", String(port)], { stdio: ["ignore", "pipe", "pipe"] });
    let stderr = "";
    child.stderr.on("data", (d) => (stderr += d));
    const listening = await new Promise((resolve) => {
      let out = "";
      child.stdout.on("data", (d) => { out += d; if (out.includes("serving ")) resolve(true); });
      child.once("exit", () => resolve(false));
      child.once("error", () => resolve(false));
    });
    if (listening) {
      child.stdout.resume(); // serve.py is quiet after its first line; never let a pipe fill
      const origin = `http://127.0.0.1:${port}`;
      return {
        port,
        origin,
        url: (path = "/") => `${origin}${path.startsWith("/") ? "" : "/"}${path}`,
        close: () => new Promise((resolve) => {
          if (child.exitCode !== null || child.signalCode !== null) return resolve();
          child.once("exit", resolve);
          child.kill();
        }),
      };
    }
    // Someone took the port between freePort() and the bind: try another.
    if (attempt >= 3) throw new Error(`scripts/serve.py did not start: ${stderr.trim()}`);
  }
}

/// Debian's Chromium, headless, with a fresh profile.
export function launch() {
  return chromium.launch({ executablePath: CHROMIUM, args: CHROMIUM_ARGS });
}

/// The server (serving `directory`) and the browser; `close()` shuts both
/// down (safe to call more than once; Ctrl-C and SIGTERM call it too).
export async function start({ directory } = {}) {
  const server = await serve(directory);
  let browser;
  try {
    browser = await launch();
  } catch (e) {
    await server.close();
    throw e;
  }
  let closing = null;
  const close = () => (closing ??= (async () => {
    process.off("SIGINT", onSignal);
    process.off("SIGTERM", onSignal);
    await browser.close().catch(() => {});
    await server.close();
  })());
  const onSignal = async () => { await close(); process.exit(130); };
  process.once("SIGINT", onSignal);
  process.once("SIGTERM", onSignal);
  return { server, browser, origin: server.origin, close };
}

/// Collects a page's console errors and uncaught errors (and, given
/// `origin`, the requests that leave it, except to URLs starting with one of
/// `allow`).
/// `onPageError(error)` and `onConsoleError(message)` are called as they
/// happen; by default console errors are printed to stderr.
export function watch(page, { origin, allow = ["data:", "blob:"], onPageError, onConsoleError = (m) => console.error(`page console: ${m.text()}`) } = {}) {
  const seen = { pageErrors: [], consoleErrors: [], foreign: [] };
  page.on("pageerror", (e) => { seen.pageErrors.push(e); onPageError?.(e); });
  page.on("console", (m) => { if (m.type() === "error") { seen.consoleErrors.push(m.text()); onConsoleError?.(m); } });
  if (origin) {
    page.on("request", (r) => {
      const url = r.url();
      if (!url.startsWith(`${origin}/`) && !allow.some((a) => url.startsWith(a))) seen.foreign.push(url);
    });
  }
  return seen;
}

/// Screenshot of a page or an element into target/browser-screenshots/NAME.png
/// (NAME with a "/": that path); returns the path.
export async function screenshot(target, name, options = {}) {
  const path = name.includes("/") ? name : `${shots}/${name}.png`;
  if (!name.includes("/")) mkdirSync(shots, { recursive: true });
  await target.screenshot({ path, ...options });
  return path;
}

/// FAIL lines on stderr, ok lines on stdout; `exit()` ends the process with
/// status 1 if anything failed.
export function verdict() {
  const v = {
    failed: false,
    fail(message) { console.error(`FAIL: ${message}`); v.failed = true; },
    check(ok, message) { if (!ok) v.fail(message); else console.log(`ok: ${message}`); },
    exit() { process.exit(v.failed ? 1 : 0); },
  };
  return v;
}

/// Waits until the page's status line says the replay is done or failed, and
/// checks it is done (`check` from verdict()), saying how long it took.
/// The final position the page shows (`#final`): [x, y, z] metres, or null
/// (with the text shown) when there is none.
export async function shownFinalPosition(page) {
  const text = await page.textContent("#final");
  const m = text.match(/x (-?[\d.]+) m, y (-?[\d.]+) m, z (-?[\d.]+) m/);
  return m ? { position: m.slice(1, 4).map(Number), text } : { position: null, text };
}

/// How far apart two positions are in their largest coordinate, metres.
export const largestDifference = (a, b) => Math.max(...a.map((v, i) => Math.abs(v - b[i])));

/// Checks the final position the page shows against the CLI's (`want`, [x,
/// y, z] m) to 0.1 mm, printing both under `what` (`check` from verdict()).
export async function checkFinalPosition(page, want, what, check) {
  const { position: got, text } = await shownFinalPosition(page);
  if (!got) return check(false, `${what}: final position not shown: ${text}`);
  const diff = largestDifference(got, want);
  console.log(`page (${what}): final position ${got.join(", ")}; CLI: ${want.join(", ")}; max difference ${diff.toExponential(2)} m`);
  check(diff <= 1e-4, `${what}: the page's final pose is the CLI's`);
}

export async function waitDone(page, check, what, timeout = 600000) {
  const started = Date.now();
  await page.waitForFunction(() => {
    const s = document.getElementById("status");
    return s.textContent.endsWith("done") || s.classList.contains("error");
  }, null, { timeout });
  const s = await page.textContent("#status");
  check(s.endsWith("done"), `${what}: status "${s}" after ${((Date.now() - started) / 1000).toFixed(1)} s`);
}
