// The recording and set-up panel: the recording's summary and topics, the
// workers' wasm memory, the role of each topic, the set-up the profile
// gives (cameras, refraction, mount), and the profile editor (apply, lab
// defaults, export, import). Applying is the entry's `applyProfile`
// (recording.js). Also fills state.hsv / state.opening from the set-up for
// the overhead panel's sliders.
import { state } from "./store.js";
import { $, download, replaceAll, row, showMessage, stem } from "./ui.js";
import { call, workers } from "./workers.js";

let hooks = { applyProfile: async () => {}, editProfile: async () => {}, setupShown: () => {} };

const ROLES = [
  ["overhead_image", "overhead camera"], ["overhead_camera_info", "overhead camera_info"], ["imu", "IMU"],
  ["pressure", "depth (pressure)"], ["rov_image", "ROV camera"], ["rov_camera_info", "ROV camera_info"],
  ["tilt", "camera tilt"], ["ground_truth", "ground-truth pose"],
];
/// The worker's `open` answer: the summary line, the topics, the recording's problems.
export function showInfo(opened) {
  const info = opened.info;
  const access = info.access.indexed ? "indexed" : `scanned: ${info.access.description}`;
  $("summary").textContent = `${state.name}: ${(info.size_bytes / 1e6).toFixed(1)} MB, ${info.duration_secs.toFixed(1)} s, ${info.message_count} messages, ${access}, ${opened.how}; opened in ${opened.openMs.toFixed(0)} ms`;
  $("summary").dataset.openMs = opened.openMs.toFixed(1);
  $("summary").dataset.start = String(info.start); // the time axes' zero (log time, s)
  const body = $("topics").querySelector("tbody");
  replaceAll(body, info.channels.map((c) => row([c.topic, c.type, c.encoding, c.count ?? "?", c.roles.join(", ") || "-"], [3])));
  const problems = [...info.warnings];
  if (!info.access.indexed) {
    problems.unshift(`${state.name}: ${info.access.description}`);
  }
  if (problems.length) showMessage(problems.join("; "), "warning");
}
/// state.setup: the role selects, the set-up line, the HSV sliders.
export function showSetup() {
  const s = state.setup;
  const topics = state.info.channels.map((c) => c.topic);
  $("roles").querySelector("tbody").replaceChildren(...ROLES.map(([key, label]) => {
    const select = document.createElement("select");
    select.dataset.role = key;
    replaceAll(select, [new Option("(none)", ""), ...topics.map((t) => new Option(t, t))]);
    select.value = s.roles[key] ?? "";
    select.addEventListener("change", async () => {
      await hooks.editProfile([{ key: `topics.${key}`, value: select.value || null }], { detector: key === "rov_image", near: "setup" });
    });
    return row([label, select]);
  }), namespaceRow(s));
  const cam = s.overhead_camera;
  $("setup-info").textContent = `overhead camera: ${cam ? `${cam.width}x${cam.height}, fx ${cam.fx.toFixed(1)}, ${cam.distortion.model ?? "plumb_bob"}` : "none"} (${s.overhead_camera_source}), at (${s.overhead_camera_position.map((v) => v.toFixed(3)).join(", ")}) m (${s.overhead_pose_source}); refraction ${s.refraction ? "on" : "off"}; ROV camera: ${s.rov_camera.width}x${s.rov_camera.height}, fx ${s.rov_camera.fx.toFixed(1)}, ${s.rov_camera.distortion.model ?? "plumb_bob"} (${s.rov_camera_source}), mount: ${s.rov_camera_mount_source}${s.warnings.length ? "; " + s.warnings.join("; ") : ""}`;
  hooks.setupShown();
}

/// The filter node's namespace (the profile's ekf_node.namespace, ROS's
/// __ns): one robot_localization configuration for /coug1 or /coug2.
function namespaceRow(s) {
  const input = document.createElement("input");
  input.type = "text";
  input.id = "filter-namespace";
  input.placeholder = "(the file's)";
  input.value = s.filter_node.namespace ?? "";
  input.title = `robot_localization's node runs as ${s.filter_node_name || "(unnamed)"} in ${s.filter_namespace}: its relative topics resolve there (ROS's __ns)`;
  input.addEventListener("change", async () => {
    await hooks.editProfile([{ key: "ekf_node.namespace", value: input.value.trim() || null }], { near: "setup" });
  });
  return row(["filter namespace", input]);
}

/// Shows the workers' wasm memory (the page's own heap is small), each as it
/// answers: the pipeline worker answers only between replays.
const memory = { pipeline: null, view: null };
export function showMemory() {
  // The pipeline and view workers, and the frame workers a split replay keeps.
  for (const which of Object.keys(workers)) {
    call("memory", [], undefined, which).then((bytes) => {
      memory[which] = bytes;
      for (const gone of Object.keys(memory)) if (!workers[gone]) delete memory[gone];
      const mb = (n) => (n === null ? "busy" : `${(n / 1048576).toFixed(0)} MiB`);
      const helpers = Object.keys(memory).filter((w) => w.startsWith("frames-"));
      const helperBytes = helpers.reduce((sum, w) => sum + (memory[w] ?? 0), 0);
      $("memory").textContent = `wasm memory: pipeline worker ${mb(memory.pipeline)}, view worker ${mb(memory.view)}` +
        (helpers.length ? `, ${helpers.length} frame worker(s) ${mb(helperBytes)}` : "");
      $("memory").dataset.bytes = String(Object.values(memory).reduce((sum, n) => sum + (n ?? 0), 0));
      $("memory").dataset.pipelineBytes = String(memory.pipeline ?? 0);
    }, () => {});
  }
}

/// The profile editor's buttons; `panelHooks.applyProfile(toml, {detector})`
/// sets a profile and replays, `panelHooks.editProfile([{key, value}], {detector})`
/// sets keys of the one in use (the roles, the filter's namespace);
/// `panelHooks.setupShown()` follows a new set-up (the other panels' settings).
export function installSetup(panelHooks) {
  hooks = panelHooks;
  $("profile-apply").addEventListener("click", () => state.info && hooks.applyProfile($("profile").value, { near: "setup" }));
  $("profile-reset").addEventListener("click", () => state.info && hooks.applyProfile(state.defaults, { near: "setup" }));
  $("profile-export").addEventListener("click", () => download(`${stem()}_profile.toml`, state.profile));
  $("import-profile").addEventListener("change", async (e) => {
    const files = [...e.target.files];
    e.target.value = "";
    if (!files.length || !state.info) return;
    const kind = $("import-kind").value;
    // robot_localization's configuration may come as a launch file and the
    // files it includes (<include>, <rosparam command="load">), picked together.
    const texts = await Promise.all(files.map(async (f) => [f.name, await f.text()]));
    const file = { name: files.map((f) => f.name).join(", ") };
    try {
      const toml = kind === "robot_localization"
        ? await call("importRobotLocalizationFiles", [state.profile, texts])
        : await call("importProfile", [state.profile, kind, texts[0][1]]);
      await hooks.applyProfile(toml, { near: "setup" });
      // What rovmap does with the file (rovmap check's report, the included
      // files from the profile), when it has something to say beyond what it uses.
      const report = await call("checkFile", kind === "robot_localization" ? [null, toml] : [texts[0][1]]);
      const said = report.lines.filter((l) => l.level !== "uses");
      if (said.length) {
        const tag = { ignored: "ignored", departure: "DEPARTS", warning: "warning", error: "ERROR" };
        // Under the replay's own warnings (the bindings of the file's inputs, say), not over them.
        showMessage(`${file.name} (${report.kind}): ${said.map((l) => `${tag[l.level]}: ${l.text}`).join("; ")}`, "warning", "setup", { append: true });
      }
    } catch (err) {
      showMessage(`${file.name}: ${err.message}; the profile is unchanged`, "error", "setup");
    }
  });
}
