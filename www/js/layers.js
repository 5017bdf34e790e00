// Layers: what the panels draw, each shown or hidden from the transport
// bar's "layers" list (as a viewer's entity tree does), remembered in this
// browser. The panels read state.layers; a change redraws them all.
import { state } from "./store.js";
import { $, loadPref, savePref } from "./ui.js";

const LAYERS = [
  ["mask", "segmentation mask (overhead)"],
  ["region", "region and centroid (overhead)"],
  ["boxes", "detection boxes (ROV)"],
  ["tracks", "track ids (ROV)"],
  ["labels", "your labels"],
  ["truth", "ground truth (map, paths)"],
  ["errors", "error lines (map)"],
  ["ellipse", "2σ ellipse (map)"],
  ["trajectories", "trajectories (map)"],
  ["allTime", "map: the whole recording, not only up to now"],
];

/// The layer list; `redraw()` draws every panel again.
export function installLayers(redraw) {
  Object.assign(state.layers, loadPref("layers", {}));
  $("layer-list").replaceChildren(...LAYERS.map(([key, text]) => {
    const label = document.createElement("label");
    const box = document.createElement("input");
    Object.assign(box, { type: "checkbox", checked: state.layers[key] });
    box.dataset.layer = key;
    box.addEventListener("change", () => {
      state.layers[key] = box.checked;
      savePref("layers", state.layers);
      redraw();
    });
    label.append(box, ` ${text}`);
    return label;
  }));
}
