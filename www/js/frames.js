// The frames on screen: fetches the overhead frame (decoded and segmented
// with the sliders' HSV bounds) and the ROV frame at state.t from the view
// worker into state.overhead / state.rov, one request per panel in flight
// (the latest wanted instant wins). What a new frame redraws is the entry's
// (app.js: installFrames); drawAll redraws every canvas.
import { state } from "./store.js";
import { $ } from "./ui.js";
import { call } from "./workers.js";

let hooks = { drawAll: () => {}, overheadShown: async () => {}, rovShown: () => {}, framesShown: () => {} };
/// `panelHooks`: {drawAll, overheadShown(resized), rovShown, framesShown}: what
/// redraws every canvas, what a new overhead or ROV frame redraws (`resized`:
/// its size changed), and what follows the frames at a new instant.
export function installFrames(panelHooks) {
  hooks = panelHooks;
}

export function drawAll() {
  hooks.drawAll();
}

let frameBusy = { overhead: false, rov: false };
let frameWanted = { overhead: false, rov: false };
/// The frames at state.t (`force`: even if already shown; `rov: false`: the
/// overhead frame only, for the HSV sliders).
export async function showFrames(force = false, { rov = true } = {}) {
  if (!state.setup || !state.info) return drawAll();
  const jobs = [["overhead", state.setup.roles.overhead_image]];
  if (rov) jobs.push(["rov", state.setup.roles.rov_image]);
  await Promise.all(jobs.map(async ([which, topic]) => {
    if (!topic) return;
    if (frameBusy[which]) { frameWanted[which] = true; return; }
    const current = state[which];
    if (!force && current && Math.abs(current.requested - state.t) < 1e-6) return;
    frameBusy[which] = true;
    try {
      do {
        frameWanted[which] = false;
        const t = state.t;
        // The sliders' settings over the profile's [segmentation] (min_area_px and the rest: the view worker's profile).
        const h = state.hsv;
        const seg = which === "overhead" && h ? { hue: [h[0], h[1]], saturation: [h[2], h[3]], value: [h[4], h[5]], opening_radius_px: state.opening } : null;
        let f;
        try {
          f = await call("frame", [topic, t, seg]);
        } catch (e) {
          state[which] = null;
          $(`${which}-info`).textContent = e.message;
          break;
        }
        const canvas = document.createElement("canvas");
        [canvas.width, canvas.height] = [f.width, f.height];
        canvas.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(f.rgba), f.width, f.height), 0, 0);
        let mask = null;
        if (f.mask) {
          mask = document.createElement("canvas");
          [mask.width, mask.height] = [f.width, f.height];
          mask.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(f.mask), f.width, f.height), 0, 0);
        }
        const resized = !state[which] || state[which].width !== f.width;
        state[which] = { canvas, mask, segmentation: f.segmentation, width: f.width, height: f.height, logTime: f.logTime, stamp: f.stamp, requested: t, ms: f.ms };
        if (which === "overhead") await hooks.overheadShown(resized);
        else hooks.rovShown();
      } while (frameWanted[which]);
    } finally {
      frameBusy[which] = false;
    }
  }));
  hooks.framesShown();
}
