// The results MCAP in the page, both ways: the file `rovmap process --mcap
// --with-source` wrote opens and replays in the page to the CLI's report
// (it holds the recording); the page's own "results MCAP" export validates
// as the CLI's does (tests/browser/results_mcap.mjs: @mcap/core, Foxglove's
// JSON schemas, rosmsg2-serialization) and states the page's report.
//   node tests/browser/results.mjs RESULTS_WITH_SOURCE.mcap CLI_REPORT.json
import { readFileSync, mkdirSync } from "node:fs";
import { root, screenshot, start, verdict, watch } from "./harness.mjs";
import { validateResultsMcap } from "./results_mcap.mjs";
import { schemaProblems } from "./file_schemas.mjs";

const [file, reportFile] = process.argv.slice(2);
const cli = JSON.parse(readFileSync(reportFile, "utf8"));
const { fail, check, exit } = verdict();
const { server, browser, close } = await start();
const out = `${root}target/browser-results`;
mkdirSync(out, { recursive: true });

try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 }, acceptDownloads: true });
  watch(page, { origin: server.origin, allow: ["data:", "blob:"], onPageError: (e) => fail(`page error: ${e.message}`) });
  await page.goto(server.url("/?recording=none"));
  await page.waitForFunction(() => document.getElementById("status").textContent === "none: cannot open");
  await page.setInputFiles("#file", file);
  const name = file.split("/").at(-1);
  await page.waitForFunction((n) => {
    const s = document.getElementById("status");
    return s.textContent.startsWith(n) && (s.textContent.endsWith("done") || s.classList.contains("error"));
  }, name, { timeout: 300000 });
  const status = await page.textContent("#status");
  check(status.endsWith("done"), `the results MCAP opens and replays in the page (status "${status}")`);
  const topics = await page.$$eval("#topics tbody tr", (trs) => trs.map((tr) => tr.cells[0].textContent));
  check(topics.includes("/rovmap/map/final") && topics.includes("/rovmap/odometry/filtered"), `rovmap's topics are listed beside the recording's (${topics.length} topics)`);
  const download = async (id, path) => {
    const [d] = await Promise.all([page.waitForEvent("download"), page.click(`#${id}`)]);
    await d.saveAs(path);
    return readFileSync(path);
  };
  const report = JSON.parse(await download("export-report", `${out}/page_report.json`));
  // wasm's libm and the native one round differently in the last digits.
  const same = (a, b) => {
    if (typeof a === "number" && typeof b === "number") return Math.abs(a - b) <= 1e-9 * Math.max(1, Math.abs(a));
    if (a && b && typeof a === "object") return Object.keys({ ...a, ...b }).every((k) => same(a[k], b[k]));
    return a === b;
  };
  check(same(report.pose_rmse, cli.pose_rmse), `pose RMSE as the CLI's: ${JSON.stringify(report.pose_rmse)} vs ${JSON.stringify(cli.pose_rmse)}`);
  check(Math.abs(report.fused.evaluation.rmse_m - cli.fused.evaluation.rmse_m) < 1e-9, `map RMSE as the CLI's: ${report.fused.evaluation.rmse_m} vs ${cli.fused.evaluation.rmse_m}`);
  check(same(report.pose_ape_evo, cli.pose_ape_evo), `evo-style APE as the CLI's: ${JSON.stringify(report.pose_ape_evo?.filtered)}`);
  // The page's files against their written schemas (schemas/).
  const map = JSON.parse(await download("export-map-json", `${out}/page_map.json`));
  const labels = JSON.parse(await download("labels-json", `${out}/page_labels.json`));
  for (const [what, value] of [["report", report], ["map", map], ["labels", labels]]) {
    const problems = schemaProblems(value);
    check(problems.length === 0, `the page's ${what} JSON validates against schemas/ (${problems.join("; ") || value.schema})`);
  }
  check(map.items.every((i) => i.covariance_m2?.length === 4 && i.covariance_m2[0] > 0), "the map's items carry their covariance");

  const exported = new Uint8Array(await download("export-mcap", `${out}/page_results.mcap`));
  const { problems, summary, stated } = await validateResultsMcap(exported, { report });
  console.log(`page export: ${summary}`);
  for (const p of problems) fail(`page export: ${p}`);
  check(problems.length === 0, "the page's results MCAP validates");
  check(stated && Math.abs(stated.fused.evaluation.rmse_m - report.fused.evaluation.rmse_m) < 1e-12, "its metadata states the page's report");
  const layout = JSON.parse(await download("export-layout", `${out}/page_results.layout.json`));
  check(layout.configById?.["3D!rovmap"]?.followTf === "map", "the page exports the Foxglove layout");
  console.log(`screenshot: ${await screenshot(page, "results-mcap")}`);
} finally {
  await close();
}
exit();
