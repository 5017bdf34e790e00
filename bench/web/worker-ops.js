// What the bench.html peer workers share (peers-worker.js, rosbag-worker.js;
// esbuild bundles it into each): timing helpers and the message protocol,
// in `{id, op, args}`, out `{id, ok: true, result}` or `{id, ok: false, error}`,
// ops run one at a time so their timings never overlap. Times: ms from
// performance.now().

export const now = () => performance.now();

export const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  const m = s.length >> 1;
  return s.length % 2 ? s[m] : (s[m - 1] + s[m]) / 2;
};

// ort and emscripten sometimes throw strings or numbers rather than Errors.
export const describe = (e) => (e instanceof Error ? e.message : String(e));

// Wraps `promise` so its failure names the step that failed.
export const step = (what, promise) =>
  Promise.resolve(promise).catch((e) => {
    throw new Error(`${what}: ${describe(e)}`);
  });

// Rejects with `what` if `promise` has not settled within `ms`.
export function withTimeout(promise, ms, what) {
  let timer;
  const timeout = new Promise((_, reject) => {
    timer = setTimeout(() => reject(new Error(`${what} timed out after ${ms} ms`)), ms);
  });
  return Promise.race([promise, timeout]).finally(() => clearTimeout(timer));
}

// Answers the page's messages with `ops` (name -> async function), one at a
// time; an error names the op (or `worker`, for an unknown one).
export function serveOps(ops, worker) {
  let queue = Promise.resolve();
  self.onmessage = ({ data }) => {
    const { id, op, args = [] } = data ?? {};
    queue = queue.then(async () => {
      try {
        const fn = ops[op];
        if (!fn) throw new Error(`unknown op ${JSON.stringify(op)} (known: ${Object.keys(ops).join(", ")})`);
        self.postMessage({ id, ok: true, result: await fn(...args) });
      } catch (e) {
        const msg = describe(e);
        const who = ops[op] ? op : worker;
        self.postMessage({ id, ok: false, error: msg.startsWith(who) ? msg : `${who}: ${msg}` });
      }
    });
  };
}
