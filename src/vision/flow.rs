//! Step 4 of §2.1: the points P_kr inside the reference ellipse and their optical flow by the
//! hierarchical (pyramidal) Lucas–Kanade method.
//!
//! Points are Shi–Tomasi corners (`goodFeaturesToTrack`) inside the ellipse shrunk by a factor, so each has
//! enough texture for both the flow and the stereo match. [`track`] runs OpenCV's pyramidal LK between two
//! prebuilt pyramids (the reference pyramid is built once and reused for every frame), optionally starting
//! from guessed positions, and drops points that fail the forward–backward check (tracking back lands more
//! than `max_forward_backward_px` from the start).

use opencv::core::{Mat, Point2f, Rect, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{core, imgproc, video};

use super::Result;
use super::skin::Ellipse;

/// Parameters of the pyramidal Lucas–Kanade tracker.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LkParams {
    /// Side of the square integration window (pixels, odd).
    pub window_px: i32,
    /// Pyramid levels above the base image.
    pub levels: i32,
    pub max_iterations: i32,
    pub epsilon_px: f64,
    /// Forward–backward consistency limit; `None` disables the check.
    pub max_forward_backward_px: Option<f32>,
}

impl Default for LkParams {
    fn default() -> Self {
        Self {
            window_px: 21,
            levels: 3,
            max_iterations: 30,
            epsilon_px: 0.01,
            max_forward_backward_px: Some(1.0),
        }
    }
}

/// An image pyramid built once for repeated LK calls.
pub struct Pyramid {
    levels: Vector<Mat>,
    pub width: i32,
    pub height: i32,
}

/// Builds the LK pyramid of an 8-bit gray image (with the derivative images, so it can serve as either end).
pub fn pyramid(gray: &Mat, p: &LkParams) -> Result<Pyramid> {
    let mut levels = Vector::<Mat>::new();
    video::build_optical_flow_pyramid(
        gray,
        &mut levels,
        Size::new(p.window_px, p.window_px),
        p.levels,
        true,
        core::BORDER_REFLECT_101,
        core::BORDER_CONSTANT,
        true,
    )?;
    let s = gray.size()?;
    Ok(Pyramid {
        levels,
        width: s.width,
        height: s.height,
    })
}

fn lk(
    from: &Pyramid,
    to: &Pyramid,
    pts: &Vector<Point2f>,
    guess: Option<&Vector<Point2f>>,
    p: &LkParams,
) -> Result<(Vector<Point2f>, Vector<u8>)> {
    let mut next = guess.cloned().unwrap_or_else(|| pts.clone());
    let mut status = Vector::<u8>::new();
    let mut err = Vector::<f32>::new();
    let criteria = TermCriteria::new(
        core::TermCriteria_COUNT + core::TermCriteria_EPS,
        p.max_iterations,
        p.epsilon_px,
    )?;
    video::calc_optical_flow_pyr_lk(
        &from.levels,
        &to.levels,
        pts,
        &mut next,
        &mut status,
        &mut err,
        Size::new(p.window_px, p.window_px),
        p.levels,
        criteria,
        video::OPTFLOW_USE_INITIAL_FLOW,
        1e-4,
    )?;
    Ok((next, status))
}

/// Tracks `pts` from the `from` image to the `to` image; `guess` (same length) seeds the search. `None`
/// for points lost, leaving the image, or failing the forward–backward check.
pub fn track(
    from: &Pyramid,
    to: &Pyramid,
    pts: &[[f32; 2]],
    guess: Option<&[[f32; 2]]>,
    p: &LkParams,
) -> Result<Vec<Option<[f32; 2]>>> {
    if pts.is_empty() {
        return Ok(Vec::new());
    }
    let src: Vector<Point2f> = pts.iter().map(|q| Point2f::new(q[0], q[1])).collect();
    let g: Option<Vector<Point2f>> = guess
        .filter(|g| g.len() == pts.len())
        .map(|g| g.iter().map(|q| Point2f::new(q[0], q[1])).collect());
    let (fwd, status) = lk(from, to, &src, g.as_ref(), p)?;
    let back = match p.max_forward_backward_px {
        Some(_) => Some(lk(to, from, &fwd, Some(&src), p)?),
        None => None,
    };
    let (w, h) = (to.width as f32, to.height as f32);
    let mut out = Vec::with_capacity(pts.len());
    for (i, start) in pts.iter().enumerate() {
        let q = fwd.get(i)?;
        let mut ok = status.get(i)? == 1 && q.x >= 0.0 && q.y >= 0.0 && q.x < w && q.y < h;
        if ok && let (Some((bpts, bstatus)), Some(limit)) = (&back, p.max_forward_backward_px) {
            let b = bpts.get(i)?;
            let d = ((b.x - start[0]).powi(2) + (b.y - start[1]).powi(2)).sqrt();
            ok = bstatus.get(i)? == 1 && d <= limit;
        }
        out.push(ok.then_some([q.x, q.y]));
    }
    Ok(out)
}

/// Up to `max_points` Shi–Tomasi corners of `gray` inside `ellipse` shrunk by `shrink`, at least
/// `min_distance_px` apart.
pub fn select_features(
    gray: &Mat,
    ellipse: &Ellipse,
    shrink: f64,
    max_points: usize,
    min_distance_px: f64,
    quality: f64,
) -> Result<Vec<[f32; 2]>> {
    let s = gray.size()?;
    let win: Rect = ellipse.window(shrink, s.width, s.height);
    if win.width < 8 || win.height < 8 || max_points == 0 {
        return Ok(Vec::new());
    }
    let crop = Mat::roi(gray, win)?;
    let mut mask = Mat::new_rows_cols_with_default(win.height, win.width, core::CV_8UC1, 0.into())?;
    for r in 0..win.height {
        let row = mask.at_row_mut::<u8>(r)?;
        for (c, m) in row.iter_mut().enumerate() {
            let x = (win.x + c as i32) as f64;
            let y = (win.y + r) as f64;
            if ellipse.contains_scaled(x, y, shrink) {
                *m = 255;
            }
        }
    }
    let mut corners = Vector::<Point2f>::new();
    imgproc::good_features_to_track(
        &crop,
        &mut corners,
        max_points as i32,
        quality,
        min_distance_px,
        &mask,
        5,
        false,
        0.04,
    )?;
    Ok(corners
        .iter()
        .map(|c| [c.x + win.x as f32, c.y + win.y as f32])
        .collect())
}

/// The image LK and the feature detector work on: the gray image minus its Gaussian blur at `sigma_px`
/// (a high-pass that removes shading and slow illumination changes, which otherwise pull the flow towards
/// zero when the head turns under a fixed light), scaled by 1.5 around 128. Only `region` (clipped to the
/// frame) is filtered, the rest is flat 128, which saves the large blur over the background. `None` sigma:
/// the gray image itself.
pub fn flow_image(gray: &Mat, sigma_px: Option<f64>, region: Option<Rect>) -> Result<Mat> {
    let Some(sigma) = sigma_px.filter(|s| *s > 0.0) else {
        return Ok(gray.try_clone()?);
    };
    let s = gray.size()?;
    let frame = Rect::new(0, 0, s.width, s.height);
    let region = super::face::intersect(region.unwrap_or(frame), frame);
    let m = (3.0 * sigma).ceil() as i32;
    let grown = super::face::grow_within(region, m, frame);
    let mut out = Mat::new_rows_cols_with_default(s.height, s.width, core::CV_8UC1, 128.into())?;
    if region.width == 0 || region.height == 0 {
        return Ok(out);
    }
    let crop = Mat::roi(gray, grown)?;
    let mut blur = Mat::default();
    imgproc::gaussian_blur(
        &crop,
        &mut blur,
        Size::new(0, 0),
        sigma,
        sigma,
        core::BORDER_REFLECT_101,
    )?;
    let mut hp = Mat::default();
    core::add_weighted(&crop, 1.5, &blur, -1.5, 128.0, &mut hp, core::CV_8U)?;
    let inner = Rect::new(
        region.x - grown.x,
        region.y - grown.y,
        region.width,
        region.height,
    );
    let src = Mat::roi(&hp, inner)?;
    let mut dst = Mat::roi_mut(&mut out, region)?;
    src.copy_to(&mut dst)?;
    Ok(out)
}

/// An 8-bit gray copy of a BGR frame.
pub fn gray(bgr: &Mat) -> Result<Mat> {
    let mut g = Mat::default();
    imgproc::cvt_color_def(bgr, &mut g, imgproc::COLOR_BGR2GRAY)?;
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth random texture sampled at (x − dx, y − dy): a sub-pixel shift of the same continuous image.
    fn texture(w: i32, h: i32, dx: f64, dy: f64) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, 0.into()).unwrap();
        let waves = [
            (0.31, 0.17, 0.0),
            (-0.23, 0.29, 1.0),
            (0.11, -0.41, 2.0),
            (0.47, 0.07, 0.5),
            (-0.05, 0.53, 1.7),
            (0.07, 0.04, 0.2),
            (-0.03, 0.09, 2.5),
            (0.13, -0.11, 1.1),
        ];
        for y in 0..h {
            let row = m.at_row_mut::<u8>(y).unwrap();
            for (x, p) in row.iter_mut().enumerate() {
                let (u, v) = (x as f64 - dx, y as f64 - dy);
                let s: f64 = waves
                    .iter()
                    .map(|(a, b, c)| (a * u + b * v + c).sin())
                    .sum();
                *p = (128.0 + 15.0 * s).clamp(0.0, 255.0) as u8;
            }
        }
        m
    }

    #[test]
    fn recovers_known_subpixel_shifts() {
        let p = LkParams::default();
        let base = texture(200, 160, 0.0, 0.0);
        let pyr0 = pyramid(&base, &p).unwrap();
        let e = Ellipse {
            cx: 100.0,
            cy: 80.0,
            a: 60.0,
            b: 45.0,
            angle_rad: 0.0,
        };
        let pts = select_features(&base, &e, 0.9, 60, 6.0, 0.01).unwrap();
        assert!(pts.len() >= 30, "{} features", pts.len());
        assert!(
            pts.iter()
                .all(|q| e.contains_scaled(q[0] as f64, q[1] as f64, 0.9))
        );
        for (dx, dy) in [(0.3, -0.2), (2.7, 1.4), (-6.25, 4.5), (11.0, -9.0)] {
            let moved = texture(200, 160, dx, dy);
            let pyr1 = pyramid(&moved, &p).unwrap();
            let out = track(&pyr0, &pyr1, &pts, None, &p).unwrap();
            let ok: Vec<_> = out
                .iter()
                .zip(&pts)
                .filter_map(|(o, q)| o.map(|o| (o, q)))
                .collect();
            assert!(
                ok.len() * 10 >= pts.len() * 9,
                "shift ({dx}, {dy}): {} of {}",
                ok.len(),
                pts.len()
            );
            let mean_err = ok
                .iter()
                .map(|(o, q)| {
                    (((o[0] - q[0]) as f64 - dx).powi(2) + ((o[1] - q[1]) as f64 - dy).powi(2))
                        .sqrt()
                })
                .sum::<f64>()
                / ok.len() as f64;
            assert!(
                mean_err < 0.1,
                "shift ({dx}, {dy}): mean error {mean_err} px"
            );
        }
    }

    #[test]
    fn high_pass_removes_a_brightness_ramp_inside_the_region_only() {
        let mut m = Mat::new_rows_cols_with_default(60, 80, core::CV_8UC1, 0.into()).unwrap();
        for y in 0..60 {
            let row = m.at_row_mut::<u8>(y).unwrap();
            for (x, p) in row.iter_mut().enumerate() {
                *p = (40 + x) as u8;
            }
        }
        let out = flow_image(&m, Some(4.0), Some(Rect::new(20, 10, 40, 30))).unwrap();
        // A linear ramp has no high frequencies: 128 inside (away from the frame border), 128 outside.
        for (x, y) in [(30, 20), (45, 30), (5, 5), (70, 50)] {
            let v = *out.at_2d::<u8>(y, x).unwrap();
            assert!((v as i32 - 128).abs() <= 1, "({x}, {y}): {v}");
        }
        let same = flow_image(&m, None, None).unwrap();
        assert_eq!(*same.at_2d::<u8>(5, 5).unwrap(), 45);
    }

    #[test]
    fn flat_image_gives_no_features_and_lost_points_are_none() {
        let p = LkParams::default();
        let flat = Mat::new_rows_cols_with_default(100, 100, core::CV_8UC1, 90.into()).unwrap();
        let e = Ellipse {
            cx: 50.0,
            cy: 50.0,
            a: 30.0,
            b: 30.0,
            angle_rad: 0.0,
        };
        assert!(
            select_features(&flat, &e, 0.9, 50, 5.0, 0.01)
                .unwrap()
                .is_empty()
        );
        // Texture in one frame, flat in the next: the forward–backward check rejects the flow.
        let tex = texture(100, 100, 0.0, 0.0);
        let pts = select_features(&tex, &e, 0.9, 30, 5.0, 0.01).unwrap();
        let out = track(
            &pyramid(&tex, &p).unwrap(),
            &pyramid(&flat, &p).unwrap(),
            &pts,
            None,
            &p,
        )
        .unwrap();
        assert!(out.iter().filter(|o| o.is_some()).count() * 4 < pts.len());
        assert!(
            track(
                &pyramid(&tex, &p).unwrap(),
                &pyramid(&tex, &p).unwrap(),
                &[],
                None,
                &p
            )
            .unwrap()
            .is_empty()
        );
    }
}
