//! Steps 6–8 of §2.1: the per-frame pipeline from a (stereo) frame to the head pose and Euler angles.
//!
//! For each frame k ([`Tracker::process`]):
//! 1. **Face.** The Haar cascade ([`super::face`]) runs at (re)initialisation on the downscaled frame and
//!    every `haar_every_frames` frames in a window around the last face. The skin model ([`super::skin`]),
//!    learned once from the first detected face, segments the window around the previous ellipse and E_k is
//!    fitted. Without a Haar detection the initial face region comes from `face_rect` when given, else from
//!    the largest region the generic skin prior accepts (documented fallback for faces the cascade does
//!    not recognise, e.g. rendered heads).
//! 2. **Reference.** At the first good frame k_r, Shi–Tomasi points inside E_kr get 3-D coordinates — stereo:
//!    validated SAD disparity and triangulation; monocular: ray casting onto a head ellipsoid fitted to
//!    E_kr ([`super::mono`]). These "model" points are kept in the reference camera frame.
//! 3. **Tracking.** Pyramidal LK carries the points from the base frame (k_r, or k−1 in incremental mode) to
//!    frame k; points outside E_k are dropped (the paper's outlier rule).
//! 4. **Pose.** Stereo: the tracked points' disparities give W_k and the rigid fit W_k = R·W_kr + t
//!    ([`crate::gesture::rigid`], Kabsch by default, trimmed at 2× the median residual). Monocular: PnP of
//!    the model points against their tracked pixels ([`super::mono::solve_pose`]: LM from the last pose,
//!    trimmed, `solvePnPRansac` as the fallback).
//! 5. **Angles.** e_k by eq. 4 of R in the project's frame, the left camera's frame (x right, y down, z away;
//!    see [`crate::corpus::import`] for the signs), the frame of the synthetic truth and of every importer.
//! 6. **Incremental mode (eq. 5).** Against frame k−1: fresh points of frame k−1 are lifted to 3-D there
//!    and mapped into the reference frame with the pose of k−1, so the fit gives R_k = δR_{k−1}·R_{k−1}
//!    directly (the exact form of e_k = e_{k−1} + δ_{k−1}, which adds Euler angles and is only right for
//!    small steps). Stereo follows the paper's rule, with its stated reason made a test: the reference
//!    estimate is used while it is *reliable* — every |angle| ≤ `incremental_threshold_deg` (25°) and at
//!    least `min_reference_fraction` of the reference points still give valid 3-D pairs (the flow of a
//!    turned head degrades before 25° on a curved face) — else incremental; back to the reference once a
//!    reliable reference estimate is under `return_threshold_deg`. Monocular: the reference estimate is
//!    much noisier without measured depth, so each frame blends the incremental pose towards the
//!    reference one by `mono_reference_weight` (a complementary filter), at any angle, unless the two
//!    differ by more than `max_step_deg` (a failed match).
//! 7. **Quality.** A frame without a face ellipse is [`Quality::NoFace`], one with fewer than `min_points`
//!    usable 3-D points (or an implausible fit) is [`Quality::TooFewPoints`]; neither stops the tracker. If
//!    the reference cannot be recovered within `max_gap_frames`, a new reference is set at the current frame
//!    with the last known pose ([`Quality::Reinitialised`]; the offset carries any error of that pose).

use std::path::PathBuf;

use nalgebra::Vector3;
use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::face::{FaceDetector, default_cascade_path, intersect};
use super::flow::{self, LkParams, Pyramid};
use super::input::Frames;
use super::mono::{HeadShape, HeadShapeParams, PnpParams, solve_pose};
use super::skin::{Ellipse, SkinModel, fit_ellipse};
use super::stereo::{self, BandPass, Plane, SadParams};
use super::{Result, VisionError};
use crate::gesture::camera::{CameraIntrinsics, StereoCalibration};
use crate::gesture::euler::euler_from_rotation;
use crate::gesture::kalman::KalmanParams;
use crate::gesture::rigid::{
    RigidMotion, RigidSolver, TrimOptions, fit_trimmed, rotation_angle_between,
};

/// Everything the tracker can be told.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrackerParams {
    /// The Haar cascade file.
    pub cascade: PathBuf,
    /// An initial face rectangle `[x, y, w, h]` (pixels) used when the cascade finds no face.
    pub face_rect: Option<[i32; 4]>,
    /// Skin samples: a rectangle `[x, y, w, h]` of the first frame the skin model is learned from (else
    /// from the centre of the detected face).
    pub skin_rect: Option<[i32; 4]>,
    /// Re-run the cascade in a window around the last face every this many frames.
    pub haar_every_frames: usize,
    /// Squared Mahalanobis radius of the skin model.
    pub skin_threshold_d2: f64,
    /// The skin search region is the previous ellipse scaled by this.
    pub window_scale: f64,
    /// Closing kernel for the skin mask, as a fraction of the face width.
    pub close_fraction: f64,
    /// Points are taken inside the reference ellipse scaled by this.
    pub feature_shrink: f64,
    /// Monocular: points also keep the whole LK window (plus 2 px) inside the ellipse. Windows across
    /// the face boundary overlap the static background and move too little, which PnP turns into too
    /// much rotation (stereo trims such points by their 3-D residual instead).
    pub mono_window_inside: bool,
    pub max_points: usize,
    pub min_points: usize,
    pub feature_quality: f64,
    pub lk: LkParams,
    /// Stereo: LK and the feature detector run on the gray image high-passed at this sigma (pixels; see
    /// [`flow::flow_image`]), which removes shading that stays put while the head turns; `None` uses the
    /// gray image.
    pub flow_high_pass_px: Option<f64>,
    /// The same for the monocular mode (off by default: on the real talking-head clips it lowered the
    /// yaw correlation with the reference from 0.87 to 0.78).
    pub mono_flow_high_pass_px: Option<f64>,
    /// Start LK at the projection of each model point under the last pose (else at its last tracked
    /// position).
    pub predict_flow: bool,
    pub band_pass: BandPass,
    /// SAD window and validation (the disparity range is set from the calibration and the last frame).
    pub sad: SadParams,
    pub min_depth_m: f64,
    pub max_depth_m: f64,
    pub solver: RigidSolver,
    pub trim_median_factor: f64,
    pub trim_floor_m: f64,
    /// Largest accepted rigid-fit RMS residual (stereo), metres.
    pub max_rms_residual_m: f64,
    /// Largest accepted rotation between consecutive frames, degrees (rejects glitches).
    pub max_step_deg: f64,
    /// Stereo: weight of the reference-frame estimate against the incremental one in reference mode.
    /// 1 is the paper's rule (the reference whenever it succeeds).
    pub stereo_reference_weight: f64,
    /// Monocular: the same weight. LK from a distant reference frame is much noisier without measured
    /// depth, so the pose follows the previous frame and is pulled towards the reference by this fraction
    /// per frame (a complementary filter: no drift in the long run, little noise in the short run).
    pub mono_reference_weight: f64,
    /// Eq. 5's switch to incremental estimation.
    pub incremental_threshold_deg: f64,
    /// Back to the reference frame when every angle is below this.
    pub return_threshold_deg: f64,
    /// The reference estimate counts as reliable only while at least this fraction of the reference
    /// points still give valid 3-D correspondences (stereo); otherwise incremental estimation takes over.
    pub min_reference_fraction: f64,
    /// Gaps up to this many frames are interpolated; a reference lost longer is replaced.
    pub max_gap_frames: usize,
    /// Kalman smoothing of the final angles (eqs. 6–7); `None` disables it.
    pub kalman: Option<KalmanParams>,
    /// Monocular: the generic head.
    pub head_shape: HeadShapeParams,
    pub pnp: PnpParams,
    /// Monocular intrinsics; guessed from the image size when `None`; a non-finite `cx`/`cy` means the
    /// image centre.
    pub intrinsics: Option<CameraIntrinsics>,
}

impl TrackerParams {
    /// The defaults with the user's settings applied (the CLI's options, the workbench's Tracking
    /// panel).
    pub fn with_settings(s: &crate::gesture::tracker_settings::TrackerSettings) -> Self {
        let base = Self::default();
        Self {
            solver: s.solver,
            max_gap_frames: s.max_gap_frames,
            kalman: s.smooth.then_some(KalmanParams {
                process_angle_deg: s.kalman_angle_noise_deg,
                process_rate_deg: s.kalman_rate_noise_deg,
                measurement_deg: s.kalman_measurement_noise_deg,
                ..KalmanParams::default()
            }),
            face_rect: s.face_rect,
            skin_rect: s.skin_rect,
            cascade: s.cascade.clone().unwrap_or(base.cascade.clone()),
            head_shape: HeadShapeParams {
                depth_ratio: s.head_depth_ratio,
                ..base.head_shape
            },
            ..base
        }
    }
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            cascade: default_cascade_path(),
            face_rect: None,
            skin_rect: None,
            haar_every_frames: 30,
            skin_threshold_d2: 12.0,
            window_scale: 1.3,
            close_fraction: 0.08,
            feature_shrink: 0.9,
            mono_window_inside: true,
            max_points: 150,
            min_points: 10,
            feature_quality: 0.001,
            lk: LkParams::default(),
            flow_high_pass_px: Some(8.0),
            mono_flow_high_pass_px: None,
            predict_flow: true,
            band_pass: BandPass::default(),
            sad: SadParams::default(),
            min_depth_m: 0.2,
            max_depth_m: 3.0,
            solver: RigidSolver::Kabsch,
            trim_median_factor: 2.0,
            trim_floor_m: 0.0003,
            max_rms_residual_m: 0.006,
            max_step_deg: 12.0,
            stereo_reference_weight: 1.0,
            mono_reference_weight: 0.15,
            incremental_threshold_deg: 25.0,
            return_threshold_deg: 20.0,
            min_reference_fraction: 0.5,
            max_gap_frames: 15,
            kalman: Some(KalmanParams::default()),
            head_shape: HeadShapeParams::default(),
            pnp: PnpParams::default(),
            intrinsics: None,
        }
    }
}

impl TrackerParams {
    /// Checks the values a user can set.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, reason: &str| {
            Err(VisionError::Param {
                name,
                reason: reason.to_owned(),
            })
        };
        if self.min_points < 3 {
            return bad(
                "min_points",
                "must be at least 3 (a rigid fit needs 3 points)",
            );
        }
        if self.max_points < self.min_points {
            return bad("max_points", "must be at least min_points");
        }
        if !(self.incremental_threshold_deg > 0.0 && self.incremental_threshold_deg < 90.0) {
            return bad("incremental_threshold_deg", "must be in (0, 90) degrees");
        }
        if !(self.return_threshold_deg > 0.0
            && self.return_threshold_deg <= self.incremental_threshold_deg)
        {
            return bad(
                "return_threshold_deg",
                "must be positive and at most incremental_threshold_deg",
            );
        }
        if !(self.min_depth_m > 0.0 && self.max_depth_m > self.min_depth_m) {
            return bad("min_depth_m", "need 0 < min_depth_m < max_depth_m");
        }
        if let Some(r) = self.face_rect
            && (r[2] <= 0 || r[3] <= 0)
        {
            return bad("face_rect", "width and height must be positive");
        }
        if let Some(r) = self.skin_rect
            && (r[2] <= 0 || r[3] <= 0)
        {
            return bad("skin_rect", "width and height must be positive");
        }
        for (name, w) in [
            ("stereo_reference_weight", self.stereo_reference_weight),
            ("mono_reference_weight", self.mono_reference_weight),
        ] {
            if !(0.0..=1.0).contains(&w) {
                return bad(name, "must be between 0 and 1");
            }
        }
        let depth = self.head_shape.depth_ratio;
        if !(depth.is_finite() && (0.25..=4.0).contains(&depth)) {
            return bad(
                "head_depth_ratio",
                "must be between 0.25 and 4 (the head's depth semi-axis over its half width; about 1 \
                 for a human head)",
            );
        }
        let width = self.head_shape.face_width_m;
        if !(width.is_finite() && (0.05..=0.5).contains(&width)) {
            return bad("face_width_m", "must be between 0.05 and 0.5 m");
        }
        if let Some(k) = &self.intrinsics {
            if !(k.focal_px.is_finite() && k.focal_px > 0.0 && k.focal_px <= 1e6) {
                return bad(
                    "focal_px",
                    "must be a positive number of pixels up to 1e6 (about the image width for a \
                     normal lens)",
                );
            }
            // NaN means "the image centre"; anything else must be a number.
            if k.cx.is_infinite() || k.cy.is_infinite() {
                return bad("principal point", "must be finite");
            }
        }
        if let Some(k) = &self.kalman {
            k.validate()?;
        }
        Ok(())
    }
}

/// What happened at a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quality {
    /// Pose against the reference frame k_r.
    Reference,
    /// Pose by incremental estimation against frame k−1 (eq. 5).
    Incremental,
    /// A new reference frame was set here with the last known pose.
    Reinitialised,
    /// No face ellipse.
    NoFace,
    /// Too few usable 3-D points, or an implausible fit.
    TooFewPoints,
}

impl Quality {
    pub fn is_lost(self) -> bool {
        matches!(self, Quality::NoFace | Quality::TooFewPoints)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Quality::Reference => "reference",
            Quality::Incremental => "incremental",
            Quality::Reinitialised => "reinitialised",
            Quality::NoFace => "no_face",
            Quality::TooFewPoints => "too_few_points",
        }
    }
}

/// Where the frame's face region came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaceSource {
    Haar,
    GivenRect,
    SkinPrior,
    /// The skin ellipse followed from the previous frame.
    Tracked,
}

/// The tracker's output for one frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FrameRecord {
    pub frame: usize,
    pub quality: Quality,
    /// [θ, φ, ψ] in degrees relative to the reference frame (before gap filling and smoothing).
    pub angles_deg: Option<[f64; 3]>,
    pub ellipse: Option<Ellipse>,
    pub face_source: Option<FaceSource>,
    /// The tracked 2-D points used for the pose (left view).
    pub points: Vec<[f32; 2]>,
    /// Points tracked by LK into frame k and inside E_k.
    pub n_tracked: usize,
    /// Points with a valid 3-D correspondence that the pose kept (stereo: validated disparity, trimmed;
    /// monocular: PnP inliers).
    pub n_valid_3d: usize,
    /// Stereo: RMS residual of the rigid fit (mm); monocular: none.
    pub rms_residual_mm: Option<f64>,
    /// The base frame of the estimate (k_r, or k−1 in incremental mode).
    pub base_frame: Option<usize>,
    /// Why a frame was flagged.
    pub note: Option<&'static str>,
}

impl FrameRecord {
    fn lost(
        frame: usize,
        quality: Quality,
        ellipse: Option<Ellipse>,
        src: Option<FaceSource>,
    ) -> Self {
        Self {
            frame,
            quality,
            angles_deg: None,
            ellipse,
            face_source: src,
            points: Vec::new(),
            n_tracked: 0,
            n_valid_3d: 0,
            rms_residual_mm: None,
            base_frame: None,
            note: None,
        }
    }
}

/// The camera model.
#[derive(Debug, Clone, Copy)]
enum Geometry {
    Stereo(StereoCalibration),
    Mono(Option<CameraIntrinsics>),
}

/// Points of a base frame with their model coordinates (reference camera frame).
struct Base {
    frame: usize,
    pyramid: Pyramid,
    ellipse: Ellipse,
    pts: Vec<[f32; 2]>,
    model: Vec<Vector3<f64>>,
    /// Last tracked position of each point (LK start), for the reference base.
    last: Vec<Option<[f32; 2]>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Reference,
    Incremental,
}

struct Estimate {
    pose: RigidMotion,
    points: Vec<[f32; 2]>,
    n_tracked: usize,
    n_valid: usize,
    rms_m: Option<f64>,
    median_disparity: Option<f64>,
}

/// Band-pass planes of the current stereo frame.
struct StereoPlanes {
    left: Plane,
    right: Plane,
}

/// The streaming head tracker.
pub struct Tracker {
    p: TrackerParams,
    geometry: Geometry,
    detector: FaceDetector,
    skin: Option<SkinModel>,
    face: Option<Rect>,
    ellipse: Option<Ellipse>,
    frames_since_haar: usize,
    reference: Option<Base>,
    previous: Option<Base>,
    mode: Mode,
    last_pose: Option<(usize, RigidMotion)>,
    disparity_hint: Option<f64>,
    shape: Option<HeadShape>,
    lost_run: usize,
}

impl Tracker {
    /// A stereo tracker for a rectified pair with calibration `calib`.
    pub fn stereo(calib: StereoCalibration, params: TrackerParams) -> Result<Self> {
        calib.validate()?;
        Self::new(Geometry::Stereo(calib), params)
    }

    /// A monocular tracker (intrinsics from `params.intrinsics` or guessed from the first frame).
    pub fn mono(params: TrackerParams) -> Result<Self> {
        let k = params.intrinsics;
        Self::new(Geometry::Mono(k), params)
    }

    fn new(geometry: Geometry, p: TrackerParams) -> Result<Self> {
        p.validate()?;
        let detector = FaceDetector::load(&p.cascade)?;
        Ok(Self {
            p,
            geometry,
            detector,
            skin: None,
            face: None,
            ellipse: None,
            frames_since_haar: 0,
            reference: None,
            previous: None,
            mode: Mode::Reference,
            last_pose: None,
            disparity_hint: None,
            shape: None,
            lost_run: 0,
        })
    }

    pub fn params(&self) -> &TrackerParams {
        &self.p
    }

    /// The frame the angles are relative to (the first reference frame), once set.
    pub fn reference_frame(&self) -> Option<usize> {
        self.reference.as_ref().map(|b| b.frame)
    }

    /// Processes one frame (pair). Bad frames give flagged records, never errors; errors are OpenCV
    /// failures or frames that do not match the calibration.
    pub fn process(&mut self, frames: &Frames) -> Result<FrameRecord> {
        let k = frames.index;
        let size = frames.left.size()?;
        match &mut self.geometry {
            Geometry::Stereo(c) => {
                if c.width as i32 != size.width || c.height as i32 != size.height {
                    return Err(VisionError::CalibrationSize {
                        path: PathBuf::from("(stereo input)"),
                        calib_w: c.width,
                        calib_h: c.height,
                        video_w: size.width,
                        video_h: size.height,
                    });
                }
            }
            Geometry::Mono(k) => {
                let guess =
                    CameraIntrinsics::guess_from_size(size.width as u32, size.height as u32);
                match k {
                    None => *k = Some(guess),
                    Some(given) => {
                        if !given.cx.is_finite() {
                            given.cx = guess.cx;
                        }
                        if !given.cy.is_finite() {
                            given.cy = guess.cy;
                        }
                    }
                }
            }
        }
        let gray = flow::gray(&frames.left)?;
        let (ellipse, source) = self.find_ellipse(&frames.left, &gray)?;
        let Some(e) = ellipse else {
            return Ok(self.lost(k, Quality::NoFace, None, source));
        };
        let high_pass = match self.geometry {
            Geometry::Stereo(_) => self.p.flow_high_pass_px,
            Geometry::Mono(_) => self.p.mono_flow_high_pass_px,
        };
        // The high-pass only where points can be: around the face.
        let region = e.window(self.p.window_scale * 1.3, size.width, size.height);
        let flow_img = flow::flow_image(&gray, high_pass, Some(region))?;
        let pyr = flow::pyramid(&flow_img, &self.p.lk)?;
        let planes = match (&self.geometry, &frames.right) {
            (Geometry::Stereo(_), Some(right)) => Some(self.band_pass_pair(&gray, right, &e)?),
            (Geometry::Stereo(_), None) => {
                return Err(VisionError::Param {
                    name: "input",
                    reason: "the stereo tracker needs a right view".into(),
                });
            }
            _ => None,
        };

        if self.reference.is_none() {
            let pose = RigidMotion::identity();
            return self.set_reference(k, pyr, &flow_img, e, source, planes.as_ref(), pose, false);
        }

        // The estimate against the previous frame (incremental, eq. 5) and against the reference k_r.
        let mut tracked_any = 0;
        let mut why = "no base frame";
        let mut note = |r: &std::result::Result<_, (usize, &'static str)>| {
            if let Err((n, reason)) = r
                && *n >= tracked_any
            {
                tracked_any = *n;
                why = reason;
            }
        };
        let w_ref = self.reference_weight();
        let prev_usable = self
            .previous
            .as_ref()
            .filter(|b| k.saturating_sub(b.frame) <= self.p.max_gap_frames + 1);
        let ref_size = self.reference.as_ref().map_or(0, |b| b.pts.len());
        let threshold = match self.mode {
            Mode::Reference => self.p.incremental_threshold_deg,
            Mode::Incremental => self.p.return_threshold_deg,
        };
        let reliable = |r: &Estimate| {
            r.n_valid as f64 >= self.p.min_reference_fraction * ref_size as f64
                && max_abs_deg(&r.pose) <= threshold
        };
        // The reference estimate: always in reference mode; in incremental mode only once the head is
        // near enough to the reference to come back (it is then the test of whether it may).
        let last_max = self.last_pose.map_or(0.0, |(_, p)| max_abs_deg(&p));
        let want_ref = self.mode == Mode::Reference
            || w_ref < 1.0
            || last_max < self.p.return_threshold_deg + self.p.max_step_deg / 2.0;
        let est_ref = match self.reference.as_ref() {
            Some(b) if want_ref => self.estimate(k, b, &pyr, &e, planes.as_ref())?,
            Some(_) => Err((0, "incremental mode")),
            None => Err((0, "no reference frame")),
        };
        note(&est_ref);
        // The incremental estimate: needed for the monocular blend, in incremental mode, and whenever
        // the reference estimate failed or is unreliable.
        let need_prev = w_ref < 1.0
            || self.mode == Mode::Incremental
            || !matches!(&est_ref, Ok((r, _)) if reliable(r));
        let est_prev = match prev_usable {
            Some(b) if need_prev => self.estimate(k, b, &pyr, &e, planes.as_ref())?,
            _ => Err((0, "no previous frame")),
        };
        note(&est_prev);
        let est_ref = match est_ref {
            Ok((r, tracked)) => {
                if let Some(b) = self.reference.as_mut() {
                    b.last = tracked;
                }
                Some(r)
            }
            Err(_) => None,
        };
        let est_prev = est_prev.ok().map(|(p, _)| p);
        let (est, used_ref) = match (est_ref, est_prev) {
            (Some(r), Some(p)) if w_ref < 1.0 => {
                // Complementary blend (monocular): the incremental pose pulled towards the reference
                // one, unless the reference estimate is far off (a failed match). Also beyond the 25°
                // threshold: without measured depth the incremental chain drifts, and a drift past the
                // threshold would otherwise never be pulled back.
                let gap = rotation_angle_between(&r.pose.rotation, &p.pose.rotation).to_degrees();
                if gap > self.p.max_step_deg {
                    (Some(p), false)
                } else {
                    let pose = blend(&p.pose, &r.pose, w_ref);
                    (Some(Estimate { pose, ..r }), true)
                }
            }
            (Some(r), Some(p)) => {
                if reliable(&r) {
                    (Some(r), true)
                } else {
                    (Some(p), false)
                }
            }
            (Some(r), None) => (Some(r), true),
            (None, Some(p)) => (Some(p), false),
            (None, None) => (None, false),
        };
        let Some(est) = est else {
            self.ellipse = Some(e);
            if self.lost_run + 1 > self.p.max_gap_frames
                && let Some((_, pose)) = self.last_pose
            {
                // The reference is gone for good: start again here with the last known pose.
                self.previous = None;
                self.mode = Mode::Reference;
                self.lost_run = 0;
                return self.set_reference(
                    k,
                    pyr,
                    &flow_img,
                    e,
                    source,
                    planes.as_ref(),
                    pose,
                    true,
                );
            }
            let mut rec = self.lost(k, Quality::TooFewPoints, Some(e), source);
            rec.n_tracked = tracked_any;
            rec.note = Some(why);
            return Ok(rec);
        };
        self.lost_run = 0;
        self.ellipse = Some(e);
        if let Some(d) = est.median_disparity {
            self.disparity_hint = Some(d);
        }
        let angles = angles_deg(&est.pose);
        let quality = if used_ref {
            Quality::Reference
        } else {
            Quality::Incremental
        };
        let base_frame = if used_ref {
            self.reference.as_ref().map(|b| b.frame)
        } else {
            self.previous.as_ref().map(|b| b.frame)
        };
        let max_abs = angles.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        self.mode = if w_ref < 1.0 {
            // Eq. 5's switch by angle, with hysteresis on the way back.
            let stay = self.mode == Mode::Incremental && max_abs >= self.p.return_threshold_deg;
            if max_abs > self.p.incremental_threshold_deg || stay {
                Mode::Incremental
            } else {
                Mode::Reference
            }
        } else if used_ref && max_abs <= self.p.incremental_threshold_deg {
            Mode::Reference
        } else {
            // Beyond the threshold, or the reference's flow became unreliable: incremental (eq. 5)
            // until a reliable reference estimate within `return_threshold_deg` is back.
            Mode::Incremental
        };
        self.last_pose = Some((k, est.pose));
        // Frame k is the next frame's incremental base (needed in incremental mode, for the blend, and as
        // the fallback when the reference fails).
        self.previous = self.make_base(k, pyr, &flow_img, &e, planes.as_ref(), &est.pose)?;
        Ok(FrameRecord {
            frame: k,
            quality,
            angles_deg: Some(angles),
            ellipse: Some(e),
            face_source: source,
            points: est.points,
            n_tracked: est.n_tracked,
            n_valid_3d: est.n_valid,
            rms_residual_mm: est.rms_m.map(|r| r * 1000.0),
            base_frame,
            note: None,
        })
    }

    fn lost(
        &mut self,
        k: usize,
        q: Quality,
        e: Option<Ellipse>,
        src: Option<FaceSource>,
    ) -> FrameRecord {
        self.lost_run += 1;
        FrameRecord::lost(k, q, e, src)
    }

    /// Steps 1–3 of the face search; updates the face, skin model and ellipse state.
    fn find_ellipse(
        &mut self,
        bgr: &Mat,
        gray: &Mat,
    ) -> Result<(Option<Ellipse>, Option<FaceSource>)> {
        let s = bgr.size()?;
        let frame = Rect::new(0, 0, s.width, s.height);
        let mut source = self.ellipse.map(|_| FaceSource::Tracked);
        if self.skin.is_none()
            && let Some([x, y, w, h]) = self.p.skin_rect
        {
            // User-given samples; unusable ones (too few, no spread) fall back to the face centre.
            self.skin =
                SkinModel::learn_from_region(bgr, Rect::new(x, y, w, h), self.p.skin_threshold_d2)?
                    .ok();
        }
        let need_haar =
            self.ellipse.is_none() || self.frames_since_haar >= self.p.haar_every_frames;
        self.frames_since_haar += 1;
        if need_haar {
            self.frames_since_haar = 0;
            // While tracking, search a window around the last face (or the ellipse when the cascade
            // never found one); at (re)initialisation the whole (downscaled) frame.
            let around = self.ellipse.map(|e| {
                self.face.unwrap_or_else(|| {
                    let w = e.window(1.0, s.width, s.height);
                    // The cascade's face box is about the skin ellipse's width, square.
                    let side = w.width.max(1);
                    Rect::new(w.x, w.y + (w.height - side) / 2, side, side)
                })
            });
            if let Some(r) = self.detector.detect(gray, around)? {
                self.face = Some(r);
                source = Some(FaceSource::Haar);
                if self.skin.is_none() {
                    self.skin = SkinModel::learn_from_face(bgr, r, self.p.skin_threshold_d2)?.ok();
                }
            } else if self.ellipse.is_none() {
                self.face = None;
            }
        }
        // Initial region without a Haar face: the given rectangle, else the skin prior.
        let mut seed_region: Option<Rect> = None;
        if self.ellipse.is_none() && self.face.is_none() {
            if let Some([x, y, w, h]) = self.p.face_rect {
                let r = intersect(Rect::new(x, y, w, h), frame);
                if r.width > 0 && r.height > 0 {
                    seed_region = Some(r);
                    source = Some(FaceSource::GivenRect);
                    if self.skin.is_none() {
                        self.skin =
                            SkinModel::learn_from_face(bgr, r, self.p.skin_threshold_d2)?.ok();
                    }
                }
            } else {
                let model = self.skin.clone().unwrap_or_else(SkinModel::generic);
                let mask = model.segment(bgr, frame)?;
                let close = ((s.width.min(s.height) as f64 * 0.02) as i32).max(3);
                let min_area = (s.width * s.height) as f64 * 0.01;
                if let Some(e0) = fit_ellipse(&mask, frame.tl(), None, close, min_area)? {
                    let r = e0.window(1.0, s.width, s.height);
                    seed_region = Some(r);
                    source = Some(FaceSource::SkinPrior);
                    if self.skin.is_none() {
                        self.skin =
                            SkinModel::learn_from_face(bgr, r, self.p.skin_threshold_d2)?.ok();
                    }
                }
            }
            if seed_region.is_none() {
                return Ok((None, None));
            }
        }
        if self.skin.is_none()
            && let Some(r) = self.face
        {
            self.skin = SkinModel::learn_from_face(bgr, r, self.p.skin_threshold_d2)?.ok();
        }
        let Some(model) = &self.skin else {
            return Ok((None, source));
        };
        // The search region: around the previous ellipse, else around the face rectangle.
        let (window, seed, limit) = match (self.ellipse, self.face.or(seed_region)) {
            (Some(e), _) => (
                e.window(self.p.window_scale, s.width, s.height),
                Some((e.cx, e.cy)),
                Some(Ellipse {
                    a: e.a * self.p.window_scale,
                    b: e.b * self.p.window_scale,
                    ..e
                }),
            ),
            (None, Some(r)) => {
                let g = intersect(
                    Rect::new(
                        r.x - r.width / 4,
                        r.y - r.height / 4,
                        r.width * 3 / 2,
                        r.height * 3 / 2 + r.height / 4,
                    ),
                    frame,
                );
                (
                    g,
                    Some((
                        r.x as f64 + r.width as f64 / 2.0,
                        r.y as f64 + r.height as f64 / 2.0,
                    )),
                    None,
                )
            }
            (None, None) => return Ok((None, source)),
        };
        if window.width < 8 || window.height < 8 {
            self.ellipse = None;
            return Ok((None, source));
        }
        let mut mask = model.segment(bgr, window)?;
        if let Some(lim) = limit {
            for r in 0..window.height {
                let row = mask.at_row_mut::<u8>(r)?;
                for (c, m) in row.iter_mut().enumerate() {
                    if *m != 0 && !lim.contains((window.x + c as i32) as f64, (window.y + r) as f64)
                    {
                        *m = 0;
                    }
                }
            }
        }
        let face_w = self
            .ellipse
            .map(|e| 2.0 * e.a.min(e.b))
            .or(self.face.or(seed_region).map(|r| r.width as f64))
            .unwrap_or(s.width as f64 / 4.0);
        let close = ((face_w * self.p.close_fraction) as i32).max(3);
        let min_area = (face_w * face_w * 0.15).max(64.0);
        let e = fit_ellipse(&mask, window.tl(), seed, close, min_area)?;
        // Plausibility: the ellipse may not jump in size.
        let e = match (e, self.ellipse) {
            (Some(n), Some(o)) if n.area() > 2.5 * o.area() || n.area() < 0.4 * o.area() => None,
            (e, _) => e,
        };
        self.ellipse = e;
        Ok((e, source))
    }

    fn reference_weight(&self) -> f64 {
        match self.geometry {
            Geometry::Stereo(_) => self.p.stereo_reference_weight,
            Geometry::Mono(_) => self.p.mono_reference_weight,
        }
        .clamp(0.0, 1.0)
    }

    fn stereo_calib(&self) -> Option<StereoCalibration> {
        match self.geometry {
            Geometry::Stereo(c) => Some(c),
            Geometry::Mono(_) => None,
        }
    }

    fn intrinsics(&self) -> CameraIntrinsics {
        match self.geometry {
            Geometry::Stereo(c) => c.intrinsics(),
            Geometry::Mono(k) => k.unwrap_or(CameraIntrinsics {
                focal_px: 1.0,
                cx: 0.0,
                cy: 0.0,
            }),
        }
    }

    /// The SAD search range: around the last median disparity, else the calibration's depth range.
    fn sad_params(&self, calib: &StereoCalibration) -> SadParams {
        let mut p = self.p.sad;
        let dmax_cal = calib
            .disparity_at_depth(self.p.min_depth_m)
            .min(calib.width as f64 * 0.6);
        let dmin_cal = calib.disparity_at_depth(self.p.max_depth_m).max(1.0);
        let (lo, hi) = match self.disparity_hint {
            Some(d) => {
                let m = (0.2 * d).max(10.0);
                ((d - m).max(dmin_cal), (d + m).min(dmax_cal))
            }
            None => (dmin_cal, dmax_cal),
        };
        p.min_disparity_px = lo.floor() as i32;
        p.max_disparity_px = (hi.ceil() as i32).max(p.min_disparity_px + 4);
        p
    }

    fn band_pass_pair(
        &self,
        gray_left: &Mat,
        right_bgr: &Mat,
        e: &Ellipse,
    ) -> Result<StereoPlanes> {
        let Some(calib) = self.stereo_calib() else {
            return Err(VisionError::Param {
                name: "input",
                reason: "band-pass pair on a monocular tracker".into(),
            });
        };
        let s = gray_left.size()?;
        // Wide enough for the next frame's search around the ellipse and the reference range.
        let region = e.window(self.p.window_scale, s.width, s.height);
        let left = stereo::band_pass(gray_left, region, &self.p.band_pass)?;
        // The widest range the matcher may use (at initialisation).
        let mut wide = self.sad_params(&calib);
        wide.min_disparity_px = wide
            .min_disparity_px
            .min(calib.disparity_at_depth(self.p.max_depth_m).max(1.0) as i32);
        if self.disparity_hint.is_none() {
            wide.max_disparity_px = wide.max_disparity_px.max(
                calib
                    .disparity_at_depth(self.p.min_depth_m)
                    .min(calib.width as f64 * 0.6) as i32,
            );
        }
        let rreg = stereo::right_region(region, &wide, s.width, s.height);
        let gray_right = flow::gray(right_bgr)?;
        let right = stereo::band_pass(&gray_right, rreg, &self.p.band_pass)?;
        Ok(StereoPlanes { left, right })
    }

    /// 3-D points (reference camera frame) for pixels of frame k at pose `pose`.
    fn lift(
        &self,
        pts: &[[f32; 2]],
        planes: Option<&StereoPlanes>,
        pose: &RigidMotion,
    ) -> Vec<Option<Vector3<f64>>> {
        match (self.stereo_calib(), planes) {
            (Some(calib), Some(pl)) => {
                let sp = self.sad_params(&calib);
                let inv_r = pose.rotation.transpose();
                pts.iter()
                    .map(|q| {
                        let (x, y) = (q[0] as f64, q[1] as f64);
                        let d = stereo::disparity_at(&pl.left, &pl.right, x, y, &sp).ok()?;
                        let w = calib.triangulate(x, y, d)?;
                        (w.z >= self.p.min_depth_m && w.z <= self.p.max_depth_m)
                            .then(|| inv_r * (w - pose.translation))
                    })
                    .collect()
            }
            _ => {
                let k = self.intrinsics();
                let Some(shape) = self.shape else {
                    return vec![None; pts.len()];
                };
                pts.iter()
                    .map(|q| shape.lift(pose, &k, [q[0] as f64, q[1] as f64]))
                    .collect()
            }
        }
    }

    fn make_base(
        &self,
        k: usize,
        pyr: Pyramid,
        gray: &Mat,
        e: &Ellipse,
        planes: Option<&StereoPlanes>,
        pose: &RigidMotion,
    ) -> Result<Option<Base>> {
        let min_dist = (e.a.min(e.b) / 20.0).max(3.0);
        let margin_px = (self.p.lk.window_px / 2 + 2) as f64;
        let shrink = match self.geometry {
            Geometry::Mono(_) if self.p.mono_window_inside => self
                .p
                .feature_shrink
                .min(1.0 - margin_px / e.a.min(e.b).max(1.0))
                .max(0.3),
            _ => self.p.feature_shrink,
        };
        let pts = flow::select_features(
            gray,
            e,
            shrink,
            self.p.max_points,
            min_dist,
            self.p.feature_quality,
        )?;
        let lifted = self.lift(&pts, planes, pose);
        let (pts, model): (Vec<_>, Vec<_>) = pts
            .into_iter()
            .zip(lifted)
            .filter_map(|(p, m)| m.map(|m| (p, m)))
            .unzip();
        if pts.len() < self.p.min_points {
            return Ok(None);
        }
        let last = pts.iter().map(|p| Some(*p)).collect();
        Ok(Some(Base {
            frame: k,
            pyramid: pyr,
            ellipse: *e,
            pts,
            model,
            last,
        }))
    }

    #[allow(clippy::too_many_arguments)]
    fn set_reference(
        &mut self,
        k: usize,
        pyr: Pyramid,
        gray: &Mat,
        e: Ellipse,
        source: Option<FaceSource>,
        planes: Option<&StereoPlanes>,
        pose: RigidMotion,
        reinit: bool,
    ) -> Result<FrameRecord> {
        if self.shape.is_none() && self.stereo_calib().is_none() {
            self.shape = Some(HeadShape::from_ellipse(
                &e,
                &self.intrinsics(),
                &self.p.head_shape,
            ));
        }
        let Some(base) = self.make_base(k, pyr, gray, &e, planes, &pose)? else {
            if self.reference.is_none() && !reinit {
                // No usable reference yet: the monocular shape waits for a good frame too.
                if self.stereo_calib().is_none() {
                    self.shape = None;
                }
            }
            let mut rec = self.lost(k, Quality::TooFewPoints, Some(e), source);
            rec.note = Some("few points with 3-D for a reference");
            return Ok(rec);
        };
        if let (Some(calib), Some(pl)) = (self.stereo_calib(), planes) {
            // Seed the disparity range from the reference points.
            let sp = self.sad_params(&calib);
            let mut ds: Vec<f64> = base
                .pts
                .iter()
                .filter_map(|q| {
                    stereo::disparity_at(&pl.left, &pl.right, q[0] as f64, q[1] as f64, &sp).ok()
                })
                .collect();
            ds.sort_by(|a, b| a.total_cmp(b));
            if !ds.is_empty() {
                self.disparity_hint = Some(ds[ds.len() / 2]);
            }
        }
        let n = base.pts.len();
        let points = base.pts.clone();
        self.reference = Some(base);
        self.previous = None;
        self.mode = Mode::Reference;
        self.lost_run = 0;
        self.last_pose = Some((k, pose));
        Ok(FrameRecord {
            frame: k,
            quality: if reinit {
                Quality::Reinitialised
            } else {
                Quality::Reference
            },
            angles_deg: Some(angles_deg(&pose)),
            ellipse: Some(e),
            face_source: source,
            points,
            n_tracked: n,
            n_valid_3d: n,
            rms_residual_mm: None,
            base_frame: Some(k),
            note: None,
        })
    }

    /// Tracks `base` into frame k and estimates the pose; `Err(n_tracked)` when it fails. On success also
    /// returns every base point's tracked position (the next LK start for the reference).
    #[allow(clippy::type_complexity)]
    fn estimate(
        &self,
        k: usize,
        base: &Base,
        pyr: &Pyramid,
        e: &Ellipse,
        planes: Option<&StereoPlanes>,
    ) -> Result<std::result::Result<(Estimate, Vec<Option<[f32; 2]>>), (usize, &'static str)>> {
        let shift = [
            (e.cx - base.ellipse.cx) as f32,
            (e.cy - base.ellipse.cy) as f32,
        ];
        let kin = self.intrinsics();
        // The prediction needs measured 3-D (stereo); the monocular head model is too rough for it.
        let predict = (self.p.predict_flow && self.stereo_calib().is_some())
            .then_some(self.last_pose)
            .flatten();
        let guess: Vec<[f32; 2]> = base
            .pts
            .iter()
            .zip(&base.last)
            .zip(&base.model)
            .map(|((p, l), m)| {
                predict
                    .and_then(|(_, pose)| kin.project(&pose.apply(m)))
                    .map(|q| [q[0] as f32, q[1] as f32])
                    .or(*l)
                    .unwrap_or([p[0] + shift[0], p[1] + shift[1]])
            })
            .collect();
        let tracked = flow::track(&base.pyramid, pyr, &base.pts, Some(&guess), &self.p.lk)?;
        let inside: Vec<usize> = (0..tracked.len())
            .filter(|&i| tracked[i].is_some_and(|q| e.contains(q[0] as f64, q[1] as f64)))
            .collect();
        let n_tracked = inside.len();
        if n_tracked < self.p.min_points {
            return Ok(Err((n_tracked, "few points tracked inside the ellipse")));
        }
        let pts: Vec<[f32; 2]> = inside.iter().filter_map(|&i| tracked[i]).collect();
        let last_pose = self
            .last_pose
            .map(|(_, p)| p)
            .unwrap_or_else(RigidMotion::identity);
        let result = match (self.stereo_calib(), planes) {
            (Some(calib), Some(pl)) => {
                let sp = self.sad_params(&calib);
                let mut model = Vec::new();
                let mut cur = Vec::new();
                let mut px = Vec::new();
                let mut disp = Vec::new();
                for (j, &i) in inside.iter().enumerate() {
                    let q = pts[j];
                    let (x, y) = (q[0] as f64, q[1] as f64);
                    let Ok(d) = stereo::disparity_at(&pl.left, &pl.right, x, y, &sp) else {
                        continue;
                    };
                    let Some(w) = calib.triangulate(x, y, d) else {
                        continue;
                    };
                    model.push(base.model[i]);
                    cur.push(w);
                    px.push(q);
                    disp.push(d);
                }
                if model.len() < self.p.min_points {
                    return Ok(Err((n_tracked, "few validated disparities")));
                }
                let trim = TrimOptions {
                    median_factor: self.p.trim_median_factor,
                    floor: self.p.trim_floor_m,
                    rounds: 4,
                };
                let Ok((fit, keep)) = fit_trimmed(self.p.solver, &model, &cur, &trim) else {
                    return Ok(Err((n_tracked, "degenerate point set")));
                };
                let n_valid = keep.iter().filter(|k| **k).count();
                if n_valid < self.p.min_points
                    || fit.rms_residual > self.p.max_rms_residual_m
                    || fit.spread[1] < 0.2 * fit.spread[0]
                {
                    return Ok(Err((n_tracked, "implausible rigid fit")));
                }
                disp.sort_by(|a, b| a.total_cmp(b));
                Estimate {
                    pose: fit.motion,
                    points: kept(&px, &keep),
                    n_tracked,
                    n_valid,
                    rms_m: Some(fit.rms_residual),
                    median_disparity: Some(disp[disp.len() / 2]),
                }
            }
            _ => {
                let model: Vec<Vector3<f64>> = inside.iter().map(|&i| base.model[i]).collect();
                let img: Vec<[f64; 2]> = pts.iter().map(|q| [q[0] as f64, q[1] as f64]).collect();
                let k = self.intrinsics();
                let Some((pose, inl)) = solve_pose(&model, &img, &k, &last_pose, &self.p.pnp)?
                else {
                    return Ok(Err((n_tracked, "no PnP solution")));
                };
                let n_valid = inl.iter().filter(|f| **f).count();
                if n_valid < self.p.min_points {
                    return Ok(Err((n_tracked, "few PnP inliers")));
                }
                Estimate {
                    pose,
                    points: kept(&pts, &inl),
                    n_tracked,
                    n_valid,
                    rms_m: None,
                    median_disparity: None,
                }
            }
        };
        // A jump larger than max_step_deg since the last good frame is a glitch.
        if let Some((kl, lp)) = self.last_pose {
            // Heads turn at most a few hundred degrees a second; a longer gap allows a little more.
            let frames = k.saturating_sub(kl).max(1) as f64;
            let step = rotation_angle_between(&lp.rotation, &result.pose.rotation).to_degrees();
            if step > self.p.max_step_deg * frames.sqrt() {
                return Ok(Err((n_tracked, "rotation jump")));
            }
        }
        Ok(Ok((result, tracked)))
    }
}

/// The points whose flag is set.
fn kept(points: &[[f32; 2]], flags: &[bool]) -> Vec<[f32; 2]> {
    points
        .iter()
        .zip(flags)
        .filter(|(_, f)| **f)
        .map(|(p, _)| *p)
        .collect()
}

/// The pose a fraction `w` of the way from `a` to `b` (rotation by slerp, translation linearly).
pub fn blend(a: &RigidMotion, b: &RigidMotion, w: f64) -> RigidMotion {
    let ra = nalgebra::Rotation3::from_matrix(&a.rotation);
    let rb = nalgebra::Rotation3::from_matrix(&b.rotation);
    RigidMotion {
        rotation: ra.slerp(&rb, w).into_inner(),
        translation: a.translation + (b.translation - a.translation) * w,
    }
}

/// The largest |angle| of a pose, degrees.
fn max_abs_deg(pose: &RigidMotion) -> f64 {
    angles_deg(pose).iter().fold(0.0f64, |m, a| m.max(a.abs()))
}

/// [θ, φ, ψ] in degrees (eq. 4) of a pose, in the project's frame (the camera frame).
pub fn angles_deg(pose: &RigidMotion) -> [f64; 3] {
    let e = euler_from_rotation(&pose.rotation);
    [e[0].to_degrees(), e[1].to_degrees(), e[2].to_degrees()]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default settings (the CLI's and the workbench's) are the tracker's own defaults, field by
    /// field, and a changed setting reaches the tracker.
    #[test]
    fn default_settings_are_the_trackers_defaults() {
        use crate::gesture::tracker_settings::TrackerSettings;
        let ours = serde_json::to_value(TrackerParams::with_settings(&TrackerSettings::default()));
        let theirs = serde_json::to_value(TrackerParams::default());
        assert_eq!(ours.unwrap(), theirs.unwrap());
        let off = TrackerParams::with_settings(&TrackerSettings {
            smooth: false,
            max_gap_frames: 4,
            head_depth_ratio: 1.5,
            ..TrackerSettings::default()
        });
        assert!(off.kalman.is_none());
        assert_eq!(off.max_gap_frames, 4);
        assert_eq!(off.head_shape.depth_ratio, 1.5);
        let own = TrackerParams::with_settings(&TrackerSettings {
            cascade: Some("my/cascade.xml".into()),
            ..TrackerSettings::default()
        });
        assert_eq!(own.cascade, std::path::Path::new("my/cascade.xml"));
    }
    use crate::gesture::euler::rotation_from_euler;

    #[test]
    fn blend_moves_along_the_geodesic() {
        let a = RigidMotion::identity();
        let b = RigidMotion {
            rotation: rotation_from_euler([0.0, 0.4, 0.0]),
            translation: Vector3::new(0.1, 0.0, 0.0),
        };
        let m = blend(&a, &b, 0.25);
        assert!((rotation_angle_between(&m.rotation, &a.rotation) - 0.1).abs() < 1e-12);
        assert!((m.translation.x - 0.025).abs() < 1e-12);
        assert!((blend(&a, &b, 1.0).rotation - b.rotation).norm() < 1e-12);
    }

    #[test]
    fn angles_are_reported_in_the_camera_frame() {
        // The project's frame is the camera frame: the pose's rotation is decomposed as it is.
        let pose = RigidMotion {
            rotation: rotation_from_euler([0.1, 0.2, 0.3]),
            translation: Vector3::zeros(),
        };
        let a = angles_deg(&pose);
        assert!((a[0] - 0.1f64.to_degrees()).abs() < 1e-9);
        assert!((a[1] - 0.2f64.to_degrees()).abs() < 1e-9);
        assert!((a[2] - 0.3f64.to_degrees()).abs() < 1e-9);
        assert!((max_abs_deg(&pose) - 0.3f64.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn parameters_are_validated_with_the_field_named() {
        assert!(TrackerParams::default().validate().is_ok());
        let cases: [(TrackerParams, &str); 10] = [
            (
                TrackerParams {
                    min_points: 2,
                    ..TrackerParams::default()
                },
                "min_points",
            ),
            (
                TrackerParams {
                    return_threshold_deg: 30.0,
                    ..TrackerParams::default()
                },
                "return_threshold_deg",
            ),
            (
                TrackerParams {
                    incremental_threshold_deg: 95.0,
                    ..TrackerParams::default()
                },
                "incremental_threshold_deg",
            ),
            (
                TrackerParams {
                    face_rect: Some([0, 0, 0, 10]),
                    ..TrackerParams::default()
                },
                "face_rect",
            ),
            (
                TrackerParams {
                    mono_reference_weight: 1.5,
                    ..TrackerParams::default()
                },
                "mono_reference_weight",
            ),
            (
                TrackerParams {
                    head_shape: HeadShapeParams {
                        depth_ratio: 0.0,
                        ..HeadShapeParams::default()
                    },
                    ..TrackerParams::default()
                },
                "head_depth_ratio",
            ),
            (
                TrackerParams {
                    head_shape: HeadShapeParams {
                        depth_ratio: -1.0,
                        ..HeadShapeParams::default()
                    },
                    ..TrackerParams::default()
                },
                "head_depth_ratio",
            ),
            (
                TrackerParams {
                    head_shape: HeadShapeParams {
                        depth_ratio: 1e9,
                        ..HeadShapeParams::default()
                    },
                    ..TrackerParams::default()
                },
                "head_depth_ratio",
            ),
            (
                TrackerParams {
                    intrinsics: Some(CameraIntrinsics {
                        focal_px: f64::NAN,
                        cx: f64::NAN,
                        cy: f64::NAN,
                    }),
                    ..TrackerParams::default()
                },
                "focal_px",
            ),
            (
                TrackerParams {
                    intrinsics: Some(CameraIntrinsics {
                        focal_px: -1.0,
                        cx: 100.0,
                        cy: 100.0,
                    }),
                    ..TrackerParams::default()
                },
                "focal_px",
            ),
        ];
        for (p, name) in cases {
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }

    #[test]
    fn quality_flags() {
        assert!(Quality::NoFace.is_lost() && Quality::TooFewPoints.is_lost());
        assert!(!Quality::Incremental.is_lost() && !Quality::Reinitialised.is_lost());
        assert_eq!(Quality::TooFewPoints.as_str(), "too_few_points");
    }
}
