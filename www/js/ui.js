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
/// A message where the user will see it: `near` names the panel (its
/// section's id) where they acted, and the message shows there, scrolled
/// into view; without it, in the top bar (always in view). `text` null
/// clears that place's message. Each message can be dismissed; `kind` is
/// "error", "warning" or "info". `source` tags what the message is about
/// (`"replay"`: one replay's warnings, stale at the next: `clearMessages`);
/// `append` adds it under the place's message instead of replacing it;
/// `detail`, the whole of what `text` abridges, is its tooltip.
export function showMessage(text, kind = "error", near = null, { source = "", append = false, detail = "" } = {}) {
  const m = noticeFor(near);
  // Appended: a line under what the place shows (an error stays an error).
  const earlier = append && !m.hidden ? m.querySelector(":scope > .text")?.textContent : null;
  const shownKind = earlier && m.dataset.kind === "error" ? "error" : kind;
  m.hidden = !text;
  m.className = `notice ${shownKind}`;
  m.dataset.kind = shownKind;
  if (!earlier) m.dataset.source = source;
  const span = document.createElement("span");
  span.className = "text";
  span.textContent = earlier ? `${earlier}\n${text}` : text ?? "";
  if (detail) span.title = detail;
  const dismiss = document.createElement("button");
  dismiss.className = "dismiss";
  dismiss.title = "dismiss";
  dismiss.setAttribute("aria-label", "dismiss");
  dismiss.textContent = "×";
  dismiss.addEventListener("click", () => (m.hidden = true));
  m.replaceChildren(span, dismiss);
  if (text && near) m.scrollIntoView({ block: "nearest" });
}
/// Hides every message tagged `source` (a new replay: the last one's warnings go).
export function clearMessages(source) {
  for (const m of document.querySelectorAll(".notice")) if (m.dataset.source === source) m.hidden = true;
}
/// After an action succeeds, its errors are stale: every error message
/// (page-wide and in panels) goes; warnings and hints stay until dismissed.
export function clearErrors() {
  for (const m of document.querySelectorAll(".notice")) if (m.dataset.kind === "error") m.hidden = true;
}
/// The message element of panel `near` (made on first use, under its
/// heading), or the top bar's.
function noticeFor(near) {
  const panel = near && $(near);
  if (!panel) return $("message");
  let m = panel.querySelector(":scope > .notice");
  if (!m) {
    m = document.createElement("div");
    m.setAttribute("role", "alert");
    panel.querySelector(":scope > h2").after(m);
  }
  return m;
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

// ---------------------------------------------------------------- preferences
// The page's own settings (layout, layers, labelling mode, plot choices),
// kept in this browser for every recording; a recording's labels and
// profile are autosave.js's.
export function loadPref(name, fallback) {
  try {
    const text = localStorage.getItem(`rovmap.${name}`);
    return text === null ? fallback : JSON.parse(text);
  } catch {
    return fallback;
  }
}
export function savePref(name, value) {
  try {
    localStorage.setItem(`rovmap.${name}`, JSON.stringify(value));
  } catch {
    // storage full or disabled: the setting lasts this visit only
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
/// The round step (1, 2 or 5 times a power of ten) at or above `raw`: the
/// spacing of the timeline's ticks and of the map's grid.
export function roundStep(raw) {
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 5, 10].map((m) => m * p).find((s) => s >= raw);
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
/// A pointer event's position in the canvas's own pixels (before any zoom:
/// zoom.js turns these into content pixels).
export function canvasPoint(canvas, e) {
  const r = canvas.getBoundingClientRect();
  return [((e.clientX - r.left) / r.width) * canvas.width, ((e.clientY - r.top) / r.height) * canvas.height];
}
export function fitCanvas(canvas, w, h) {
  if (canvas.width !== w || canvas.height !== h) [canvas.width, canvas.height] = [w, h];
  fitBox(canvas);
}
/// A frame's canvas shown as large as its panel's view allows, at its own
/// aspect ratio (so a pointer's position maps to one pixel, see canvasPoint).
export function fitBox(canvas) {
  const view = canvas.parentElement;
  if (!view?.classList.contains("view")) return;
  const [w, h] = [view.clientWidth, view.clientHeight];
  if (!w || !h) return;
  const f = Math.min(w / canvas.width, h / canvas.height);
  canvas.style.width = `${Math.floor(canvas.width * f)}px`;
  canvas.style.height = `${Math.floor(canvas.height * f)}px`;
}
