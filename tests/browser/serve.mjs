// scripts/serve.py against hostile requests (issue 19): every response
// carries the page's Content-Security-Policy (the <meta> of www/index.html,
// so that it covers the workers too), directories are not listed, and no
// Range header, however long or malformed, drops the connection.
//   node tests/browser/serve.mjs
import { readFileSync } from "node:fs";
import { root, serve, verdict } from "./harness.mjs";

const { fail, check, exit } = verdict();
const server = await serve();
const index = readFileSync(`${root}www/index.html`);
const meta = index.toString().match(/http-equiv="Content-Security-Policy" content="([^"]*)"/)?.[1];

/// {status, headers, body: Buffer} of a GET, or {error} if the connection failed.
async function get(path, headers = {}) {
  try {
    const r = await fetch(server.url(path), { headers, redirect: "manual" });
    return { status: r.status, headers: r.headers, body: Buffer.from(await r.arrayBuffer()) };
  } catch (e) {
    return { error: e.cause?.message ?? e.message };
  }
}

try {
  // ---- the policy, as a header, on the page and on what it loads
  check(Boolean(meta), "www/index.html has a Content-Security-Policy <meta>");
  for (const path of ["/", "/index.html", "/bench.html", "/worker.js", "/bench-worker.js", "/pkg/rovmap_wasm_bg.wasm", "/no-such-file"]) {
    const r = await get(path);
    const csp = r.headers?.get("content-security-policy");
    check(csp === meta, `${path}: ${r.status ?? r.error}, Content-Security-Policy ${csp === meta ? "as in index.html's <meta>" : `"${csp}"`}`);
  }
  const wasm = await get("/pkg/rovmap_wasm_bg.wasm");
  check(/'wasm-unsafe-eval'/.test(wasm.headers?.get("content-security-policy") ?? "") && wasm.headers?.get("content-type") === "application/wasm",
    "the workers may compile the wasm ('wasm-unsafe-eval'), served as application/wasm");

  // ---- no directory listings; a directory's index.html is still served
  for (const path of ["/js/", "/pkg/", "/data/", "/js"]) {
    const r = await get(path);
    const listed = r.body?.toString().includes("Directory listing");
    check(!listed && (r.status === 404 || (r.status === 301 && path === "/js")), `${path}: ${r.status ?? r.error}, not listed`);
  }
  const home = await get("/");
  check(home.status === 200 && home.body.equals(index), "/ is index.html");

  // ---- ranges
  const size = index.length;
  const range = async (value) => ({ value, ...(await get("/index.html", { Range: value })) });
  let r = await range("bytes=0-9");
  check(r.status === 206 && r.body.equals(index.subarray(0, 10)) && r.headers.get("content-range") === `bytes 0-9/${size}`, `${r.value}: ${r.status}, the first 10 bytes`);
  r = await range("bytes=-5");
  check(r.status === 206 && r.body.equals(index.subarray(size - 5)), `${r.value}: ${r.status}, the last 5 bytes`);
  r = await range(`bytes=${size - 3}-`);
  check(r.status === 206 && r.body.equals(index.subarray(size - 3)), `${r.value}: ${r.status}, the last 3 bytes`);
  r = await range(`bytes=${size}-`);
  check(r.status === 416 && r.headers.get("content-range") === `bytes */${size}`, `${r.value}: ${r.status ?? r.error} (past the end)`);
  r = await range("bytes=9999999999999999999-");
  check(r.status === 416, `a 19-digit start: ${r.status ?? r.error}`);
  const digits = "9".repeat(5000);
  for (const value of [`bytes=${digits}-`, `bytes=0-${digits}`, `bytes=-${digits}`, `bytes=${digits}-${digits}`, "bytes=99999999999999999999-", "bytes=-", "bytes=5-2", "bytes=0-1,5-6", "bytes=x-y", "lines=0-9", ""]) {
    r = await range(value);
    const whole = r.status === 200 && r.body.equals(index);
    check(whole || r.status === 416, `Range "${value.length > 40 ? value.slice(0, 20) + `…(${value.length} chars)` : value}": ${r.status ?? `connection failed (${r.error})`}${whole ? ", the whole file" : ""}`);
  }
  // The server still answers after all that.
  r = await get("/index.html");
  check(r.status === 200, `the server still serves: ${r.status ?? r.error}`);
} catch (e) {
  fail(e.stack ?? String(e));
} finally {
  await server.close();
}
exit();
