// Zoom and pan of a canvas's content (the overhead frame, the ROV frame, the
// map): the wheel zooms about the pointer, + / - / 0 zoom in, out and back
// to the whole while the pointer is over the canvas, and a drag pans (the
// middle button always; the left one where the panel says so, e.g. outside
// labelling mode). The view is {zoom, x, y}: a content pixel takes `zoom`
// canvas pixels, and (x, y) is the content pixel at the canvas's top-left
// corner; + doubles the zoom and - halves it, about the pointer. Panels draw through `apply(ctx)` and read pointers through
// `toContent`, so a click lands on the same content pixel at any zoom. The
// view is published on the canvas as `data-view` (JSON), for tests.
import { canvasPoint } from "./ui.js";

const MAX_ZOOM = 32;
const zoomables = new Set();
let hovered = null;

/// Makes `canvas` zoomable; `redraw()` draws it again at the new view.
export function zoomable(canvas, redraw) {
  const view = { zoom: 1, x: 0, y: 0 };
  const z = {
    view,
    canvas,
    /// Canvas pixel -> content pixel.
    toContent: ([u, v]) => [view.x + u / view.zoom, view.y + v / view.zoom],
    /// Content pixel -> canvas pixel.
    toCanvas: ([u, v]) => [(u - view.x) * view.zoom, (v - view.y) * view.zoom],
    /// Sets `ctx`'s transform to the view (content pixels in, canvas pixels out).
    apply: (ctx) => ctx.setTransform(view.zoom, 0, 0, view.zoom, -view.x * view.zoom, -view.y * view.zoom),
    /// Multiplies the zoom by `factor`, keeping canvas pixel `at` (default: the centre) in place.
    zoomBy(factor, at = [canvas.width / 2, canvas.height / 2]) {
      const [u, v] = z.toContent(at);
      view.zoom = Math.min(Math.max(view.zoom * factor, 1), MAX_ZOOM);
      view.x = u - at[0] / view.zoom;
      view.y = v - at[1] / view.zoom;
      settle();
    },
    /// The whole content again.
    reset() {
      Object.assign(view, { zoom: 1, x: 0, y: 0 });
      settle();
    },
    /// Pans with the pointer from `e` (a pointerdown) until it is released;
    /// `onClick()` runs instead if it did not move (a click, not a drag).
    pan(e, onClick = () => {}) {
      const start = [e.clientX, e.clientY], from = [view.x, view.y];
      let moved = false;
      canvas.setPointerCapture(e.pointerId);
      canvas.classList.add("panning");
      const move = (m) => {
        const r = canvas.getBoundingClientRect();
        const [dx, dy] = [m.clientX - start[0], m.clientY - start[1]];
        if (Math.hypot(dx, dy) > 3) moved = true;
        if (!moved) return;
        view.x = from[0] - (dx * canvas.width) / r.width / view.zoom;
        view.y = from[1] - (dy * canvas.height) / r.height / view.zoom;
        settle();
      };
      const up = () => {
        canvas.removeEventListener("pointermove", move);
        canvas.removeEventListener("pointerup", up);
        canvas.removeEventListener("pointercancel", up);
        canvas.classList.remove("panning");
        if (!moved) onClick();
      };
      canvas.addEventListener("pointermove", move);
      canvas.addEventListener("pointerup", up);
      canvas.addEventListener("pointercancel", up);
    },
  };
  // The content may change size (another camera's resolution): keep the view inside it.
  function settle() {
    const [w, h] = [canvas.width, canvas.height];
    view.x = Math.min(Math.max(view.x, 0), w - w / view.zoom);
    view.y = Math.min(Math.max(view.y, 0), h - h / view.zoom);
    canvas.dataset.view = JSON.stringify(view);
    redraw();
  }
  canvas.dataset.view = JSON.stringify(view);
  const point = (e) => canvasPoint(canvas, e);
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    // One notch (deltaY 100) is a factor 1.25; trackpads send smaller steps.
    z.zoomBy(Math.pow(1.25, -Math.sign(e.deltaY) * Math.min(Math.abs(e.deltaY) / 100, 3)), point(e));
  }, { passive: false });
  canvas.addEventListener("pointerdown", (e) => {
    if (e.button === 1) {
      e.preventDefault();
      z.pan(e);
    }
  });
  canvas.addEventListener("pointerenter", () => (hovered = z));
  canvas.addEventListener("pointermove", (e) => (z.pointer = point(e)));
  canvas.addEventListener("pointerleave", () => hovered === z && (hovered = null));
  zoomables.add(z);
  return z;
}

/// The page's zoom keys, for the canvas under the pointer: true if `key` was one.
export function zoomKey(key) {
  if (!hovered) return false;
  if (key === "+" || key === "=") hovered.zoomBy(2, hovered.pointer);
  else if (key === "-") hovered.zoomBy(1 / 2, hovered.pointer);
  else if (key === "0") hovered.reset();
  else return false;
  return true;
}
