// Detection in wasm32 in Debian's headless Chromium against the native run:
// the page's own wasm module (www/pkg) loads the bundled model and detects in
// each image; the boxes must equal those `rovmap detect` printed natively.
//   node tests/browser/detection.mjs NATIVE.jsonl
// where NATIVE.jsonl is `rovmap detect`'s output (one JSON line per image,
// image paths relative to the repository root).
import { readFileSync } from "node:fs";
import { root, start, verdict, watch } from "./harness.mjs";

const native = readFileSync(process.argv[2], "utf8").trim().split("\n").map((l) => JSON.parse(l));
if (native.length === 0) throw new Error("no native detections given");
const { fail, exit } = verdict();

// Served from the repository root so the test can read the fixture images;
// the page's module is at /www/pkg.
const { server, browser, close } = await start({ directory: root });
try {
  const page = await browser.newPage();
  watch(page, { onPageError: (e) => fail(`page error: ${e.message}`) });
  await page.goto(server.url("/tests/browser/blank.html"));
  const images = native.map((n) => n.image);
  const got = await page.evaluate(async (images) => {
    const wasm = await import("/www/pkg/rovmap_wasm.js");
    await wasm.default();
    const bytes = async (url) => new Uint8Array(await (await fetch(url)).arrayBuffer());
    const detector = new wasm.WasmDetector(await bytes("/fixtures/detector/litter.onnx"), undefined);
    const out = [];
    for (const image of images) {
      const encoded = await bytes(`/${image}`);
      const t0 = performance.now();
      const result = detector.detectEncoded(encoded, 0.25, 0.45);
      out.push({ ...result, ms: performance.now() - t0 });
    }
    // Bad input is an error, not a crash.
    let truncated = "";
    try { new wasm.WasmDetector((await bytes("/fixtures/detector/litter.onnx")).slice(0, 1000), undefined); } catch (e) { truncated = String(e.message ?? e); }
    return { out, truncated };
  }, images);
  // Native and wasm run different float kernels (AVX2/AVX-512 vs simd128),
  // so scores differ in the last bits: boxes are matched as sets (same class,
  // nearest box), never by position in the list, whose order among tied scores
  // is not defined. Only a box whose score sits at the threshold may be missing
  // from one side.
  const threshold = 0.25, atThreshold = (d) => Math.abs(d.score - threshold) < 1e-4;
  const difference = (a, b) => Math.max(...a.bbox.map((v, j) => Math.abs(v - b.bbox[j])), Math.abs(a.score - b.score) * 100);
  for (const [k, want] of native.entries()) {
    const have = got.out[k];
    const unmatched = [...have.detections];
    let worst = 0;
    for (const a of want.detections) {
      let best = -1;
      for (let j = 0; j < unmatched.length; j++) {
        if (unmatched[j].class === a.class && (best < 0 || difference(a, unmatched[j]) < difference(a, unmatched[best]))) best = j;
      }
      if (best < 0 || difference(a, unmatched[best]) > 1e-3) {
        if (!atThreshold(a)) fail(`${want.image}: native detection ${JSON.stringify(a)} has no match in wasm (${JSON.stringify(have.detections)})`);
        continue;
      }
      worst = Math.max(worst, difference(a, unmatched[best]));
      unmatched.splice(best, 1);
    }
    for (const b of unmatched) if (!atThreshold(b)) fail(`${want.image}: wasm detection ${JSON.stringify(b)} has no match natively`);
    console.log(`${want.image}: ${have.detections.length} boxes in wasm (${have.ms.toFixed(0)} ms), ${want.detections.length} native; largest difference ${worst.toExponential(2)} px (score x100)`);
  }
  if (!/not an ONNX model/.test(got.truncated)) fail(`a truncated model gave: "${got.truncated}"`);
  else console.log(`truncated model in wasm: ${got.truncated}`);
} finally {
  await close();
}
exit();
