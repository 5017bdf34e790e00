// Autosave: the labels and the profile, kept in IndexedDB per recording
// content (state.contentId, not the file name), restored when the same
// recording is opened again; and the detections and overhead segmentations
// of the last few replays (recording.js), so a reload replays without
// detecting or segmenting again.
import { state } from "./store.js";
import { $, showMessage } from "./ui.js";

const db = new Promise((resolve) => {
  const req = indexedDB.open("rovmap", 3);
  req.onupgradeneeded = () => {
    for (const store of ["recordings", "detections", "segmentations"]) {
      if (!req.result.objectStoreNames.contains(store)) req.result.createObjectStore(store);
    }
  };
  req.onsuccess = () => resolve(req.result);
  req.onerror = () => resolve(null);
});

/// What a replay left in `store` ("detections", "segmentations") under
/// `key` (recording.js says what it is), or null.
export async function loadKept(storeName, key) {
  const d = await db;
  if (!d) return null;
  return new Promise((resolve) => {
    const req = d.transaction(storeName).objectStore(storeName).get(key);
    req.onsuccess = () => resolve(req.result?.value ?? null);
    req.onerror = () => resolve(null);
  });
}
/// Keeps `value` in `store` under `key`, and only the newest `kept` entries.
/// A failure only costs a later replay that work: it is not shown.
export async function saveKept(storeName, key, value, kept) {
  const d = await db;
  if (!d) return;
  await new Promise((resolve) => {
    const tx = d.transaction(storeName, "readwrite");
    const store = tx.objectStore(storeName);
    store.put({ value, saved: Date.now() }, key);
    const all = store.getAll();
    const keys = store.getAllKeys();
    keys.onsuccess = () => {
      const byAge = keys.result.map((k, i) => [k, all.result[i].saved]).sort((a, b) => b[1] - a[1]);
      for (const [k] of byAge.slice(kept)) store.delete(k);
    };
    tx.oncomplete = tx.onerror = tx.onabort = () => resolve();
  });
}
/// What was saved for this recording: {labels, nextLabel, profile, name, saved}, or null.
export async function loadSaved(key) {
  await flush(); // a save still scheduled (for this recording, opened again) comes first
  const d = await db;
  if (!d) return null;
  return new Promise((resolve) => {
    const req = d.transaction("recordings").objectStore("recordings").get(key);
    req.onsuccess = () => resolve(req.result ?? null);
    req.onerror = () => resolve(null);
  });
}
// Saves are keyed when scheduled, not when written: by the time a debounce
// timer fires, another recording may be open (state.contentId changed) or
// none (cleared), and the labels in `state` are that one's.
let pending = null; // the scheduled save: {key, record, timer}
let written = Promise.resolve(); // every save started so far, in order

/// Saves the open recording's labels and profile soon (changes in a burst
/// are saved once).
export function autosave() {
  if (!state.contentId) return;
  clearTimeout(pending?.timer);
  const record = { labels: state.labels, nextLabel: state.nextLabel, profile: state.profile, name: state.name, saved: new Date().toISOString() };
  pending = { key: state.contentId, record, timer: setTimeout(flush, 150) };
}
/// Writes the scheduled save now; resolves once every save so far is
/// written (open() awaits it before it switches recordings).
export function flush() {
  if (pending) {
    const { key, record, timer } = pending;
    clearTimeout(timer);
    pending = null;
    written = written.then(() => write(key, record));
  }
  return written;
}
/// One record into IndexedDB; never rejects (a failure is shown instead).
async function write(key, record) {
  const d = await db;
  if (!d) return;
  try {
    await new Promise((resolve, reject) => {
      const tx = d.transaction("recordings", "readwrite");
      tx.objectStore("recordings").put(record, key);
      tx.oncomplete = resolve;
      tx.onerror = tx.onabort = () => reject(tx.error ?? new Error("transaction aborted"));
    });
    $("labels-panel").dataset.saved = String(record.labels.length);
  } catch (e) {
    showMessage(`labels not saved in this browser (${e.message}); export them to keep them`, "warning");
  }
}
