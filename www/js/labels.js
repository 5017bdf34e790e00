// The ground-truth labels panel and the labels themselves (state.labels):
// litter items and ROV check points, added and moved on the overhead frame
// (overhead.js) or the map (map.js); undo/redo; the table; the class choice;
// their overhead pixels; the label files (JSON and CSV, read and written by
// rovmap-core through the view worker). What a change redraws besides
// the table is the entry's (app.js) `onLabelsChanged` listener.
import { state } from "./store.js";
import { $, download, loadPref, replaceAll, row, savePref, showMessage, stem } from "./ui.js";
import { call } from "./workers.js";
import { autosave } from "./autosave.js";
import { poseAt, stampOf } from "./timeline.js";

let afterChange = () => {};
/// `fn({evaluate})` runs after every change of the labels (or the selection),
/// once their overhead pixels are known; `evaluate`: the report is stale.
export function onLabelsChanged(fn) {
  afterChange = fn;
}

// ---------------------------------------------------------------- kinds and planes
/// Litter labels, and ROV check points (`kind: "rov"`, at instant `t`).
export const litter = () => state.labels.filter((l) => l.kind !== "rov");
export const checkpoints = () => state.labels.filter((l) => l.kind === "rov");
/// The plane a label lives on: litter on the labelling plane (the worker's
/// default), an ROV check point at the filtered base_link height then.
export const zOf = (l) => (l.kind === "rov" ? poseAt(l.t)?.state[3] ?? null : null);

// ---------------------------------------------------------------- undo and redo
/// The labels as an undo step.
export const labelsSnapshot = () => JSON.stringify([state.labels, state.nextLabel]);
const UNDO_STEPS = 200;
const UNDO_CHARS = 64e6; // with 100k labels a step is ~8 MB: keep a few, not 200
function snapshot() {
  state.undo.push(JSON.stringify([state.labels, state.nextLabel]));
  let chars = state.undo.reduce((n, step) => n + step.length, 0);
  while (state.undo.length > UNDO_STEPS || (state.undo.length > 1 && chars > UNDO_CHARS)) chars -= state.undo.shift().length;
  state.redo = [];
}
/// Back to an undo step. The selection stays on its label if that is still
/// there, else moves to the last label, so Delete acts on what is in view.
function restore(text) {
  [state.labels, state.nextLabel] = JSON.parse(text);
  if (!state.labels.some((l) => l.id === state.selected)) state.selected = state.labels.at(-1)?.id ?? null;
  labelsChanged();
}
export function undo() {
  if (!state.undo.length) return;
  state.redo.push(JSON.stringify([state.labels, state.nextLabel]));
  restore(state.undo.pop());
}
export function redo() {
  if (!state.redo.length) return;
  state.undo.push(JSON.stringify([state.labels, state.nextLabel]));
  restore(state.redo.pop());
}

// ---------------------------------------------------------------- changes
/// A fresh id: `prefix` ("L" litter, "R" check point) and a number past
/// state.nextLabel (so an id deleted this session is not given again) and
/// past every id of that prefix (an imported file may number L1, L3: the
/// next is L4, not a second L3). Suffixes too long to count exactly are left
/// out of the maximum; the id is still checked against every existing one.
function newLabelId(prefix) {
  const pattern = new RegExp(`^${prefix}(\\d{1,15})$`);
  const ids = new Set();
  let n = Number.isSafeInteger(state.nextLabel) && state.nextLabel > 0 ? state.nextLabel : 1;
  for (const l of state.labels) {
    const id = String(l.id);
    ids.add(id);
    const m = pattern.exec(id);
    if (m) n = Math.max(n, Number(m[1]) + 1);
  }
  while (ids.has(`${prefix}${n}`)) n++;
  state.nextLabel = n + 1;
  return `${prefix}${n}`;
}
/// A new label at floor point (x, y): the kind and class the panel has chosen.
export function addLabel(x, y) {
  snapshot();
  const rov = $("label-kind").value === "rov";
  const label = rov
    ? { id: newLabelId("R"), kind: "rov", t: state.overhead?.stamp ?? stampOf(state.t), x, y }
    : { id: newLabelId("L"), class: $("label-class").value || state.classNames[0], x, y };
  state.labels.push(label);
  state.selected = label.id;
  labelsChanged();
}
/// Deletes `label` (the object: an imported file may repeat an id, and only
/// the one row's label goes).
export function deleteLabel(label) {
  snapshot();
  state.labels = state.labels.filter((l) => l !== label);
  if (state.selected === label.id) state.selected = null;
  labelsChanged();
}
/// The selected label (the first with the selected id), or undefined.
export const selectedLabel = () => state.labels.find((l) => l.id === state.selected);
/// Selects the label `by` places after the selected one (wrapping round).
export function cycleSelection(by) {
  if (!state.labels.length) return showMessage("no labels yet: turn on labelling mode (L) and click on the overhead frame or the map", "info", "labels-panel");
  const at = state.labels.findIndex((l) => l.id === state.selected);
  const next = at < 0 ? (by > 0 ? 0 : state.labels.length - 1) : (at + by + state.labels.length) % state.labels.length;
  state.selected = state.labels[next].id;
  labelsChanged({ evaluate: false });
}
/// Delete with a label selected deletes it; without, says how to select one.
export function deleteSelected() {
  const label = selectedLabel();
  if (label) deleteLabel(label);
  else showMessage("no label is selected: click one (on a frame, the map or its id in the table), or press [ or ]", "info", "labels-panel");
}
/// A click on a frame or the map outside labelling mode: how to label.
export function labellingHint(panel) {
  showMessage("labelling mode is off: press L (or tick \"labelling mode\" in the labels panel) to add labels by clicking; drag pans, the wheel zooms", "info", panel);
}
export function setLabels(labels) {
  snapshot();
  state.labels = labels;
  state.nextLabel = 1; // newLabelId goes past the ids these labels have
  state.selected = null;
  labelsChanged();
}
/// A drag of a label ended: one undo step back to `before` (labelsSnapshot()).
export function commitDrag(before) {
  state.undo.push(before);
  state.redo = [];
  labelsChanged();
}
export async function labelsChanged({ evaluate = true } = {}) {
  renderLabels();
  autosave();
  await updateLabelPixels();
  afterChange({ evaluate });
}
/// The table shows this many labels at most (100k rows of selects would
/// take the page seconds to lay out), then a line with how many more.
const TABLE_ROWS = 500;
export function renderLabels() {
  const shown = state.labels.slice(0, TABLE_ROWS).map(labelRow);
  const more = state.labels.length - shown.length;
  if (more > 0) {
    const tr = row([`… and ${more} more (export to see them all)`]);
    tr.cells[0].colSpan = 5;
    shown.push(tr);
  }
  replaceAll($("labels").querySelector("tbody"), shown);
  $("labels-panel").dataset.count = String(state.labels.length);
  $("labels").querySelector("tr.selected")?.scrollIntoView({ block: "nearest" });
}
/// A label's row: id, class (or instant), x, y, delete.
function labelRow(l) {
  if (l.kind === "rov") {
    const del = document.createElement("button");
    del.textContent = "delete";
    del.addEventListener("click", () => deleteLabel(l));
    const tr = row([l.id, `ROV at ${(l.t - (state.info?.start ?? 0)).toFixed(2)} s`, l.x.toFixed(4), l.y.toFixed(4), del], [2, 3]);
    if (l.id === state.selected) tr.className = "selected";
    selectOnClick(tr, l);
    return tr;
  }
  const select = document.createElement("select");
  const classes = state.classNames.includes(l.class) || !l.class ? state.classNames : [...state.classNames, l.class];
  select.append(...classes.map((c) => new Option(c, c)));
  select.value = l.class ?? "";
  select.addEventListener("change", () => { snapshot(); l.class = select.value; labelsChanged(); });
  const del = document.createElement("button");
  del.textContent = "delete";
  del.addEventListener("click", () => deleteLabel(l));
  const tr = row([l.id, select, l.x.toFixed(4), l.y.toFixed(4), del], [2, 3]);
  if (l.id === state.selected) tr.className = "selected";
  selectOnClick(tr, l);
  return tr;
}
/// A click on a row (not on its class or delete) selects its label: it is
/// then ringed on the frame and the map, and its pair marked in the RMSE panel.
function selectOnClick(tr, l) {
  tr.addEventListener("click", (e) => {
    if (e.target.closest("select, button")) return;
    state.selected = l.id;
    labelsChanged({ evaluate: false });
  });
}
/// Each label's pixel on the overhead frame on screen (state.labelPixels).
export async function updateLabelPixels() {
  const o = state.overhead;
  if (!o || !state.info) return (state.labelPixels = []);
  state.labelPixels = await call("pixelsFromFloor", [state.labels.map((l) => [l.x, l.y, zOf(l)]), o.width, o.height]);
}
/// The class choice: the detector's classes (state.classNames), keys 1-9.
export function fillClassSelect() {
  const select = $("label-class");
  const keep = select.value;
  select.replaceChildren(...state.classNames.map((c, i) => new Option(`${i + 1} ${c}`, c)));
  if (state.classNames.includes(keep)) select.value = keep;
}

// ---------------------------------------------------------------- label files
// The file formats are rovmap-core's (one parser, one writer: the CLI's
// `--truth` files are the same); here the page's labels are only converted.

/// The labels as rovmap-core's `Labels`: {litter, rov_checkpoints}.
function labelsFile() {
  return {
    litter: litter().map(({ id, class: c, x, y }) => ({ id, class: c ?? null, x, y })),
    rov_checkpoints: checkpoints().map(({ id, t, x, y }) => ({ id, stamp_secs: t, x, y })),
  };
}
/// The labels file as `format` ("json": litter and check points; "csv": litter).
export const writeLabelsFile = (format) => call("writeLabels", [labelsFile(), format]);
/// A labels file (any form rovmap-core reads) as the page's labels.
export async function readLabelsFile(text, name) {
  let file;
  try {
    file = await call("parseLabels", [text]);
  } catch (e) {
    throw new Error(`${name}: ${e.message}`);
  }
  return file.litter.map(({ id, class: c, x, y }) => ({ id, class: c ?? null, x, y }))
    .concat(file.rov_checkpoints.map(({ id, stamp_secs, x, y }) => ({ id, kind: "rov", t: stamp_secs, x, y })));
}

// ---------------------------------------------------------------- the panel's buttons
export function installLabels() {
  // Labelling mode is remembered in this browser (a reload keeps it).
  const mode = $("label-mode");
  mode.checked = loadPref("labelMode", false);
  mode.addEventListener("change", () => savePref("labelMode", mode.checked));
  $("undo").addEventListener("click", undo);
  $("redo").addEventListener("click", redo);
  $("clear-labels").addEventListener("click", () => setLabels([]));
  $("use-recorded").addEventListener("click", async () => {
    if (!state.info) return;
    const truth = await call("recordedTruth");
    if (!truth) return showMessage("this recording has no litter ground truth in its metadata", "warning", "labels-panel");
    setLabels(truth.map((g) => ({ id: String(g.id), class: g.class ?? null, x: g.x, y: g.y })));
  });
  $("labels-json").addEventListener("click", async () => download(`${stem()}_labels.json`, await writeLabelsFile("json"), "application/json"));
  $("labels-csv").addEventListener("click", async () => download(`${stem()}_labels.csv`, await writeLabelsFile("csv"), "text/csv"));
  $("import-labels").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    e.target.value = "";
    if (!file) return;
    try {
      setLabels(await readLabelsFile(await file.text(), file.name));
      showMessage(null, "error", "labels-panel");
    } catch (err) {
      showMessage(`labels not imported: ${err.message}; your labels are unchanged`, "error", "labels-panel");
    }
  });
}

/// The ground-truth labels panel (js/panels.js's contract): its table is
/// redrawn when the labels change.
export const panel = { id: "labels-panel", install: installLabels };
