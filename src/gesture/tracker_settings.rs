//! The user-facing settings of the head tracker, shared by the CLI and the workbench.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::kalman::KalmanParams;
use super::rigid::RigidSolver;

/// The settings of the head tracker (§2.1) that its users choose: what `headgesture track` takes on its
/// command line and the workbench's Tracking panel edits (the rest of the tracker keeps its defaults;
/// `vision::TrackerParams::with_settings` applies them). Free of OpenCV types, so a workspace holds it
/// in any build.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerSettings {
    /// Rigid-motion solver: closed-form SVD, or the Appendix's Newton method on the Stiefel manifold.
    pub solver: RigidSolver,
    /// Gaps up to this many frames are interpolated.
    pub max_gap_frames: usize,
    /// Kalman smoothing of the angles (eqs. 6–7), with its three noise levels (degrees).
    pub smooth: bool,
    pub kalman_angle_noise_deg: f64,
    pub kalman_rate_noise_deg: f64,
    pub kalman_measurement_noise_deg: f64,
    /// Monocular head ellipsoid: depth semi-axis over the half width.
    pub head_depth_ratio: f64,
    /// Initial face rectangle `[x, y, w, h]` (pixels) for when the cascade finds no face.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub face_rect: Option<[i32; 4]>,
    /// A rectangle of the first frame to learn the skin colour from (else the detected face's centre).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skin_rect: Option<[i32; 4]>,
    /// The Haar cascade file of the face detector; `None` is [`default_cascade_path`]. In a workspace a
    /// relative path is relative to the workspace's folder, on the command line to the working directory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cascade: Option<PathBuf>,
}

/// Where Debian's `opencv-data` puts the frontal-face cascade.
pub const DEFAULT_CASCADE: &str =
    "/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml";

/// The cascade to use when none is chosen: `HEADGESTURE_HAAR_CASCADE` when set, else
/// [`DEFAULT_CASCADE`].
pub fn default_cascade_path() -> PathBuf {
    std::env::var_os("HEADGESTURE_HAAR_CASCADE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(DEFAULT_CASCADE))
}

impl Default for TrackerSettings {
    fn default() -> Self {
        let k = KalmanParams::default();
        Self {
            solver: Default::default(),
            max_gap_frames: 15,
            smooth: true,
            kalman_angle_noise_deg: k.process_angle_deg,
            kalman_rate_noise_deg: k.process_rate_deg,
            kalman_measurement_noise_deg: k.measurement_deg,
            head_depth_ratio: 1.0,
            face_rect: None,
            skin_rect: None,
            cascade: None,
        }
    }
}
