// A `ros2 bag record` folder opened in the page as a user would: its three
// split MCAP files and metadata.yaml picked together in the file dialog. The
// page shows one recording whose topics and counts are the single file's.
// Then ROS 1 bags: robot_localization's own, unchanged, and the same
// messages split in three bags (NAME_0.bag, ...; none, bz2, lz4).
//   node tests/browser/bag.mjs BAG_FOLDER SINGLE.mcap ROS1_FOLDER SINGLE.bag
// (BAG_FOLDER, ROS1_FOLDER: the Husky recording cut in thirds by tests/cli.rs,
// under target/tmp/.)
import { readdirSync } from "node:fs";
import { screenshot, start, verdict, watch } from "./harness.mjs";

const [folder, single, ros1Folder, ros1Single] = process.argv.slice(2);
const { fail, check, exit } = verdict();
const { server, browser, close } = await start();

/// Opens `files` (recording `name`) through the page's file dialog; the topics table and status.
async function openInPage(files, name) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 800 } });
  watch(page, { origin: server.origin, allow: ["data:"], onPageError: (e) => fail(`page error: ${e.message}`) });
  // No recording at start-up; its failed opening must be over before ours.
  await page.goto(server.url("/?recording=none"));
  await page.waitForFunction(() => document.getElementById("status").textContent === "none: cannot open");
  await page.setInputFiles("#file", files);
  await page.waitForFunction((n) => {
    const s = document.getElementById("status");
    return s.textContent.startsWith(n) && (s.textContent.endsWith("done") || s.classList.contains("error"));
  }, name, { timeout: 120000 });
  const status = await page.textContent("#status");
  const topics = (await page.$$eval("#topics tbody tr", (trs) => trs.map((tr) => [...tr.cells].slice(0, 4).map((c) => c.textContent)))).sort();
  const summary = await page.textContent("#summary");
  return { page, status, topics, summary };
}

try {
  const files = readdirSync(folder).map((f) => `${folder}/${f}`);
  check(files.length === 4, `the bag folder holds three MCAP files and metadata.yaml (${files.length} files)`);
  const bag = await openInPage(files, "husky_bag");
  console.log(`bag: status "${bag.status}"; ${bag.summary}`);
  check(bag.status.endsWith("done"), `the bag opens and replays (status "${bag.status}")`);
  const one = await openInPage([single], "husky_bag1");
  check(JSON.stringify(bag.topics) === JSON.stringify(one.topics), `the bag's topics and counts are the single file's: ${JSON.stringify(bag.topics)} vs ${JSON.stringify(one.topics)}`);
  check(bag.topics.length > 0, "topics are listed");
  console.log(`screenshot: ${await screenshot(bag.page, "bag")}`);

  // ROS 1: the bag as upstream ships it, and split in three.
  const ros1 = await openInPage([ros1Single], "husky_bag1.bag");
  console.log(`ROS 1 bag: status "${ros1.status}"; ${ros1.summary}`);
  check(ros1.status.endsWith("done"), `the ROS 1 bag opens and replays (status "${ros1.status}")`);
  const counts = (t) => Object.fromEntries(t.filter((r) => r[0] !== "/tf_static").map((r) => [r[0], r[3]]));
  check(JSON.stringify(counts(ros1.topics)) === JSON.stringify(counts(one.topics)), `the ROS 1 bag's topics and counts are its MCAP conversion's: ${JSON.stringify(counts(ros1.topics))} vs ${JSON.stringify(counts(one.topics))}`);
  check(ros1.topics.some((r) => r[1] === "sensor_msgs/Imu" && r[2].includes("ros1")), `its types and encodings are ROS 1's: ${JSON.stringify(ros1.topics[0])}`);
  console.log(`screenshot: ${await screenshot(ros1.page, "bag-ros1")}`);
  const splitFiles = readdirSync(ros1Folder).map((f) => `${ros1Folder}/${f}`);
  const split = await openInPage(splitFiles, "husky_split");
  check(JSON.stringify(split.topics) === JSON.stringify(ros1.topics), `the three split ROS 1 bags are one recording, the single bag's: ${JSON.stringify(split.topics)}`);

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
