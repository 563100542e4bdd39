//! The OpenCV head tracker of §2.1 (feature `vision`): stereo (or monocular) video in, Euler angles of the
//! head relative to a reference frame out, one frame at a time.
//!
//! Steps, one module each (every step is a function with its own tests on constructed images):
//! 1. [`input`] — video files through OpenCV's videoio: a left/right pair or one side-by-side file, or one
//!    monocular file; frames are streamed, never collected.
//! 2. [`face`] — the face rectangle by the Haar cascade (Viola–Jones / Lienhart–Maydt), run on a
//!    downscaled image at (re)initialisation and every K frames in a window around the last face.
//! 3. [`skin`] — the Gaussian skin-colour model (learned from the detected face) and the ellipse E_k fitted
//!    to the skin region.
//! 4. [`flow`] — feature points inside the reference ellipse and the pyramidal Lucas–Kanade tracker.
//! 5. [`stereo`] — band-pass images, SAD disparity at the tracked points with left–right, uniqueness and
//!    texture validation; triangulation by [`crate::gesture::camera`].
//! 6. [`mono`] — the monocular alternative: a generic head ellipsoid fitted to the reference ellipse and the
//!    pose by `solvePnPRansac`.
//! 7. [`tracker`] — the per-frame pipeline: rigid motion by [`crate::gesture::rigid`], Euler angles by eq. 4,
//!    the 25° switch to incremental estimation (eq. 5), re-initialisation, quality flags.
//! 8. [`run`] — whole files: streaming the frames through the tracker, gap filling and Kalman smoothing
//!    (eqs. 6–7, [`crate::gesture::kalman`]), the per-frame details CSV, the overlay video, evaluation
//!    against a truth CSV.

pub mod corpus;
pub mod evaluate;
pub mod face;
pub mod flow;
pub mod input;
pub mod mono;
pub mod overlay;
pub mod run;
pub mod skin;
pub mod stereo;
pub mod tracker;

use std::path::PathBuf;

pub use run::{TrackInput, TrackOptions, TrackOutput, TrackSummary, track_video};
pub use skin::Ellipse;
pub use tracker::{FrameRecord, Quality, TrackerParams};

/// Errors of the vision pipeline; each names the file or frame it concerns.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("{}: no such file", path.display())]
    Missing { path: PathBuf },
    #[error("{}: cannot open as a video: {reason}", path.display())]
    Open { path: PathBuf, reason: String },
    #[error("{}: the video has no frames", path.display())]
    Empty { path: PathBuf },
    #[error("{}: frame {frame}: {reason}", path.display())]
    Frame {
        path: PathBuf,
        frame: usize,
        reason: String,
    },
    #[error(
        "{}: side-by-side video must have an even width with both views side by side, got {width}x{height}",
        path.display()
    )]
    SideBySideWidth {
        path: PathBuf,
        width: i32,
        height: i32,
    },
    #[error("left video {}: {left_w}x{left_h}, right video {}: {right_w}x{right_h}: the views must have the same size", left.display(), right.display())]
    SizeMismatch {
        left: PathBuf,
        right: PathBuf,
        left_w: i32,
        left_h: i32,
        right_w: i32,
        right_h: i32,
    },
    #[error(
        "calibration is for {calib_w}x{calib_h} views but {} has {video_w}x{video_h} views",
        path.display()
    )]
    CalibrationSize {
        path: PathBuf,
        calib_w: u32,
        calib_h: u32,
        video_w: i32,
        video_h: i32,
    },
    #[error("Haar cascade {}: {reason}", path.display())]
    Cascade { path: PathBuf, reason: String },
    #[error("{}: no frame had a trackable face ({frames} frames read)", path.display())]
    NoFace { path: PathBuf, frames: usize },
    #[error("invalid tracker parameter {name}: {reason}")]
    Param { name: &'static str, reason: String },
    #[error(transparent)]
    Calibration(#[from] crate::gesture::camera::CalibrationError),
    #[error(transparent)]
    Angles(#[from] crate::gesture::angles::AngleError),
    #[error(transparent)]
    File(#[from] crate::fsutil::FileError),
    #[error(transparent)]
    Video(#[from] crate::video::VideoError),
    #[error(transparent)]
    Kalman(#[from] crate::gesture::kalman::KalmanError),
    #[error(transparent)]
    Cancelled(#[from] crate::progress::Cancelled),
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

pub type Result<T> = std::result::Result<T, VisionError>;
