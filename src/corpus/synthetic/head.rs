//! The synthetic speaker's head: a closed triangle mesh over a (longitude, latitude) grid — an ellipsoid
//! skull with a jaw, eye sockets, brow ridge, nose, lips, chin, cheekbones, ears and hair volume — and its
//! albedo texture baked once from procedural functions (skin with multi-scale detail and freckles, eyes with
//! iris and pupil, brows, lips, nostrils, hair strands, ears), so that optical flow finds texture anywhere
//! on the face.
//!
//! Head frame (metres): the project frame of [`crate::corpus::import`] with the head at rest — x to the
//! image right (the speaker's left), y down, z away from the camera; the face looks along −z and the origin is
//! the centre of the skull ellipsoid, roughly at eye level.

use std::f32::consts::PI;

use rayon::prelude::*;

use super::noise::{fbm3, hash01, value3};

/// Half width, half height and half depth of the skull ellipsoid (m).
pub const SKULL_HALF_AXES_M: [f32; 3] = [0.076, 0.115, 0.098];

/// Eye centres in the head frame: x = ±`EYE_X_M`, y = −`FACE_SHIFT_Y_M`, on the face surface.
pub const EYE_X_M: f32 = 0.032;

/// A textured head mesh.
pub struct HeadModel {
    pub n_lon: usize,
    pub n_lat: usize,
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub uv: Vec<[f32; 2]>,
    /// Per-vertex specular strength (skin shines, hair less).
    pub shininess: Vec<f32>,
    /// Outward-facing triangles (counter-clockwise seen from outside in a right-handed frame).
    pub triangles: Vec<[u32; 3]>,
    pub texture: Texture,
}

/// An RGB texture (values in `[0, 1]`), u wraps around the head, v runs top to bottom.
pub struct Texture {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
}

impl Texture {
    /// Bilinear lookup; u wraps, v clamps.
    #[inline]
    pub fn sample(&self, u: f32, v: f32) -> [f32; 3] {
        let x = u * self.width as f32 - 0.5;
        let y = (v * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0f, y0f) = (
            super::scene::fast_floor(x) as f32,
            super::scene::fast_floor(y) as f32,
        );
        let (fx, fy) = (x - x0f, y - y0f);
        let w = self.width as i64;
        let x0 = (x0f as i64).rem_euclid(w) as usize;
        let x1 = (x0 + 1) % self.width;
        let y0 = y0f as usize;
        let y1 = (y0 + 1).min(self.height - 1);
        let a = self.rgb[y0 * self.width + x0];
        let b = self.rgb[y0 * self.width + x1];
        let c = self.rgb[y1 * self.width + x0];
        let d = self.rgb[y1 * self.width + x1];
        let mut out = [0.0; 3];
        for k in 0..3 {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bot = c[k] + (d[k] - c[k]) * fx;
            out[k] = top + (bot - top) * fy;
        }
        out
    }
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Unnormalised 2-D Gaussian bump.
fn g2(dx: f32, dy: f32, sx: f32, sy: f32) -> f32 {
    (-0.5 * ((dx / sx).powi(2) + (dy / sy).powi(2))).exp()
}

/// Unit direction of grid point (lon, lat): lon = 0, lat = 0 looks at the camera (−z), lat > 0 is up (−y),
/// lon > 0 towards +x.
fn direction(lon: f32, lat: f32) -> [f32; 3] {
    [lon.sin() * lat.cos(), -lat.sin(), -lon.cos() * lat.cos()]
}

/// Exponent of the skull superquadric (2 = ellipsoid; larger is boxier, like a real cranium).
const SKULL_EXPONENT: f32 = 2.5;

/// The undisplaced skull point in direction `d`: a superquadric cranium, a narrower jaw, and a lower face
/// brought forward so that the profile from brow to chin is nearly upright.
fn base_point(d: [f32; 3]) -> [f32; 3] {
    let [ax, ay, az] = SKULL_HALF_AXES_M;
    let n = SKULL_EXPONENT;
    let r = 1.0
        / ((d[0] / ax).abs().powf(n) + (d[1] / ay).abs().powf(n) + (d[2] / az).abs().powf(n))
            .powf(1.0 / n);
    let mut p = d.map(|c| c * r);
    // Jaw and lower face narrower than the cranium.
    p[0] *= 1.0 - 0.24 * smoothstep(0.0, 0.105, p[1]);
    // Lower face forward (front only, fading out towards the cheeks).
    let wf = smoothstep(0.25, 0.6, -d[2]) * (1.0 - smoothstep(0.03, 0.065, p[0].abs()));
    let lower = smoothstep(0.0, 0.07, p[1]) * (1.0 - smoothstep(0.10, 0.125, p[1]));
    p[2] -= 0.016 * wf * lower;
    p
}

/// Hairline height (y, m) as a function of |lon| (0 = front, π = back).
fn hairline_y(abs_lon: f32) -> f32 {
    const KNOTS: [(f32, f32); 8] = [
        (0.0, -0.064),
        (0.9, -0.052),
        (1.2, -0.032),
        (1.45, -0.030),
        (1.75, -0.026),
        (2.1, 0.045),
        (2.5, 0.082),
        (PI, 0.09),
    ];
    for w in KNOTS.windows(2) {
        let ((a0, y0), (a1, y1)) = (w[0], w[1]);
        if abs_lon <= a1 {
            let t = ((abs_lon - a0) / (a1 - a0)).clamp(0.0, 1.0);
            let t = t * t * (3.0 - 2.0 * t);
            return y0 + (y1 - y0) * t;
        }
    }
    KNOTS[KNOTS.len() - 1].1
}

/// 1 on hair, 0 on skin, with a jagged 2 mm transition.
fn hair_mask(lon: f32, p: [f32; 3], seed: u32) -> f32 {
    let jag = 0.0035 * fbm3(p, 260.0, 2, seed ^ 0x4a1);
    let yh = hairline_y(lon.abs()) + jag;
    1.0 - smoothstep(yh - 0.002, yh + 0.002, p[1])
}

/// Front weight (1 on the face, 0 at the sides and back).
fn front_weight(d: [f32; 3]) -> f32 {
    smoothstep(0.25, 0.6, -d[2])
}

/// Side weight for the ears.
fn side_weight(d: [f32; 3]) -> f32 {
    smoothstep(0.72, 0.92, d[0].abs())
}

/// Ear-local coordinates (along z, along y) relative to the ear centre.
fn ear_coords(p: [f32; 3]) -> (f32, f32) {
    (p[2] - 0.012, p[1] - 0.008)
}

/// Face features are laid out with the eye line at y = 0 of this shifted coordinate: the eyes sit
/// `FACE_SHIFT_Y_M` above the skull centre.
pub const FACE_SHIFT_Y_M: f32 = 0.014;

/// Radial displacement of the face features (m) at base point `p`.
fn face_displacement(p: [f32; 3]) -> f32 {
    let (x, y) = (p[0], p[1] + FACE_SHIFT_Y_M);
    let mut h = 0.0;
    for s in [-1.0f32, 1.0] {
        let ex = x - s * EYE_X_M;
        h -= 0.0065 * g2(ex, y + 0.001, 0.015, 0.010); // eye socket
        h += 0.0035 * g2(ex, y, 0.009, 0.0055); // eyeball
        h += 0.0045 * g2(x - s * 0.030, y + 0.019, 0.022, 0.007); // brow ridge
        h += 0.0075 * g2(x - s * 0.0155, y - 0.043, 0.0055, 0.0055); // nostril wing
        h += 0.0050 * g2(x - s * 0.046, y - 0.018, 0.015, 0.014); // cheekbone
    }
    // Nose: a ridge from the bridge (y = −0.008) to the tip (y = 0.046), dropping sharply below the tip.
    let t = ((y + 0.008) / 0.054).clamp(0.0, 1.0);
    let height = if y <= 0.046 {
        0.004 + 0.019 * t.powf(1.4)
    } else {
        0.023 * (-((y - 0.046) / 0.0055).powi(2)).exp()
    };
    let sx = 0.0055 + 0.0045 * t;
    h += height * (-0.5 * (x / sx).powi(2)).exp() * smoothstep(-0.022, -0.006, y);
    h += 0.0035 * g2(x, y - 0.069, 0.020, 0.0045); // upper lip
    h += 0.0035 * g2(x, y - 0.080, 0.018, 0.0050); // lower lip
    h -= 0.0015 * g2(x, y - 0.0745, 0.020, 0.0015); // mouth groove
    h += 0.0060 * g2(x, y - 0.102, 0.020, 0.010); // chin
    h
}

fn ear_displacement(p: [f32; 3]) -> f32 {
    let (ez, ey) = ear_coords(p);
    // A flap standing out from the side of the head, with a hollow (concha) in front of its centre.
    let flap = 0.024 * (-0.5 * ((ez / 0.011).powi(2) + (ey / 0.027).powi(2)).powi(2)).exp();
    flap - 0.008 * g2(ez + 0.003, ey - 0.004, 0.005, 0.009)
}

/// The displaced surface point at (lon, lat).
fn surface_point(lon: f32, lat: f32, seed: u32) -> [f32; 3] {
    let d = direction(lon, lat);
    let p = base_point(d);
    let disp = front_weight(d) * face_displacement(p)
        + side_weight(d) * ear_displacement(p)
        + 0.008 * hair_mask(lon, p, seed);
    [p[0] + disp * d[0], p[1] + disp * d[1], p[2] + disp * d[2]]
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * t)
}

/// The albedo at (lon, lat): every painted feature of the head.
fn albedo(lon: f32, lat: f32, seed: u32) -> [f32; 3] {
    let d = direction(lon, lat);
    let p = base_point(d);
    let (x, y) = (p[0], p[1] + FACE_SHIFT_Y_M);
    let wf = front_weight(d);

    // Skin with large blotches, medium mottling and fine pores.
    let n1 = fbm3(p, 70.0, 3, seed ^ 0x11);
    let n2 = value3(p.map(|c| c * 420.0), seed ^ 0x22);
    let n3 = value3(p.map(|c| c * 900.0), seed ^ 0x33);
    let shade = 1.0 + 0.09 * n1 + 0.07 * n2 + 0.04 * n3;
    let mut c = [
        0.87 * shade,
        0.645 * shade * (1.0 - 0.02 * n1),
        0.53 * shade,
    ];
    // Rosy cheeks, nose tip and ears.
    let mut rosy = 0.0;
    for s in [-1.0f32, 1.0] {
        rosy += 0.6 * g2(x - s * 0.045, y - 0.032, 0.016, 0.014) * wf;
    }
    rosy += 0.45 * g2(x, y - 0.044, 0.008, 0.007) * wf;
    rosy += 0.5 * side_weight(d) * g2(ear_coords(p).0, ear_coords(p).1, 0.012, 0.028);
    c = mix(c, [0.85, 0.52, 0.48], 0.35 * rosy.min(1.0));

    // Freckles and moles: at most one spot per 7 mm cell, kept inside its cell.
    let cell = 0.007;
    let ci = p.map(|v| (v / cell).floor() as i32);
    if hash01(ci[0], ci[1], ci[2], seed ^ 0x55) < 0.35 {
        let centre = [0, 1, 2].map(|k| {
            (ci[k] as f32 + 0.2 + 0.6 * hash01(ci[0], ci[1], ci[2], seed ^ (0x60 + k as u32)))
                * cell
        });
        let r = 0.0006 + 0.0008 * hash01(ci[0], ci[1], ci[2], seed ^ 0x70);
        let dist =
            ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2))
                .sqrt();
        let dark = 0.25 + 0.25 * hash01(ci[0], ci[1], ci[2], seed ^ 0x71);
        let m = 1.0 - smoothstep(0.6 * r, r, dist);
        c = mix(c, [0.55, 0.36, 0.27], dark * m / 0.5);
    }

    if wf > 0.0 {
        c = paint_face(c, x, y, wf, p, seed);
    }

    // Ears: darker concha, a lighter rim.
    let ws = side_weight(d);
    if ws > 0.0 {
        let (ez, ey) = ear_coords(p);
        let inner = g2(ez + 0.003, ey - 0.004, 0.005, 0.009);
        let rim = (((ez / 0.011).powi(2) + (ey / 0.027).powi(2)).sqrt() - 0.95).abs();
        c = mix(c, [0.55, 0.33, 0.30], 0.6 * ws * inner);
        c = mix(
            c,
            [0.95, 0.72, 0.62],
            0.35 * ws * (1.0 - smoothstep(0.0, 0.12, rim)),
        );
    }

    // Hair over everything else.
    let hm = hair_mask(lon, p, seed);
    if hm > 0.0 {
        let strands = value3([p[0] * 420.0, p[1] * 55.0, p[2] * 420.0], seed ^ 0x99);
        let clumps = fbm3(p, 90.0, 2, seed ^ 0x9a);
        let v = (0.75 + 0.35 * strands + 0.2 * clumps).max(0.2);
        let hair = [0.17 * v, 0.105 * v, 0.07 * v];
        c = mix(c, hair, hm);
    }
    c.map(|v| v.clamp(0.0, 1.0))
}

/// Eyes, brows, nostrils and lips on the face (front) region.
fn paint_face(mut c: [f32; 3], x: f32, y: f32, wf: f32, p: [f32; 3], seed: u32) -> [f32; 3] {
    for s in [-1.0f32, 1.0] {
        let ex = x - s * EYE_X_M;
        // Almond-shaped opening.
        let half_w = 0.0135;
        if ex.abs() < half_w + 0.002 {
            let open = 0.0056 * (1.0 - (ex / half_w).powi(2)).max(0.0);
            let ey = y - 0.0005;
            if ey.abs() < open {
                let r = (ex.powi(2) + ey.powi(2)).sqrt();
                let ang = ey.atan2(ex);
                let mut e = [0.93, 0.90, 0.87];
                if r < 0.0058 {
                    let streak = value3([ang * 6.0, r * 900.0, s], seed ^ 0x1e);
                    let v = 0.85 + 0.3 * streak;
                    e = [0.36 * v, 0.24 * v, 0.13 * v];
                    if r > 0.0052 {
                        e = [0.15, 0.10, 0.07];
                    }
                }
                if r < 0.0025 {
                    e = [0.03, 0.025, 0.025];
                }
                if ((ex + 0.0016).powi(2) + (ey + 0.0016).powi(2)).sqrt() < 0.0008 {
                    e = [0.97, 0.97, 0.97];
                }
                // Corners shadowed.
                let corner = smoothstep(0.7 * half_w, half_w, ex.abs());
                e = mix(e, [0.55, 0.40, 0.36], 0.7 * corner);
                c = mix(c, e, wf);
            }
            // Lids: a dark upper line with lashes, a thin lower line.
            let up = (ey - (-open)).abs();
            if up < 0.0012 && ex.abs() < half_w {
                c = mix(c, [0.16, 0.10, 0.09], 0.9 * wf);
            }
            let lo = (ey - open).abs();
            if lo < 0.0006 && ex.abs() < half_w {
                c = mix(c, [0.55, 0.33, 0.30], 0.7 * wf);
            }
            // Upper lid crease.
            let crease = (ey - (-open - 0.0035)).abs();
            if crease < 0.0007 && ex.abs() < 0.85 * half_w {
                c = mix(c, [0.62, 0.44, 0.38], 0.5 * wf);
            }
        }
        // Brows: arcs above the eyes with hair strands.
        let bx = x - s * (EYE_X_M + 0.002);
        if bx.abs() < 0.025 {
            let centre_y = -0.0175 - 0.0045 * (1.0 - (bx / 0.023).powi(2)).max(0.0);
            let thick = 0.0032 * (1.0 - 0.6 * (bx / 0.025).abs()) + 0.0008;
            let dist = (y - centre_y).abs();
            if dist < thick {
                let strands = value3([p[0] * 120.0, p[1] * 700.0, p[2] * 700.0], seed ^ 0xb0);
                let v = 0.8 + 0.4 * strands;
                let m = 1.0 - smoothstep(0.7 * thick, thick, dist);
                c = mix(c, [0.20 * v, 0.13 * v, 0.09 * v], 0.92 * m * wf);
            }
        }
        // Nostrils (seen from slightly below).
        let nd = g2(x - s * 0.0085, y - 0.0495, 0.0032, 0.0018);
        c = mix(c, [0.28, 0.14, 0.12], (0.95 * nd).min(1.0) * wf);
    }
    // Lips.
    let upper = 1.0
        - smoothstep(
            0.8,
            1.0,
            (x / 0.023).powi(2) + ((y - 0.0700) / 0.0046).powi(2),
        );
    let lower = 1.0
        - smoothstep(
            0.8,
            1.0,
            (x / 0.021).powi(2) + ((y - 0.0800) / 0.0055).powi(2),
        );
    let lip = upper.max(lower);
    if lip > 0.0 {
        let creases = value3([p[0] * 900.0, p[1] * 90.0, p[2] * 90.0], seed ^ 0xc1);
        let v = 0.92 + 0.1 * creases;
        c = mix(c, [0.74 * v, 0.38 * v, 0.38 * v], 0.9 * lip * wf);
    }
    if (y - 0.0745).abs() < 0.0012 && x.abs() < 0.0205 {
        let m = 1.0 - smoothstep(0.0005, 0.0012, (y - 0.0745).abs());
        c = mix(c, [0.30, 0.10, 0.10], m * wf);
    }
    c
}

impl HeadModel {
    /// Builds the mesh (`n_lon` × `n_lat` cells) and bakes a `tex_width` × `tex_width / 2` texture
    /// (2×2 supersampled). Deterministic in `seed`.
    pub fn build(n_lon: usize, n_lat: usize, tex_width: usize, seed: u32) -> Self {
        let (nl, nt) = (n_lon.max(8), n_lat.max(4));
        let cols = nl + 1;
        let mut positions = Vec::with_capacity(cols * (nt + 1));
        let mut uv = Vec::with_capacity(cols * (nt + 1));
        let mut shininess = Vec::with_capacity(cols * (nt + 1));
        for j in 0..=nt {
            let v = j as f32 / nt as f32;
            let lat = PI / 2.0 - PI * v;
            for i in 0..=nl {
                let u = i as f32 / nl as f32;
                let lon = -PI + 2.0 * PI * u;
                positions.push(surface_point(lon, lat, seed));
                uv.push([u, v]);
                let d = direction(lon, lat);
                let hm = hair_mask(lon, base_point(d), seed);
                shininess.push(0.10 - 0.07 * hm);
            }
        }
        let idx = |i: usize, j: usize| (j * cols + i) as u32;
        let mut triangles = Vec::with_capacity(nl * nt * 2);
        for j in 0..nt {
            for i in 0..nl {
                let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
                for t in [[a, b, c], [a, c, d]] {
                    let [p0, p1, p2] = t.map(|k| positions[k as usize]);
                    let n = cross(sub(p1, p0), sub(p2, p0));
                    if dot(n, n) < 1e-18 {
                        continue; // degenerate at the poles
                    }
                    let outward = dot(n, p0) > 0.0;
                    triangles.push(if outward { t } else { [t[0], t[2], t[1]] });
                }
            }
        }
        let normals = vertex_normals(&positions, &triangles, cols, nt);
        let texture = bake_texture(tex_width.max(16), seed);
        Self {
            n_lon: nl,
            n_lat: nt,
            positions,
            normals,
            uv,
            shininess,
            triangles,
            texture,
        }
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Area-weighted vertex normals; the seam columns and the pole rows share their normals.
fn vertex_normals(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    cols: usize,
    nt: usize,
) -> Vec<[f32; 3]> {
    let mut acc = vec![[0.0f32; 3]; positions.len()];
    for t in triangles {
        let [p0, p1, p2] = t.map(|k| positions[k as usize]);
        let n = cross(sub(p1, p0), sub(p2, p0));
        for &k in t {
            for a in 0..3 {
                acc[k as usize][a] += n[a];
            }
        }
    }
    for j in 0..=nt {
        let (first, last) = (j * cols, j * cols + cols - 1);
        let s = [0, 1, 2].map(|a| acc[first][a] + acc[last][a]);
        acc[first] = s;
        acc[last] = s;
    }
    for j in [0, nt] {
        let row = j * cols..(j + 1) * cols;
        let mut s = [0.0f32; 3];
        for k in row.clone() {
            for a in 0..3 {
                s[a] += acc[k][a];
            }
        }
        for k in row {
            acc[k] = s;
        }
    }
    acc.iter()
        .zip(positions)
        .map(|(n, p)| {
            let len = dot(*n, *n).sqrt();
            if len > 0.0 {
                n.map(|v| v / len)
            } else {
                let l = dot(*p, *p).sqrt().max(1e-9);
                p.map(|v| v / l)
            }
        })
        .collect()
}

fn bake_texture(width: usize, seed: u32) -> Texture {
    let height = (width / 2).max(8);
    let rgb: Vec<[f32; 3]> = (0..width * height)
        .into_par_iter()
        .map(|k| {
            let (tx, ty) = (k % width, k / width);
            let mut s = [0.0f32; 3];
            for (ox, oy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                let lon = -PI + 2.0 * PI * (tx as f32 + ox) / width as f32;
                let lat = PI / 2.0 - PI * (ty as f32 + oy) / height as f32;
                let c = albedo(lon, lat, seed);
                for a in 0..3 {
                    s[a] += 0.25 * c[a];
                }
            }
            s
        })
        .collect();
    Texture { width, height, rgb }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_is_closed_outward_and_has_a_nose() {
        let h = HeadModel::build(64, 40, 64, 1);
        assert_eq!(h.positions.len(), 65 * 41);
        for t in &h.triangles {
            let [p0, p1, p2] = t.map(|k| h.positions[k as usize]);
            let n = cross(sub(p1, p0), sub(p2, p0));
            let c = [0, 1, 2].map(|a| (p0[a] + p1[a] + p2[a]) / 3.0);
            assert!(dot(n, c) > 0.0, "triangle faces inwards");
        }
        // The nose tip is the most forward point of the face (most negative z near x = 0).
        let front = h
            .positions
            .iter()
            .min_by(|a, b| a[2].total_cmp(&b[2]))
            .unwrap();
        assert!(
            front[0].abs() < 0.01 && front[1] > 0.015 && front[1] < 0.06,
            "{front:?}"
        );
        assert!(front[2] < -0.11, "nose protrudes: {front:?}");
    }

    #[test]
    fn texture_has_skin_face_and_dark_hair() {
        let t = bake_texture(128, 1);
        // Forehead (front, above the eyes) is skin: red > green > blue.
        let fore = t.sample(0.5, 0.40);
        assert!(
            fore[0] > fore[1] && fore[1] > fore[2] && fore[0] > 0.6,
            "{fore:?}"
        );
        // The crown is hair: dark.
        let crown = t.sample(0.5, 0.05);
        assert!(crown[0] < 0.3, "{crown:?}");
    }
}
