//! The monocular mode: 3-D points from a generic head shape and the per-frame pose by `solvePnPRansac`.
//!
//! The head is an ellipsoid fitted to the reference ellipse E_kr ([`HeadShape::from_ellipse`]): its width is
//! a typical face width (`face_width_m`, 0.15 m), its height follows the ellipse's aspect ratio, its depth
//! semi-axis is `depth_ratio` times the half width, and it sits at the distance where that width spans the
//! ellipse's minor axis (the image ellipse is the ellipsoid's silhouette). Image points are lifted to the
//! ellipsoid's front surface by ray casting ([`HeadShape::lift`]), giving "model" coordinates in the
//! reference camera frame; the pose of a later frame is the (R, t) that maps the model points onto their
//! tracked image positions ([`solve_pose`]). The rotation does not depend on the assumed absolute size,
//! only on the shape's proportions.

use nalgebra::{Matrix3, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Vector};
use opencv::prelude::*;

use super::Result;
use super::skin::Ellipse;
use crate::gesture::camera::CameraIntrinsics;
use crate::gesture::euler::rot_z;
use crate::gesture::rigid::RigidMotion;

/// A head ellipsoid in the reference camera frame (OpenCV axes: x right, y down, z forward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadShape {
    pub centre: Vector3<f64>,
    /// Semi-axes along the head's own x (across the face), y (up the face) and z (depth), metres.
    pub radii: Vector3<f64>,
    /// In-image rotation of the head's axes (from the ellipse orientation).
    pub roll_rad: f64,
}

/// Proportions of the generic head.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeadShapeParams {
    pub face_width_m: f64,
    /// Depth semi-axis over the half width.
    pub depth_ratio: f64,
}

impl Default for HeadShapeParams {
    fn default() -> Self {
        Self {
            face_width_m: 0.15,
            depth_ratio: 1.0,
        }
    }
}

impl HeadShape {
    /// The ellipsoid whose silhouette is the image ellipse `e`.
    pub fn from_ellipse(e: &Ellipse, k: &CameraIntrinsics, p: &HeadShapeParams) -> Self {
        // Head x axis along the ellipse's minor axis, y along the major one.
        let (minor, major, roll) = if e.a >= e.b {
            (e.b, e.a, e.angle_rad - std::f64::consts::FRAC_PI_2)
        } else {
            (e.a, e.b, e.angle_rad)
        };
        // Keep the roll in (−90°, 90°]: the face is upright-ish.
        let roll = (roll + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI)
            - std::f64::consts::FRAC_PI_2;
        let rx = p.face_width_m / 2.0;
        let z = k.focal_px * rx / minor.max(1.0);
        let centre = k.ray(e.cx, e.cy) * z;
        Self {
            centre,
            radii: Vector3::new(rx, rx * major / minor.max(1.0), rx * p.depth_ratio),
            roll_rad: roll,
        }
    }

    /// The model point (reference camera frame) seen at pixel `px` when the head has moved by `pose`
    /// (model → current camera): the first intersection of the viewing ray with the posed ellipsoid.
    pub fn lift(
        &self,
        pose: &RigidMotion,
        k: &CameraIntrinsics,
        px: [f64; 2],
    ) -> Option<Vector3<f64>> {
        let dir = k.ray(px[0], px[1]);
        let rt = pose.rotation.transpose();
        let roll_t = rot_z(self.roll_rad).transpose();
        // Ray in model coordinates q(s) = o + s·v, then in the ellipsoid's own frame.
        let o = -(rt * pose.translation);
        let v = rt * dir;
        let o_l = roll_t * (o - self.centre);
        let v_l = roll_t * v;
        let inv = Vector3::new(
            1.0 / self.radii.x.powi(2),
            1.0 / self.radii.y.powi(2),
            1.0 / self.radii.z.powi(2),
        );
        let a: f64 = (0..3).map(|i| v_l[i] * v_l[i] * inv[i]).sum();
        let b: f64 = (0..3).map(|i| 2.0 * o_l[i] * v_l[i] * inv[i]).sum();
        let c: f64 = (0..3).map(|i| o_l[i] * o_l[i] * inv[i]).sum::<f64>() - 1.0;
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 || a <= 0.0 {
            return None;
        }
        let s = (-b - disc.sqrt()) / (2.0 * a);
        if s <= 0.0 {
            return None;
        }
        Some(o + v * s)
    }
}

/// The camera matrix of `k` as a 3×3 `CV_64F` Mat.
fn camera_matrix(k: &CameraIntrinsics) -> Result<Mat> {
    Ok(Mat::from_slice_2d(&[
        [k.focal_px, 0.0, k.cx],
        [0.0, k.focal_px, k.cy],
        [0.0, 0.0, 1.0],
    ])?)
}

/// PnP settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PnpParams {
    pub ransac_iterations: i32,
    pub reprojection_error_px: f32,
    pub confidence: f64,
}

impl Default for PnpParams {
    fn default() -> Self {
        Self {
            ransac_iterations: 100,
            reprojection_error_px: 2.0,
            confidence: 0.99,
        }
    }
}

/// The pose (model → camera) mapping `model` points onto `image` pixels, starting from `guess` (the previous
/// frame's pose). First Levenberg–Marquardt (`solvePnP`, iterative, from the guess) with two rounds of
/// trimming at max(3·median, `reprojection_error_px`) — this keeps the pose continuous and avoids the
/// mirror flips that minimal-sample solutions produce on a shallow head model; when that leaves fewer
/// than half the points, `solvePnPRansac` from the same guess. Returns the pose and the inlier flags, or
/// `None` when no consistent pose is found.
pub fn solve_pose(
    model: &[Vector3<f64>],
    image: &[[f64; 2]],
    k: &CameraIntrinsics,
    guess: &RigidMotion,
    p: &PnpParams,
) -> Result<Option<(RigidMotion, Vec<bool>)>> {
    if model.len() < 6 || model.len() != image.len() {
        return Ok(None);
    }
    let cam = camera_matrix(k)?;
    let n = model.len();
    // Continuity first.
    let mut keep = vec![true; n];
    let mut pose = *guess;
    let mut ok = false;
    for _ in 0..3 {
        let idx: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
        if idx.len() < 6 {
            break;
        }
        let Some(next) = pnp_iterative(model, image, &idx, &cam, &pose)? else {
            break;
        };
        pose = next;
        ok = true;
        let res: Vec<f64> = (0..n)
            .map(|i| reprojection_px(k, &pose, &model[i], &image[i]))
            .collect();
        let mut sorted = res.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let thr = (3.0 * sorted[n / 2]).max(p.reprojection_error_px as f64);
        let next_keep: Vec<bool> = res.iter().map(|r| *r <= thr).collect();
        if next_keep == keep {
            break;
        }
        keep = next_keep;
    }
    let kept = keep.iter().filter(|k| **k).count();
    if ok && 2 * kept >= n && plausible(&pose, model) {
        return Ok(Some((pose, keep)));
    }
    ransac(model, image, &cam, guess, p)
}

fn reprojection_px(
    k: &CameraIntrinsics,
    pose: &RigidMotion,
    q: &Vector3<f64>,
    px: &[f64; 2],
) -> f64 {
    match k.project(&pose.apply(q)) {
        Some(r) => ((r[0] - px[0]).powi(2) + (r[1] - px[1]).powi(2)).sqrt(),
        None => f64::INFINITY,
    }
}

/// The moved points stay in front of the camera and the numbers are finite. (The pose is relative —
/// model points are in the reference camera frame — so t itself may be near zero.)
fn plausible(pose: &RigidMotion, model: &[Vector3<f64>]) -> bool {
    let centroid = model.iter().fold(Vector3::zeros(), |a, q| a + q) / model.len() as f64;
    pose.rotation.iter().all(|v| v.is_finite())
        && pose.translation.iter().all(|v| v.is_finite())
        && pose.apply(&centroid).z > 0.0
}

fn to_cv(
    model: &[Vector3<f64>],
    image: &[[f64; 2]],
    idx: &[usize],
) -> (Vector<Point3f>, Vector<Point2f>) {
    (
        idx.iter()
            .map(|&i| Point3f::new(model[i].x as f32, model[i].y as f32, model[i].z as f32))
            .collect(),
        idx.iter()
            .map(|&i| Point2f::new(image[i][0] as f32, image[i][1] as f32))
            .collect(),
    )
}

fn pose_mats(guess: &RigidMotion) -> Result<(Mat, Mat)> {
    Ok((
        rotation_to_rvec(&guess.rotation)?,
        Mat::from_slice_2d(&[
            [guess.translation.x],
            [guess.translation.y],
            [guess.translation.z],
        ])?,
    ))
}

fn pose_from_mats(rvec: &Mat, tvec: &Mat) -> Result<RigidMotion> {
    let mut r = Mat::default();
    calib3d::rodrigues_def(rvec, &mut r)?;
    let mut rot = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            rot[(i, j)] = *r.at_2d::<f64>(i as i32, j as i32)?;
        }
    }
    Ok(RigidMotion {
        rotation: rot,
        translation: Vector3::new(
            *tvec.at::<f64>(0)?,
            *tvec.at::<f64>(1)?,
            *tvec.at::<f64>(2)?,
        ),
    })
}

fn pnp_iterative(
    model: &[Vector3<f64>],
    image: &[[f64; 2]],
    idx: &[usize],
    cam: &Mat,
    guess: &RigidMotion,
) -> Result<Option<RigidMotion>> {
    let (obj, img) = to_cv(model, image, idx);
    let (mut rvec, mut tvec) = pose_mats(guess)?;
    let ok = calib3d::solve_pnp(
        &obj,
        &img,
        cam,
        &Mat::default(),
        &mut rvec,
        &mut tvec,
        true,
        calib3d::SOLVEPNP_ITERATIVE,
    )?;
    ok.then(|| pose_from_mats(&rvec, &tvec)).transpose()
}

fn ransac(
    model: &[Vector3<f64>],
    image: &[[f64; 2]],
    cam: &Mat,
    guess: &RigidMotion,
    p: &PnpParams,
) -> Result<Option<(RigidMotion, Vec<bool>)>> {
    let all: Vec<usize> = (0..model.len()).collect();
    let (obj, img) = to_cv(model, image, &all);
    let (mut rvec, mut tvec) = pose_mats(guess)?;
    let mut inliers = Vector::<i32>::new();
    let ok = calib3d::solve_pnp_ransac(
        &obj,
        &img,
        cam,
        &Mat::default(),
        &mut rvec,
        &mut tvec,
        true,
        p.ransac_iterations,
        p.reprojection_error_px,
        p.confidence,
        &mut inliers,
        calib3d::SOLVEPNP_ITERATIVE,
    )?;
    if !ok || inliers.len() < 6 {
        return Ok(None);
    }
    let pose = pose_from_mats(&rvec, &tvec)?;
    if !plausible(&pose, model) {
        return Ok(None);
    }
    let mut flags = vec![false; model.len()];
    for i in inliers.iter() {
        if let Some(f) = flags.get_mut(i as usize) {
            *f = true;
        }
    }
    Ok(Some((pose, flags)))
}

fn rotation_to_rvec(r: &Matrix3<f64>) -> Result<Mat> {
    let m = Mat::from_slice_2d(&[
        [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
        [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
        [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
    ])?;
    let mut v = Mat::default();
    calib3d::rodrigues_def(&m, &mut v)?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gesture::euler::rotation_from_euler;
    use crate::gesture::rigid::rotation_angle_between;

    fn k() -> CameraIntrinsics {
        CameraIntrinsics {
            focal_px: 400.0,
            cx: 160.0,
            cy: 120.0,
        }
    }

    #[test]
    fn shape_silhouette_matches_the_ellipse_and_lift_lands_on_the_surface() {
        let e = Ellipse {
            cx: 170.0,
            cy: 110.0,
            a: 80.0,
            b: 60.0,
            angle_rad: std::f64::consts::FRAC_PI_2 + 0.1,
        };
        let s = HeadShape::from_ellipse(&e, &k(), &HeadShapeParams::default());
        assert!((s.roll_rad - 0.1).abs() < 1e-12);
        assert!((s.centre.z - 400.0 * 0.075 / 60.0).abs() < 1e-9);
        assert!((s.radii.y / s.radii.x - 80.0 / 60.0).abs() < 1e-12);
        let id = RigidMotion::identity();
        let q = s.lift(&id, &k(), [170.0, 110.0]).unwrap();
        assert!(
            (q.z - (s.centre.z - s.radii.z)).abs() < 1e-3,
            "front of the head"
        );
        // A pixel well outside the ellipse misses the head.
        assert!(s.lift(&id, &k(), [10.0, 10.0]).is_none());
        // Lifting under a pose: the lifted model point projects back to the pixel through the pose.
        let r = rotation_from_euler([0.1, -0.2, 0.05]);
        let pose = RigidMotion {
            rotation: r,
            translation: s.centre - r * s.centre + Vector3::new(0.01, 0.0, 0.02),
        };
        let px = [180.0, 100.0];
        let m = s.lift(&pose, &k(), px).unwrap();
        let back = k().project(&pose.apply(&m)).unwrap();
        assert!((back[0] - px[0]).abs() < 1e-9 && (back[1] - px[1]).abs() < 1e-9);
    }

    #[test]
    fn pnp_recovers_a_known_pose() {
        let e = Ellipse {
            cx: 160.0,
            cy: 120.0,
            a: 75.0,
            b: 55.0,
            angle_rad: std::f64::consts::FRAC_PI_2,
        };
        let s = HeadShape::from_ellipse(&e, &k(), &HeadShapeParams::default());
        let id = RigidMotion::identity();
        let mut model = Vec::new();
        for y in (60..180).step_by(9) {
            for x in (115..205).step_by(9) {
                if let Some(q) = s.lift(&id, &k(), [x as f64, y as f64]) {
                    model.push(q);
                }
            }
        }
        assert!(model.len() > 60);
        let r = rotation_from_euler([0.2, -0.3, 0.1]);
        let c = s.centre;
        let pose = RigidMotion {
            rotation: r,
            translation: c - r * c + Vector3::new(0.01, -0.005, 0.02),
        };
        let mut image: Vec<[f64; 2]> = model
            .iter()
            .map(|q| k().project(&pose.apply(q)).unwrap())
            .collect();
        // Two gross outliers for RANSAC.
        image[3][0] += 40.0;
        image[10][1] -= 30.0;
        let (est, inl) = solve_pose(&model, &image, &k(), &id, &PnpParams::default())
            .unwrap()
            .unwrap();
        assert!(!inl[3] && !inl[10]);
        assert!(
            rotation_angle_between(&est.rotation, &r) < 1e-3,
            "{}",
            rotation_angle_between(&est.rotation, &r)
        );
        assert!(
            solve_pose(&model[..4], &image[..4], &k(), &id, &PnpParams::default())
                .unwrap()
                .is_none()
        );
    }
}
