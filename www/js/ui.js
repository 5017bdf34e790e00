// Small DOM helpers every panel uses, and the page's status line: the status
// text, the message banner (errors and warnings) and the progress bar.
import { state } from "./store.js";

export const $ = (id) => document.getElementById(id);
export const CLASS_COLOURS = ["#e67e22", "#16a085", "#8e44ad", "#7f8c8d", "#c0392b", "#2980b9"];

// ---------------------------------------------------------------- status line
export function setStatus(text, isError = false) {
  $("status").textContent = text;
  $("status").classList.toggle("error", isError);
}
export function showMessage(text, kind = "error") {
  const m = $("message");
  m.hidden = !text;
  m.textContent = text ?? "";
  m.className = kind;
}
/// A worker's progress message ({stage, done, total}), or null: done.
export function progress(p) {
  const bar = $("progress");
  bar.hidden = !p;
  if (p) {
    bar.max = p.total || 1;
    bar.value = p.done;
    setStatus(`${state.name}: ${p.stage} ${Math.round((100 * p.done) / (p.total || 1))}%`);
  }
}

// ---------------------------------------------------------------- DOM
/// A table row; `numeric` lists the cells aligned as numbers.
export function row(cells, numeric = []) {
  const tr = document.createElement("tr");
  cells.forEach((text, i) => {
    const td = document.createElement("td");
    if (text instanceof Node) td.append(text);
    else td.textContent = text;
    if (numeric.includes(i)) td.className = "n";
    tr.append(td);
  });
  return tr;
}
/// `parent`'s children replaced by `children` (any iterable), appended one by
/// one: `replaceChildren(...children)` passes each as an argument, and a data
/// array (labels, channels, pairs) of 100k items overflows the call stack.
export function replaceAll(parent, children) {
  const fragment = document.createDocumentFragment();
  for (const c of children) fragment.append(c);
  parent.replaceChildren(fragment);
}
/// [smallest, largest] of the finite numbers in `values` (any iterable), or
/// [Infinity, -Infinity] if there are none. A loop: `Math.min(...values)`
/// throws a RangeError on large arrays.
export function extent(values) {
  let lo = Infinity, hi = -Infinity;
  for (const v of values) {
    if (!Number.isFinite(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  return [lo, hi];
}
export function download(name, text, type = "text/plain") {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type }));
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
/// Export file names start with the recording's name.
export const stem = () => (state.name ?? "rovmap").replace(/\.mcap$/, "");

// ---------------------------------------------------------------- canvases
/// A pointer event's position in the canvas's own pixels.
export function canvasPoint(canvas, e) {
  const r = canvas.getBoundingClientRect();
  return [((e.clientX - r.left) / r.width) * canvas.width, ((e.clientY - r.top) / r.height) * canvas.height];
}
export function fitCanvas(canvas, w, h) {
  if (canvas.width !== w || canvas.height !== h) [canvas.width, canvas.height] = [w, h];
}
