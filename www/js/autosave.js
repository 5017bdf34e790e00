// Autosave: the labels and the profile, kept in IndexedDB per recording
// content (state.contentId, not the file name), restored when the same
// recording is opened again.
import { state } from "./store.js";
import { $ } from "./ui.js";

const db = new Promise((resolve) => {
  const req = indexedDB.open("rovmap", 1);
  req.onupgradeneeded = () => req.result.createObjectStore("recordings");
  req.onsuccess = () => resolve(req.result);
  req.onerror = () => resolve(null);
});
/// What was saved for this recording: {labels, nextLabel, profile, name, saved}, or null.
export async function loadSaved(key) {
  const d = await db;
  if (!d) return null;
  return new Promise((resolve) => {
    const req = d.transaction("recordings").objectStore("recordings").get(key);
    req.onsuccess = () => resolve(req.result ?? null);
    req.onerror = () => resolve(null);
  });
}
let saveTimer = null;
/// Saves soon (changes in a burst are saved once).
export function autosave() {
  clearTimeout(saveTimer);
  saveTimer = setTimeout(saveNow, 150);
}
export async function saveNow() {
  const d = await db;
  if (!d || !state.contentId) return;
  const record = { labels: state.labels, nextLabel: state.nextLabel, profile: state.profile, name: state.name, saved: new Date().toISOString() };
  await new Promise((resolve) => {
    const tx = d.transaction("recordings", "readwrite");
    tx.objectStore("recordings").put(record, state.contentId);
    tx.oncomplete = tx.onerror = resolve;
  });
  $("labels-panel").dataset.saved = String(state.labels.length);
}
