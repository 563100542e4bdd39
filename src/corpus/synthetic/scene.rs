//! CPU rendering of the synthetic speaker for a rectified stereo rig (§2.1.1's recording setup): two identical
//! pinhole cameras, the right one `baseline_m` along +x of the left, both looking along +z. One 3-D scene is
//! seen by both, so disparities are physical (d = f·B / Z) and a stereo tracker can triangulate.
//!
//! The static part — a textured wall (no skin hues), the speaker's shirt and neck — is ray-cast once per view
//! with its depth. Each frame the head mesh is posed (X_cam = R·X_head + t), lit per vertex (ambient, a key
//! light from the upper left, a fill from the right, a weak view-dependent Blinn–Phong highlight), and
//! rasterised with a z-buffer against the static depth, with perspective-correct texture coordinates.

use std::f32::consts::PI;

use super::head::HeadModel;
use super::noise::{fbm3, hash01, value3};
use crate::corpus::manifest::StereoCalibration;

/// Where things stand in the left-camera frame (metres).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SceneLayout {
    /// Head centre at rest (between the two cameras, in front of them).
    pub head_rest_centre_m: [f64; 3],
    /// The neck pivot the head rotates about, in the head frame.
    pub pivot_in_head_m: [f64; 3],
    pub wall_z_m: f64,
    pub torso_centre_m: [f64; 3],
    pub torso_half_axes_m: [f64; 3],
    pub neck_radius_m: f64,
    /// Neck from this y (inside the head) down to the torso.
    pub neck_y_range_m: [f64; 2],
}

impl SceneLayout {
    pub fn for_baseline(baseline_m: f64) -> Self {
        let hx = baseline_m / 2.0;
        Self {
            head_rest_centre_m: [hx, -0.025, 0.80],
            pivot_in_head_m: [0.0, 0.095, 0.025],
            wall_z_m: 2.4,
            torso_centre_m: [hx, 0.31, 0.87],
            torso_half_axes_m: [0.25, 0.17, 0.12],
            neck_radius_m: 0.052,
            neck_y_range_m: [0.0, 0.30],
        }
    }
}

/// A head pose: X_cam = R·X_head + t (left-camera frame).
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub rotation: [[f32; 3]; 3],
    pub translation: [f32; 3],
}

#[derive(Debug, Clone, Copy)]
struct Camera {
    focal_px: f32,
    cx: f32,
    cy: f32,
    origin_x_m: f32,
}

struct StaticView {
    rgb: Vec<u8>,
    inv_depth: Vec<f32>,
}

/// Per-thread buffers for [`Scene::render_pair`].
#[derive(Default)]
pub struct Scratch {
    depth: Vec<f32>,
    world: Vec<[f32; 3]>,
    diffuse: Vec<f32>,
    normal: Vec<[f32; 3]>,
    /// Screen x, y, 1/z, diffuse light and specular light per vertex for the current view.
    screen: Vec<[f32; 5]>,
}

pub struct Scene {
    width: usize,
    height: usize,
    cams: [Camera; 2],
    statics: [StaticView; 2],
    head: HeadModel,
}

const AMBIENT: f32 = 0.30;
const KEY_WEIGHT: f32 = 0.72;
const FILL_WEIGHT: f32 = 0.22;
const SPEC_EXPONENT: i32 = 24;

fn normalize(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / l)
}
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// Towards the key light (upper left, in front).
fn key_light() -> [f32; 3] {
    normalize([-0.45, -0.55, -0.70])
}
/// Towards the fill light (right, in front).
fn fill_light() -> [f32; 3] {
    normalize([0.65, -0.05, -0.75])
}

fn lambert(n: [f32; 3]) -> f32 {
    AMBIENT
        + KEY_WEIGHT * dot(n, key_light()).max(0.0)
        + FILL_WEIGHT * dot(n, fill_light()).max(0.0)
}

/// ⌊x⌋ without a libm call (x within the i32 range).
#[inline]
pub(crate) fn fast_floor(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) > x { t - 1 } else { t }
}

/// ⌈x⌉ without a libm call.
#[inline]
fn fast_ceil(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) < x { t + 1 } else { t }
}

fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl Scene {
    pub fn new(cal: &StereoCalibration, layout: &SceneLayout, head: HeadModel, seed: u32) -> Self {
        let [w, h] = cal.image_size.map(|v| v as usize);
        let cam = |x: f64| Camera {
            focal_px: cal.focal_px as f32,
            cx: cal.principal_point_px[0] as f32,
            cy: cal.principal_point_px[1] as f32,
            origin_x_m: x as f32,
        };
        let cams = [cam(0.0), cam(cal.baseline_m)];
        let statics = cams.map(|c| render_static(&c, w, h, layout, seed));
        Self {
            width: w,
            height: h,
            cams,
            statics,
            head,
        }
    }

    /// The head model being rendered.
    pub fn head(&self) -> &HeadModel {
        &self.head
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }

    /// Projects a left-camera-frame point into view 0 (left) or 1 (right): pixel `[x, y]` (centres at
    /// integer coordinates) or `None` behind the camera.
    pub fn project(&self, view: usize, p: [f64; 3]) -> Option<[f64; 2]> {
        let c = &self.cams[view];
        let z = p[2];
        (z > 1e-6).then(|| {
            [
                c.focal_px as f64 * (p[0] - c.origin_x_m as f64) / z + c.cx as f64,
                c.focal_px as f64 * p[1] / z + c.cy as f64,
            ]
        })
    }

    /// Renders the head at `pose` into both views: RGB24 frames, rows top to bottom.
    pub fn render_pair(&self, pose: &Pose, s: &mut Scratch) -> [Vec<u8>; 2] {
        let n = self.head.positions.len();
        s.world.resize(n, [0.0; 3]);
        s.normal.resize(n, [0.0; 3]);
        s.diffuse.resize(n, 0.0);
        s.screen.resize(n, [0.0; 5]);
        let r = pose.rotation;
        let rot = |v: [f32; 3]| {
            [
                r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
                r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
                r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
            ]
        };
        let t = pose.translation;
        for k in 0..n {
            let p = rot(self.head.positions[k]);
            s.world[k] = [p[0] + t[0], p[1] + t[1], p[2] + t[2]];
            let nw = rot(self.head.normals[k]);
            s.normal[k] = nw;
            s.diffuse[k] = lambert(nw);
        }
        let key = key_light();
        [0, 1].map(|view| {
            let cam = self.cams[view];
            let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
            for k in 0..n {
                let w = s.world[k];
                let iz = 1.0 / w[2].max(1e-4);
                let sx = cam.focal_px * (w[0] - cam.origin_x_m) * iz + cam.cx;
                let sy = cam.focal_px * w[1] * iz + cam.cy;
                let v = normalize([cam.origin_x_m - w[0], -w[1], -w[2]]);
                let hv = normalize([key[0] + v[0], key[1] + v[1], key[2] + v[2]]);
                let spec =
                    self.head.shininess[k] * dot(s.normal[k], hv).max(0.0).powi(SPEC_EXPONENT);
                s.screen[k] = [sx, sy, iz, s.diffuse[k], spec];
                x0 = x0.min(sx);
                y0 = y0.min(sy);
                x1 = x1.max(sx);
                y1 = y1.max(sy);
            }
            let st = &self.statics[view];
            let mut out = st.rgb.clone();
            let (w, h) = (self.width, self.height);
            s.depth.resize(w * h, 0.0);
            let bx0 = (x0.floor().max(0.0) as usize).min(w);
            let bx1 = ((x1.ceil() + 1.0).max(0.0) as usize).min(w);
            let by0 = (y0.floor().max(0.0) as usize).min(h);
            let by1 = ((y1.ceil() + 1.0).max(0.0) as usize).min(h);
            for y in by0..by1 {
                let row = y * w;
                s.depth[row + bx0..row + bx1].copy_from_slice(&st.inv_depth[row + bx0..row + bx1]);
            }
            self.raster(&s.screen, &mut s.depth, &mut out);
            out
        })
    }

    fn raster(&self, screen: &[[f32; 5]], depth: &mut [f32], out: &mut [u8]) {
        let (w, h) = (self.width as i32, self.height as i32);
        let head = &self.head;
        for tri in &head.triangles {
            let [ia, ib, ic] = tri.map(|k| k as usize);
            let (a, b, c) = (screen[ia], screen[ib], screen[ic]);
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            // Outward triangles facing the camera wind negatively in (x right, y down) screen space.
            if area >= -1e-9 {
                continue;
            }
            let minx = fast_ceil(a[0].min(b[0]).min(c[0])).max(0);
            let maxx = fast_floor(a[0].max(b[0]).max(c[0])).min(w - 1);
            let miny = fast_ceil(a[1].min(b[1]).min(c[1])).max(0);
            let maxy = fast_floor(a[1].max(b[1]).max(c[1])).min(h - 1);
            if minx > maxx || miny > maxy {
                continue;
            }
            let inv_area = 1.0 / area;
            let (ua, ub, uc) = (head.uv[ia], head.uv[ib], head.uv[ic]);
            for py in miny..=maxy {
                let fy = py as f32;
                for px in minx..=maxx {
                    let fx = px as f32;
                    let w0 = ((c[0] - b[0]) * (fy - b[1]) - (c[1] - b[1]) * (fx - b[0])) * inv_area;
                    let w1 = ((a[0] - c[0]) * (fy - c[1]) - (a[1] - c[1]) * (fx - c[0])) * inv_area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let iz = w0 * a[2] + w1 * b[2] + w2 * c[2];
                    let di = py as usize * self.width + px as usize;
                    if iz <= depth[di] {
                        continue;
                    }
                    depth[di] = iz;
                    let inv = 1.0 / iz;
                    let (q0, q1, q2) = (w0 * a[2] * inv, w1 * b[2] * inv, w2 * c[2] * inv);
                    let u = q0 * ua[0] + q1 * ub[0] + q2 * uc[0];
                    let v = q0 * ua[1] + q1 * ub[1] + q2 * uc[1];
                    let diff = q0 * a[3] + q1 * b[3] + q2 * c[3];
                    let spec = q0 * a[4] + q1 * b[4] + q2 * c[4];
                    let alb = head.texture.sample(u, v);
                    let o = di * 3;
                    out[o] = to_u8(alb[0] * diff + spec);
                    out[o + 1] = to_u8(alb[1] * diff + spec);
                    out[o + 2] = to_u8(alb[2] * diff + spec);
                }
            }
        }
    }
}

/// A framed picture on the wall (non-skin colours, with a pattern so that the background has texture).
#[derive(Debug, Clone, Copy)]
struct Poster {
    rect: [f64; 4],
    a: [f32; 3],
    b: [f32; 3],
    pattern: u32,
    freq: f32,
}

/// Background colours: blues, teals, greens, purples, greys and white — no skin hues.
const PALETTE: [[f32; 3]; 8] = [
    [0.10, 0.45, 0.50],
    [0.12, 0.16, 0.40],
    [0.20, 0.50, 0.25],
    [0.40, 0.25, 0.52],
    [0.90, 0.90, 0.92],
    [0.25, 0.27, 0.30],
    [0.55, 0.70, 0.80],
    [0.30, 0.40, 0.20],
];

fn posters(seed: u32) -> Vec<Poster> {
    let mut out = Vec::new();
    let mut k = 0;
    while out.len() < 7 && k < 200 {
        let kk = k;
        let r = |i: u32| hash01(kk, i as i32, 17, seed) as f64;
        let (w, h) = (0.22 + 0.30 * r(0), 0.18 + 0.30 * r(1));
        let (x0, y0) = (-1.05 + 2.1 * r(2) - w / 2.0, -0.80 + 1.2 * r(3) - h / 2.0);
        let rect = [x0, y0, x0 + w, y0 + h];
        k += 1;
        let overlaps = out.iter().any(|p: &Poster| {
            rect[0] < p.rect[2] + 0.05
                && p.rect[0] < rect[2] + 0.05
                && rect[1] < p.rect[3] + 0.05
                && p.rect[1] < rect[3] + 0.05
        });
        if overlaps {
            continue;
        }
        let ia = (r(4) * 8.0) as usize % 8;
        let ib = (ia + 1 + (r(5) * 7.0) as usize) % 8;
        out.push(Poster {
            rect,
            a: PALETTE[ia],
            b: PALETTE[ib],
            pattern: (r(6) * 4.0) as u32,
            freq: 12.0 + 30.0 * r(7) as f32,
        });
    }
    out
}

fn wall_albedo(x: f64, y: f64, posters: &[Poster], seed: u32) -> [f32; 3] {
    let p = [x as f32, y as f32, 0.0];
    let v = 1.0 + 0.08 * fbm3(p, 4.0, 3, seed ^ 0x301) + 0.05 * value3(p.map(|c| c * 60.0), seed);
    let mut c = [0.52 * v, 0.58 * v, 0.64 * v];
    for q in posters {
        let [x0, y0, x1, y1] = q.rect;
        if x < x0 || x > x1 || y < y0 || y > y1 {
            continue;
        }
        let border = 0.015;
        if x < x0 + border || x > x1 - border || y < y0 + border || y > y1 - border {
            c = [0.16, 0.16, 0.18];
            break;
        }
        let (u, w) = ((x - x0) as f32, (y - y0) as f32);
        let t = match q.pattern {
            0 => ((2.0 * PI * q.freq * w).sin() > 0.0) as u32 as f32,
            1 => ((((u * q.freq) as i32 + (w * q.freq) as i32) & 1) == 0) as u32 as f32,
            2 => smoothstep(-0.05, 0.05, fbm3(p, q.freq * 0.6, 3, seed ^ 0x77)),
            _ => {
                let cx = ((x0 + x1) / 2.0) as f32;
                let cy = ((y0 + y1) / 2.0) as f32;
                let r = ((x as f32 - cx).powi(2) + (y as f32 - cy).powi(2)).sqrt();
                ((2.0 * PI * q.freq * r).sin() > 0.0) as u32 as f32
            }
        };
        let grain = 1.0 + 0.06 * value3(p.map(|c| c * 150.0), seed ^ 0x5);
        c = [0, 1, 2].map(|k| (q.a[k] + (q.b[k] - q.a[k]) * t) * grain);
        break;
    }
    c
}

fn shirt_albedo(p: [f64; 3], seed: u32) -> [f32; 3] {
    let q = p.map(|v| v as f32);
    let weave = value3(q.map(|c| c * 650.0), seed ^ 0x401);
    let folds = fbm3(q, 14.0, 3, seed ^ 0x402);
    let v = 0.92 + 0.08 * weave + 0.12 * folds;
    [0.16 * v, 0.27 * v, 0.45 * v]
}

fn neck_albedo(p: [f64; 3], seed: u32) -> [f32; 3] {
    let q = p.map(|v| v as f32);
    let v = 1.0 + 0.07 * fbm3(q, 70.0, 3, seed ^ 0x11) + 0.04 * value3(q.map(|c| c * 420.0), seed);
    [0.80 * v, 0.58 * v, 0.48 * v]
}

/// Ray-casts the static scene for one camera: colour and 1/z per pixel.
fn render_static(cam: &Camera, w: usize, h: usize, l: &SceneLayout, seed: u32) -> StaticView {
    use rayon::prelude::*;
    let posters = posters(seed);
    let mut rgb = vec![0u8; w * h * 3];
    let mut inv_depth = vec![0f32; w * h];
    let wall_light = lambert([0.0, 0.0, -1.0]);
    rgb.par_chunks_mut(w * 3)
        .zip(inv_depth.par_chunks_mut(w))
        .enumerate()
        .for_each(|(j, (row, drow))| {
            for i in 0..w {
                let d = [
                    (i as f64 - cam.cx as f64) / cam.focal_px as f64,
                    (j as f64 - cam.cy as f64) / cam.focal_px as f64,
                    1.0,
                ];
                let o = [cam.origin_x_m as f64, 0.0, 0.0];
                let mut t_best = l.wall_z_m;
                let wp = [o[0] + d[0] * t_best, d[1] * t_best];
                let mut col = wall_albedo(wp[0], wp[1], &posters, seed).map(|c| c * wall_light);
                // Torso (ellipsoid).
                let c = l.torso_centre_m;
                let a = l.torso_half_axes_m;
                let o2 = [0, 1, 2].map(|k| (o[k] - c[k]) / a[k]);
                let d2 = [0, 1, 2].map(|k| d[k] / a[k]);
                let qa = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2];
                let qb = 2.0 * (o2[0] * d2[0] + o2[1] * d2[1] + o2[2] * d2[2]);
                let qc = o2[0] * o2[0] + o2[1] * o2[1] + o2[2] * o2[2] - 1.0;
                let disc = qb * qb - 4.0 * qa * qc;
                if disc > 0.0 {
                    let t = (-qb - disc.sqrt()) / (2.0 * qa);
                    if t > 0.0 && t < t_best {
                        t_best = t;
                        let p = [0, 1, 2].map(|k| o[k] + d[k] * t);
                        let n = [0, 1, 2].map(|k| ((p[k] - c[k]) / (a[k] * a[k])) as f32);
                        col = shirt_albedo(p, seed).map(|v| v * lambert(normalize(n)));
                    }
                }
                // Neck (vertical cylinder under the head).
                let (nx, nz) = (l.head_rest_centre_m[0], l.head_rest_centre_m[2] + 0.02);
                let (ox, oz) = (o[0] - nx, o[2] - nz);
                let qa = d[0] * d[0] + d[2] * d[2];
                let qb = 2.0 * (ox * d[0] + oz * d[2]);
                let qc = ox * ox + oz * oz - l.neck_radius_m * l.neck_radius_m;
                let disc = qb * qb - 4.0 * qa * qc;
                if disc > 0.0 {
                    let t = (-qb - disc.sqrt()) / (2.0 * qa);
                    let y = d[1] * t;
                    if t > 0.0 && t < t_best && y > l.neck_y_range_m[0] && y < l.neck_y_range_m[1] {
                        t_best = t;
                        let p = [0, 1, 2].map(|k| o[k] + d[k] * t);
                        let n = normalize([(p[0] - nx) as f32, 0.0, (p[2] - nz) as f32]);
                        // Under the chin the neck is in the head's shadow.
                        let shadow = 0.55 + 0.45 * smoothstep(0.10, 0.20, y as f32);
                        col = neck_albedo(p, seed).map(|v| v * lambert(n) * shadow);
                    }
                }
                drow[i] = (1.0 / t_best) as f32;
                for k in 0..3 {
                    row[i * 3 + k] = to_u8(col[k]);
                }
            }
        });
    StaticView { rgb, inv_depth }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(w: u32, h: u32) -> (Scene, SceneLayout, StereoCalibration) {
        let cal = StereoCalibration {
            focal_px: 1.25 * w as f64,
            principal_point_px: [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0],
            baseline_m: 0.09,
            image_size: [w, h],
        };
        let layout = SceneLayout::for_baseline(cal.baseline_m);
        let head = HeadModel::build(96, 60, 192, 1);
        (Scene::new(&cal, &layout, head, 1), layout, cal)
    }

    fn rest_pose(l: &SceneLayout) -> Pose {
        Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: l.head_rest_centre_m.map(|v| v as f32),
        }
    }

    #[test]
    fn the_head_appears_where_it_projects_with_physical_disparity() {
        let (sc, l, cal) = scene(160, 120);
        let mut s = Scratch::default();
        let [left, right] = sc.render_pair(&rest_pose(&l), &mut s);
        let c = l.head_rest_centre_m;
        // A point on the cheek surface, in front of the skull centre.
        let p = [c[0] + 0.03, c[1] + 0.03, c[2] - 0.085];
        let pl = sc.project(0, p).unwrap();
        let pr = sc.project(1, p).unwrap();
        let disparity = pl[0] - pr[0];
        assert!((disparity - cal.focal_px * cal.baseline_m / p[2]).abs() < 1e-3);
        let px = |img: &[u8], q: [f64; 2]| {
            let (x, y) = (q[0].round() as usize, q[1].round() as usize);
            let o = (y * 160 + x) * 3;
            [img[o], img[o + 1], img[o + 2]]
        };
        for (img, q) in [(&left, pl), (&right, pr)] {
            let [r, g, b] = px(img, q);
            assert!(r > g && g > b && r > 120, "skin at the cheek: {r} {g} {b}");
        }
        // Far from the head: background (not skin-like: blue at least as strong as red).
        let [r, _, b] = px(&left, [3.0, 3.0]);
        assert!(b as i32 >= r as i32 - 10, "background {r} {b}");
    }
}
