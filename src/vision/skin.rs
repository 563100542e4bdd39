//! Step 3 of §2.1: the Gaussian skin-colour model and the face ellipse E_k.
//!
//! Skin colour is modelled as a 2-D Gaussian over the chroma (Cr, Cb) of YCrCb, which separates colour from
//! brightness. [`SkinModel::learn`] estimates it from sampled skin pixels (by default the centre of the
//! detected face rectangle, trimmed of eyes, brows and lips by iterated Mahalanobis rejection);
//! [`SkinModel::generic`] is a broad prior (Chai & Ngan's Cr ∈ [133, 173], Cb ∈ [77, 127]) used only when no
//! face rectangle is available. A pixel is skin when its squared Mahalanobis distance is below
//! `threshold_d2`; the test is a 256×256 lookup table.
//!
//! [`fit_ellipse`] cleans the mask (opening, closing), takes the outer contour containing the seed point (or
//! the largest one) and returns the ellipse with the same second moments as the filled region.

use opencv::core::{Mat, Point, Rect, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use super::Result;

/// A rotated ellipse in image pixels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ellipse {
    pub cx: f64,
    pub cy: f64,
    /// Semi-axis along `angle_rad`.
    pub a: f64,
    /// Semi-axis across it.
    pub b: f64,
    /// Direction of the `a` axis from the image x axis (towards +y, i.e. clockwise on screen).
    pub angle_rad: f64,
}

impl Ellipse {
    /// The ellipse with the same area moments as a filled region: centre m10/m00, m01/m00 and semi-axes
    /// 2√λ of the central second-moment matrix (exact for a filled ellipse).
    pub fn from_moments(
        m00: f64,
        m10: f64,
        m01: f64,
        mu20: f64,
        mu11: f64,
        mu02: f64,
    ) -> Option<Self> {
        if m00.is_nan() || m00 <= 0.0 {
            return None;
        }
        let (cxx, cxy, cyy) = (mu20 / m00, mu11 / m00, mu02 / m00);
        let mean = 0.5 * (cxx + cyy);
        let diff = (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt();
        let (l1, l2) = (mean + diff, mean - diff);
        if l2.is_nan() || l2 <= 0.0 {
            return None;
        }
        Some(Self {
            cx: m10 / m00,
            cy: m01 / m00,
            a: 2.0 * l1.sqrt(),
            b: 2.0 * l2.sqrt(),
            angle_rad: 0.5 * (2.0 * cxy).atan2(cxx - cyy),
        })
    }

    /// True when (x, y) lies inside the ellipse scaled by `scale` about its centre.
    pub fn contains_scaled(&self, x: f64, y: f64, scale: f64) -> bool {
        let (s, c) = self.angle_rad.sin_cos();
        let dx = x - self.cx;
        let dy = y - self.cy;
        let u = (dx * c + dy * s) / (self.a * scale);
        let v = (-dx * s + dy * c) / (self.b * scale);
        u * u + v * v <= 1.0
    }

    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.contains_scaled(x, y, 1.0)
    }

    /// Axis-aligned bounding box of the ellipse scaled by `scale`, as (x0, y0, x1, y1).
    pub fn bounds(&self, scale: f64) -> (f64, f64, f64, f64) {
        let (s, c) = self.angle_rad.sin_cos();
        let (a, b) = (self.a * scale, self.b * scale);
        let hx = ((a * c).powi(2) + (b * s).powi(2)).sqrt();
        let hy = ((a * s).powi(2) + (b * c).powi(2)).sqrt();
        (self.cx - hx, self.cy - hy, self.cx + hx, self.cy + hy)
    }

    /// The bounding box scaled by `scale`, clipped to a `width`×`height` image.
    pub fn window(&self, scale: f64, width: i32, height: i32) -> Rect {
        let (x0, y0, x1, y1) = self.bounds(scale);
        let x0 = (x0.floor() as i32).clamp(0, width);
        let y0 = (y0.floor() as i32).clamp(0, height);
        let x1 = (x1.ceil() as i32).clamp(0, width);
        let y1 = (y1.ceil() as i32).clamp(0, height);
        Rect::new(x0, y0, x1 - x0, y1 - y0)
    }

    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.a * self.b
    }
}

/// A Gaussian skin-colour model over (Cr, Cb).
#[derive(Debug, Clone)]
pub struct SkinModel {
    pub mean: [f64; 2],
    /// Covariance [[cr·cr, cr·cb], [cr·cb, cb·cb]].
    pub cov: [[f64; 2]; 2],
    pub threshold_d2: f64,
    lut: Vec<bool>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkinError {
    #[error("skin model: {0} samples are too few (need 20)")]
    TooFewSamples(usize),
    #[error("skin model: the samples have no colour spread (covariance is singular)")]
    Singular,
}

impl SkinModel {
    /// A model from its mean and covariance; `threshold_d2` is the squared Mahalanobis radius.
    pub fn new(mean: [f64; 2], cov: [[f64; 2]; 2], threshold_d2: f64) -> Option<Self> {
        let det = cov[0][0] * cov[1][1] - cov[0][1] * cov[1][0];
        if det.is_nan() || det <= 1e-9 {
            return None;
        }
        let inv = [
            [cov[1][1] / det, -cov[0][1] / det],
            [-cov[1][0] / det, cov[0][0] / det],
        ];
        let mut lut = vec![false; 256 * 256];
        for cr in 0..256 {
            for cb in 0..256 {
                let d = [cr as f64 - mean[0], cb as f64 - mean[1]];
                let d2 = d[0] * (inv[0][0] * d[0] + inv[0][1] * d[1])
                    + d[1] * (inv[1][0] * d[0] + inv[1][1] * d[1]);
                lut[cr * 256 + cb] = d2 <= threshold_d2;
            }
        }
        Some(Self {
            mean,
            cov,
            threshold_d2,
            lut,
        })
    }

    /// The broad prior used when no face rectangle is known (Chai & Ngan's skin box as ±2σ).
    pub fn generic() -> Self {
        // The covariance is positive definite, so `new` succeeds.
        Self::new([153.0, 102.0], [[100.0, 0.0], [0.0, 156.0]], 9.21).unwrap_or_else(|| Self {
            mean: [153.0, 102.0],
            cov: [[100.0, 0.0], [0.0, 156.0]],
            threshold_d2: 9.21,
            lut: vec![false; 256 * 256],
        })
    }

    /// Is (Cr, Cb) skin?
    pub fn is_skin(&self, cr: u8, cb: u8) -> bool {
        self.lut[cr as usize * 256 + cb as usize]
    }

    /// Estimates the model from (Cr, Cb) samples: mean and covariance, re-estimated three times on the
    /// samples within squared Mahalanobis distance 6 (drops eyes, brows, lips, hair).
    pub fn learn(samples: &[[u8; 2]], threshold_d2: f64) -> std::result::Result<Self, SkinError> {
        if samples.len() < 20 {
            return Err(SkinError::TooFewSamples(samples.len()));
        }
        let mut keep: Vec<[f64; 2]> = samples.iter().map(|s| [s[0] as f64, s[1] as f64]).collect();
        let mut est = moments2(&keep).ok_or(SkinError::Singular)?;
        for _ in 0..3 {
            let (mean, cov) = est;
            let Some(m) = Self::new(mean, cov, 6.0) else {
                return Err(SkinError::Singular);
            };
            let next: Vec<[f64; 2]> = keep
                .iter()
                .copied()
                .filter(|s| m.lut[s[0] as usize * 256 + s[1] as usize])
                .collect();
            if next.len() < 20 {
                break;
            }
            keep = next;
            est = moments2(&keep).ok_or(SkinError::Singular)?;
        }
        let (mean, cov) = est;
        Self::new(mean, cov, threshold_d2).ok_or(SkinError::Singular)
    }

    /// Learns from the centre of a face rectangle (central half of the width, 25–85 % of the height) of a
    /// BGR frame.
    pub fn learn_from_face(
        bgr: &Mat,
        face: Rect,
        threshold_d2: f64,
    ) -> Result<std::result::Result<Self, SkinError>> {
        let inner = Rect::new(
            face.x + face.width / 4,
            face.y + face.height / 4,
            face.width / 2,
            face.height * 6 / 10,
        );
        Self::learn_from_region(bgr, inner, threshold_d2)
    }

    /// Learns from every pixel of `region` of a BGR frame (skin samples the user points at).
    pub fn learn_from_region(
        bgr: &Mat,
        region: Rect,
        threshold_d2: f64,
    ) -> Result<std::result::Result<Self, SkinError>> {
        let size = bgr.size()?;
        let inner = super::face::intersect(region, Rect::new(0, 0, size.width, size.height));
        if inner.width < 2 || inner.height < 2 {
            return Ok(Err(SkinError::TooFewSamples(0)));
        }
        let ycrcb = to_ycrcb(bgr, inner)?;
        let mut samples = Vec::with_capacity((inner.width * inner.height) as usize);
        for r in 0..ycrcb.rows() {
            let row = ycrcb.at_row::<opencv::core::Vec3b>(r)?;
            for p in row {
                samples.push([p[1], p[2]]);
            }
        }
        Ok(Self::learn(&samples, threshold_d2))
    }

    /// The skin mask (0 or 255, `window`-sized) of a BGR frame inside `window`.
    pub fn segment(&self, bgr: &Mat, window: Rect) -> Result<Mat> {
        let ycrcb = to_ycrcb(bgr, window)?;
        let mut mask = Mat::new_rows_cols_with_default(
            window.height,
            window.width,
            opencv::core::CV_8UC1,
            0.into(),
        )?;
        for r in 0..ycrcb.rows() {
            let src = ycrcb.at_row::<opencv::core::Vec3b>(r)?;
            let dst = mask.at_row_mut::<u8>(r)?;
            for (d, p) in dst.iter_mut().zip(src) {
                if self.is_skin(p[1], p[2]) {
                    *d = 255;
                }
            }
        }
        Ok(mask)
    }
}

fn moments2(s: &[[f64; 2]]) -> Option<([f64; 2], [[f64; 2]; 2])> {
    if s.is_empty() {
        return None;
    }
    let n = s.len() as f64;
    let m = [
        s.iter().map(|p| p[0]).sum::<f64>() / n,
        s.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let mut c = [[0.0; 2]; 2];
    for p in s {
        let d = [p[0] - m[0], p[1] - m[1]];
        c[0][0] += d[0] * d[0] / n;
        c[0][1] += d[0] * d[1] / n;
        c[1][1] += d[1] * d[1] / n;
    }
    c[1][0] = c[0][1];
    // Floor the variances at 1 (8-bit chroma quantisation) so a flat-coloured face still gives a model.
    c[0][0] = c[0][0].max(1.0);
    c[1][1] = c[1][1].max(1.0);
    Some((m, c))
}

fn to_ycrcb(bgr: &Mat, window: Rect) -> Result<Mat> {
    let roi = Mat::roi(bgr, window)?;
    let mut out = Mat::default();
    imgproc::cvt_color_def(&roi, &mut out, imgproc::COLOR_BGR2YCrCb)?;
    Ok(out)
}

/// Fits E_k to a skin mask whose top-left corner is at `offset` in the frame: opening (3×3) and closing
/// (`close_px` ellipse) clean it, then the outer contour containing `seed` (frame coordinates; else the
/// largest) gives the ellipse of its filled area. `None` when no contour has `min_area_px`.
pub fn fit_ellipse(
    mask: &Mat,
    offset: Point,
    seed: Option<(f64, f64)>,
    close_px: i32,
    min_area_px: f64,
) -> Result<Option<Ellipse>> {
    let mut opened = Mat::default();
    let k3 = imgproc::get_structuring_element_def(imgproc::MORPH_ELLIPSE, Size::new(3, 3))?;
    imgproc::morphology_ex_def(mask, &mut opened, imgproc::MORPH_OPEN, &k3)?;
    let mut closed = Mat::default();
    let kc = imgproc::get_structuring_element_def(
        imgproc::MORPH_ELLIPSE,
        Size::new(close_px.max(1) | 1, close_px.max(1) | 1),
    )?;
    imgproc::morphology_ex_def(&opened, &mut closed, imgproc::MORPH_CLOSE, &kc)?;
    let mut contours = Vector::<Vector<Point>>::new();
    imgproc::find_contours(
        &closed,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
        offset,
    )?;
    let mut best: Option<(bool, f64, opencv::core::Moments)> = None;
    for c in contours.iter() {
        let m = imgproc::moments_def(&c)?;
        let area = m.m00.abs();
        if area < min_area_px {
            continue;
        }
        let holds_seed = match seed {
            Some((x, y)) => {
                imgproc::point_polygon_test(
                    &c,
                    opencv::core::Point2f::new(x as f32, y as f32),
                    false,
                )? >= 0.0
            }
            None => false,
        };
        let better = match &best {
            None => true,
            Some((s, a, _)) => (holds_seed, area) > (*s, *a),
        };
        if better {
            best = Some((holds_seed, area, m));
        }
    }
    Ok(best.and_then(|(_, _, m)| {
        // Contour moments are signed by orientation; normalise.
        let sg = m.m00.signum();
        Ellipse::from_moments(
            m.m00 * sg,
            m.m10 * sg,
            m.m01 * sg,
            m.mu20 * sg,
            m.mu11 * sg,
            m.mu02 * sg,
        )
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, Vec3b};

    fn frame_with_ellipse(e: &Ellipse, skin: [u8; 3], bg: [u8; 3]) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(
            240,
            320,
            opencv::core::CV_8UC3,
            Scalar::new(bg[0] as f64, bg[1] as f64, bg[2] as f64, 0.0),
        )
        .unwrap();
        for y in 0..240 {
            let row = m.at_row_mut::<Vec3b>(y).unwrap();
            for (x, p) in row.iter_mut().enumerate() {
                if e.contains(x as f64, y as f64) {
                    // Mild brightness texture, as on a face.
                    let t = 1.0 + 0.15 * ((x as f64 * 0.9).sin() * (y as f64 * 0.7).cos());
                    *p = Vec3b::from([
                        (skin[0] as f64 * t).min(255.0) as u8,
                        (skin[1] as f64 * t).min(255.0) as u8,
                        (skin[2] as f64 * t).min(255.0) as u8,
                    ]);
                }
            }
        }
        m
    }

    #[test]
    fn ellipse_from_moments_of_a_filled_ellipse() {
        // Moments of a filled ellipse sampled on a fine grid.
        let e = Ellipse {
            cx: 10.0,
            cy: -4.0,
            a: 30.0,
            b: 18.0,
            angle_rad: 0.4,
        };
        let (mut m00, mut m10, mut m01) = (0.0, 0.0, 0.0);
        let mut pts = Vec::new();
        let h = 0.1;
        let mut y = -40.0;
        while y < 40.0 {
            let mut x = -30.0;
            while x < 50.0 {
                if e.contains(x, y) {
                    m00 += 1.0;
                    m10 += x;
                    m01 += y;
                    pts.push((x, y));
                }
                x += h;
            }
            y += h;
        }
        let (cx, cy) = (m10 / m00, m01 / m00);
        let (mut mu20, mut mu11, mut mu02) = (0.0, 0.0, 0.0);
        for (x, y) in pts {
            mu20 += (x - cx) * (x - cx);
            mu11 += (x - cx) * (y - cy);
            mu02 += (y - cy) * (y - cy);
        }
        let f = Ellipse::from_moments(m00, m10, m01, mu20, mu11, mu02).unwrap();
        assert!((f.cx - 10.0).abs() < 0.05 && (f.cy + 4.0).abs() < 0.05);
        assert!((f.a - 30.0).abs() < 0.05 && (f.b - 18.0).abs() < 0.05);
        assert!((f.angle_rad - 0.4).abs() < 1e-3);
        assert!(Ellipse::from_moments(0.0, 0.0, 0.0, 1.0, 0.0, 1.0).is_none());
    }

    #[test]
    fn containment_and_bounds() {
        let e = Ellipse {
            cx: 0.0,
            cy: 0.0,
            a: 10.0,
            b: 5.0,
            angle_rad: std::f64::consts::FRAC_PI_2,
        };
        assert!(e.contains(0.0, 9.9) && !e.contains(9.9, 0.0) && e.contains(4.9, 0.0));
        let (x0, y0, x1, y1) = e.bounds(1.0);
        assert!((x0 + 5.0).abs() < 1e-9 && (y0 + 10.0).abs() < 1e-9);
        assert!((x1 - 5.0).abs() < 1e-9 && (y1 - 10.0).abs() < 1e-9);
        assert!(e.contains_scaled(0.0, 11.0, 1.2));
    }

    #[test]
    fn learned_model_segments_a_skin_ellipse_and_the_fit_recovers_it() {
        let truth = Ellipse {
            cx: 170.0,
            cy: 118.0,
            a: 70.0,
            b: 52.0,
            angle_rad: 1.35,
        };
        // Skin-like BGR on a blue-grey background.
        let frame = frame_with_ellipse(&truth, [120, 150, 210], [150, 110, 80]);
        let face = Rect::new(120, 60, 100, 110);
        let model = SkinModel::learn_from_face(&frame, face, 12.0)
            .unwrap()
            .unwrap();
        assert!(
            model.mean[0] > 140.0 && model.mean[1] < 120.0,
            "{:?}",
            model.mean
        );
        let window = Rect::new(40, 10, 270, 225);
        let mask = model.segment(&frame, window).unwrap();
        let e = fit_ellipse(&mask, window.tl(), Some((170.0, 118.0)), 7, 100.0)
            .unwrap()
            .unwrap();
        assert!(
            (e.cx - truth.cx).abs() < 1.0 && (e.cy - truth.cy).abs() < 1.0,
            "{e:?}"
        );
        assert!(
            (e.a - truth.a).abs() < 1.5 && (e.b - truth.b).abs() < 1.5,
            "{e:?}"
        );
        assert!((e.angle_rad - truth.angle_rad).abs() < 0.03, "{e:?}");
        // The generic prior finds the same region.
        let g = SkinModel::generic().segment(&frame, window).unwrap();
        let e2 = fit_ellipse(&g, window.tl(), None, 7, 100.0)
            .unwrap()
            .unwrap();
        assert!((e2.cx - truth.cx).abs() < 1.5, "{e2:?}");
        // No skin, no ellipse.
        let empty = frame_with_ellipse(
            &Ellipse {
                a: 0.0,
                b: 0.0,
                ..truth
            },
            [0; 3],
            [150, 110, 80],
        );
        let m = model.segment(&empty, window).unwrap();
        assert!(
            fit_ellipse(&m, window.tl(), None, 7, 100.0)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn learning_rejects_too_few_or_flat_samples() {
        assert_eq!(
            SkinModel::learn(&[[150, 100]; 5], 9.0).unwrap_err(),
            SkinError::TooFewSamples(5)
        );
        // Constant colour: the variance floor keeps the model usable.
        let m = SkinModel::learn(&[[150, 100]; 50], 9.0).unwrap();
        assert!(m.is_skin(150, 100) && !m.is_skin(170, 100));
    }
}
