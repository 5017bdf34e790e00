// A results MCAP (`rovmap process --mcap`, or the page's export) read by
// other people's code, as Foxglove would: the file by @mcap/core's indexed
// reader, every Foxglove JSON message validated against @foxglove/schemas'
// JSON schemas (ajv), every ROS 2 message decoded by
// @foxglove/rosmsg2-serialization, the metadata parsed, and every topic a
// layout names present.
//   node tests/browser/results_mcap.mjs RESULTS.mcap [LAYOUT.json] [REPORT.json]
// As a module: validateResultsMcap(bytes, { layout, report }) -> { problems, summary }.
import { readFileSync } from "node:fs";
import { McapIndexedReader } from "@mcap/core";
import schemas from "@foxglove/schemas/jsonschema.js";
import { parse as parseMsgDef } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import Ajv from "ajv";

/// The topics every results file has (with a replay that has them).
export const RESULT_TOPICS = ["/rovmap/odometry/filtered", "/rovmap/odometry/smoothed", "/rovmap/overhead/annotations",
  "/rovmap/rov_camera/annotations", "/rovmap/map/live", "/rovmap/map/final", "/rovmap/ground_truth", "/rovmap/trajectories"];

function readable(bytes) {
  return {
    size: async () => BigInt(bytes.byteLength),
    read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
  };
}

/// Topics a Foxglove layout refers to: image and annotation topics, 3D topics, plot paths.
function layoutTopics(layout) {
  const topics = new Set();
  for (const config of Object.values(layout.configById ?? {})) {
    if (config.imageMode?.imageTopic) topics.add(config.imageMode.imageTopic);
    for (const t of Object.keys(config.imageMode?.annotations ?? {})) topics.add(t);
    for (const t of Object.keys(config.topics ?? {})) topics.add(t);
    for (const p of config.paths ?? []) topics.add(p.value.split(".")[0]);
  }
  return topics;
}

export async function validateResultsMcap(bytes, { layout, report } = {}) {
  const problems = [];
  const reader = await McapIndexedReader.Initialize({ readable: readable(bytes) });
  const ajv = new Ajv({ strict: false, allErrors: false });
  const validators = new Map();
  const decoders = new Map();
  const counts = new Map();
  const topicOf = new Map();
  for (const [id, channel] of reader.channelsById) {
    topicOf.set(id, channel.topic);
    const schema = reader.schemasById.get(channel.schemaId);
    if (channel.messageEncoding === "json" && schema?.name.startsWith("foxglove.")) {
      const definition = schemas[schema.name.slice("foxglove.".length)];
      if (!definition) problems.push(`${channel.topic}: no Foxglove schema named ${schema.name}`);
      else validators.set(id, ajv.compile(definition));
    } else if (channel.messageEncoding === "cdr" && channel.topic.startsWith("/rovmap/") || channel.topic === "/tf" && schema?.encoding === "ros2msg") {
      decoders.set(id, new MessageReader(parseMsgDef(new TextDecoder().decode(schema.data), { ros2: true })));
    }
  }
  const textDecoder = new TextDecoder();
  const firstOdometry = {};
  for await (const message of reader.readMessages()) {
    const topic = topicOf.get(message.channelId);
    counts.set(topic, (counts.get(topic) ?? 0) + 1);
    const validate = validators.get(message.channelId);
    if (validate) {
      let value;
      try { value = JSON.parse(textDecoder.decode(message.data)); } catch (e) { problems.push(`${topic}: not JSON: ${e.message}`); continue; }
      if (!validate(value) && problems.length < 20) {
        problems.push(`${topic} at ${message.logTime}: ${ajv.errorsText(validate.errors)}`);
      }
    }
    const decoder = decoders.get(message.channelId);
    if (decoder) {
      try {
        const value = decoder.readMessage(message.data);
        if (topic.startsWith("/rovmap/odometry/") && !firstOdometry[topic]) firstOdometry[topic] = value;
      } catch (e) {
        if (problems.length < 20) problems.push(`${topic}: CDR does not decode: ${e.message}`);
      }
    }
  }
  const metadata = new Map();
  for await (const record of reader.readMetadata()) metadata.set(record.name, record.metadata);
  let stated;
  try {
    stated = JSON.parse(metadata.get("rovmap.report")?.get("report.json"));
    JSON.parse(metadata.get("rovmap.labels")?.get("labels.json"));
    if (!metadata.get("rovmap.profile")?.get("profile.toml")?.includes("[frames]")) problems.push("rovmap.profile: no profile TOML");
  } catch (e) {
    problems.push(`metadata: ${e.message}`);
  }
  if (report && stated && JSON.stringify(stated.pose_rmse) !== JSON.stringify(report.pose_rmse)) {
    problems.push(`the report in the metadata is not the one written beside it: ${JSON.stringify(stated.pose_rmse)} vs ${JSON.stringify(report.pose_rmse)}`);
  }
  for (const t of RESULT_TOPICS) if (!counts.get(t)) problems.push(`no message on ${t}`);
  const filtered = firstOdometry["/rovmap/odometry/filtered"];
  if (filtered && (filtered.header.frame_id === "" || filtered.child_frame_id === "" || filtered.pose.covariance.length !== 36)) {
    problems.push(`odometry: frames or covariance missing: ${JSON.stringify(filtered).slice(0, 200)}`);
  }
  if (layout) {
    for (const t of layoutTopics(layout)) if (!counts.has(t)) problems.push(`the layout names ${t}, which the file lacks`);
  }
  const validated = [...validators.keys()].reduce((n, id) => n + (counts.get(topicOf.get(id)) ?? 0), 0);
  const decoded = [...decoders.keys()].reduce((n, id) => n + (counts.get(topicOf.get(id)) ?? 0), 0);
  const summary = `${reader.channelsById.size} channels, ${[...counts.values()].reduce((a, b) => a + b, 0)} messages; ` +
    `${validated} Foxglove JSON messages valid against @foxglove/schemas, ${decoded} ROS 2 messages decoded; metadata ${[...metadata.keys()].join(", ")}`;
  return { problems, summary, counts, stated };
}

if (import.meta.url === `file://${process.argv[1]}`) {
  const [file, layoutFile, reportFile] = process.argv.slice(2);
  const layout = layoutFile ? JSON.parse(readFileSync(layoutFile, "utf8")) : undefined;
  const report = reportFile ? JSON.parse(readFileSync(reportFile, "utf8")) : undefined;
  const { problems, summary } = await validateResultsMcap(new Uint8Array(readFileSync(file)), { layout, report });
  console.log(`${file}: ${summary}`);
  for (const p of problems) console.log(`FAIL ${p}`);
  console.log(problems.length ? `${problems.length} problems` : "ok: the results MCAP validates");
  process.exit(problems.length ? 1 : 0);
}
