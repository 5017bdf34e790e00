// A `ros2 bag record` folder opened in the page as a user would: its three
// split MCAP files and metadata.yaml picked together in the file dialog. The
// page shows one recording whose topics and counts are the single file's.
//   node tests/browser/bag.mjs BAG_FOLDER SINGLE.mcap
// (BAG_FOLDER: the Husky bag cut in thirds by tests/cli.rs, under target/tmp/.)
import { readdirSync } from "node:fs";
import { screenshot, start, verdict, watch } from "./harness.mjs";

const [folder, single] = process.argv.slice(2);
const { fail, check, exit } = verdict();
const { server, browser, close } = await start();

/// Opens `files` through the page's file dialog; the topics table and status.
async function openInPage(files) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 800 } });
  watch(page, { origin: server.origin, allow: ["data:"], onPageError: (e) => fail(`page error: ${e.message}`) });
  // No recording at start-up; its failed opening must be over before ours.
  await page.goto(server.url("/?recording=none"));
  await page.waitForFunction(() => document.getElementById("status").textContent === "none: cannot open");
  await page.setInputFiles("#file", files);
  await page.waitForFunction((n) => {
    const s = document.getElementById("status");
    return s.textContent.startsWith(n) && (s.textContent.endsWith("done") || s.classList.contains("error"));
  }, files.length > 1 ? "husky_bag" : "husky_bag1", { timeout: 120000 });
  const status = await page.textContent("#status");
  const topics = (await page.$$eval("#topics tbody tr", (trs) => trs.map((tr) => [...tr.cells].slice(0, 4).map((c) => c.textContent)))).sort();
  const summary = await page.textContent("#summary");
  return { page, status, topics, summary };
}

try {
  const files = readdirSync(folder).map((f) => `${folder}/${f}`);
  check(files.length === 4, `the bag folder holds three MCAP files and metadata.yaml (${files.length} files)`);
  const bag = await openInPage(files);
  console.log(`bag: status "${bag.status}"; ${bag.summary}`);
  check(bag.status.endsWith("done"), `the bag opens and replays (status "${bag.status}")`);
  const one = await openInPage([single]);
  check(JSON.stringify(bag.topics) === JSON.stringify(one.topics), `the bag's topics and counts are the single file's: ${JSON.stringify(bag.topics)} vs ${JSON.stringify(one.topics)}`);
  check(bag.topics.length > 0, "topics are listed");
  console.log(`screenshot: ${await screenshot(bag.page, "bag")}`);

  // Importing robot_localization's own parameter file shows what rovmap does
  // with it (rovmap check's report): its unused parameters named.
  const yaml = single.replace(/\.mcap$/, "_ekf.yaml");
  await bag.page.selectOption("#import-kind", "robot_localization");
  await bag.page.setInputFiles("#import-profile", yaml);
  // The message is in the set-up panel, where the file was imported.
  await bag.page.waitForFunction(() => document.querySelector("#setup > .notice")?.textContent.includes("robot_localization parameters"), null, { timeout: 60000 });
  const message = await bag.page.textContent("#setup > .notice");
  check(message.includes("ignored: `debug` is not used by rovmap"), `the import shows rovmap check's report: "${message.slice(0, 160)}…"`);
} finally {
  await close();
}
exit();
