// The benchmark harness's fixed detector input, x[i] = (i mod 255) / 255 in
// NCHW order: every runtime is timed on it (`rovmap-bench stages` and
// bench/peers.py build the same tensor).
export function harnessInput(len) {
  const x = new Float32Array(len);
  for (let i = 0; i < len; i++) x[i] = (i % 255) / 255;
  return x;
}
