//! Per-pixel ray casting of the overhead and ROV cameras.
//!
//! Colours are display-referred RGB in 0..1 (no gamma step), soft-clipped
//! above 0.85 and quantised to 8 bits after Gaussian sensor noise.
//!
//! Light model: the hall's ceiling lights seen through the surface give an
//! irradiance `brightness · falloff(r) · exp(-c·depth) · (ambient + (1 -
//! ambient)·n_z)` (r the horizontal distance from the pool centre, `c` the
//! per-channel Beer-Lambert coefficients, red attenuating fastest), modulated on
//! upward faces by animated caustics and by the ROV's and the litter's soft
//! shadows; a Blinn-Phong highlight for the shiny items. Light reaching the
//! camera over an in-water path of length L is `radiance · exp(-c·L) +
//! water_color · brightness · falloff · (1 - exp(-s·L))` (veiling light). The
//! overhead view adds the ceiling lights' specular glare on the rippled surface
//! (Fresnel-weighted) and small yellowish surface reflections ("specks").

use nalgebra::{Isometry3, Point2, Point3, Vector2, Vector3};
use rovmap_core::camera::{plane_to_pixel, refract, FlatInterface, PinholeCamera};
use rovmap_core::msgs::RgbFrame;
use serde::Serialize;

use crate::motion::{Trajectory, TruthState};
use crate::rng::{hash3, mix64, unit_from_hash, Rng, Stream};
use crate::scenario::{LitterClass, Scenario};
use crate::world::{Hit, ObjectId, PlacedRov, World, V3};

/// Share of the irradiance that does not depend on the surface's orientation.
const AMBIENT: f64 = 0.38;
/// Scale of the Blinn-Phong highlight.
const SPECULAR_SCALE: f64 = 0.6;
/// Radiance of a ceiling light panel relative to the hall's diffuse light.
const CEILING_LIGHT_RADIANCE: f64 = 45.0;
/// Size of the caustic texture, texels per side.
const CAUSTIC_TEXELS: usize = 256;
/// Caustic cells per texture side.
const CAUSTIC_CELLS: usize = 6;

/// A tileable caustic pattern (Worley F2 - F1 edges) and its animation.
#[derive(Clone, Debug)]
pub(crate) struct Caustics {
    texels: Vec<f32>,
    mean: f64,
    period_m: f64,
    speed: f64,
    strength: f64,
}

impl Caustics {
    fn new(scenario: &Scenario) -> Caustics {
        let l = &scenario.lighting;
        let mut rng = Rng::new(scenario.seed, Stream::Caustics);
        let n = CAUSTIC_CELLS;
        let points: Vec<[f64; 2]> = (0..n * n).map(|_| [rng.uniform(), rng.uniform()]).collect();
        let warp = [rng.uniform(), rng.uniform(), rng.uniform(), rng.uniform()];
        let mut texels = vec![0f32; CAUSTIC_TEXELS * CAUSTIC_TEXELS];
        let mut sum = 0.0;
        for j in 0..CAUSTIC_TEXELS {
            for i in 0..CAUSTIC_TEXELS {
                // A tileable sinusoidal warp curves the cell edges.
                let (a, b) = ((i as f64 + 0.5) / CAUSTIC_TEXELS as f64, (j as f64 + 0.5) / CAUSTIC_TEXELS as f64);
                let tau = std::f64::consts::TAU;
                let u = (a
                    + 0.035 * (tau * (2.0 * b + warp[0])).sin()
                    + 0.02 * (tau * (3.0 * a + 5.0 * b + warp[1])).sin())
                    * n as f64;
                let v = (b
                    + 0.035 * (tau * (2.0 * a + warp[2])).sin()
                    + 0.02 * (tau * (4.0 * a - 3.0 * b + warp[3])).sin())
                    * n as f64;
                let (cu, cv) = (u.floor() as i64, v.floor() as i64);
                let (mut f1, mut f2) = (f64::INFINITY, f64::INFINITY);
                for dv in -1..=1 {
                    for du in -1..=1 {
                        let (gu, gv) = (cu + du, cv + dv);
                        let idx = (gv.rem_euclid(n as i64) as usize) * n + gu.rem_euclid(n as i64) as usize;
                        let p = points[idx];
                        let (px, py) = (gu as f64 + p[0], gv as f64 + p[1]);
                        let d = ((px - u).powi(2) + (py - v).powi(2)).sqrt();
                        if d < f1 {
                            f2 = f1;
                            f1 = d;
                        } else if d < f2 {
                            f2 = d;
                        }
                    }
                }
                let edge = (-(f2 - f1) / 0.17).exp();
                texels[j * CAUSTIC_TEXELS + i] = edge as f32;
                sum += edge;
            }
        }
        Caustics {
            texels,
            mean: sum / (CAUSTIC_TEXELS * CAUSTIC_TEXELS) as f64,
            period_m: l.caustics_scale_m * n as f64,
            speed: l.caustics_speed_m_s,
            strength: l.caustics_strength,
        }
    }

    fn sample(&self, u: f64, v: f64) -> f64 {
        const MASK: i64 = CAUSTIC_TEXELS as i64 - 1;
        let n = CAUSTIC_TEXELS as f64;
        let (x, y) = (u * n - 0.5, v * n - 0.5);
        let (i0, j0) = (fast_floor(x), fast_floor(y));
        let (fx, fy) = (x - i0 as f64, y - j0 as f64);
        let at = |i: i64, j: i64| self.texels[((j & MASK) as usize) * CAUSTIC_TEXELS + (i & MASK) as usize] as f64;
        let a = at(i0, j0) * (1.0 - fx) + at(i0 + 1, j0) * fx;
        let b = at(i0, j0 + 1) * (1.0 - fx) + at(i0 + 1, j0 + 1) * fx;
        a * (1.0 - fy) + b * fy
    }

    /// Texture coordinates (texels, kept positive) of the two layers at floor
    /// point (x, y) at t = 0, for [`Caustics::at_coords`].
    pub(crate) fn coords(&self, x: f64, y: f64) -> [f32; 4] {
        const BIAS: f64 = 64.0 * CAUSTIC_TEXELS as f64;
        let n = CAUSTIC_TEXELS as f64;
        let p = self.period_m;
        let wrap = |v: f64| (v.rem_euclid(n) + BIAS) as f32;
        [
            wrap(n * x / p),
            wrap(n * y / p),
            wrap(n * ((0.8 * x - 0.6 * y) / (0.77 * p) + 0.37)),
            wrap(n * ((0.6 * x + 0.8 * y) / (0.77 * p) + 0.11)),
        ]
    }

    /// The animation's texel offsets at time t (wrapped to one period).
    pub(crate) fn offsets(&self, t: f64) -> [f32; 4] {
        let n = CAUSTIC_TEXELS as f64;
        let s = self.speed * t;
        let p = self.period_m;
        let wrap = |v: f64| (v.rem_euclid(n) - 0.5) as f32;
        [wrap(n * 0.8 * s / p), wrap(n * 0.6 * s / p), wrap(n * -0.7 * s / (0.77 * p)), wrap(n * 0.5 * s / (0.77 * p))]
    }

    #[inline]
    fn sample_texels(&self, x: f32, y: f32) -> f32 {
        const MASK: usize = CAUSTIC_TEXELS - 1;
        // x, y > 0: truncation is floor.
        let (i0, j0) = (x as usize, y as usize);
        let (fx, fy) = (x - i0 as f32, y - j0 as f32);
        let (i1, j1) = ((i0 + 1) & MASK, (j0 + 1) & MASK);
        let (i0, j0) = (i0 & MASK, j0 & MASK);
        let t = &self.texels;
        let a = t[j0 * CAUSTIC_TEXELS + i0] * (1.0 - fx) + t[j0 * CAUSTIC_TEXELS + i1] * fx;
        let b = t[j1 * CAUSTIC_TEXELS + i0] * (1.0 - fx) + t[j1 * CAUSTIC_TEXELS + i1] * fx;
        a * (1.0 - fy) + b * fy
    }

    /// [`Caustics::at`] from precomputed coordinates and offsets.
    #[inline]
    pub(crate) fn at_coords(&self, c: &[f32; 4], off: &[f32; 4]) -> f64 {
        if self.strength == 0.0 {
            return 0.0;
        }
        let c1 = self.sample_texels(c[0] + off[0], c[1] + off[1]);
        let c2 = self.sample_texels(c[2] + off[2], c[3] + off[3]);
        self.strength * ((c1 + c2) as f64 - 2.0 * self.mean) * 1.6
    }

    /// Zero-mean caustic modulation at floor point (x, y) and time t, times the strength.
    pub(crate) fn at(&self, x: f64, y: f64, t: f64) -> f64 {
        if self.strength == 0.0 {
            return 0.0;
        }
        let s = self.speed * t;
        let p = self.period_m;
        let c1 = self.sample((x + 0.8 * s) / p, (y + 0.6 * s) / p);
        let c2 = self.sample(
            (0.8 * x - 0.6 * y - 0.7 * s) / (0.77 * p) + 0.37,
            (0.6 * x + 0.8 * y + 0.5 * s) / (0.77 * p) + 0.11,
        );
        self.strength * (c1 + c2 - 2.0 * self.mean) * 1.6
    }
}

/// Light and water optics shared by both cameras.
#[derive(Clone, Debug)]
pub(crate) struct Optics {
    brightness: f64,
    attenuation: V3,
    water_color: V3,
    scattering: f64,
    falloff_r2: f64,
    pub(crate) caustics: Caustics,
    pub(crate) refractive_index: f64,
    ceiling_z: f64,
    lights: Vec<[f64; 4]>,
}

impl Optics {
    pub(crate) fn new(scenario: &Scenario) -> Optics {
        let l = &scenario.lighting;
        Optics {
            brightness: l.brightness,
            attenuation: Vector3::from(l.attenuation_per_m),
            water_color: Vector3::from(l.water_color),
            scattering: l.scattering_per_m,
            falloff_r2: l.falloff_radius_m * l.falloff_radius_m,
            caustics: Caustics::new(scenario),
            refractive_index: scenario.pool.refractive_index,
            ceiling_z: l.ceiling_height_m,
            lights: l.ceiling_lights.clone(),
        }
    }

    fn falloff(&self, x: f64, y: f64) -> f64 {
        self.brightness / (1.0 + (x * x + y * y) / self.falloff_r2)
    }

    fn transmit(&self, length: f64) -> V3 {
        let l = length.max(0.0);
        Vector3::new((-self.attenuation.x * l).exp(), (-self.attenuation.y * l).exp(), (-self.attenuation.z * l).exp())
    }

    /// Light reaching the camera from a point seen over `length` metres of water.
    fn through_water(&self, radiance: V3, length: f64, at: V3) -> V3 {
        let veil = 1.0 - (-self.scattering * length.max(0.0)).exp();
        radiance.component_mul(&self.transmit(length)) + self.water_color * (self.falloff(at.x, at.y) * veil)
    }

    /// Radiance of the hit towards `-view`, split as (orientation-independent
    /// part, upward-light part): the caller scales the second by caustics and shadows.
    fn shade_split(&self, hit: &Hit, view: V3) -> (V3, V3) {
        let p = hit.point;
        let e0 = self.transmit(-p.z) * self.falloff(p.x, p.y);
        let nz = hit.normal.z.max(0.0);
        let albedo = hit.material.albedo;
        let ambient = albedo.component_mul(&e0) * AMBIENT;
        let mut upward = albedo.component_mul(&e0) * ((1.0 - AMBIENT) * nz);
        if hit.material.specular > 0.0 {
            let half = (Vector3::z() - view).normalize();
            let s = hit.normal.dot(&half).max(0.0).powi(hit.material.shininess);
            upward += e0 * (hit.material.specular * SPECULAR_SCALE * s);
        }
        (ambient, upward)
    }

    /// Whether a ray from a surface point in direction `dir` (z > 0) meets a ceiling light, softly.
    fn ceiling_light(&self, surface: Vector2<f64>, dir: V3) -> f64 {
        if dir.z <= 1e-6 {
            return 0.0;
        }
        let t = self.ceiling_z / dir.z;
        self.light_mask(surface.x + dir.x * t, surface.y + dir.y * t)
    }

    /// How much of a ceiling light is at ceiling point (x, y) (soft edges).
    fn light_mask(&self, x: f64, y: f64) -> f64 {
        let mut m: f64 = 0.0;
        for l in &self.lights {
            let edge = 0.04;
            let fx = ((l[2] / 2.0 - (x - l[0]).abs()) / edge + 0.5).clamp(0.0, 1.0);
            let fy = ((l[3] / 2.0 - (y - l[1]).abs()) / edge + 0.5).clamp(0.0, 1.0);
            m = m.max(fx * fy);
        }
        m
    }
}

/// `x.floor()` as an integer, without a libm call (the baseline x86-64 target has no SSE4.1 `roundsd`).
#[inline]
pub(crate) fn fast_floor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// Threads the renderers use (0 = one per available core).
static RENDER_THREADS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Sets how many threads render a frame (0 = one per core, the default; 1 =
/// single-threaded). Images are identical whatever the count: every pixel is a
/// pure function of the scene, its index and the seed.
pub fn set_render_threads(threads: usize) {
    RENDER_THREADS.store(threads, std::sync::atomic::Ordering::Relaxed);
}

fn thread_count(rows: usize) -> usize {
    if cfg!(target_family = "wasm") {
        return 1;
    }
    let n = match RENDER_THREADS.load(std::sync::atomic::Ordering::Relaxed) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    n.clamp(1, 16).min(rows.max(1))
}

/// Calls `f(row_index, row)` for every `row_len`-long row of `out`, in bands on threads.
fn par_rows<T: Send, F: Fn(usize, &mut [T]) + Sync>(rows: usize, row_len: usize, out: &mut [T], f: F) {
    let threads = thread_count(rows);
    if threads <= 1 || row_len == 0 {
        for (j, row) in out.chunks_mut(row_len.max(1)).enumerate() {
            f(j, row);
        }
        return;
    }
    let band = rows.div_ceil(threads);
    std::thread::scope(|scope| {
        for (b, chunk) in out.chunks_mut(band * row_len).enumerate() {
            let f = &f;
            scope.spawn(move || {
                for (k, row) in chunk.chunks_mut(row_len).enumerate() {
                    f(b * band + k, row);
                }
            });
        }
    });
}

/// [`par_rows`] over an RGB float image and a per-pixel id buffer of width `w`.
fn par_rows2<F: Fn(usize, &mut [f32], &mut [u32]) + Sync>(
    rows: usize,
    w: usize,
    rgb: &mut [f32],
    ids: &mut [u32],
    f: F,
) {
    let threads = thread_count(rows);
    if threads <= 1 || w == 0 {
        for (j, (row, row_ids)) in rgb.chunks_mut(w * 3).zip(ids.chunks_mut(w)).enumerate() {
            f(j, row, row_ids);
        }
        return;
    }
    let band = rows.div_ceil(threads);
    std::thread::scope(|scope| {
        for (b, (chunk, chunk_ids)) in rgb.chunks_mut(band * w * 3).zip(ids.chunks_mut(band * w)).enumerate() {
            let f = &f;
            scope.spawn(move || {
                for (k, (row, row_ids)) in chunk.chunks_mut(w * 3).zip(chunk_ids.chunks_mut(w)).enumerate() {
                    f(b * band + k, row, row_ids);
                }
            });
        }
    });
}

/// Optical blur (3-tap separable Gaussian of std `blur_px`), Gaussian sensor
/// noise (std `noise_std`, 0..1 units) and quantisation of a float RGB image.
fn finish(linear: Vec<f32>, w: usize, h: usize, blur_px: f32, noise_std: f32, seed: u64) -> Vec<u8> {
    let row_len = w * 3;
    let (k0, k1) = if blur_px > 0.0 && w >= 2 && h >= 2 {
        let side = (-1.0 / (2.0 * blur_px * blur_px)).exp();
        (1.0 / (1.0 + 2.0 * side), side / (1.0 + 2.0 * side))
    } else {
        (1.0, 0.0)
    };
    // Horizontal pass.
    let mut tmp = vec![0f32; linear.len()];
    {
        let src = &linear;
        par_rows(h, row_len, &mut tmp, |j, out| {
            let row = &src[j * row_len..(j + 1) * row_len];
            if k1 == 0.0 || w < 2 {
                out.copy_from_slice(row);
                return;
            }
            for ch in 0..3 {
                out[ch] = k0 * row[ch] + k1 * (row[ch] + row[3 + ch]);
                let last = (w - 1) * 3 + ch;
                out[last] = k0 * row[last] + k1 * (row[last - 3] + row[last]);
            }
            for x in 3..row_len.saturating_sub(3) {
                out[x] = k0 * row[x] + k1 * (row[x - 3] + row[x + 3]);
            }
        });
    }
    // Vertical pass, sensor noise and quantisation.
    let mut data = vec![0u8; linear.len()];
    let src = &tmp;
    par_rows(h, row_len, &mut data, |j, out| {
        let (u, d) = (j.saturating_sub(1), (j + 1).min(h - 1));
        let (up, mid, down) = (
            &src[u * row_len..(u + 1) * row_len],
            &src[j * row_len..(j + 1) * row_len],
            &src[d * row_len..(d + 1) * row_len],
        );
        for i in 0..w {
            // One hash per pixel: three approximately normal numbers, each the
            // sum of four 5-bit uniforms (Irwin-Hall), scaled to unit variance.
            let hsh = mix64(seed.wrapping_add((j * w + i) as u64));
            for ch in 0..3 {
                let bits = hsh >> (ch * 20);
                let sum = (bits & 31) + ((bits >> 5) & 31) + ((bits >> 10) & 31) + ((bits >> 15) & 31);
                let g = (sum as f32 - 62.0) * (1.0 / 18.475_66);
                let x = i * 3 + ch;
                let v = k0 * mid[x] + k1 * (up[x] + down[x]);
                out[x] = to_u8(v + g * noise_std);
            }
        }
    });
    data
}

/// Unit directions sampling a sphere's extent (faces, edges and corners of a cube).
fn sphere_samples() -> Vec<V3> {
    let mut out = Vec::with_capacity(26);
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) != (0, 0, 0) {
                    out.push(Vector3::new(x as f64, y as f64, z as f64).normalize());
                }
            }
        }
    }
    out
}

/// Schlick's approximation of the Fresnel reflectance of water seen from air.
fn fresnel(cos_i: f64, n: f64) -> f64 {
    let r0 = ((n - 1.0) / (n + 1.0)).powi(2);
    r0 + (1.0 - r0) * (1.0 - cos_i.clamp(0.0, 1.0)).powi(5)
}

/// Soft clip above 0.85 (a rational shoulder reaching 1 asymptotically) and
/// 8-bit quantisation.
#[inline]
fn to_u8(v: f32) -> u8 {
    const KNEE: f32 = 0.85;
    let v = if v > KNEE {
        let x = (v - KNEE) * (1.0 / (1.0 - KNEE));
        KNEE + (1.0 - KNEE) * x / (1.0 + x)
    } else {
        v
    };
    (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// A small yellowish reflection drifting on the surface.
#[derive(Clone, Debug)]
struct Speck {
    base: Vector2<f64>,
    velocity: Vector2<f64>,
    radius: f64,
    omega: f64,
    phase: f64,
    wobble: [f64; 4],
}

/// A disc drawn over the overhead image (a speck or a large reflection).
#[derive(Clone, Copy, Debug)]
struct Disc {
    center: Vector2<f64>,
    radius: f64,
    alpha: f64,
    bbox: [i64; 4],
    /// Outline harmonics `[a2, phase2, a3, phase3]`: r(θ) = radius·(1 + a2·sin(2θ+φ2) + a3·sin(3θ+φ3)).
    wobble: [f64; 4],
}

impl Disc {
    /// Radius of the outline in the direction (dx, dy).
    fn radius_towards(&self, dx: f64, dy: f64) -> f64 {
        let [a2, p2, a3, p3] = self.wobble;
        if a2 == 0.0 && a3 == 0.0 {
            return self.radius;
        }
        let theta = dy.atan2(dx);
        self.radius * (1.0 + a2 * (2.0 * theta + p2).sin() + a3 * (3.0 * theta + p3).sin())
    }
}

/// Static per-pixel data of the fixed overhead camera.
#[derive(Clone, Copy, Debug, Default)]
struct OverheadPixel {
    surface: [f32; 2],
    dir: [f32; 3],
    t_static: f32,
    hit: [f32; 3],
    ambient: [f32; 3],
    upward: [f32; 3],
    veil: [f32; 3],
    fresnel: f32,
    glare: bool,
    floor_like: bool,
    caustic: [f32; 4],
    /// Where the reflection off the flat surface meets the ceiling (x, y).
    ceiling: [f32; 2],
    /// The air ray's direction (x, y, z).
    d_air: [f32; 3],
}

/// Per-pixel data every overhead frame reads (kept small: the frame loop
/// streams it once).
#[derive(Clone, Copy, Debug, Default)]
struct HotPixel {
    /// Static radiance not modulated by caustics or shadows (ambient + veil).
    base: [f32; 3],
    /// Static radiance of the upward light (caustics and shadows scale it).
    upward: [f32; 3],
    /// Caustic texture coordinates of the static hit.
    caustic: [f32; 4],
    /// Index into the glare table, `u32::MAX` if the ceiling lights' reflection never comes near.
    glare: u32,
    /// Bit 0: the hit faces up (caustics).
    flags: u8,
}

const HOT_FLOOR: u8 = 1;
/// Ripple components of the surface.
const RIPPLES: usize = 6;

/// Pixels whose view of the surface can reflect a ceiling light.
#[derive(Clone, Copy, Debug)]
struct GlarePixel {
    /// The flat surface's reflection on the ceiling (x, y).
    ceiling: [f32; 2],
    /// The air ray's direction.
    d_air: [f32; 3],
    /// Fresnel reflectance.
    fresnel: f32,
    /// cos and sin of each ripple's spatial phase at this surface point.
    phase: [[f32; 2]; RIPPLES],
}

/// The overhead camera's renderer: the static scene is traced once (2x2
/// supersampled); each frame adds the ROV, caustics, shadows, glare, specks and noise.
pub struct OverheadRenderer {
    camera: PinholeCamera,
    world_from_camera: Isometry3<f64>,
    pixels: Vec<OverheadPixel>,
    hot: Vec<HotPixel>,
    glare: Vec<GlarePixel>,
    optics: Optics,
    specks: Vec<Speck>,
    speck_region: [f64; 2],
    speck_color: V3,
    large: Vec<(f64, f64, Vector2<f64>, f64)>,
    glare_strength: f64,
    ripples: Vec<[f64; 7]>,
    noise_std: f32,
    noise_seed: u64,
    blur_px: f32,
}

impl OverheadRenderer {
    /// Prepares the renderer (traces the static scene).
    pub(crate) fn new(
        scenario: &Scenario,
        world: &World,
        camera: PinholeCamera,
        trajectory: &Trajectory,
    ) -> OverheadRenderer {
        let optics = Optics::new(scenario);
        let oc = &scenario.overhead_camera;
        let world_from_camera = crate::frames::overhead_world_from_optical(oc.position_m);
        let origin: V3 = world_from_camera.translation.vector;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let n = optics.refractive_index;
        let footprint = 1.0 / camera.fx.max(1e-9);
        let mut pixels = vec![OverheadPixel::default(); w * h];
        // Rays through the pixel centres (exact), and through sub-pixel
        // positions by bilinear interpolation of those (the distortion is smooth).
        let centre_rays: Vec<Option<V3>> = (0..w * h)
            .map(|k| {
                let ray = camera.unproject(Point2::new((k % w) as f64, (k / w) as f64))?;
                Some(world_from_camera.rotation * ray.into_inner())
            })
            .collect();
        let ray_at = |u: f64, v: f64| -> Option<V3> {
            let (i0, j0) = (fast_floor(u), fast_floor(v));
            let (fx, fy) = (u - i0 as f64, v - j0 as f64);
            let get = |i: i64, j: i64| -> Option<V3> {
                let (i, j) = (i.clamp(0, w as i64 - 1) as usize, j.clamp(0, h as i64 - 1) as usize);
                centre_rays[j * w + i]
            };
            let top = get(i0, j0)? * (1.0 - fx) + get(i0 + 1, j0)? * fx;
            let bottom = get(i0, j0 + 1)? * (1.0 - fx) + get(i0 + 1, j0 + 1)? * fx;
            let d = top * (1.0 - fy) + bottom * fy;
            let n = d.norm();
            (n > 0.0).then(|| d / n)
        };
        let trace = |u: f64, v: f64| -> Option<(Vector2<f64>, V3, V3)> {
            let exact = u.fract() == 0.0 && v.fract() == 0.0 && u >= 0.0 && v >= 0.0;
            let d_air =
                if exact { centre_rays.get(v as usize * w + u as usize).copied().flatten()? } else { ray_at(u, v)? };
            if d_air.z >= 0.0 {
                return None;
            }
            let t = -origin.z / d_air.z;
            let s = origin + d_air * t;
            let d_water = refract(nalgebra::Unit::new_normalize(d_air), Vector3::z_axis(), 1.0, n)?;
            Some((Vector2::new(s.x, s.y), d_air, d_water.into_inner()))
        };
        for j in 0..h {
            for i in 0..w {
                let Some((surface, d_air, d_water)) = trace(i as f64, j as f64) else {
                    continue;
                };
                let px = &mut pixels[j * w + i];
                px.surface = [surface.x as f32, surface.y as f32];
                px.dir = [d_water.x as f32, d_water.y as f32, d_water.z as f32];
                px.fresnel = fresnel(-d_air.z, n) as f32;
                let reflected = Vector3::new(d_air.x, d_air.y, -d_air.z);
                px.d_air = [d_air.x as f32, d_air.y as f32, d_air.z as f32];
                let tc = optics.ceiling_z / reflected.z.max(1e-6);
                px.ceiling = [(surface.x + reflected.x * tc) as f32, (surface.y + reflected.y * tc) as f32];
                let mut near_light = false;
                // How far the ripples can swing the reflection on the ceiling.
                let margin = 0.2 + optics.ceiling_z * 2.2 * (2.4 * scenario.lighting.ripple_slope);
                for l in &optics.lights {
                    let tc = optics.ceiling_z / reflected.z.max(1e-6);
                    let (x, y) = (surface.x + reflected.x * tc, surface.y + reflected.y * tc);
                    if (x - l[0]).abs() < l[2] / 2.0 + margin && (y - l[1]).abs() < l[3] / 2.0 + margin {
                        near_light = true;
                    }
                }
                px.glare = near_light && scenario.lighting.glare_strength > 0.0;
                // 2x2 supersampling of the static scene.
                let mut acc = [Vector3::zeros(); 4];
                let mut hit_acc = Vector3::zeros();
                let mut samples = 0.0;
                let mut t_min = f64::INFINITY;
                let mut floor_like = 0;
                for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let Some((s2, _, d2)) = trace(i as f64 + du, j as f64 + dv) else {
                        continue;
                    };
                    let o = Vector3::new(s2.x, s2.y, 0.0);
                    let fp = footprint * (origin.z + 1.0) * 0.5;
                    let Some(hit) = world.trace_static(o, d2, None, fp) else {
                        continue;
                    };
                    let (ambient, mut upward) = optics.shade_split(&hit, d2);
                    let mut ambient = ambient;
                    if hit.material.opacity < 1.0 {
                        if let ObjectId::Litter(id) = hit.object {
                            if let Some(behind) = world.trace_static(hit.point, d2, Some(id), fp) {
                                let (ba, bu) = optics.shade_split(&behind, d2);
                                let tint = (hit.material.albedo + Vector3::repeat(1.0)) * 0.5;
                                let k = 1.0 - hit.material.opacity;
                                let shadow = world.litter_shadow(behind.point);
                                let (ba, bu) = (ba.component_mul(&tint) * k, (bu * shadow).component_mul(&tint) * k);
                                ambient = ambient * hit.material.opacity + ba;
                                upward = upward * hit.material.opacity + bu;
                            }
                        }
                    }
                    upward *= world.litter_shadow(hit.point);
                    let radiance_t = optics.transmit(hit.t);
                    acc[0] += ambient.component_mul(&radiance_t);
                    acc[1] += upward.component_mul(&radiance_t);
                    acc[2] += optics.through_water(Vector3::zeros(), hit.t, hit.point);
                    hit_acc += hit.point;
                    t_min = t_min.min(hit.t);
                    if hit.normal.z > 0.5 {
                        floor_like += 1;
                    }
                    samples += 1.0;
                }
                if samples > 0.0 {
                    let f = |v: V3| [(v.x / samples) as f32, (v.y / samples) as f32, (v.z / samples) as f32];
                    px.ambient = f(acc[0]);
                    px.upward = f(acc[1]);
                    px.veil = f(acc[2]);
                    let hp = hit_acc / samples;
                    px.hit = [hp.x as f32, hp.y as f32, hp.z as f32];
                    px.caustic = optics.caustics.coords(hp.x, hp.y);
                    px.t_static = t_min as f32;
                    px.floor_like = floor_like >= 2;
                } else {
                    px.t_static = f32::INFINITY;
                }
            }
        }

        // Specks: small yellowish reflections on the surface within the view.
        let l = &scenario.lighting;
        let mut rng = Rng::new(scenario.seed, Stream::Specks);
        let h_cam = origin.z.max(0.1);
        let region =
            [h_cam * (camera.width as f64 / 2.0) / camera.fx, h_cam * (camera.height as f64 / 2.0) / camera.fy];
        let specks = (0..l.specks_count)
            .map(|_| {
                let angle = rng.range(0.0, std::f64::consts::TAU);
                let speed = rng.range(0.01, 0.04);
                Speck {
                    base: Vector2::new(
                        rng.range(-region[0], region[0]) + origin.x,
                        rng.range(-region[1], region[1]) + origin.y,
                    ),
                    velocity: Vector2::new(angle.cos(), angle.sin()) * speed,
                    radius: l.specks_radius_m * rng.range(0.6, 1.0),
                    omega: rng.range(0.3, 1.2),
                    phase: rng.range(0.0, std::f64::consts::TAU),
                    wobble: [
                        rng.range(0.0, 0.3),
                        rng.range(0.0, std::f64::consts::TAU),
                        rng.range(0.0, 0.15),
                        rng.range(0.0, std::f64::consts::TAU),
                    ],
                }
            })
            .collect();
        let ev = &scenario.events;
        let large = ev
            .large_reflection_at_s
            .iter()
            .map(|&t0| {
                let p = trajectory.at(t0).position;
                let offset = if p.x > 0.0 { -0.75 } else { 0.75 };
                (
                    t0,
                    t0 + ev.large_reflection_duration_s,
                    Vector2::new(p.x + offset, p.y * 0.5),
                    ev.large_reflection_radius_m,
                )
            })
            .collect();
        let ripples: Vec<[f64; 7]> = (0..RIPPLES)
            .map(|k| {
                let wavelength = [0.31, 0.19, 0.13, 0.083, 0.055, 0.037][k];
                let angle = rng.range(0.0, std::f64::consts::TAU);
                let kk = std::f64::consts::TAU / wavelength;
                // [kx, ky, omega (deep-water dispersion), phase, slope amplitude, unit kx, unit ky]
                [
                    kk * angle.cos(),
                    kk * angle.sin(),
                    (9.81 * kk).sqrt(),
                    rng.range(0.0, std::f64::consts::TAU),
                    l.ripple_slope * 0.4,
                    angle.cos(),
                    angle.sin(),
                ]
            })
            .collect();
        let c = l.specks_color;
        // Glare: the pixels whose reflection can reach a light, given the
        // largest slope the ripples can have, with their ripple phases.
        let max_slope: f64 = ripples.iter().map(|r| r[4].abs()).sum();
        let mut glare = Vec::new();
        let hot = pixels
            .iter()
            .map(|px| {
                let mut index = u32::MAX;
                if px.glare {
                    let (dx, dy, dz) = (px.d_air[0] as f64, px.d_air[1] as f64, px.d_air[2] as f64);
                    let rz = (-dz).max(1e-6);
                    let k = optics.ceiling_z / rz;
                    let rxy = (dx * dx + dy * dy).sqrt();
                    let swing = k * (2.0 * dz.abs() * max_slope + rxy / rz * 2.0 * rxy * max_slope) + 0.05;
                    let (cx, cy) = (px.ceiling[0] as f64, px.ceiling[1] as f64);
                    let near = optics
                        .lights
                        .iter()
                        .any(|l| (cx - l[0]).abs() < l[2] / 2.0 + swing && (cy - l[1]).abs() < l[3] / 2.0 + swing);
                    if near && glare.len() < u32::MAX as usize {
                        let (x, y) = (px.surface[0] as f64, px.surface[1] as f64);
                        let mut phase = [[0f32; 2]; RIPPLES];
                        for (p, r) in phase.iter_mut().zip(&ripples) {
                            let a = r[0] * x + r[1] * y + r[3];
                            *p = [a.cos() as f32, a.sin() as f32];
                        }
                        index = glare.len() as u32;
                        glare.push(GlarePixel { ceiling: px.ceiling, d_air: px.d_air, fresnel: px.fresnel, phase });
                    }
                }
                HotPixel {
                    base: [px.ambient[0] + px.veil[0], px.ambient[1] + px.veil[1], px.ambient[2] + px.veil[2]],
                    upward: px.upward,
                    caustic: px.caustic,
                    glare: index,
                    flags: if px.floor_like { HOT_FLOOR } else { 0 },
                }
            })
            .collect();
        OverheadRenderer {
            camera,
            world_from_camera,
            pixels,
            hot,
            glare,
            optics,
            specks,
            speck_region: region,
            speck_color: Vector3::new(c[0], c[1], c[2]),
            large,
            glare_strength: l.glare_strength,
            ripples,
            noise_std: (oc.noise_std / 255.0) as f32,
            noise_seed: mix64(scenario.seed ^ 0x0E4D),
            blur_px: oc.blur_px as f32,
        }
    }

    /// The camera the images are rendered with.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// `map_from_overhead_camera_optical`.
    pub fn world_from_camera(&self) -> Isometry3<f64> {
        self.world_from_camera
    }

    fn discs(&self, time_s: f64) -> Vec<Disc> {
        let mut out = Vec::new();
        let origin = self.world_from_camera.translation.vector;
        let mut push = |center: Vector2<f64>, radius: f64, alpha: f64, wobble: [f64; 4]| {
            if alpha <= 0.0 || radius <= 0.0 {
                return;
            }
            let p = self.world_from_camera.inverse_transform_point(&Point3::new(center.x, center.y, 0.0));
            let Some(px) = self.camera.project(p) else { return };
            let reach = radius * (1.0 + wobble[0].abs() + wobble[2].abs());
            let r_px = reach * self.camera.fx.max(self.camera.fy) / origin.z.max(0.1) * 1.4 + 2.0;
            out.push(Disc {
                center,
                radius,
                alpha,
                bbox: [
                    (px.x - r_px).floor() as i64,
                    (px.y - r_px).floor() as i64,
                    (px.x + r_px).ceil() as i64,
                    (px.y + r_px).ceil() as i64,
                ],
                wobble,
            });
        };
        for s in &self.specks {
            let wrap = |v: f64, c: f64, half: f64| (v - c + half).rem_euclid(2.0 * half) - half + c;
            let p = s.base + s.velocity * time_s;
            let p = Vector2::new(wrap(p.x, origin.x, self.speck_region[0]), wrap(p.y, origin.y, self.speck_region[1]));
            let alpha = (1.6 * (s.omega * time_s + s.phase).sin()).clamp(0.0, 1.0) * 0.9;
            let [a2, p2, a3, p3] = s.wobble;
            push(p, s.radius, alpha, [a2, p2 + 0.7 * time_s, a3, p3 - 0.5 * time_s]);
        }
        for &(t0, t1, c, r) in &self.large {
            if time_s >= t0 && time_s <= t1 {
                push(c, r, 0.95, [0.22, 0.6 + 0.8 * time_s, 0.12, 2.0 - 0.6 * time_s]);
            }
        }
        out
    }

    /// The clipped pixel rectangle covering the images of `points` (seen
    /// through the surface), grown by 15 % and 4 px; the whole image if a point
    /// does not project; `None` if the rectangle misses the image.
    fn screen_rect(&self, points: &[V3]) -> Option<[usize; 4]> {
        let (w, h) = (self.camera.width as f64, self.camera.height as f64);
        let interface = FlatInterface { surface_z: 0.0, refractive_index: self.optics.refractive_index };
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for p in points {
            match plane_to_pixel(&self.camera, &self.world_from_camera, Point3::from(*p), Some(&interface)) {
                Some(px) => b = [b[0].min(px.x), b[1].min(px.y), b[2].max(px.x), b[3].max(px.y)],
                None => return Some([0, 0, self.camera.width as usize - 1, self.camera.height as usize - 1]),
            }
        }
        let (mx, my) = (0.15 * (b[2] - b[0]) + 4.0, 0.15 * (b[3] - b[1]) + 4.0);
        let b = [b[0] - mx, b[1] - my, b[2] + mx, b[3] + my];
        if !(b[0] <= w - 1.0 && b[1] <= h - 1.0 && b[2] >= 0.0 && b[3] >= 0.0) {
            return None;
        }
        Some([
            b[0].max(0.0).floor() as usize,
            b[1].max(0.0).floor() as usize,
            (b[2].min(w - 1.0).ceil() as usize).min(self.camera.width as usize - 1),
            (b[3].min(h - 1.0).ceil() as usize).min(self.camera.height as usize - 1),
        ])
    }

    /// The glare added at a glare pixel: the ripples' slope δ (from the
    /// precomputed phases: cos(a - ωt) = cos a·cos ωt + sin a·sin ωt) tilts the
    /// normal to (-δx, -δy, 1); to first order the reflection r = (dx, dy, -dz)
    /// changes by Δr_xy = 2·dz·δ and Δr_z = 2·(d_xy·δ), moving its ceiling
    /// point by k·(Δr_xy - r_xy·Δr_z / r_z), k = H / r_z.
    fn glare_at(&self, g: &GlarePixel, ripple_time: &[[f64; 2]; RIPPLES]) -> V3 {
        let (mut sx, mut sy) = (0.0, 0.0);
        for ((p, t), r) in g.phase.iter().zip(ripple_time).zip(&self.ripples) {
            let c = (p[0] as f64 * t[0] + p[1] as f64 * t[1]) * r[4];
            sx += c * r[5];
            sy += c * r[6];
        }
        let (dx, dy, dz) = (g.d_air[0] as f64, g.d_air[1] as f64, g.d_air[2] as f64);
        let rz = (-dz).max(1e-6);
        let k = self.optics.ceiling_z / rz;
        let (drx, dry) = (2.0 * dz * sx, 2.0 * dz * sy);
        let drz = 2.0 * (dx * sx + dy * sy);
        let cx = g.ceiling[0] as f64 + k * (drx - dx * drz / rz);
        let cy = g.ceiling[1] as f64 + k * (dry - dy * drz / rz);
        let m = self.optics.light_mask(cx, cy);
        if m <= 0.0 {
            return Vector3::zeros();
        }
        let v = m * g.fresnel as f64 * CEILING_LIGHT_RADIANCE * self.glare_strength * self.optics.brightness;
        Vector3::new(v, v, v * 0.97)
    }

    /// Renders the frame at `state` (the ROV) and `time_s` (animation), into RGB8.
    pub(crate) fn render(&self, world: &World, state: &TruthState, time_s: f64, frame_index: u64) -> RgbFrame {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let mut linear = vec![0f32; w * h * 3];
        let rov = PlacedRov::new(&world.rov, state.world_from_base());
        let discs = self.discs(time_s);
        let origin: V3 = self.world_from_camera.translation.vector;
        let footprint_surface = origin.z / self.camera.fx.max(1e-9);
        let frame_seed = hash3(self.noise_seed, frame_index, 0x5EED);
        let caustics = &self.optics.caustics;
        let caustic_offsets = caustics.offsets(time_s);
        let optics = &self.optics;
        // cos and sin of each ripple's temporal phase ω·t.
        let mut ripple_time = [[0f64; 2]; RIPPLES];
        for (rt, r) in ripple_time.iter_mut().zip(&self.ripples) {
            let b = r[2] * time_s;
            *rt = [b.cos(), b.sin()];
        }
        let rov_sample = |o: V3, d: V3, t_max: f64| -> Option<(u8, V3)> {
            let rh = rov.hit(o, d, t_max)?;
            let (am, mut up) = optics.shade_split(&rh, d);
            if rh.normal.z > 0.5 {
                up *= (1.0 + caustics.at(rh.point.x, rh.point.y, time_s) * 0.7).max(0.0);
            }
            let code = if rh.object == ObjectId::Patch { 2 } else { 1 };
            Some((code, optics.through_water(am + up, rh.t, rh.point)))
        };
        // The pixels whose rays may meet the ROV: the image of its bounding
        // sphere (sampled points, refracted), with a margin.
        let (sphere_c, sphere_r) = rov.bounding_sphere();
        let sphere: Vec<V3> = sphere_samples().iter().map(|u| sphere_c + u * sphere_r).collect();
        let rect = self.screen_rect(&sphere).unwrap_or([usize::MAX, usize::MAX, 0, 0]);
        // The pixels the ROV's shadow may darken: its footprint on the floor.
        let under = rov.bounding_sphere().0;
        let footprint = rov.shadow_corners(world.floor_height(under.x, under.y));
        let shadow_rect = self.screen_rect(&footprint).unwrap_or([usize::MAX, usize::MAX, 0, 0]);
        let rect_w = if rect[0] == usize::MAX { 0 } else { rect[2] - rect[0] + 1 };
        let mut centre: Vec<(u8, V3)> = Vec::new();
        if rect_w > 0 {
            centre.reserve(rect_w * (rect[3] - rect[1] + 1));
            for j in rect[1]..=rect[3] {
                for i in rect[0]..=rect[2] {
                    let px = &self.pixels[j * w + i];
                    let s = Vector3::new(px.surface[0] as f64, px.surface[1] as f64, 0.0);
                    let d = Vector3::new(px.dir[0] as f64, px.dir[1] as f64, px.dir[2] as f64);
                    let c = if px.dir[2] < 0.0 { rov_sample(s, d, px.t_static as f64) } else { None };
                    centre.push(c.unwrap_or((0, Vector3::zeros())));
                }
            }
        }
        let render_row = |j: usize, row: &mut [f32]| {
            let row_discs: Vec<&Disc> =
                discs.iter().filter(|d| d.bbox[1] <= j as i64 && d.bbox[3] >= j as i64).collect();
            for i in 0..w {
                let idx = j * w + i;
                let hp = &self.hot[idx];
                let upward = Vector3::new(hp.upward[0] as f64, hp.upward[1] as f64, hp.upward[2] as f64);
                let base = Vector3::new(hp.base[0] as f64, hp.base[1] as f64, hp.base[2] as f64);
                let mut light = 1.0;
                if hp.flags & HOT_FLOOR != 0 {
                    light = (1.0 + caustics.at_coords(&hp.caustic, &caustic_offsets)).max(0.0);
                }
                let mut col = base + upward * light;
                if i >= shadow_rect[0] && i <= shadow_rect[2] && j >= shadow_rect[1] && j <= shadow_rect[3] {
                    let px = &self.pixels[idx];
                    let hit = Vector3::new(px.hit[0] as f64, px.hit[1] as f64, px.hit[2] as f64);
                    let shadow = rov.shadow(hit);
                    if shadow > 0.0 {
                        let ambient = Vector3::new(px.ambient[0] as f64, px.ambient[1] as f64, px.ambient[2] as f64);
                        col -= ambient * (0.6 * shadow) + upward * (light * shadow);
                    }
                }
                let in_rov_rect = i >= rect[0] && i <= rect[2] && j >= rect[1] && j <= rect[3];
                if hp.glare != u32::MAX {
                    if let Some(g) = self.glare.get(hp.glare as usize) {
                        col += self.glare_at(g, &ripple_time);
                    }
                }
                let needs_cold =
                    in_rov_rect || row_discs.iter().any(|d| (i as i64) >= d.bbox[0] && (i as i64) <= d.bbox[2]);
                if !needs_cold {
                    row[i * 3] = col.x as f32;
                    row[i * 3 + 1] = col.y as f32;
                    row[i * 3 + 2] = col.z as f32;
                    continue;
                }
                let px = &self.pixels[idx];

                // The ROV: one ray per pixel, 2x2 supersampled at its edges.
                let s = Vector3::new(px.surface[0] as f64, px.surface[1] as f64, 0.0);
                let d = Vector3::new(px.dir[0] as f64, px.dir[1] as f64, px.dir[2] as f64);
                if in_rov_rect {
                    let code = |ii: usize, jj: usize| -> u8 {
                        if ii < rect[0] || ii > rect[2] || jj < rect[1] || jj > rect[3] {
                            return 0;
                        }
                        centre[(jj - rect[1]) * rect_w + (ii - rect[0])].0
                    };
                    let (c0, c_col) = centre[(j - rect[1]) * rect_w + (i - rect[0])];
                    let edge = [(1isize, 0isize), (-1, 0), (0, 1), (0, -1)].iter().any(|&(di, dj)| {
                        let ii = (i as isize + di).clamp(0, w as isize - 1) as usize;
                        let jj = (j as isize + dj).clamp(0, h as isize - 1) as usize;
                        code(ii, jj) != c0
                    });
                    if !edge {
                        if c0 != 0 {
                            col = c_col;
                        }
                    } else {
                        let nb = |di: isize, dj: isize| {
                            let ii = (i as isize + di).clamp(0, w as isize - 1) as usize;
                            let jj = (j as isize + dj).clamp(0, h as isize - 1) as usize;
                            let q = &self.pixels[jj * w + ii];
                            (
                                Vector3::new(q.surface[0] as f64, q.surface[1] as f64, 0.0),
                                Vector3::new(q.dir[0] as f64, q.dir[1] as f64, q.dir[2] as f64),
                            )
                        };
                        let (sr, dr) = nb(1, 0);
                        let (sl, dl) = nb(-1, 0);
                        let (sd, dd) = nb(0, 1);
                        let (su, du) = nb(0, -1);
                        let mut sum = Vector3::zeros();
                        for (a, b) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                            let s2 = s + (sr - sl) * (a * 0.5) + (sd - su) * (b * 0.5);
                            let d2 = (d + (dr - dl) * (a * 0.5) + (dd - du) * (b * 0.5)).normalize();
                            sum += rov_sample(s2, d2, px.t_static as f64).map_or(col, |(_, c)| c);
                        }
                        col = sum * 0.25;
                    }
                }

                // Yellowish reflections on the surface.
                for disc in &row_discs {
                    if (i as i64) < disc.bbox[0] || (i as i64) > disc.bbox[2] {
                        continue;
                    }
                    let (dx, dy) = (s.x - disc.center.x, s.y - disc.center.y);
                    let dist = (dx * dx + dy * dy).sqrt();
                    let cover = ((disc.radius_towards(dx, dy) - dist) / footprint_surface + 0.5).clamp(0.0, 1.0);
                    if cover > 0.0 {
                        let a = disc.alpha * cover;
                        let c = self.speck_color * (0.75 + 0.25 * self.optics.brightness.min(1.6));
                        col = col * (1.0 - a) + c * a;
                    }
                }
                row[i * 3] = col.x as f32;
                row[i * 3 + 1] = col.y as f32;
                row[i * 3 + 2] = col.z as f32;
            }
        };
        par_rows(h, w * 3, &mut linear, render_row);
        RgbFrame {
            width: w as u32,
            height: h as u32,
            data: finish(linear, w, h, self.blur_px, self.noise_std, frame_seed),
        }
    }
}

/// A litter item's ground-truth box in an ROV camera image.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LitterBox {
    /// The item's id (see the `litter` ground truth).
    pub id: usize,
    /// Its class.
    pub class: LitterClass,
    /// Tight pixel box of its visible pixels `[x_min, y_min, x_max, y_max]`
    /// (pixel edges: a single pixel (u, v) is `[u, v, u + 1, v + 1]`).
    pub bbox_px: [u32; 4],
    /// Visible pixels.
    pub visible_pixels: u64,
    /// Visible share of the item's projection: occlusion by other items and
    /// the image border both count.
    pub visible_fraction: f64,
    /// Distance from the camera to the item's centre, m.
    pub distance_m: f64,
}

/// An ROV camera frame and its litter boxes.
#[derive(Clone, Debug)]
pub struct RovView {
    /// The image.
    pub image: RgbFrame,
    /// Ground-truth boxes of the litter items with at least one visible pixel.
    pub boxes: Vec<LitterBox>,
}

/// Options of [`render_rov_view`].
#[derive(Clone, Debug)]
pub struct RovViewOptions {
    /// Time, s (animates the caustics).
    pub time_s: f64,
    /// Gaussian noise std, 8-bit levels.
    pub noise_std: f64,
    /// Seed of the noise.
    pub noise_seed: u64,
    /// Strength of the ROV's forward lights (0 = off).
    pub headlight_strength: f64,
    /// Optical blur, Gaussian std in pixels (0 = sharp; at most ~1.5).
    pub blur_px: f64,
    /// World pose of the ROV's body, for its shadow on the floor (`None`: no ROV).
    pub world_from_base: Option<Isometry3<f64>>,
}

/// What a ROV-camera ray is traced against.
#[derive(Clone, Copy)]
struct TraceContext<'a> {
    world: &'a World,
    opts: &'a RovViewOptions,
    rov: Option<&'a PlacedRov<'a>>,
    /// Pixel footprint per metre of distance.
    fp: f64,
    /// Litter items the camera's primary rays can meet.
    in_view: &'a [usize],
    /// Litter items whose contact shadows can be in view.
    shadowing: &'a [usize],
}

/// The ROV camera's renderer: per-pixel rays in the optical frame, cached.
pub struct RovRenderer {
    camera: PinholeCamera,
    rays: Vec<[f32; 3]>,
    optics: Optics,
    /// Largest |x/z| and |y/z| of the rays (the field of view, for culling).
    tan_half: [f64; 2],
}

impl RovRenderer {
    /// Prepares the ray table of `camera`.
    pub fn new(scenario: &Scenario, camera: PinholeCamera) -> RovRenderer {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut rays = vec![[0f32; 3]; w * h];
        for j in 0..h {
            for i in 0..w {
                if let Some(r) = camera.unproject(Point2::new(i as f64, j as f64)) {
                    rays[j * w + i] = [r.x as f32, r.y as f32, r.z as f32];
                }
            }
        }
        let mut tan_half = [0.0f64; 2];
        for r in &rays {
            if r[2] > 0.0 {
                tan_half[0] = tan_half[0].max((r[0] / r[2]).abs() as f64);
                tan_half[1] = tan_half[1].max((r[1] / r[2]).abs() as f64);
            }
        }
        RovRenderer {
            camera,
            rays,
            optics: Optics::new(scenario),
            tan_half: [tan_half[0] * 1.02 + 0.01, tan_half[1] * 1.02 + 0.01],
        }
    }

    /// The camera.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    fn trace(&self, ctx: &TraceContext<'_>, o: V3, d: V3, depth: u32) -> (V3, Option<usize>) {
        let TraceContext { world, opts, rov, fp, in_view, shadowing } = *ctx;
        let optics = &self.optics;
        // Primary rays meet only the items in view; reflected ones any.
        let (items, shadow_items) = if depth == 0 { (Some(in_view), Some(shadowing)) } else { (None, None) };
        let hit = world.trace_static_among(o, d, None, fp, items);
        // The water surface from below.
        let t_surface = if d.z > 1e-9 { -o.z / d.z } else { f64::INFINITY };
        if t_surface > 0.0 && hit.as_ref().is_none_or(|h| h.t > t_surface) {
            let s = o + d * t_surface;
            let n = optics.refractive_index;
            let sin2 = 1.0 - d.z * d.z;
            if sin2 * n * n < 1.0 {
                // Snell's window: the bright hall above, and its lights.
                let out = refract(nalgebra::Unit::new_normalize(d), Vector3::z_axis(), n, 1.0)
                    .map(|u| u.into_inner())
                    .unwrap_or(Vector3::z());
                let mut sky = Vector3::new(0.78, 0.84, 0.88) * (optics.brightness * 1.1);
                let m = optics.ceiling_light(Vector2::new(s.x, s.y), out);
                sky += Vector3::repeat(m * 3.0 * optics.brightness);
                return (optics.through_water(sky * (1.0 - fresnel(out.z, n)), t_surface, s), None);
            }
            if depth == 0 {
                // Total internal reflection: the pool mirrored.
                let r = Vector3::new(d.x, d.y, -d.z);
                let (c, _) = self.trace(ctx, s, r, depth + 1);
                let c = (c - optics.water_color * optics.falloff(s.x, s.y)).map(|v| v.max(0.0));
                return (optics.through_water(c * 0.85, t_surface, s), None);
            }
            return (optics.through_water(Vector3::zeros(), t_surface, s), None);
        }
        let Some(hit) = hit else {
            return (optics.water_color * optics.falloff(o.x, o.y), None);
        };
        let (ambient, mut upward) = optics.shade_split(&hit, d);
        let mut radiance = ambient;
        let mut light = 1.0;
        if hit.normal.z > 0.5 {
            light = (1.0 + optics.caustics.at(hit.point.x, hit.point.y, opts.time_s)).max(0.0);
        }
        light *= world.litter_shadow_among(hit.point, shadow_items);
        if let Some(rov) = rov {
            light *= 1.0 - rov.shadow(hit.point);
        }
        upward *= light;
        radiance += upward;
        if opts.headlight_strength > 0.0 {
            let lambert = (-hit.normal.dot(&d)).max(0.0);
            let dist = hit.t;
            let k = opts.headlight_strength * lambert / (0.3 + dist * dist)
                * (-2.0 * self.optics.attenuation.y * dist).exp();
            radiance += hit.material.albedo * k;
        }
        let mut object = match hit.object {
            ObjectId::Litter(id) => Some(id),
            _ => None,
        };
        if hit.material.opacity < 1.0 && depth == 0 {
            if let ObjectId::Litter(id) = hit.object {
                let behind = world.trace_static(hit.point, d, Some(id), fp);
                if let Some(b) = behind {
                    let (ba, bu) = optics.shade_split(&b, d);
                    let tint = (hit.material.albedo + Vector3::repeat(1.0)) * 0.5;
                    let k = 1.0 - hit.material.opacity;
                    let b_rad = (ba + bu * world.litter_shadow(b.point))
                        .component_mul(&tint)
                        .component_mul(&optics.transmit(b.t));
                    radiance = radiance * hit.material.opacity + b_rad * k;
                }
                object = Some(id);
            }
        }
        (optics.through_water(radiance, hit.t, hit.point), object)
    }

    /// Renders a view from `world_from_camera` (the optical frame) and finds
    /// the visible litter's boxes.
    pub fn render(&self, world: &World, world_from_camera: &Isometry3<f64>, opts: &RovViewOptions) -> RovView {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let mut linear = vec![0f32; w * h * 3];
        let mut ids: Vec<u32> = vec![u32::MAX; w * h];
        let o: V3 = world_from_camera.translation.vector;
        let rot = world_from_camera.rotation.to_rotation_matrix();
        let placed = opts.world_from_base.map(|p| PlacedRov::new(&world.rov, p));
        let fp = 1.0 / self.camera.fx.max(1e-9);
        let noise_std = (opts.noise_std / 255.0) as f32;
        let frame_seed = mix64(opts.noise_seed ^ 0x0B0B);
        let in_view = world.litter_in_view(world_from_camera, self.tan_half, 0.01);
        let shadowing = world.litter_in_view(world_from_camera, self.tan_half, 0.3);
        let ctx = TraceContext { world, opts, rov: placed.as_ref(), fp, in_view: &in_view, shadowing: &shadowing };
        let trace_row = |j: usize, row: &mut [f32], row_ids: &mut [u32]| {
            for i in 0..w {
                let r = self.rays[j * w + i];
                let d = rot * Vector3::new(r[0] as f64, r[1] as f64, r[2] as f64);
                let (col, id) = if r[2] > 0.0 { self.trace(&ctx, o, d, 0) } else { (Vector3::zeros(), None) };
                if let Some(id) = id {
                    row_ids[i] = id as u32;
                }
                row[i * 3] = col.x as f32;
                row[i * 3 + 1] = col.y as f32;
                row[i * 3 + 2] = col.z as f32;
            }
        };
        par_rows2(h, w, &mut linear, &mut ids, trace_row);
        let boxes = self.boxes(world, world_from_camera, &ids);
        let data = finish(linear, w, h, opts.blur_px as f32, noise_std, frame_seed);
        RovView { image: RgbFrame { width: w as u32, height: h as u32, data }, boxes }
    }

    fn boxes(&self, world: &World, world_from_camera: &Isometry3<f64>, ids: &[u32]) -> Vec<LitterBox> {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let n = world.litter.len();
        let mut count = vec![0u64; n];
        let mut bbox = vec![[u32::MAX, u32::MAX, 0u32, 0u32]; n];
        for (idx, &id) in ids.iter().enumerate() {
            let k = id as usize;
            if k < n {
                count[k] += 1;
                let (x, y) = ((idx % w) as u32, (idx / w) as u32);
                let b = &mut bbox[k];
                b[0] = b[0].min(x);
                b[1] = b[1].min(y);
                b[2] = b[2].max(x + 1);
                b[3] = b[3].max(y + 1);
            }
        }
        let o: V3 = world_from_camera.translation.vector;
        let rot = world_from_camera.rotation.to_rotation_matrix();
        let mut out = Vec::new();
        for item in &world.litter {
            let k = item.id;
            if count[k] == 0 {
                continue;
            }
            // Projected box of the item's corners, to count its unoccluded pixels.
            let mut proj = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
            let mut behind = 0;
            for c in item.corners() {
                let pc = world_from_camera.inverse_transform_point(&Point3::from(c));
                match self.camera.project(pc) {
                    Some(p) => {
                        proj = [proj[0].min(p.x), proj[1].min(p.y), proj[2].max(p.x), proj[3].max(p.y)];
                    }
                    None => behind += 1,
                }
            }
            let mut truncation = 1.0;
            if behind == 0 && proj[0].is_finite() {
                let full = (proj[2] - proj[0] + 1.0) * (proj[3] - proj[1] + 1.0);
                let cx =
                    [proj[0].max(-0.5), proj[1].max(-0.5), proj[2].min(w as f64 - 0.5), proj[3].min(h as f64 - 0.5)];
                let clipped = (cx[2] - cx[0] + 1.0).max(0.0) * (cx[3] - cx[1] + 1.0).max(0.0);
                if full > 0.0 {
                    truncation = (clipped / full).clamp(0.0, 1.0);
                }
            } else if behind > 0 {
                truncation = (8 - behind) as f64 / 8.0;
            }
            // Unoccluded pixels inside the image: rays against this item alone.
            let (x0, y0, x1, y1) = if behind == 0 && proj[0].is_finite() {
                (
                    (proj[0].floor() - 2.0).max(0.0) as usize,
                    (proj[1].floor() - 2.0).max(0.0) as usize,
                    ((proj[2].ceil() + 2.0).max(0.0) as usize).min(w - 1),
                    ((proj[3].ceil() + 2.0).max(0.0) as usize).min(h - 1),
                )
            } else {
                (0, 0, w - 1, h - 1)
            };
            let mut alone = 0u64;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let r = self.rays[y * w + x];
                    if r[2] <= 0.0 {
                        continue;
                    }
                    let d = rot * Vector3::new(r[0] as f64, r[1] as f64, r[2] as f64);
                    if item.hit(o, d, f64::INFINITY).is_some() {
                        alone += 1;
                    }
                }
            }
            let alone = alone.max(count[k]);
            let center = Vector3::new(item.center[0], item.center[1], item.center[2]);
            out.push(LitterBox {
                id: k,
                class: item.class,
                bbox_px: bbox[k],
                visible_pixels: count[k],
                visible_fraction: (count[k] as f64 / alone as f64 * truncation).clamp(0.0, 1.0),
                distance_m: (center - o).norm(),
            });
        }
        out
    }
}

/// Renders the ROV camera's view of `world` from `world_from_camera` (the
/// `rov_camera_optical` pose in the world) with `camera`, and returns the
/// image with the ground-truth boxes of the visible litter (class, tight pixel
/// box, visible fraction) — training data for the litter detector.
///
/// Builds the ray table of `camera` on each call; to render many views with
/// one camera, keep a [`RovRenderer`].
pub fn render_rov_view(
    scenario: &Scenario,
    world: &World,
    camera: &PinholeCamera,
    world_from_camera: &Isometry3<f64>,
    options: &RovViewOptions,
) -> RovView {
    RovRenderer::new(scenario, camera.clone()).render(world, world_from_camera, options)
}

/// A random ROV-camera pose looking at the floor from inside the pool: for
/// making detector training data with [`render_rov_view`]. Returns
/// `map_from_rov_camera_optical`.
pub fn random_rov_camera_pose(scenario: &Scenario, index: u64) -> Isometry3<f64> {
    let h = |k: u64| unit_from_hash(hash3(scenario.seed, index, k));
    let p = &scenario.path;
    let [x0, x1, y0, y1] = scenario.litter.area_m;
    let x = x0 + (x1 - x0) * h(1);
    let y = y0 + (y1 - y0) * h(2);
    let z = p.depth_range_m[0] + (p.depth_range_m[1] - p.depth_range_m[0]) * h(3);
    let yaw = (h(4) - 0.5) * std::f64::consts::TAU;
    let tilt = 15.0 + 40.0 * h(5);
    let base = Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::from_euler_angles((h(6) - 0.5) * 0.06, (h(7) - 0.5) * 0.06, yaw),
    );
    base * crate::frames::base_from_rov_optical(scenario.rov_camera.translation_m, tilt)
}
