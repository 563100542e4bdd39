//! Camera geometry of the tracker (§2.1.1), without OpenCV: the rectified stereo calibration (its JSON
//! file), pinhole intrinsics for the monocular mode, triangulation from disparity, and the change from
//! OpenCV's camera frame to the frame the angles are reported in.
//!
//! Frames. The tracker measures in the left camera's OpenCV frame (x right, y down, z away from the camera,
//! metres). Angles are reported in the *viewer frame* (x right, y up, z towards the camera — the frame of a
//! Y-up, +Z-forward head mesh facing the camera, and of the talking_heads reference poses):
//! R_viewer = C·R_camera·C with C = diag(1, −1, −1) ([`viewer_from_camera`]). In this frame, with
//! R = Rx(θ)Ry(φ)Rz(ψ) (eq. 3): θ > 0 tips the top of the head towards the camera (looking down), φ > 0
//! turns the face towards the image's right-hand side (the subject's left), ψ > 0 tilts the head
//! anticlockwise as seen in the image.
//!
//! The calibration JSON (`--calib`; the corpus manifest embeds the same fields):
//! ```json
//! {"focal_px": 500.0, "cx": 320.0, "cy": 240.0, "baseline_m": 0.12, "width": 640, "height": 480}
//! ```
//! Both views are rectified and share `focal_px`, `cx`, `cy`; the right camera sits `baseline_m` to the
//! right of the left one, so a point at depth Z has disparity d = x_left − x_right = focal_px·baseline_m/Z.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use crate::fsutil::{self, FileError};

/// A rectified stereo pair's calibration (pixels and metres; `width`×`height` is one view).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StereoCalibration {
    pub focal_px: f64,
    pub cx: f64,
    pub cy: f64,
    pub baseline_m: f64,
    pub width: u32,
    pub height: u32,
}

/// Pinhole intrinsics of one camera (square pixels, no distortion).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraIntrinsics {
    pub focal_px: f64,
    pub cx: f64,
    pub cy: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{}: not a stereo calibration: {reason}", path.display())]
    Json { path: PathBuf, reason: String },
    #[error("{}calibration field {field} = {value}: {reason}", path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default())]
    Field {
        path: Option<PathBuf>,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

impl StereoCalibration {
    /// Reads and validates a calibration JSON file.
    pub fn load(path: &Path) -> Result<Self, CalibrationError> {
        let text = fsutil::read_to_string(path)?;
        let calib: Self = serde_json::from_str(&text).map_err(|e| CalibrationError::Json {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        calib.validate().map_err(|e| match e {
            CalibrationError::Field {
                field,
                value,
                reason,
                ..
            } => CalibrationError::Field {
                path: Some(path.to_path_buf()),
                field,
                value,
                reason,
            },
            other => other,
        })?;
        Ok(calib)
    }

    /// Checks every field is usable.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |field, value, reason| {
            Err(CalibrationError::Field {
                path: None,
                field,
                value,
                reason,
            })
        };
        if !(self.focal_px.is_finite() && self.focal_px > 0.0) {
            return bad(
                "focal_px",
                self.focal_px,
                "must be a positive number of pixels",
            );
        }
        if !(self.baseline_m.is_finite() && self.baseline_m > 0.0) {
            return bad(
                "baseline_m",
                self.baseline_m,
                "must be positive (the right camera is to the right of the left one)",
            );
        }
        if self.width == 0 {
            return bad("width", 0.0, "must be positive");
        }
        if self.height == 0 {
            return bad("height", 0.0, "must be positive");
        }
        if !(self.cx.is_finite() && self.cx >= 0.0 && self.cx <= self.width as f64) {
            return bad("cx", self.cx, "must lie inside the image width");
        }
        if !(self.cy.is_finite() && self.cy >= 0.0 && self.cy <= self.height as f64) {
            return bad("cy", self.cy, "must lie inside the image height");
        }
        Ok(())
    }

    pub fn intrinsics(&self) -> CameraIntrinsics {
        CameraIntrinsics {
            focal_px: self.focal_px,
            cx: self.cx,
            cy: self.cy,
        }
    }

    /// Disparity (px) of a point at depth `z_m`.
    pub fn disparity_at_depth(&self, z_m: f64) -> f64 {
        self.focal_px * self.baseline_m / z_m
    }

    /// The 3-D point (left camera frame, metres) seen at left-image pixel (`x`, `y`) with disparity
    /// `disparity_px` = x_left − x_right; `None` for non-positive disparity.
    pub fn triangulate(&self, x: f64, y: f64, disparity_px: f64) -> Option<Vector3<f64>> {
        if !(disparity_px.is_finite() && disparity_px > 0.0) {
            return None;
        }
        let z = self.focal_px * self.baseline_m / disparity_px;
        Some(Vector3::new(
            (x - self.cx) * z / self.focal_px,
            (y - self.cy) * z / self.focal_px,
            z,
        ))
    }
}

impl CameraIntrinsics {
    /// A guess when nothing is known: principal point at the centre, focal length equal to the larger
    /// image side (about 53° horizontal field of view, typical of webcams and phone cameras).
    pub fn guess_from_size(width: u32, height: u32) -> Self {
        Self {
            focal_px: width.max(height) as f64,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        }
    }

    /// Pixel of a 3-D point in this camera's frame; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        if p.z <= 0.0 {
            return None;
        }
        Some([
            self.focal_px * p.x / p.z + self.cx,
            self.focal_px * p.y / p.z + self.cy,
        ])
    }

    /// Unit-free viewing ray (z = 1) through pixel (`x`, `y`).
    pub fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        Vector3::new(
            (x - self.cx) / self.focal_px,
            (y - self.cy) / self.focal_px,
            1.0,
        )
    }
}

/// R in the viewer frame (x right, y up, z towards the camera) from R in OpenCV's camera frame.
/// The map is its own inverse.
pub fn viewer_from_camera(r_camera: &Matrix3<f64>) -> Matrix3<f64> {
    let c = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    c * r_camera * c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gesture::euler::{euler_from_rotation, rotation_from_euler};

    fn calib() -> StereoCalibration {
        StereoCalibration {
            focal_px: 500.0,
            cx: 320.0,
            cy: 240.0,
            baseline_m: 0.1,
            width: 640,
            height: 480,
        }
    }

    #[test]
    fn triangulation_inverts_projection() {
        let c = calib();
        let p = Vector3::new(0.05, -0.03, 0.8);
        let k = c.intrinsics();
        let l = k.project(&p).unwrap();
        let r = k
            .project(&(p - Vector3::new(c.baseline_m, 0.0, 0.0)))
            .unwrap();
        assert!((l[1] - r[1]).abs() < 1e-12, "rectified: same row");
        let q = c.triangulate(l[0], l[1], l[0] - r[0]).unwrap();
        assert!((p - q).norm() < 1e-12);
        assert!(c.triangulate(1.0, 1.0, 0.0).is_none());
        assert!((c.disparity_at_depth(0.8) - (l[0] - r[0])).abs() < 1e-9);
    }

    #[test]
    fn viewer_frame_keeps_nod_and_flips_turn_and_tilt() {
        let e = [0.2, -0.3, 0.1];
        let v = euler_from_rotation(&viewer_from_camera(&rotation_from_euler(e)));
        assert!(
            (v[0] - 0.2).abs() < 1e-12 && (v[1] - 0.3).abs() < 1e-12 && (v[2] + 0.1).abs() < 1e-12
        );
    }

    #[test]
    fn load_validates_and_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("calib.json");
        std::fs::write(&p, serde_json::to_string(&calib()).unwrap()).unwrap();
        assert_eq!(StereoCalibration::load(&p).unwrap(), calib());
        std::fs::write(
            &p,
            r#"{"focal_px": 500, "cx": 320, "cy": 240, "baseline_m": -0.1, "width": 640, "height": 480}"#,
        )
        .unwrap();
        let e = StereoCalibration::load(&p).unwrap_err().to_string();
        assert!(e.contains("calib.json") && e.contains("baseline_m"), "{e}");
        std::fs::write(&p, r#"{"focal_px": 500}"#).unwrap();
        let e = StereoCalibration::load(&p).unwrap_err().to_string();
        assert!(
            e.contains("calib.json") && e.contains("missing field"),
            "{e}"
        );
        let e = StereoCalibration::load(&dir.path().join("nope.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope.json"), "{e}");
    }
}
