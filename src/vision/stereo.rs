//! Step 5 of §2.1: disparity at the tracked points by SAD correlation on band-pass images, validated, for
//! triangulation with the rectified calibration ([`crate::gesture::camera::StereoCalibration`]).
//!
//! * [`band_pass`]: difference of Gaussians (σ_fine − σ_coarse) of a crop of the gray image, which removes
//!   the brightness and gain differences between the two cameras and the pixel noise (as in ref. \[22\] of the paper).
//! * [`disparity_at`]: for a left-image point (sub-pixel), the sum of absolute differences between its
//!   window and right-image windows on the same row over an integer disparity range, with sub-pixel
//!   refinement by the equiangular (V-shaped) fit that suits SAD. The match is *validated* (ref. \[23\]):
//!   enough texture in the window, a unique minimum (best cost at most `uniqueness` times the best cost two
//!   or more disparities away), a best cost small against the window's texture (`max_cost_ratio`), not at
//!   the end of the search range, and left–right consistency (matching
//!   the right window back into the left image lands within `max_lr_difference_px`).
//!
//! Samples at sub-pixel positions are bilinear; all windows of one search share their fractional offset,
//! so each row is interpolated once into a strip.

use opencv::core::{Mat, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::Result;

/// A float image crop; `data[(y − y0)·width + (x − x0)]` is pixel (x, y) of the frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    pub x0: i32,
    pub y0: i32,
    pub width: i32,
    pub height: i32,
    pub data: Vec<f32>,
}

impl Plane {
    /// Bilinear sample at frame coordinates (x, y); `None` outside.
    pub fn sample(&self, x: f64, y: f64) -> Option<f32> {
        let u = x - self.x0 as f64;
        let v = y - self.y0 as f64;
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (iu, iv) = (u.floor() as i32, v.floor() as i32);
        if iu + 1 >= self.width || iv + 1 >= self.height {
            return None;
        }
        let (fu, fv) = ((u - iu as f64) as f32, (v - iv as f64) as f32);
        let i = (iv * self.width + iu) as usize;
        let w = self.width as usize;
        let d = &self.data;
        let top = d[i] + fu * (d[i + 1] - d[i]);
        let bot = d[i + w] + fu * (d[i + w + 1] - d[i + w]);
        Some(top + fv * (bot - top))
    }

    /// Bilinear samples at (x + k, y) for k = 0..out.len() into `out` (the same values as [`Plane::sample`],
    /// computed a row at a time since they share their fractional offsets); `None` if any falls outside.
    pub fn sample_row(&self, x: f64, y: f64, out: &mut [f32]) -> Option<()> {
        let u = x - self.x0 as f64;
        let v = y - self.y0 as f64;
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (iu, iv) = (u.floor() as i32, v.floor() as i32);
        if iu + out.len() as i32 >= self.width || iv + 1 >= self.height {
            return None;
        }
        let (fu, fv) = ((u - iu as f64) as f32, (v - iv as f64) as f32);
        let w = self.width as usize;
        let start = iv as usize * w + iu as usize;
        let top = &self.data[start..start + out.len() + 1];
        let bot = &self.data[start + w..start + w + out.len() + 1];
        for (k, o) in out.iter_mut().enumerate() {
            let t = top[k] + fu * (top[k + 1] - top[k]);
            let b = bot[k] + fu * (bot[k + 1] - bot[k]);
            *o = t + fv * (b - t);
        }
        Some(())
    }

    /// A plane from a single-channel `CV_32F` Mat placed at (x0, y0).
    pub fn from_mat(m: &Mat, x0: i32, y0: i32) -> Result<Self> {
        let mut data = Vec::with_capacity((m.rows() * m.cols()) as usize);
        for r in 0..m.rows() {
            data.extend_from_slice(m.at_row::<f32>(r)?);
        }
        Ok(Self {
            x0,
            y0,
            width: m.cols(),
            height: m.rows(),
            data,
        })
    }
}

/// The difference-of-Gaussians band-pass filter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BandPass {
    pub sigma_fine_px: f64,
    pub sigma_coarse_px: f64,
}

impl Default for BandPass {
    fn default() -> Self {
        Self {
            sigma_fine_px: 0.8,
            sigma_coarse_px: 4.0,
        }
    }
}

/// The band-pass image of `gray` (8-bit) over `region` (clipped to the frame), computed on the region
/// grown by three coarse sigmas so the borders are right.
pub fn band_pass(gray: &Mat, region: Rect, bp: &BandPass) -> Result<Plane> {
    let s = gray.size()?;
    let m = (3.0 * bp.sigma_coarse_px).ceil() as i32;
    let grown = super::face::grow_within(region, m, Rect::new(0, 0, s.width, s.height));
    if grown.width < 2 || grown.height < 2 {
        return Ok(Plane {
            x0: grown.x,
            y0: grown.y,
            width: 0,
            height: 0,
            data: Vec::new(),
        });
    }
    let crop = Mat::roi(gray, grown)?;
    let mut f = Mat::default();
    crop.convert_to(&mut f, opencv::core::CV_32F, 1.0, 0.0)?;
    let mut fine = Mat::default();
    let mut coarse = Mat::default();
    imgproc::gaussian_blur(
        &f,
        &mut fine,
        Size::new(0, 0),
        bp.sigma_fine_px,
        bp.sigma_fine_px,
        opencv::core::BORDER_REFLECT_101,
    )?;
    imgproc::gaussian_blur(
        &f,
        &mut coarse,
        Size::new(0, 0),
        bp.sigma_coarse_px,
        bp.sigma_coarse_px,
        opencv::core::BORDER_REFLECT_101,
    )?;
    let mut out = Plane::from_mat(&fine, grown.x, grown.y)?;
    let c = Plane::from_mat(&coarse, grown.x, grown.y)?;
    for (o, c) in out.data.iter_mut().zip(&c.data) {
        *o -= c;
    }
    Ok(out)
}

/// SAD matcher settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SadParams {
    /// The window is (2h+1)×(2h+1).
    pub half_window: i32,
    pub min_disparity_px: i32,
    pub max_disparity_px: i32,
    /// Left–right check tolerance.
    pub max_lr_difference_px: f64,
    /// Best cost ≤ `uniqueness` × the best cost at least two disparities away.
    pub uniqueness: f64,
    /// Minimum mean |band-pass| in the left window (gray levels).
    pub min_texture: f32,
    /// Largest best SAD as a fraction of Σ|template| (a good match leaves a small remainder).
    pub max_cost_ratio: f64,
}

impl Default for SadParams {
    fn default() -> Self {
        Self {
            half_window: 4,
            min_disparity_px: 1,
            max_disparity_px: 128,
            max_lr_difference_px: 1.0,
            uniqueness: 0.9,
            min_texture: 0.8,
            max_cost_ratio: 0.6,
        }
    }
}

/// Why a disparity was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Rejection {
    /// The window or the search range leaves the band-pass crop.
    OutOfImage,
    LowTexture,
    NotUnique,
    AtSearchLimit,
    LeftRightMismatch,
    /// The best SAD is large compared with the window's texture.
    PoorMatch,
}

/// The window of `plane` centred at (x, y), row-major; `None` outside.
fn window(plane: &Plane, x: f64, y: f64, h: i32) -> Option<Vec<f32>> {
    let side = (2 * h + 1) as usize;
    let mut w = vec![0f32; side * side];
    for (jj, j) in (-h..=h).enumerate() {
        plane.sample_row(
            x - h as f64,
            y + j as f64,
            &mut w[jj * side..(jj + 1) * side],
        )?;
    }
    Some(w)
}

/// SAD costs of `template` (centred at x) against `plane` windows centred at x + dir·d, for the
/// disparities d of [dmin, dmax] whose windows lie inside the plane. Returns the first such d and the costs.
#[allow(clippy::too_many_arguments)]
fn costs(
    template: &[f32],
    plane: &Plane,
    x: f64,
    y: f64,
    dir: i32,
    dmin: i32,
    dmax: i32,
    h: i32,
) -> Option<(i32, Vec<f32>)> {
    let side = (2 * h + 1) as usize;
    // Offsets t with x + t inside the plane (bilinear needs the next pixel too).
    let t_lo = (plane.x0 as f64 - x).ceil() as i32;
    let t_hi = ((plane.x0 + plane.width - 1) as f64 - x).ceil() as i32 - 1;
    let (dlo, dhi) = if dir < 0 {
        (dmin.max(h - t_hi), dmax.min(-t_lo - h))
    } else {
        (dmin.max(t_lo + h), dmax.min(t_hi - h))
    };
    if dhi < dlo {
        return None;
    }
    // Strip offsets t = dir·d + i cover [tmin, tmax].
    let (tmin, tmax) = if dir < 0 {
        (-dhi - h, -dlo + h)
    } else {
        (dlo - h, dhi + h)
    };
    let len = (tmax - tmin + 1) as usize;
    let mut strips = vec![0f32; side * len];
    for (jj, j) in (-h..=h).enumerate() {
        plane.sample_row(
            x + tmin as f64,
            y + j as f64,
            &mut strips[jj * len..(jj + 1) * len],
        )?;
    }
    let mut out = Vec::with_capacity((dhi - dlo + 1) as usize);
    for d in dlo..=dhi {
        let mut sad = 0f32;
        let start = (dir * d - h - tmin) as usize;
        for jj in 0..side {
            let row = &strips[jj * len + start..jj * len + start + side];
            let tpl = &template[jj * side..(jj + 1) * side];
            for (a, b) in tpl.iter().zip(row) {
                sad += (a - b).abs();
            }
        }
        out.push(sad);
    }
    Some((dlo, out))
}

/// Index of the minimum, the sub-pixel offset by the equiangular fit, and the uniqueness test.
fn best_of(c: &[f32], uniqueness: f64) -> std::result::Result<f64, Rejection> {
    let (i0, &c0) = c
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or(Rejection::OutOfImage)?;
    if i0 == 0 || i0 + 1 == c.len() {
        return Err(Rejection::AtSearchLimit);
    }
    let second = c
        .iter()
        .enumerate()
        .filter(|(i, _)| i.abs_diff(i0) >= 2)
        .map(|(_, v)| *v)
        .fold(f32::INFINITY, f32::min);
    if (c0 as f64) >= uniqueness * second as f64 {
        return Err(Rejection::NotUnique);
    }
    let (cm, cp) = (c[i0 - 1] as f64, c[i0 + 1] as f64);
    let denom = cm.max(cp) - c0 as f64;
    let delta = if denom > 0.0 {
        0.5 * (cm - cp) / denom
    } else {
        0.0
    };
    Ok(i0 as f64 + delta)
}

/// The validated sub-pixel disparity x_left − x_right at left-image point (x, y).
pub fn disparity_at(
    left: &Plane,
    right: &Plane,
    x: f64,
    y: f64,
    p: &SadParams,
) -> std::result::Result<f64, Rejection> {
    let h = p.half_window;
    let tpl = window(left, x, y, h).ok_or(Rejection::OutOfImage)?;
    let texture = tpl.iter().map(|v| v.abs()).sum::<f32>() / tpl.len() as f32;
    if texture < p.min_texture {
        return Err(Rejection::LowTexture);
    }
    let (dmin, dmax) = (p.min_disparity_px, p.max_disparity_px);
    let (d0, c) = costs(&tpl, right, x, y, -1, dmin, dmax, h).ok_or(Rejection::OutOfImage)?;
    let d = d0 as f64 + best_of(&c, p.uniqueness)?;
    let best = c.iter().copied().fold(f32::INFINITY, f32::min) as f64;
    if best > p.max_cost_ratio * (texture as f64 * tpl.len() as f64) {
        return Err(Rejection::PoorMatch);
    }
    // Left–right consistency: the right window at x − d matched back into the left image (over the part
    // of the range the left crop holds, which must include d).
    let xr = x - d;
    let tpl_r = window(right, xr, y, h).ok_or(Rejection::OutOfImage)?;
    let (b0, back) = costs(&tpl_r, left, xr, y, 1, dmin, dmax, h).ok_or(Rejection::OutOfImage)?;
    if (b0 as f64) > d - 2.0 || ((b0 + back.len() as i32 - 1) as f64) < d + 2.0 {
        return Err(Rejection::OutOfImage);
    }
    let d_back = b0 as f64 + best_of(&back, 1.0).map_err(|_| Rejection::LeftRightMismatch)?;
    if (d_back - d).abs() > p.max_lr_difference_px {
        return Err(Rejection::LeftRightMismatch);
    }
    Ok(d)
}

/// The right-image region the matcher needs for left points inside `left_region`.
pub fn right_region(left_region: Rect, p: &SadParams, width: i32, height: i32) -> Rect {
    let m = p.half_window + 2;
    super::face::intersect(
        Rect::new(
            left_region.x - p.max_disparity_px - m,
            left_region.y - m,
            left_region.width + (p.max_disparity_px - p.min_disparity_px) + 2 * m,
            left_region.height + 2 * m,
        ),
        Rect::new(0, 0, width, height),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex(x: f64, y: f64) -> f64 {
        let waves = [
            (0.41, 0.13, 0.0),
            (-0.27, 0.33, 1.0),
            (0.19, -0.47, 2.0),
            (0.61, 0.09, 0.5),
            (-0.07, 0.71, 1.7),
            (0.83, -0.31, 0.3),
        ];
        waves
            .iter()
            .map(|(a, b, c)| (a * x + b * y + c).sin())
            .sum()
    }

    /// Left and right planes of a fronto-parallel textured scene with disparity d(x, y).
    fn pair(d: impl Fn(f64, f64) -> f64, gain: f64) -> (Plane, Plane) {
        let (w, h) = (240, 80);
        let mut l = Vec::new();
        let mut r = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f64, y as f64);
                l.push((20.0 * tex(xf, yf)) as f32);
                // Right pixel x shows the scene point at left x + d.
                let mut xl = xf;
                for _ in 0..20 {
                    xl = xf + d(xl, yf);
                }
                r.push((gain * 20.0 * tex(xl, yf)) as f32);
            }
        }
        let mk = |data| Plane {
            x0: 0,
            y0: 0,
            width: w,
            height: h,
            data,
        };
        (mk(l), mk(r))
    }

    #[test]
    fn row_sampling_matches_point_sampling() {
        let p = Plane {
            x0: 3,
            y0: -2,
            width: 7,
            height: 4,
            data: (0..28).map(|i| ((i * 37) % 11) as f32).collect(),
        };
        let mut row = [0f32; 5];
        p.sample_row(4.3, -0.6, &mut row).unwrap();
        for (k, v) in row.iter().enumerate() {
            assert_eq!(Some(*v), p.sample(4.3 + k as f64, -0.6));
        }
        assert!(
            p.sample_row(5.5, 0.0, &mut row).is_none(),
            "runs off the right edge"
        );
        assert!(
            p.sample_row(2.9, 0.0, &mut row).is_none(),
            "starts left of the plane"
        );
    }

    #[test]
    fn bilinear_sampling() {
        let p = Plane {
            x0: 10,
            y0: 20,
            width: 2,
            height: 2,
            data: vec![0.0, 1.0, 2.0, 3.0],
        };
        assert_eq!(p.sample(10.5, 20.5), Some(1.5));
        assert_eq!(p.sample(10.0, 20.0), Some(0.0));
        assert_eq!(p.sample(9.9, 20.0), None);
        assert_eq!(p.sample(11.0, 20.0), None);
    }

    #[test]
    fn recovers_known_constant_and_fractional_disparities() {
        let params = SadParams {
            min_disparity_px: 10,
            max_disparity_px: 80,
            ..SadParams::default()
        };
        for d_true in [23.0, 37.25, 51.5, 64.8] {
            let (l, r) = pair(|_, _| d_true, 1.0);
            let mut worst: f64 = 0.0;
            let mut n = 0;
            for y in (10..70).step_by(7) {
                for x in (100..230).step_by(11) {
                    let d = disparity_at(&l, &r, x as f64 + 0.3, y as f64, &params).unwrap();
                    worst = worst.max((d - d_true).abs());
                    n += 1;
                }
            }
            assert!(n > 50);
            assert!(worst < 0.15, "disparity {d_true}: worst error {worst} px");
        }
    }

    #[test]
    fn slanted_surface_and_camera_gain() {
        // Disparity varying along x (a slanted plane) and a 20 % gain difference between the cameras.
        let params = SadParams {
            min_disparity_px: 10,
            max_disparity_px: 80,
            ..SadParams::default()
        };
        let dfun = |x: f64, _y: f64| 30.0 + 0.05 * x;
        let (l, r) = pair(dfun, 1.2);
        let mut errs = Vec::new();
        for y in (10..70).step_by(9) {
            for x in (100..230).step_by(13) {
                let d = disparity_at(&l, &r, x as f64, y as f64, &params).unwrap();
                errs.push((d - dfun(x as f64, 0.0)).abs());
            }
        }
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        assert!(mean < 0.2, "mean error {mean}");
    }

    #[test]
    fn validation_rejects_flat_periodic_and_inconsistent_matches() {
        let params = SadParams {
            min_disparity_px: 5,
            max_disparity_px: 60,
            ..SadParams::default()
        };
        let w = 200;
        let mk = |f: &dyn Fn(i32, i32) -> f32| Plane {
            x0: 0,
            y0: 0,
            width: w,
            height: 40,
            data: (0..40)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .map(|(x, y)| f(x, y))
                .collect(),
        };
        let flat = mk(&|_, _| 0.0);
        assert_eq!(
            disparity_at(&flat, &flat, 150.0, 20.0, &params),
            Err(Rejection::LowTexture)
        );
        // A stripe pattern with period 8 px: many equal minima.
        let stripes = mk(&|x, _| if (x / 4) % 2 == 0 { 10.0 } else { -10.0 });
        assert_eq!(
            disparity_at(&stripes, &stripes, 150.0, 20.0, &params),
            Err(Rejection::NotUnique)
        );
        // Right image unrelated to the left one: the left-right check (or uniqueness) fails.
        let (l, _) = pair(|_, _| 20.0, 1.0);
        let noise = mk(&|x, y| (20.0 * tex(y as f64 * 1.7 + 3.0, x as f64 * 0.9)) as f32);
        let mut accepted = 0;
        for x in (90..190).step_by(5) {
            if disparity_at(&l, &noise, x as f64, 20.0, &params).is_ok() {
                accepted += 1;
            }
        }
        assert!(accepted <= 2, "{accepted} of 20 random matches accepted");
        // Near the image border.
        assert_eq!(
            disparity_at(&l, &l, 2.0, 20.0, &params),
            Err(Rejection::OutOfImage)
        );
    }

    #[test]
    fn band_pass_removes_offset_and_gain() {
        let mut m =
            Mat::new_rows_cols_with_default(60, 80, opencv::core::CV_8UC1, 0.into()).unwrap();
        let mut m2 = m.clone();
        for y in 0..60 {
            let r = m.at_row_mut::<u8>(y).unwrap();
            for (x, p) in r.iter_mut().enumerate() {
                *p = (100.0 + 5.0 * tex(x as f64, y as f64)) as u8;
            }
            let r2 = m2.at_row_mut::<u8>(y).unwrap();
            for (x, p) in r2.iter_mut().enumerate() {
                *p = (40.0 + 5.0 * tex(x as f64, y as f64)) as u8;
            }
        }
        let bp = BandPass::default();
        let region = Rect::new(20, 20, 40, 20);
        let a = band_pass(&m, region, &bp).unwrap();
        let b = band_pass(&m2, region, &bp).unwrap();
        let mean = a.data.iter().sum::<f32>() / a.data.len() as f32;
        assert!(mean.abs() < 1.0, "band-pass mean {mean}");
        let diff = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max);
        assert!(diff < 1.01, "offset leaks through: {diff}");
        assert_eq!((a.x0, a.y0), (8, 8));
    }
}
