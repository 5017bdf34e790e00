// A recording in the paper's lab's own form, opened in the page as that lab
// would: the ROS 1 bag (raw bgr8 /TestOps/Camera, the Bar30 inside
// /mavlink/from, no camera_info, no /tf_static) picked in the file dialog,
// then its profile imported (the lab's launch file as robot_localization's
// parameters, the calibration its nodes hard-code). The page's report equals
// `rovmap process` on the same files: the same map, the same final pose, the
// lab's inputs bound to rovmap's stages and said; the bundled detector warned
// about (the bag is not the simulator's).
//   node tests/browser/lab_bag.mjs LAB.bag LAB_profile.toml CLI_report.json CLI_final_x CLI_final_y CLI_final_z
// (scripts/test.sh renders fixtures/scenarios/lab_form.toml and runs the CLI.)
import { copyFileSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { checkFinalPosition, screenshot, start, verdict, waitDone, watch } from "./harness.mjs";

const [bag, profile, reportPath, ...finalArgs] = process.argv.slice(2);
const want = finalArgs.map(Number);
const native = JSON.parse(readFileSync(reportPath, "utf8"));
const { fail, check, exit } = verdict();
/// The lab's launch file the simulator writes beside its profile (LAB_profile.toml -> LAB.launch).
const launchOf = (profilePath) => profilePath.replace(/_profile\.toml$/, ".launch");
const { server, browser, close } = await start();
try {
  const context = await browser.newContext({ viewport: { width: 1400, height: 900 }, acceptDownloads: true });
  const page = await context.newPage();
  watch(page, { origin: server.origin, allow: ["data:", "blob:"], onPageError: (e) => fail(`page error: ${e.message}`) });
  await page.goto(server.url("/?recording=none"));
  await page.waitForFunction(() => document.getElementById("status").textContent === "none: cannot open");
  await page.setInputFiles("#file", [bag]);
  await waitDone(page, check, "the lab's bag opens and replays with the default profile", 300000);
  const topics = await page.$$eval("#topics tbody tr", (trs) => trs.map((tr) => tr.cells[0].textContent));
  check(topics.includes("/TestOps/Camera") && topics.includes("/mavlink/from"), `the lab's topics are listed: ${topics.join(", ")}`);
  // The bundled model on a recording that is not the simulator's (a lab's
  // bag has no simulator record): the Detector panel warns that the model
  // knows only simulator frames.
  const detector = await page.textContent("#detector-info");
  check(detector.startsWith("bundled") && detector.includes("Warning: the bundled detector was trained on simulator frames only"), `the bundled model on a recording that is not the simulator's: "${detector}"`);
  await screenshot(await page.$("#setup"), "app-detector-warning");

  // The lab's profile: the page replays with it.
  // (Done again, with another final pose: the replay with the lab's profile.)
  const before = await page.textContent("#final");
  await page.selectOption("#import-kind", "profile");
  await page.setInputFiles("#import-profile", profile);
  await page.waitForFunction((previous) => {
    const s = document.getElementById("status");
    return s.classList.contains("error") || (s.textContent.endsWith("done") && document.getElementById("final").textContent !== previous);
  }, before, { timeout: 300000 });
  await waitDone(page, check, "the bag replays with the lab's profile", 1000);
  await checkFinalPosition(page, want, "the lab's bag", check);
  const [download] = await Promise.all([page.waitForEvent("download"), page.click("#export-report")]);
  const pageReport = JSON.parse(readFileSync(await download.path(), "utf8"));
  const objects = (r) => r.fused.objects.map((o) => [o.class, o.x, o.y]);
  const [a, b] = [objects(pageReport), objects(native)];
  const worst = a.length === b.length ? Math.max(...a.map((o, i) => Math.hypot(o[1] - b[i][1], o[2] - b[i][2]))) : Infinity;
  console.log(`page map: ${a.length} items, CLI map: ${b.length} items, largest difference ${worst.toExponential(2)} m`);
  check(a.length === b.length && a.length > 0 && a.every((o, i) => o[0] === b[i][0]) && worst < 1e-6, "the page's map is the CLI's");
  const bound = pageReport.warnings.filter((w) => w.includes("bound: "));
  check(bound.length === 3 && bound.some((w) => w.includes("odom0 (`/BlueRov2/real_coord`")), `the lab's inputs are bound and said: ${bound.join("; ")}`);
  const shown = await page.$$eval(".notice", (ns) => ns.filter((n) => !n.hidden).map((n) => n.textContent).join(" "));
  check(shown.includes("bound: odom0"), `the page shows the bindings: "${shown.slice(0, 200)}…"`);
  // The bag's header stamps are six days before its log times (the
  // scenario's output.header_stamp_offset_s): said, and the plots on the
  // timeline's clock, not 518,400 s before it.
  const said = "header stamps are 518400.0 s (6.00 days) before the log times";
  const detail = await page.$$eval(".notice .text", (ts) => ts.map((t) => t.title).join("\n"));
  check(pageReport.warnings.some((w) => w.includes(said)) && detail.includes(said), "the six days between the stamps and the log times are said (the report, the warning's tooltip)");
  const duration = Number(/\/ ([\d.]+) s$/.exec(await page.textContent("#clock"))?.[1]);
  const spans = await page.$$eval("#plots .plot", (els) => els.map((e) => e.dataset.span.split(",").map(Number)));
  check(spans.length > 0 && spans.every(([a, b]) => a >= -0.5 && b <= duration + 0.5 && b - a > duration / 2),
    `the plots span the timeline's ${duration} s: ${spans.map(([a, b]) => `${a.toFixed(2)}..${b.toFixed(2)} s`).join(", ")}`);
  console.log(`screenshot: ${await screenshot(page, "lab-bag")}`);

  // The lab's launch file as a lab keeps it, included by another
  // (`$(find pkg)/launch/...`), both picked together in the import: the
  // included one travels with the profile, and the replay is the same.
  const dir = mkdtempSync(`${tmpdir()}/rovmap-lab-include-`);
  const wrapper = `${dir}/bluerov_mapping.launch`, included = `${dir}/lab.launch`;
  writeFileSync(wrapper, `<launch>\n  <include file="$(find bluerov_mapping)/launch/lab.launch"/>\n</launch>\n`);
  copyFileSync(launchOf(profile), included);
  await page.selectOption("#import-kind", "robot_localization");
  const beforeInclude = await page.inputValue("#profile");
  await page.setInputFiles("#import-profile", [included, wrapper]);
  await page.waitForFunction((previous) => document.getElementById("profile").value !== previous, beforeInclude, { timeout: 60000 });
  await waitDone(page, check, "the bag replays with the launch file that includes the lab's", 300000);
  const kept = await page.inputValue("#profile");
  check(kept.includes("<include file=\"$(find bluerov_mapping)/launch/lab.launch\"/>") && /\[ekf_files\]/.test(kept) && kept.includes('"lab.launch"'),
    "the including file is the configuration, the included one kept in the profile's ekf_files");
  const notes = await page.$$eval(".notice", (ns) => ns.filter((n) => !n.hidden).map((n) => n.textContent).join(" "));
  check(!notes.includes("not read"), `nothing is said to be not read: "${notes.slice(0, 200)}…"`);
  await checkFinalPosition(page, want, "the lab's bag, its launch file included by another", check);
  rmSync(dir, { recursive: true, force: true });
} finally {
  await close();
}
exit();
