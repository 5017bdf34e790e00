//! The simulated world: the tiled pool, the litter on its floor and the ROV's
//! body, as primitives a ray can hit (planes, oriented boxes, cylinders).
//!
//! World frame ENU, origin at the pool centre on the water surface, z up; the
//! floor is at `z = -water_depth_m`. The ROV is described in `base_link` (FLU):
//! its top surface is at `z = patch_height_m - 0.002`, the patch a square at
//! `z = patch_height_m` centred on the z axis.

use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use serde::Serialize;

use crate::rng::{hash3, mix64, unit_from_hash, Rng, Stream};
use crate::scenario::{LitterClass, Scenario};
use crate::SimError;

pub(crate) type V3 = Vector3<f64>;

/// Smallest ray parameter accepted as a hit, m.
pub(crate) const EPS: f64 = 1e-7;

/// Surface properties at a hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Material {
    /// Diffuse albedo, RGB.
    pub albedo: V3,
    /// Specular strength.
    pub specular: f64,
    /// Blinn-Phong exponent.
    pub shininess: i32,
    /// Opacity (1 = opaque); transparent plastics and glass are less.
    pub opacity: f64,
}

impl Material {
    const fn matte(r: f64, g: f64, b: f64) -> Material {
        Material { albedo: Vector3::new(r, g, b), specular: 0.04, shininess: 8, opacity: 1.0 }
    }
}

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ObjectId {
    /// The pool floor.
    Floor,
    /// A pool wall.
    Wall,
    /// Litter item (index into [`World::litter`]).
    Litter(usize),
    /// The ROV's body.
    Rov,
    /// The yellow patch.
    Patch,
}

/// A ray hit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit {
    /// Ray parameter (distance for a unit direction), m.
    pub t: f64,
    /// World point.
    pub point: V3,
    /// World unit normal facing the ray.
    pub normal: V3,
    /// Surface.
    pub material: Material,
    /// Which object.
    pub object: ObjectId,
}

/// An axis-aligned primitive in some local frame.
#[derive(Clone, Copy, Debug)]
enum Shape {
    /// Box with these half sizes, centred on `center`.
    Box { half: V3 },
    /// Cylinder of `radius` along local axis `axis` (0 x, 1 y, 2 z), from
    /// `-half_length` to `half_length` around `center`.
    Cylinder { axis: usize, radius: f64, half_length: f64 },
}

/// A coloured band along a part's first axis (local x of the object).
#[derive(Clone, Copy, Debug)]
struct Band {
    x0: f64,
    x1: f64,
    material: Material,
}

#[derive(Clone, Copy, Debug)]
struct Part {
    center: V3,
    shape: Shape,
    material: Material,
    band: Option<Band>,
}

/// Ray-box (axis aligned, centred at the origin) intersection: entry t and normal.
fn hit_box(o: V3, d: V3, half: V3) -> Option<(f64, V3)> {
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    let mut axis_near = 0;
    for i in 0..3 {
        if d[i].abs() < 1e-15 {
            if o[i].abs() > half[i] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[i];
        let mut t0 = (-half[i] - o[i]) * inv;
        let mut t1 = (half[i] - o[i]) * inv;
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis_near = i;
        }
        t_far = t_far.min(t1);
        if t_near > t_far {
            return None;
        }
    }
    if t_near <= EPS || !t_near.is_finite() {
        return None;
    }
    let mut n = Vector3::zeros();
    n[axis_near] = -d[axis_near].signum();
    Some((t_near, n))
}

/// Ray-cylinder (along `axis`, centred at the origin) intersection from outside.
fn hit_cylinder(o: V3, d: V3, axis: usize, radius: f64, half_length: f64) -> Option<(f64, V3)> {
    let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut best: Option<(f64, V3)> = None;
    // Side.
    let a = d[a1] * d[a1] + d[a2] * d[a2];
    if a > 1e-15 {
        let b = o[a1] * d[a1] + o[a2] * d[a2];
        let c = o[a1] * o[a1] + o[a2] * o[a2] - radius * radius;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            if t > EPS {
                let p = o + d * t;
                if p[axis].abs() <= half_length {
                    let mut n = p;
                    n[axis] = 0.0;
                    best = Some((t, n / radius));
                }
            }
        }
    }
    // Caps.
    if d[axis].abs() > 1e-15 {
        for side in [-1.0, 1.0] {
            let t = (side * half_length - o[axis]) / d[axis];
            if t > EPS && best.is_none_or(|(bt, _)| t < bt) {
                let p = o + d * t;
                if p[a1] * p[a1] + p[a2] * p[a2] <= radius * radius {
                    let mut n = Vector3::zeros();
                    n[axis] = side;
                    best = Some((t, n));
                }
            }
        }
    }
    best
}

impl Part {
    /// Hit in the part owner's local frame: (t, local normal, local point).
    fn hit(&self, o: V3, d: V3) -> Option<(f64, V3)> {
        let lo = o - self.center;
        match self.shape {
            Shape::Box { half } => hit_box(lo, d, half),
            Shape::Cylinder { axis, radius, half_length } => hit_cylinder(lo, d, axis, radius, half_length),
        }
    }

    fn material_at(&self, local: V3) -> Material {
        match self.band {
            Some(b) if local.x >= b.x0 && local.x <= b.x1 => b.material,
            _ => self.material,
        }
    }
}

/// The nearest hit among parts in a local frame: (t, local normal, material).
fn hit_parts(parts: &[Part], o: V3, d: V3, t_max: f64) -> Option<(f64, V3, Material)> {
    let mut best: Option<(f64, V3, usize)> = None;
    for (i, part) in parts.iter().enumerate() {
        if let Some((t, n)) = part.hit(o, d) {
            if t < t_max && best.is_none_or(|(bt, _, _)| t < bt) {
                best = Some((t, n, i));
            }
        }
    }
    best.map(|(t, n, i)| (t, n, parts[i].material_at(o + d * t)))
}

/// A litter item lying on the floor.
#[derive(Clone, Debug, Serialize)]
pub struct LitterObject {
    /// Index, from 0.
    pub id: usize,
    /// Class.
    pub class: LitterClass,
    /// Colour variant.
    pub variant: String,
    /// Centre of the item's bounding box, world, m.
    pub center: [f64; 3],
    /// Heading of the long axis from world x, rad.
    pub yaw: f64,
    /// Extent along the long axis, m.
    pub length: f64,
    /// Extent across, m.
    pub width: f64,
    /// Extent up, m.
    pub height: f64,
    #[serde(skip)]
    parts: Vec<Part>,
    #[serde(skip)]
    bound_radius: f64,
    #[serde(skip)]
    cos_sin: [f64; 2],
}

impl LitterObject {
    fn center_v(&self) -> V3 {
        Vector3::new(self.center[0], self.center[1], self.center[2])
    }

    /// World -> local (x along the item's axis).
    fn to_local(&self, v: V3) -> V3 {
        let [c, s] = self.cos_sin;
        Vector3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
    }

    fn to_world(&self, v: V3) -> V3 {
        let [c, s] = self.cos_sin;
        Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// Nearest hit of a world ray with this item (before `t_max`).
    pub(crate) fn hit(&self, o: V3, d: V3, t_max: f64) -> Option<Hit> {
        // Bounding sphere first.
        let oc = o - self.center_v();
        let b = oc.dot(&d);
        let c = oc.norm_squared() - self.bound_radius * self.bound_radius;
        if c > 0.0 && (b > 0.0 || b * b < c) {
            return None;
        }
        let lo = self.to_local(oc);
        let ld = self.to_local(d);
        let (t, n, material) = hit_parts(&self.parts, lo, ld, t_max)?;
        let point = o + d * t;
        Some(Hit { t, point, normal: self.to_world(n), material, object: ObjectId::Litter(self.id) })
    }

    /// The eight corners of the bounding box, world.
    pub(crate) fn corners(&self) -> [V3; 8] {
        let mut out = [Vector3::zeros(); 8];
        for (i, corner) in out.iter_mut().enumerate() {
            let sx = if i & 1 == 0 { -0.5 } else { 0.5 };
            let sy = if i & 2 == 0 { -0.5 } else { 0.5 };
            let sz = if i & 4 == 0 { -0.5 } else { 0.5 };
            let local = Vector3::new(sx * self.length, sy * self.width, sz * self.height);
            *corner = self.center_v() + self.to_world(local);
        }
        out
    }

    /// Contact shadow the item casts on the floor at `p` (0 none .. ~0.45).
    pub(crate) fn floor_shadow(&self, p: Vector2<f64>) -> f64 {
        let dx = p.x - self.center[0];
        let dy = p.y - self.center[1];
        let r = self.bound_radius + 0.06;
        if dx * dx + dy * dy > r * r {
            return 0.0;
        }
        let l = self.to_local(Vector3::new(dx, dy, 0.0));
        let ox = (l.x.abs() - self.length / 2.0).max(0.0);
        let oy = (l.y.abs() - self.width / 2.0 * 0.8).max(0.0);
        let dist = (ox * ox + oy * oy).sqrt();
        0.45 * (-dist / 0.025).exp()
    }
}

/// Sizes of each class: (length, width, height), m.
fn class_size(class: LitterClass) -> (f64, f64, f64) {
    match class {
        LitterClass::Plastic => (0.22, 0.07, 0.07),
        LitterClass::Glass => (0.25, 0.075, 0.075),
        LitterClass::Carton => (0.20, 0.10, 0.07),
        LitterClass::Metal => (0.12, 0.066, 0.066),
    }
}

fn cyl_x(x0: f64, x1: f64, radius: f64, z: f64, material: Material, band: Option<Band>) -> Part {
    Part {
        center: Vector3::new((x0 + x1) / 2.0, 0.0, z),
        shape: Shape::Cylinder { axis: 0, radius, half_length: (x1 - x0) / 2.0 },
        material,
        band: band.map(|b| Band { x0: b.x0 - (x0 + x1) / 2.0, x1: b.x1 - (x0 + x1) / 2.0, ..b }),
    }
}

const LABEL_COLORS: [[f64; 3]; 5] =
    [[0.85, 0.15, 0.12], [0.15, 0.35, 0.80], [0.10, 0.60, 0.25], [0.95, 0.95, 0.95], [0.90, 0.55, 0.10]];

/// Where a litter item lies: floor point, heading and floor height.
struct Placement {
    x: f64,
    y: f64,
    yaw: f64,
    floor_z: f64,
}

fn make_litter(id: usize, class: LitterClass, variant: &str, at: Placement, h: u64) -> LitterObject {
    let Placement { x, y, yaw, floor_z } = at;
    let (length, width, height) = class_size(class);
    let pick = |k: u64| unit_from_hash(hash3(h, k, 0));
    let label = {
        let c = LABEL_COLORS[(pick(1) * LABEL_COLORS.len() as f64) as usize % LABEL_COLORS.len()];
        Material::matte(c[0], c[1], c[2])
    };
    let has_label = pick(2) < 0.7;
    let parts = match class {
        LitterClass::Plastic | LitterClass::Glass => {
            let r = width / 2.0;
            let (body, opacity, spec) = match (class, variant) {
                (LitterClass::Plastic, "blue") => ([0.55, 0.78, 0.95], 0.55, 0.6),
                (LitterClass::Plastic, _) => ([0.86, 0.92, 0.95], 0.45, 0.6),
                (_, "brown") => ([0.42, 0.22, 0.07], 0.85, 0.7),
                _ => ([0.12, 0.42, 0.14], 0.8, 0.7),
            };
            let glass =
                Material { albedo: Vector3::new(body[0], body[1], body[2]), specular: spec, shininess: 60, opacity };
            let half = length / 2.0;
            let body_end = half - 0.32 * length;
            let band =
                has_label.then_some(Band { x0: -half + 0.2 * length, x1: body_end - 0.08 * length, material: label });
            let cap_color = LABEL_COLORS[(pick(3) * 5.0) as usize % 5];
            let mut parts = vec![
                cyl_x(-half, body_end, r, 0.0, glass, band),
                cyl_x(body_end, body_end + 0.1 * length, r * 0.7, 0.0, glass, None),
                cyl_x(body_end + 0.1 * length, half - 0.05 * length, r * 0.38, 0.0, glass, None),
            ];
            if class == LitterClass::Plastic {
                parts.push(cyl_x(
                    half - 0.05 * length,
                    half,
                    r * 0.42,
                    0.0,
                    Material::matte(cap_color[0], cap_color[1], cap_color[2]),
                    None,
                ));
            } else {
                parts.push(cyl_x(half - 0.05 * length, half, r * 0.42, 0.0, glass, None));
            }
            parts
        }
        LitterClass::Carton => {
            let base = match variant {
                "brown" => Material::matte(0.58, 0.42, 0.26),
                _ => Material::matte(0.88, 0.88, 0.84),
            };
            let print = if variant == "brown" { Material::matte(0.40, 0.28, 0.16) } else { label };
            let x0 = -length / 2.0 + length * (0.15 + 0.2 * pick(4));
            vec![Part {
                center: Vector3::zeros(),
                shape: Shape::Box { half: Vector3::new(length / 2.0, width / 2.0, height / 2.0) },
                material: base,
                band: Some(Band { x0, x1: x0 + 0.35 * length, material: print }),
            }]
        }
        LitterClass::Metal => {
            let silver =
                Material { albedo: Vector3::new(0.78, 0.78, 0.80), specular: 0.9, shininess: 40, opacity: 1.0 };
            let body = if variant == "red" {
                Material { albedo: Vector3::new(0.78, 0.08, 0.08), specular: 0.6, shininess: 30, opacity: 1.0 }
            } else {
                Material { specular: 0.9, ..label }
            };
            let half = length / 2.0;
            vec![cyl_x(
                -half,
                half,
                width / 2.0,
                0.0,
                silver,
                Some(Band { x0: -half + 0.012, x1: half - 0.012, material: body }),
            )]
        }
    };
    let bound_radius = (length * length + width * width + height * height).sqrt() / 2.0 + 1e-3;
    LitterObject {
        id,
        class,
        variant: variant.to_string(),
        center: [x, y, floor_z + height / 2.0],
        yaw,
        length,
        width,
        height,
        parts,
        bound_radius,
        cos_sin: [yaw.cos(), yaw.sin()],
    }
}

/// The ROV's body, in `base_link`.
#[derive(Clone, Debug)]
pub(crate) struct RovBody {
    parts: Vec<Part>,
    patch_half: f64,
    patch_z: f64,
    patch_material: Material,
    bound_center: V3,
    bound_radius: f64,
    /// Axis-aligned box around every part and the patch, in base_link: centre, half sizes.
    aabb: (V3, V3),
    half_footprint: [f64; 2],
    bottom_z: f64,
}

impl RovBody {
    fn new(scenario: &Scenario) -> RovBody {
        let r = &scenario.rov;
        let [l, w, h] = r.body_size_m;
        let top = r.patch_height_m - 0.002;
        let bottom = top - h;
        let black = Material::matte(0.05, 0.05, 0.055);
        let grey = Material::matte(0.16, 0.16, 0.17);
        let blue = Material { albedo: Vector3::new(0.08, 0.24, 0.62), specular: 0.2, shininess: 20, opacity: 1.0 };
        let acrylic = Material { albedo: Vector3::new(0.30, 0.40, 0.50), specular: 0.5, shininess: 40, opacity: 1.0 };
        let boxed = |x0: f64, x1: f64, y0: f64, y1: f64, z0: f64, z1: f64, material: Material| Part {
            center: Vector3::new((x0 + x1) / 2.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0),
            shape: Shape::Box { half: Vector3::new((x1 - x0) / 2.0, (y1 - y0) / 2.0, (z1 - z0) / 2.0) },
            material,
            band: None,
        };
        let cyl = |axis: usize, c: V3, radius: f64, length: f64, material: Material| Part {
            center: c,
            shape: Shape::Cylinder { axis, radius, half_length: length / 2.0 },
            material,
            band: None,
        };
        let (hl, hw) = (l / 2.0, w / 2.0);
        let plate = 0.012f64.min(hw / 4.0);
        let mut parts = vec![
            // Side frame plates.
            boxed(-hl, hl, hw - plate, hw, bottom, top - 0.01, black),
            boxed(-hl, hl, -hw, -hw + plate, bottom, top - 0.01, black),
            // Top cover plate the patch is stuck on.
            boxed(-0.35 * l, 0.35 * l, -0.3 * w, 0.3 * w, top - 0.008, top, grey),
            // Buoyancy blocks.
            boxed(-0.28 * l, 0.28 * l, 0.3 * w, hw - plate, top - 0.35 * h, top - 0.004, black),
            boxed(-0.28 * l, 0.28 * l, -hw + plate, -0.3 * w, top - 0.35 * h, top - 0.004, black),
            // Electronics tube and battery tube.
            cyl(0, Vector3::new(0.02 * l, 0.0, top - 0.34 * h), 0.11 * w + 0.012, 0.9 * l, acrylic),
            cyl(0, Vector3::new(0.0, 0.0, bottom + 0.2 * h), 0.1 * w, 0.65 * l, grey),
            // Skid plate.
            boxed(-hl + 0.02, hl - 0.02, -hw + plate, hw - plate, bottom, bottom + 0.01, black),
        ];
        // Vertical thrusters (blue) at the corners, horizontal ones below.
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            parts.push(cyl(2, Vector3::new(sx * 0.41 * l, sy * 0.36 * w, top - 0.2 * h), 0.13 * w, 0.2 * h, blue));
            parts.push(cyl(0, Vector3::new(sx * 0.36 * l, sy * 0.36 * w, bottom + 0.3 * h), 0.11 * w, 0.2 * l, black));
        }
        let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
        for part in &parts {
            let half = match part.shape {
                Shape::Box { half } => half,
                Shape::Cylinder { axis, radius, half_length } => {
                    let mut e = Vector3::repeat(radius);
                    e[axis] = half_length;
                    e
                }
            };
            lo = lo.inf(&(part.center - half));
            hi = hi.sup(&(part.center + half));
        }
        let ph = r.patch_size_m / 2.0;
        lo = lo.inf(&Vector3::new(-ph, -ph, r.patch_height_m)) - Vector3::repeat(1e-3);
        hi = hi.sup(&Vector3::new(ph, ph, r.patch_height_m)) + Vector3::repeat(1e-3);
        let aabb = ((lo + hi) / 2.0, (hi - lo) / 2.0);
        let bound_center = aabb.0;
        let bound_radius = aabb.1.norm() + 1e-3;
        let pc = r.patch_color;
        RovBody {
            parts,
            patch_half: r.patch_size_m / 2.0,
            patch_z: r.patch_height_m,
            patch_material: Material {
                albedo: Vector3::new(pc[0], pc[1], pc[2]),
                specular: 0.05,
                shininess: 10,
                opacity: 1.0,
            },
            bound_center,
            bound_radius,
            aabb,
            half_footprint: [hl, hw],
            bottom_z: bottom,
        }
    }
}

/// The ROV placed in the world for one instant.
#[derive(Clone, Debug)]
pub(crate) struct PlacedRov<'a> {
    body: &'a RovBody,
    world_from_base: Isometry3<f64>,
    bound_center_world: V3,
    yaw_sin_cos: (f64, f64),
}

impl<'a> PlacedRov<'a> {
    /// The body at `world_from_base`.
    pub(crate) fn new(body: &'a RovBody, world_from_base: Isometry3<f64>) -> Self {
        let bound_center_world = (world_from_base * Point3::from(body.bound_center)).coords;
        let yaw_sin_cos = world_from_base.rotation.euler_angles().2.sin_cos();
        PlacedRov { body, world_from_base, bound_center_world, yaw_sin_cos }
    }

    /// Whether the ray may hit the body before `t_max` (bounding sphere).
    pub(crate) fn may_hit(&self, o: V3, d: V3, t_max: f64) -> bool {
        let oc = o - self.bound_center_world;
        let b = oc.dot(&d);
        let c = oc.norm_squared() - self.body.bound_radius * self.body.bound_radius;
        let disc = b * b - c;
        disc >= 0.0 && -b - disc.sqrt() < t_max && -b + disc.sqrt() > 0.0
    }

    /// Nearest hit of a world ray with the body or the patch.
    pub(crate) fn hit(&self, o: V3, d: V3, t_max: f64) -> Option<Hit> {
        if !self.may_hit(o, d, t_max) {
            return None;
        }
        let inv = self.world_from_base.inverse();
        let lo = (inv * Point3::from(o)).coords;
        let ld = inv.rotation * d;
        let (c, half) = self.body.aabb;
        let rel = lo - c;
        let inside = rel.x.abs() <= half.x && rel.y.abs() <= half.y && rel.z.abs() <= half.z;
        if !inside && hit_box(rel, ld, half).is_none_or(|(t, _)| t >= t_max) {
            return None;
        }
        let mut best = hit_parts(&self.body.parts, lo, ld, t_max).map(|(t, n, m)| (t, n, m, ObjectId::Rov));
        // The patch: a square seen from above.
        if ld.z < 0.0 {
            let t = (self.body.patch_z - lo.z) / ld.z;
            if t > EPS && best.as_ref().is_none_or(|b| t < b.0) && t < t_max {
                let p = lo + ld * t;
                if p.x.abs() <= self.body.patch_half && p.y.abs() <= self.body.patch_half {
                    best = Some((t, Vector3::z(), self.body.patch_material, ObjectId::Patch));
                }
            }
        }
        best.map(|(t, n, material, object)| Hit {
            t,
            point: o + d * t,
            normal: self.world_from_base.rotation * n,
            material,
            object,
        })
    }

    /// World centre and radius of the body's bounding sphere.
    pub(crate) fn bounding_sphere(&self) -> (V3, f64) {
        (self.bound_center_world, self.body.bound_radius)
    }

    /// Corners of the region where [`PlacedRov::shadow`] can be non-zero, at
    /// the floor and 0.2 m above it.
    pub(crate) fn shadow_corners(&self, floor_z: f64) -> Vec<V3> {
        let c = self.world_from_base.translation.vector;
        let [hl, hw] = self.body.half_footprint;
        let pen = 0.05 + 0.45 * (c.z + self.body.bottom_z - floor_z).max(0.0);
        let (s, co) = self.yaw_sin_cos;
        let mut out = Vec::with_capacity(8);
        for (lx, ly) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let (x, y) = (lx * (hl + pen), ly * (hw + pen));
            // A sloped floor dips below the height under the ROV by a few centimetres.
            for z in [floor_z - 0.05, floor_z + 0.2] {
                out.push(Vector3::new(c.x + co * x - s * y, c.y + s * x + co * y, z));
            }
        }
        out
    }

    /// Fraction of the light from above the body blocks at world point `p`
    /// (a soft shadow, 0 = none).
    pub(crate) fn shadow(&self, p: V3) -> f64 {
        let c = self.world_from_base.translation.vector;
        let height = c.z + self.body.bottom_z - p.z;
        if height <= 0.0 {
            return 0.0;
        }
        let (dx, dy) = (p.x - c.x, p.y - c.y);
        let [hl, hw] = self.body.half_footprint;
        let pen = 0.05 + 0.45 * height;
        let reach = hl + hw + pen;
        if dx * dx + dy * dy > reach * reach {
            return 0.0;
        }
        let (s, co) = self.yaw_sin_cos;
        let lx = co * dx + s * dy;
        let ly = -s * dx + co * dy;
        let soft = |v: f64, half: f64| ((half + pen - v.abs()) / (2.0 * pen)).clamp(0.0, 1.0);
        0.55 * soft(lx, hl) * soft(ly, hw) / (1.0 + 1.5 * height)
    }
}

/// The static world: pool and litter, plus the ROV's body model.
#[derive(Clone, Debug)]
pub struct World {
    pub(crate) half_x: f64,
    pub(crate) half_y: f64,
    /// The floor's height at the pool's centre, m.
    pub(crate) floor_z: f64,
    /// Its rise per metre along x and y.
    pub(crate) floor_slope: [f64; 2],
    pub(crate) wall_top_z: f64,
    tile: f64,
    grout: f64,
    tile_color: V3,
    grout_color: V3,
    tile_seed: u64,
    pub(crate) litter: Vec<LitterObject>,
    pub(crate) rov: RovBody,
}

impl World {
    /// Builds the pool, places the litter (hand-placed items, then the
    /// seeded random ones, kept `min_separation_m` apart) and the ROV model.
    ///
    /// # Errors
    ///
    /// [`SimError::Invalid`] naming `litter` if the random items cannot be
    /// placed (area too small for the count and separation).
    pub fn new(scenario: &Scenario) -> Result<World, SimError> {
        scenario.validate()?;
        let pool = &scenario.pool;
        let floor_z = -pool.water_depth_m;
        let floor_at = |x: f64, y: f64| floor_z + pool.floor_slope[0] * x + pool.floor_slope[1] * y;
        let mut rng = Rng::new(scenario.seed, Stream::Litter);
        let mut litter: Vec<LitterObject> = Vec::new();
        for item in &scenario.litter.items {
            let variants = item.class.variants();
            let variant = match &item.variant {
                Some(v) => v.clone(),
                None => variants[rng.index(variants.len())].to_string(),
            };
            let h = rng.next_u64();
            litter.push(make_litter(
                litter.len(),
                item.class,
                &variant,
                Placement {
                    x: item.x_m,
                    y: item.y_m,
                    yaw: item.yaw_deg.to_radians(),
                    floor_z: floor_at(item.x_m, item.y_m),
                },
                h,
            ));
        }
        let lt = &scenario.litter;
        let [x0, x1, y0, y1] = lt.area_m;
        let (hx, hy) = (pool.length_m / 2.0 - 0.15, pool.width_m / 2.0 - 0.15);
        let (x0, x1, y0, y1) = (x0.max(-hx), x1.min(hx), y0.max(-hy), y1.min(hy));
        for class in LitterClass::ALL {
            let count = match class {
                LitterClass::Plastic => lt.plastic,
                LitterClass::Glass => lt.glass,
                LitterClass::Carton => lt.carton,
                LitterClass::Metal => lt.metal,
            };
            for _ in 0..count {
                let mut placed = false;
                for _ in 0..5000 {
                    let x = rng.range(x0.min(x1), x1.max(x0));
                    let y = rng.range(y0.min(y1), y1.max(y0));
                    let far = litter.iter().all(|o| {
                        let (dx, dy) = (o.center[0] - x, o.center[1] - y);
                        dx * dx + dy * dy >= lt.min_separation_m * lt.min_separation_m
                    });
                    if far {
                        let yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
                        let variants = class.variants();
                        let variant = variants[rng.index(variants.len())];
                        let h = rng.next_u64();
                        let floor_z = floor_at(x, y);
                        litter.push(make_litter(litter.len(), class, variant, Placement { x, y, yaw, floor_z }, h));
                        placed = true;
                        break;
                    }
                }
                if !placed {
                    return Err(SimError::Invalid {
                        key: "litter".into(),
                        reason: format!(
                            "cannot place {} more item(s) {} m apart inside litter.area_m {:?}: lower the counts or min_separation_m",
                            count,
                            lt.min_separation_m,
                            lt.area_m
                        ),
                    });
                }
            }
        }
        Ok(World {
            half_x: pool.length_m / 2.0,
            half_y: pool.width_m / 2.0,
            floor_z,
            floor_slope: pool.floor_slope,
            wall_top_z: pool.wall_height_m,
            tile: pool.tile_size_m,
            grout: pool.grout_width_m,
            tile_color: Vector3::from(pool.tile_color),
            grout_color: Vector3::from(pool.grout_color),
            tile_seed: Rng::new(scenario.seed, Stream::Tiles).next_u64(),
            litter,
            rov: RovBody::new(scenario),
        })
    }

    /// The floor's height at (x, y), m.
    pub(crate) fn floor_height(&self, x: f64, y: f64) -> f64 {
        self.floor_z + self.floor_slope[0] * x + self.floor_slope[1] * y
    }

    /// The litter items.
    pub fn litter(&self) -> &[LitterObject] {
        &self.litter
    }

    /// Tile albedo at tile coordinates (u, v), box-filtered over `footprint` metres.
    fn tile_albedo(&self, u: f64, v: f64, footprint: f64) -> V3 {
        let s = self.tile;
        let (iu, iv) = (crate::render::fast_floor(u / s) as f64, crate::render::fast_floor(v / s) as f64);
        let du = (u - (iu + 0.5) * s).abs(); // distance from the tile centre
        let dv = (v - (iv + 0.5) * s).abs();
        let edge = s / 2.0 - self.grout / 2.0;
        let fp = footprint.max(1e-6);
        let cover = |d: f64| ((d - edge) / fp + 0.5).clamp(0.0, 1.0);
        let g = cover(du).max(cover(dv)).min(1.0);
        let h = mix64(
            self.tile_seed
                ^ (iu as i64 as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (iv as i64 as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
        );
        let tint = 0.95 + 0.08 * unit_from_hash(h);
        self.tile_color * tint * (1.0 - g) + self.grout_color * g
    }

    /// Nearest hit of a ray under water with the pool (floor, walls) and the
    /// litter, skipping litter item `skip`. `footprint_per_m` is the pixel
    /// footprint per metre of distance (for grout anti-aliasing).
    pub(crate) fn trace_static(&self, o: V3, d: V3, skip: Option<usize>, footprint_per_m: f64) -> Option<Hit> {
        self.trace_static_among(o, d, skip, footprint_per_m, None)
    }

    /// [`World::trace_static`] against only the litter items listed in
    /// `items` (all when `None`).
    pub(crate) fn trace_static_among(
        &self,
        o: V3,
        d: V3,
        skip: Option<usize>,
        footprint_per_m: f64,
        items: Option<&[usize]>,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        // Floor: the plane z = floor_z + sx·x + sy·y.
        let [sx, sy] = self.floor_slope;
        let closing = d.z - sx * d.x - sy * d.y;
        if closing < 0.0 {
            let t = (self.floor_z + sx * o.x + sy * o.y - o.z) / closing;
            if t > EPS {
                let p = o + d * t;
                if p.x.abs() <= self.half_x && p.y.abs() <= self.half_y {
                    let albedo = self.tile_albedo(p.x, p.y, footprint_per_m * t / (-closing).max(0.2));
                    best = Some(Hit {
                        t,
                        point: p,
                        normal: Vector3::new(-sx, -sy, 1.0).normalize(),
                        material: Material { albedo, specular: 0.08, shininess: 30, opacity: 1.0 },
                        object: ObjectId::Floor,
                    });
                }
            }
        }
        // Walls.
        for (axis, half) in [(0usize, self.half_x), (1usize, self.half_y)] {
            if d[axis].abs() < 1e-12 {
                continue;
            }
            let side = d[axis].signum();
            let t = (side * half - o[axis]) / d[axis];
            if t > EPS && best.as_ref().is_none_or(|b| t < b.t) {
                let p = o + d * t;
                let other = 1 - axis;
                let other_half = if axis == 0 { self.half_y } else { self.half_x };
                let floor = self.floor_height(p.x, p.y);
                if p[other].abs() <= other_half && p.z >= floor && p.z <= self.wall_top_z {
                    let mut n = Vector3::zeros();
                    n[axis] = -side;
                    let cos = d[axis].abs().max(0.2);
                    let albedo = self.tile_albedo(p[other], p.z - floor, footprint_per_m * t / cos);
                    best = Some(Hit {
                        t,
                        point: p,
                        normal: n,
                        material: Material { albedo, specular: 0.08, shininess: 30, opacity: 1.0 },
                        object: ObjectId::Wall,
                    });
                }
            }
        }
        let mut t_max = best.as_ref().map_or(f64::INFINITY, |b| b.t);
        let mut test = |item: &LitterObject| {
            if Some(item.id) == skip {
                return;
            }
            if let Some(hit) = item.hit(o, d, t_max) {
                t_max = hit.t;
                best = Some(hit);
            }
        };
        match items {
            Some(ids) => ids.iter().filter_map(|&k| self.litter.get(k)).for_each(&mut test),
            None => self.litter.iter().for_each(&mut test),
        }
        best
    }

    /// Contact shadows of the litter on the floor at `p`, as a light factor (1 = none).
    pub(crate) fn litter_shadow(&self, p: V3) -> f64 {
        self.litter_shadow_among(p, None)
    }

    /// [`World::litter_shadow`] of only the items listed (all when `None`).
    pub(crate) fn litter_shadow_among(&self, p: V3, items: Option<&[usize]>) -> f64 {
        if p.z > self.floor_height(p.x, p.y) + 1e-6 {
            return 1.0;
        }
        let xy = Vector2::new(p.x, p.y);
        let mut light = 1.0;
        match items {
            Some(ids) => {
                for item in ids.iter().filter_map(|&k| self.litter.get(k)) {
                    light *= 1.0 - item.floor_shadow(xy);
                }
            }
            None => {
                for item in &self.litter {
                    light *= 1.0 - item.floor_shadow(xy);
                }
            }
        }
        light
    }

    /// Items whose bounding sphere grown by `margin` may be seen from a camera
    /// at `world_from_camera` with half-angle tangents `tan_half` (x, y).
    pub(crate) fn litter_in_view(
        &self,
        world_from_camera: &Isometry3<f64>,
        tan_half: [f64; 2],
        margin: f64,
    ) -> Vec<usize> {
        let [tx, ty] = tan_half;
        let (nx, ny) = ((1.0 + tx * tx).sqrt(), (1.0 + ty * ty).sqrt());
        self.litter
            .iter()
            .filter(|item| {
                let c = world_from_camera.inverse_transform_point(&Point3::from(item.center_v()));
                let r = item.bound_radius + margin;
                !(c.z < -r
                    || (c.x - tx * c.z) / nx > r
                    || (-c.x - tx * c.z) / nx > r
                    || (c.y - ty * c.z) / ny > r
                    || (-c.y - ty * c.z) / ny > r)
            })
            .map(|item| item.id)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_and_cylinders_are_hit_from_outside() {
        let (t, n) = hit_box(Vector3::new(0.0, 0.0, 5.0), -Vector3::z(), Vector3::new(1.0, 1.0, 1.0)).unwrap();
        assert!((t - 4.0).abs() < 1e-12 && n == Vector3::z());
        let (t, n) = hit_cylinder(Vector3::new(0.0, 0.0, 5.0), -Vector3::z(), 0, 0.5, 1.0).unwrap();
        assert!((t - 4.5).abs() < 1e-12 && (n - Vector3::z()).norm() < 1e-12);
        let (t, n) = hit_cylinder(Vector3::new(5.0, 0.0, 0.0), -Vector3::x(), 0, 0.5, 1.0).unwrap();
        assert!((t - 4.0).abs() < 1e-12 && n == Vector3::x());
        assert!(hit_cylinder(Vector3::new(0.0, 2.0, 5.0), -Vector3::z(), 0, 0.5, 1.0).is_none());
    }

    #[test]
    fn litter_is_placed_apart_inside_the_area() {
        let s = Scenario::default();
        let w = World::new(&s).unwrap();
        assert_eq!(w.litter.len(), 8);
        for a in &w.litter {
            assert!((a.center[2] - (-1.0 + a.height / 2.0)).abs() < 1e-12);
            for b in &w.litter {
                if a.id != b.id {
                    let d = ((a.center[0] - b.center[0]).powi(2) + (a.center[1] - b.center[1]).powi(2)).sqrt();
                    assert!(d >= 0.4);
                }
            }
        }
        let mut crowded = Scenario::default();
        crowded.litter.plastic = 200;
        let err = World::new(&crowded).unwrap_err().to_string();
        assert!(err.contains("litter"), "{err}");
    }
}
