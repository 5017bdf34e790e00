// One robot_localization configuration for a robot recorded under a
// namespace, as ROS runs a node with `__ns:=/coug1`: robot_localization's own
// Husky recording with every topic but /tf_static pushed under /coug1
// (rewritten here by @mcap/core, not by rovmap) and its parameter file with
// relative input topics. In the page, `?ns=/coug1` replays it to the CLI's
// final pose on the original recording; without it, the error says where the
// topics were recorded and how to run the node there.
//   node tests/browser/namespace.mjs HUSKY.mcap HUSKY_ekf.yaml X Y Z
// (X Y Z: `rovmap ekf --config HUSKY_ekf.yaml HUSKY.mcap`'s final position.)
import { readFileSync, rmSync, writeFileSync } from "node:fs";
import { McapStreamReader, McapWriter, TempBuffer } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";
import { checkFinalPosition, root, screenshot, start, verdict, waitDone, watch } from "./harness.mjs";

const [recording, parameters, ...finalArgs] = process.argv.slice(2);
const want = finalArgs.map(Number);
const NAMESPACE = "/coug1";
const { fail, check, exit } = verdict();

/// The recording with its topics under `namespace` (/tf_static stays global).
async function pushedUnder(bytes, namespace) {
  await zstd.isLoaded;
  const reader = new McapStreamReader({ decompressHandlers: { zstd: (data, size) => zstd.decompress(data, Number(size)) } });
  reader.append(bytes);
  const out = new TempBuffer();
  const writer = new McapWriter({ writable: out });
  await writer.start({ profile: "ros2", library: "namespace.mjs (@mcap/core)" });
  const schemas = new Map(), channels = new Map();
  const moved = new Set();
  for (let record; (record = reader.nextRecord()); ) {
    if (record.type === "Schema") {
      schemas.set(record.id, await writer.registerSchema({ name: record.name, encoding: record.encoding, data: record.data }));
    } else if (record.type === "Channel") {
      const topic = record.topic === "/tf_static" ? record.topic : `${namespace}${record.topic}`;
      if (topic !== record.topic) moved.add(topic);
      channels.set(record.id, await writer.registerChannel({ topic, schemaId: schemas.get(record.schemaId), messageEncoding: record.messageEncoding, metadata: record.metadata }));
    } else if (record.type === "Message") {
      await writer.addMessage({ ...record, channelId: channels.get(record.channelId) });
    }
  }
  await writer.end();
  return { bytes: out.get(), moved: [...moved] };
}

const served = `${root}www/data/namespace_husky.mcap`;
const servedParameters = `${root}www/data/namespace_husky_ekf.yaml`;
const { bytes, moved } = await pushedUnder(readFileSync(recording), NAMESPACE);
writeFileSync(served, bytes);
// The inputs written relative (`imu/data`), as a configuration meant for any namespace is.
const relative = readFileSync(parameters, "utf8").replace(/^(\s*(?:odom|imu|pose|twist)\d+:\s*)\//gm, "$1");
check(relative !== readFileSync(parameters, "utf8"), "the parameter file's input topics are made relative");
writeFileSync(servedParameters, relative);
console.log(`recording rewritten by @mcap/core: ${moved.join(", ")}`);

const { server, browser, close } = await start();
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 800 } });
  watch(page, { origin: server.origin, onPageError: (e) => fail(`page error: ${e.message}`) });
  const query = "url=data/namespace_husky.mcap&params=data/namespace_husky_ekf.yaml";

  // Without the namespace: the inputs are not found, and the page says where they are.
  await page.goto(server.url(`/?${query}`));
  await page.waitForFunction(() => /done|failed/.test(document.getElementById("status").textContent), null, { timeout: 120000 });
  const status = await page.textContent("#status");
  const said = await page.$$eval(".notice", (ns) => ns.filter((n) => !n.hidden).map((n) => n.textContent).join(" "));
  check(status.endsWith("EKF failed") && said.includes(`recorded under namespace \`${NAMESPACE}\``) && said.includes(`--ns ${NAMESPACE}`),
    `without the namespace the EKF fails and says where the inputs were recorded: "${status}", "${said.slice(0, 240)}…"`);
  await screenshot(page, "namespace-missing");

  // With ?ns=: the node runs in /coug1, as the CLI's `--ns /coug1` would, and ends where the original did.
  await page.goto(server.url(`/?${query}&ns=${encodeURIComponent(NAMESPACE)}`));
  await waitDone(page, check, `the EKF in ${NAMESPACE}`, 120000);
  await checkFinalPosition(page, want, `the Husky recording under ${NAMESPACE}, ?ns=${NAMESPACE}`, check);
  console.log(`screenshot: ${await screenshot(page, "namespace")}`);
} catch (e) {
  fail(e.stack ?? String(e));
} finally {
  await close();
  rmSync(served, { force: true });
  rmSync(servedParameters, { force: true });
}
exit();
