// The workbench's layout: the top bar's height (--top-h, so the grid fills
// the window below it), the splitters between the grid's columns and rows,
// a maximise button on every panel (Escape restores), and all of it
// remembered in this browser.
import { $, fitBox, loadPref, savePref } from "./ui.js";

const DEFAULT = { c1: 1.3, c2: 1, c3: 1, r1: 1, r2: 1, maximised: null };
let layout = { ...DEFAULT };
let onResize = () => {};

/// Sets the layout up; `resized()` runs after any panel changed size.
export function installLayout(resized) {
  onResize = resized;
  layout = { ...DEFAULT, ...loadPref("layout", {}) };
  const top = $("top");
  new ResizeObserver(() => {
    document.documentElement.style.setProperty("--top-h", `${top.offsetHeight}px`);
    placeSplitters();
  }).observe(top);
  for (const panel of document.querySelectorAll("#workbench > .panel")) {
    const button = document.createElement("button");
    button.className = "maximise";
    button.title = "maximise this panel (Escape: back)";
    button.textContent = "⤢";
    button.addEventListener("click", () => maximise(layout.maximised === panel.id ? null : panel.id));
    panel.querySelector(":scope > h2").append(button);
  }
  for (const [kind, key] of [["col", "c1"], ["col", "c2"], ["row", "r1"]]) {
    const bar = document.createElement("div");
    bar.className = `splitter ${kind}`;
    bar.dataset.key = key;
    bar.addEventListener("pointerdown", (e) => drag(e, bar, kind, key));
    $("workbench").append(bar);
  }
  new ResizeObserver(() => placeSplitters()).observe($("workbench"));
  // The frames follow their views' sizes; the map and the plots redraw at theirs.
  const views = new ResizeObserver((entries) => {
    for (const e of entries) for (const c of e.target.querySelectorAll("canvas")) fitBox(c);
    onResize();
  });
  for (const view of document.querySelectorAll("#workbench .view")) views.observe(view);
  $("layout-reset").addEventListener("click", () => {
    layout = { ...DEFAULT };
    apply();
  });
  document.addEventListener("keydown", (e) => {
    if (e.key === "Escape" && layout.maximised) maximise(null);
  });
  apply();
}

function maximise(id) {
  layout.maximised = id;
  apply();
}
function apply() {
  const w = $("workbench").style;
  for (const k of ["c1", "c2", "c3", "r1", "r2"]) w.setProperty(`--${k}`, `${layout[k]}fr`);
  for (const panel of document.querySelectorAll("#workbench > .panel")) {
    panel.classList.toggle("maximised", panel.id === layout.maximised);
    const b = panel.querySelector(".maximise");
    b.textContent = panel.id === layout.maximised ? "⤡" : "⤢";
  }
  savePref("layout", layout);
  placeSplitters();
  requestAnimationFrame(() => onResize());
}
/// Each splitter sits on the gap between two tracks of the grid.
function placeSplitters() {
  const grid = $("workbench");
  const panels = [...grid.querySelectorAll(":scope > .panel")];
  if (panels.length < 6) return;
  const g = grid.getBoundingClientRect();
  const [a, b] = [panels[0], panels[1]].map((p) => p.getBoundingClientRect());
  for (const bar of grid.querySelectorAll(".splitter")) {
    const s = bar.style;
    if (bar.dataset.key === "c1") Object.assign(s, { left: `${a.right - g.left}px`, top: "0", height: "100%" });
    if (bar.dataset.key === "c2") Object.assign(s, { left: `${b.right - g.left}px`, top: "0", height: "100%" });
    if (bar.dataset.key === "r1") Object.assign(s, { top: `${a.bottom - g.top}px`, left: "0", width: "100%" });
  }
}
/// Dragging a splitter moves the boundary: the two tracks beside it share
/// their space in a new proportion.
function drag(e, bar, kind, key) {
  e.preventDefault();
  bar.setPointerCapture(e.pointerId);
  const grid = $("workbench");
  const panels = [...grid.querySelectorAll(":scope > .panel")];
  const [first, second] = kind === "row" ? [panels[0], panels[3]] : key === "c1" ? [panels[0], panels[1]] : [panels[1], panels[2]];
  const next = { c1: "c2", c2: "c3", r1: "r2" }[key];
  const r0 = first.getBoundingClientRect(), r1 = second.getBoundingClientRect();
  const [start, end] = kind === "row" ? [r0.top, r1.bottom] : [r0.left, r1.right];
  const total = layout[key] + layout[next];
  const move = (m) => {
    const at = kind === "row" ? m.clientY : m.clientX;
    const f = Math.min(Math.max((at - start) / (end - start), 0.15), 0.85);
    layout[key] = total * f;
    layout[next] = total * (1 - f);
    apply();
  };
  const up = () => {
    bar.removeEventListener("pointermove", move);
    bar.removeEventListener("pointerup", up);
  };
  bar.addEventListener("pointermove", move);
  bar.addEventListener("pointerup", up);
}
