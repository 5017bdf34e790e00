// The ground-truth labels panel and the labels themselves (state.labels):
// litter items and ROV check points, added and moved on the overhead frame
// (overhead.js) or the map (map.js); undo/redo; the table; the class choice;
// their overhead pixels; the label files (JSON and CSV, read and written by
// rovmap-core through the view worker). What a change redraws besides
// the table is the entry's (app.js) `onLabelsChanged` listener.
import { state } from "./store.js";
import { $, download, row, showMessage, stem } from "./ui.js";
import { call } from "./workers.js";
import { autosave } from "./autosave.js";
import { poseAt } from "./timeline.js";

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
function snapshot() {
  state.undo.push(JSON.stringify([state.labels, state.nextLabel]));
  if (state.undo.length > 200) state.undo.shift();
  state.redo = [];
}
function restore(text) {
  [state.labels, state.nextLabel] = JSON.parse(text);
  state.selected = null;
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
/// A new label at floor point (x, y): the kind and class the panel has chosen.
export function addLabel(x, y) {
  snapshot();
  const rov = $("label-kind").value === "rov";
  const label = rov
    ? { id: `R${state.nextLabel++}`, kind: "rov", t: state.overhead?.stamp ?? state.t, x, y }
    : { id: `L${state.nextLabel++}`, class: $("label-class").value || state.classNames[0], x, y };
  state.labels.push(label);
  state.selected = label.id;
  labelsChanged();
}
export function deleteLabel(id) {
  snapshot();
  state.labels = state.labels.filter((l) => l.id !== id);
  if (state.selected === id) state.selected = null;
  labelsChanged();
}
export function setLabels(labels) {
  snapshot();
  state.labels = labels;
  state.nextLabel = labels.length + 1;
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
export function renderLabels() {
  $("labels").querySelector("tbody").replaceChildren(...state.labels.map((l) => {
    if (l.kind === "rov") {
      const del = document.createElement("button");
      del.textContent = "delete";
      del.addEventListener("click", () => deleteLabel(l.id));
      const tr = row([l.id, `ROV at ${(l.t - (state.info?.start ?? 0)).toFixed(2)} s`, l.x.toFixed(4), l.y.toFixed(4), del], [2, 3]);
      if (l.id === state.selected) tr.className = "selected";
      return tr;
    }
    const select = document.createElement("select");
    const classes = state.classNames.includes(l.class) || !l.class ? state.classNames : [...state.classNames, l.class];
    select.append(...classes.map((c) => new Option(c, c)));
    select.value = l.class ?? "";
    select.addEventListener("change", () => { snapshot(); l.class = select.value; labelsChanged(); });
    const del = document.createElement("button");
    del.textContent = "delete";
    del.addEventListener("click", () => deleteLabel(l.id));
    const tr = row([l.id, select, l.x.toFixed(4), l.y.toFixed(4), del], [2, 3]);
    if (l.id === state.selected) tr.className = "selected";
    tr.addEventListener("click", (e) => { if (e.target === tr.cells[0]) { state.selected = l.id; labelsChanged({ evaluate: false }); } });
    return tr;
  }));
  $("labels-panel").dataset.count = String(state.labels.length);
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
  $("undo").addEventListener("click", undo);
  $("redo").addEventListener("click", redo);
  $("clear-labels").addEventListener("click", () => setLabels([]));
  $("use-recorded").addEventListener("click", async () => {
    if (!state.info) return;
    const truth = await call("recordedTruth");
    if (!truth) return showMessage("this recording has no litter ground truth in its metadata", "warning");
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
      showMessage(null);
    } catch (err) {
      showMessage(`labels not imported: ${err.message}; your labels are unchanged`);
    }
  });
}
