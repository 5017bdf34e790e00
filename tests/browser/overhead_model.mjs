// The demo's overhead camera, modelled in the tests independently of
// rovmap-core: where a floor point appears on the overhead frame.
/// World point -> overhead pixel, written here independently of rovmap-core:
/// refraction at the flat water surface z = 0 (n = 1.333, the profile's
/// defaults), pinhole with plumb_bob distortion (OpenCV's model).
export function overheadPixel(info, tf) {
  return (x, y, z) => pixelOf(info, tf, x, y, z);
}
function pixelOf(info, tf, x, y, z) {
  const c = tf.transform.translation, q = tf.transform.rotation;
  const [h1, h2] = [c.z - 0, 0 - z];
  const dx = x - c.x, dy = y - c.y, D = Math.hypot(dx, dy);
  let lo = 0, hi = D;
  for (let i = 0; i < 200; i++) {
    const r = (lo + hi) / 2;
    const f = r / Math.hypot(r, h1) - 1.333 * (D - r) / Math.hypot(D - r, h2);
    if (f < 0) lo = r; else hi = r;
  }
  const r = (lo + hi) / 2;
  const s = D > 0 ? [c.x + (dx * r) / D, c.y + (dy * r) / D, 0] : [c.x, c.y, 0];
  // camera = R^T (s - c), R from the quaternion (world_from_camera).
  const v = [s[0] - c.x, s[1] - c.y, s[2] - c.z];
  const { w, x: qx, y: qy, z: qz } = q;
  const R = [
    [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * w), 2 * (qx * qz + qy * w)],
    [2 * (qx * qy + qz * w), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * w)],
    [2 * (qx * qz - qy * w), 2 * (qy * qz + qx * w), 1 - 2 * (qx * qx + qy * qy)],
  ];
  const pc = [0, 1, 2].map((j) => R[0][j] * v[0] + R[1][j] * v[1] + R[2][j] * v[2]);
  const [a, b] = [pc[0] / pc[2], pc[1] / pc[2]];
  const [k1, k2, p1, p2, k3] = info.d;
  const r2 = a * a + b * b, radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
  const xd = a * radial + 2 * p1 * a * b + p2 * (r2 + 2 * a * a);
  const yd = b * radial + p1 * (r2 + 2 * b * b) + 2 * p2 * a * b;
  return [info.k[0] * xd + info.k[2], info.k[4] * yd + info.k[5]];
}

