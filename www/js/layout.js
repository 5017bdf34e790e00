// The workbench's layout: its panels in the order of js/panels.js's list, in
// three columns and as many rows as they need; the top bar's height
// (--top-h, so the grid fills the window below it), the splitters between
// the grid's columns and rows, a maximise button on every panel (Escape
// restores), and all of it remembered in this browser.
import { $, fitBox, loadPref, savePref } from "./ui.js";

const COLUMNS = 3;
// Track sizes (fr) by key: columns c1..c3, rows r1..rN; the panel maximised.
const DEFAULT = { c1: 1.3, c2: 1, c3: 1, maximised: null };
let layout = { ...DEFAULT };
let panels = []; // the panels' sections, in grid order
let rows = 1;
let onResize = () => {};

/// Sets the layout up for the panels `ids` (in grid order); `resized()` runs
/// after any panel changed size.
export function installLayout(ids, resized) {
  onResize = resized;
  layout = { ...DEFAULT, ...loadPref("layout", {}) };
  const grid = $("workbench");
  // The list orders the grid: each section goes where the list puts it.
  panels = ids.map((id) => $(id));
  for (const panel of panels) grid.append(panel);
  rows = Math.ceil(panels.length / COLUMNS);
  const top = $("top");
  new ResizeObserver(() => {
    document.documentElement.style.setProperty("--top-h", `${top.offsetHeight}px`);
    placeSplitters();
  }).observe(top);
  for (const panel of panels) {
    const button = document.createElement("button");
    button.className = "maximise";
    button.title = "maximise this panel (Escape: back)";
    button.textContent = "⤢";
    button.addEventListener("click", () => maximise(layout.maximised === panel.id ? null : panel.id));
    panel.querySelector(":scope > h2").append(button);
  }
  const splitters = [
    ...Array.from({ length: COLUMNS - 1 }, (_, i) => ["col", i + 1]),
    ...Array.from({ length: rows - 1 }, (_, i) => ["row", i + 1]),
  ];
  for (const [kind, index] of splitters) {
    const bar = document.createElement("div");
    bar.className = `splitter ${kind}`;
    bar.dataset.key = `${kind === "col" ? "c" : "r"}${index}`;
    bar.addEventListener("pointerdown", (e) => drag(e, bar, kind, index));
    grid.append(bar);
  }
  new ResizeObserver(() => placeSplitters()).observe(grid);
  // The frames follow their views' sizes; the map and the plots redraw at theirs.
  const views = new ResizeObserver((entries) => {
    for (const e of entries) for (const c of e.target.querySelectorAll("canvas")) fitBox(c);
    onResize();
  });
  for (const view of grid.querySelectorAll(".view")) views.observe(view);
  $("layout-reset").addEventListener("click", () => {
    layout = { ...DEFAULT };
    apply();
  });
  document.addEventListener("keydown", (e) => {
    if (e.key === "Escape" && layout.maximised) maximise(null);
  });
  apply();
}

/// A track's size (fr): `kind` "c" or "r", `index` from 1.
const track = (kind, index) => layout[`${kind}${index}`] ?? 1;

function maximise(id) {
  layout.maximised = id;
  apply();
}
function apply() {
  const w = $("workbench").style;
  const tracks = (kind, n) => Array.from({ length: n }, (_, i) => `minmax(0, ${track(kind, i + 1)}fr)`).join(" ");
  w.gridTemplateColumns = tracks("c", COLUMNS);
  w.gridTemplateRows = tracks("r", rows);
  for (const panel of panels) {
    panel.classList.toggle("maximised", panel.id === layout.maximised);
    const b = panel.querySelector(".maximise");
    b.textContent = panel.id === layout.maximised ? "⤡" : "⤢";
  }
  savePref("layout", layout);
  placeSplitters();
  requestAnimationFrame(() => onResize());
}
/// The panel at a column's or a row's end (`index` from 1): the boundary after it.
const before = (kind, index) => panels[kind === "col" ? index - 1 : (index - 1) * COLUMNS];
/// Each splitter sits on the gap between two tracks of the grid.
function placeSplitters() {
  const grid = $("workbench");
  if (panels.length < 2) return;
  const g = grid.getBoundingClientRect();
  for (const bar of grid.querySelectorAll(".splitter")) {
    const [kind, index] = [bar.classList.contains("col") ? "col" : "row", Number(bar.dataset.key.slice(1))];
    const edge = before(kind, index)?.getBoundingClientRect();
    if (!edge) continue;
    if (kind === "col") Object.assign(bar.style, { left: `${edge.right - g.left}px`, top: "0", height: "100%" });
    else Object.assign(bar.style, { top: `${edge.bottom - g.top}px`, left: "0", width: "100%" });
  }
}
/// Dragging a splitter moves the boundary: the two tracks beside it share
/// their space in a new proportion.
function drag(e, bar, kind, index) {
  e.preventDefault();
  bar.setPointerCapture(e.pointerId);
  const [first, second] = [before(kind, index), before(kind, index + 1)];
  const t = kind === "row" ? "r" : "c";
  const r0 = first.getBoundingClientRect(), r1 = second.getBoundingClientRect();
  const [start, end] = kind === "row" ? [r0.top, r1.bottom] : [r0.left, r1.right];
  const total = track(t, index) + track(t, index + 1);
  const move = (m) => {
    const at = kind === "row" ? m.clientY : m.clientX;
    const f = Math.min(Math.max((at - start) / (end - start), 0.15), 0.85);
    layout[`${t}${index}`] = total * f;
    layout[`${t}${index + 1}`] = total * (1 - f);
    apply();
  };
  const up = () => {
    bar.removeEventListener("pointermove", move);
    bar.removeEventListener("pointerup", up);
  };
  bar.addEventListener("pointermove", move);
  bar.addEventListener("pointerup", up);
}
