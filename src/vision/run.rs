//! Whole videos: frames streamed through the [`Tracker`], then gap filling and Kalman smoothing of the angle
//! series, the per-frame details, and the summary the CLI prints.
//!
//! Memory: frames are decoded one at a time (two ahead on a second thread) and handed to the caller's
//! `on_frame` callback (which writes the details CSV and the overlay video) and dropped, so memory does not
//! grow with the video; only the per-frame angles and flags (≈40 bytes a frame) are kept for smoothing.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::input::{FrameSource, Frames, Prefetch};
use super::tracker::{FrameRecord, Quality, Tracker, TrackerParams};
use super::{Result, VisionError};
use crate::gesture::angles::{CSV_HEADER, HeadAngles};
use crate::gesture::camera::StereoCalibration;
use crate::gesture::gesture_features;
use crate::gesture::kalman::{fill_all, interpolate_gaps, kalman_smooth};
use crate::progress::Control;

/// The video(s) to track.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackInput {
    Stereo { left: PathBuf, right: PathBuf },
    SideBySide(PathBuf),
    Mono(PathBuf),
}

impl TrackInput {
    pub fn is_stereo(&self) -> bool {
        !matches!(self, TrackInput::Mono(_))
    }

    /// The file that names the input in messages.
    pub fn main_path(&self) -> &Path {
        match self {
            TrackInput::Stereo { left, .. } => left,
            TrackInput::SideBySide(p) | TrackInput::Mono(p) => p,
        }
    }
}

/// How to track.
#[derive(Debug, Clone)]
pub struct TrackOptions {
    pub params: TrackerParams,
    /// Required for stereo input.
    pub calibration: Option<StereoCalibration>,
    /// Frame rate when the container does not state one.
    pub fallback_rate_hz: f64,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            params: TrackerParams::default(),
            calibration: None,
            fallback_rate_hz: 30.0,
        }
    }
}

/// Counts and speed of a run (the CLI's `--json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackSummary {
    pub frames: usize,
    /// Frames without a measurement (no face or too few points).
    pub lost_frames: usize,
    /// Lost frames in gaps of at most `max_gap_frames`, filled by linear interpolation.
    pub interpolated_frames: usize,
    pub incremental_frames: usize,
    pub reinitialisations: usize,
    /// The frame the angles are relative to.
    pub reference_frame: usize,
    pub rate_hz: f64,
    pub elapsed_s: f64,
    /// Frames (pairs) per second, decoding included.
    pub fps: f64,
    pub warnings: Vec<String>,
}

/// The result of tracking a video.
#[derive(Debug, Clone)]
pub struct TrackOutput {
    /// Final angles (gaps filled, smoothed), one per frame.
    pub angles: HeadAngles,
    /// The tracker's angles before filling and smoothing.
    pub raw_deg: Vec<Option<[f64; 3]>>,
    pub quality: Vec<Quality>,
    /// Frames whose angles were interpolated over a short gap.
    pub interpolated: Vec<bool>,
    pub summary: TrackSummary,
}

/// The per-frame callback of [`track_video`]: the record, the decoded frames and the frame rate (Hz).
pub type OnFrame<'a> = dyn FnMut(&FrameRecord, &Frames, f64) -> Result<()> + 'a;

/// Tracks a whole video. `on_frame` sees every frame with its record (for details, overlays, GUIs).
pub fn track_video(
    input: &TrackInput,
    opts: &TrackOptions,
    ctl: Control<'_>,
    on_frame: &mut OnFrame<'_>,
) -> Result<TrackOutput> {
    let start = Instant::now();
    let source = match input {
        TrackInput::Stereo { left, right } if crate::fsutil::same_file(left, right) => {
            return Err(VisionError::Open {
                path: right.clone(),
                reason: format!(
                    "the right view is the same file as the left view {}: a stereo pair needs the \
                     two cameras' videos",
                    left.display()
                ),
            });
        }
        TrackInput::Stereo { left, right } => FrameSource::stereo_pair(left, right)?,
        TrackInput::SideBySide(p) => FrameSource::side_by_side(p)?,
        TrackInput::Mono(p) => FrameSource::mono(p)?,
    };
    let mut tracker = if input.is_stereo() {
        let calib = opts.calibration.ok_or(VisionError::Param {
            name: "calibration",
            reason: "stereo tracking needs the rectified calibration (--calib)".into(),
        })?;
        Tracker::stereo(calib, opts.params.clone())?
    } else {
        Tracker::mono(opts.params.clone())?
    };
    let mut warnings: Vec<String> = source.count_warning().into_iter().collect();
    let rate_hz = source.fps().unwrap_or_else(|| {
        warnings.push(format!(
            "{}: no frame rate in the container, assuming {} Hz",
            input.main_path().display(),
            opts.fallback_rate_hz
        ));
        opts.fallback_rate_hz
    });
    let total = source.reported_frames().unwrap_or(0) as u64;
    let main_path = input.main_path().to_path_buf();
    let mut frames = Prefetch::start(source, 3);
    let mut raw = Vec::new();
    let mut quality = Vec::new();
    let stage = "tracking";
    while let Some(f) = frames.next_frames()? {
        ctl.check()?;
        let rec = tracker.process(&f).map_err(|e| match e {
            VisionError::CalibrationSize {
                calib_w,
                calib_h,
                video_w,
                video_h,
                ..
            } => VisionError::CalibrationSize {
                path: main_path.clone(),
                calib_w,
                calib_h,
                video_w,
                video_h,
            },
            other => other,
        })?;
        on_frame(&rec, &f, rate_hz)?;
        raw.push(rec.angles_deg);
        quality.push(rec.quality);
        ctl.report(stage, raw.len() as u64, total.max(raw.len() as u64));
    }
    let elapsed_s = start.elapsed().as_secs_f64();
    let reference_frame = tracker.reference_frame();
    let (angles, interpolated) =
        finish_angles(&raw, rate_hz, tracker.params()).ok_or(VisionError::NoFace {
            path: main_path.clone(),
            frames: raw.len(),
        })??;
    let lost_frames = quality.iter().filter(|q| q.is_lost()).count();
    if lost_frames * 2 > raw.len() {
        warnings.push(format!(
            "{}: the head was lost on {lost_frames} of {} frames ({:.0} %), so most angles are \
             interpolated or held: check the calibration or intrinsics, the face rectangle and that the \
             views are the right pair",
            main_path.display(),
            raw.len(),
            100.0 * lost_frames as f64 / raw.len().max(1) as f64
        ));
    }
    let summary = TrackSummary {
        frames: raw.len(),
        lost_frames,
        interpolated_frames: interpolated.iter().filter(|f| **f).count(),
        incremental_frames: quality
            .iter()
            .filter(|q| **q == Quality::Incremental)
            .count(),
        reinitialisations: quality
            .iter()
            .filter(|q| **q == Quality::Reinitialised)
            .count(),
        reference_frame: reference_frame.unwrap_or(0),
        rate_hz,
        elapsed_s,
        fps: raw.len() as f64 / elapsed_s.max(1e-9),
        warnings,
    };
    Ok(TrackOutput {
        angles,
        raw_deg: raw,
        quality,
        interpolated,
        summary,
    })
}

/// Fills short gaps by interpolation and smooths (or, without Kalman, fills every gap linearly).
/// `None` when no frame was measured.
#[allow(clippy::type_complexity)]
pub fn finish_angles(
    raw: &[Option<[f64; 3]>],
    rate_hz: f64,
    p: &TrackerParams,
) -> Option<Result<(HeadAngles, Vec<bool>)>> {
    raw.iter().flatten().next()?;
    let (filled, interpolated) = interpolate_gaps(raw, p.max_gap_frames);
    let deg = match &p.kalman {
        Some(k) => match kalman_smooth(&filled, k) {
            Ok(s) => s.iter().map(|x| [x[0], x[1], x[2]]).collect(),
            Err(e) => return Some(Err(e.into())),
        },
        None => fill_all(&filled)?,
    };
    Some(Ok((HeadAngles::new(rate_hz, deg), interpolated)))
}

/// Writes the final angles in the shared layout (the four `HeadAngles` columns, read back by
/// [`HeadAngles::read_csv`]) followed by the first differences of eq. 1 and the per-frame flags.
pub fn write_angles_csv(path: &Path, out: &TrackOutput) -> Result<()> {
    let a = &out.angles;
    let f = gesture_features(&a.deg);
    crate::fsutil::atomic_write_with(path, |w| {
        writeln!(w, "{}", a.header_comment())?;
        writeln!(
            w,
            "{CSV_HEADER},dtheta_deg,dphi_deg,dpsi_deg,quality,interpolated"
        )?;
        for (k, x) in f.iter().enumerate() {
            writeln!(
                w,
                "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{}",
                k as f64 / a.rate_hz,
                x[0],
                x[1],
                x[2],
                x[3],
                x[4],
                x[5],
                out.quality.get(k).map(|q| q.as_str()).unwrap_or(""),
                u8::from(out.interpolated.get(k).copied().unwrap_or(false)),
            )?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Header of the per-frame details CSV.
pub const DETAILS_HEADER: &str = "frame,time_s,quality,face_source,theta_raw_deg,phi_raw_deg,psi_raw_deg,n_tracked,n_valid_3d,rms_residual_mm,base_frame,ellipse_cx,ellipse_cy,ellipse_a,ellipse_b,ellipse_angle_deg,note,points";

/// One row of the details CSV; `points` is `x y` pairs separated by `;`.
pub fn write_details_row(
    w: &mut dyn Write,
    rec: &FrameRecord,
    rate_hz: f64,
) -> std::io::Result<()> {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
    let a = rec.angles_deg;
    let src = rec
        .face_source
        .map(|s| {
            serde_json::to_value(s)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default()
        })
        .unwrap_or_default();
    let e = rec.ellipse;
    let pts: Vec<String> = rec
        .points
        .iter()
        .map(|p| format!("{:.2} {:.2}", p[0], p[1]))
        .collect();
    writeln!(
        w,
        "{},{:.6},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        rec.frame,
        rec.frame as f64 / rate_hz,
        rec.quality.as_str(),
        src,
        opt(a.map(|a| a[0])),
        opt(a.map(|a| a[1])),
        opt(a.map(|a| a[2])),
        rec.n_tracked,
        rec.n_valid_3d,
        opt(rec.rms_residual_mm),
        rec.base_frame.map(|b| b.to_string()).unwrap_or_default(),
        opt(e.map(|e| e.cx)),
        opt(e.map(|e| e.cy)),
        opt(e.map(|e| e.a)),
        opt(e.map(|e| e.b)),
        opt(e.map(|e| e.angle_rad.to_degrees())),
        rec.note.unwrap_or(""),
        pts.join(";"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gesture::kalman::KalmanParams;
    use crate::vision::Ellipse;

    #[test]
    fn finishing_fills_short_gaps_and_smooths() {
        let mut raw: Vec<Option<[f64; 3]>> =
            (0..40).map(|k| Some([k as f64 * 0.5, 0.0, -1.0])).collect();
        raw[10] = None;
        raw[11] = None;
        let p = TrackerParams {
            kalman: None,
            max_gap_frames: 3,
            ..TrackerParams::default()
        };
        let (a, interp) = finish_angles(&raw, 30.0, &p).unwrap().unwrap();
        assert_eq!(a.len(), 40);
        assert!(interp[10] && interp[11] && !interp[12]);
        assert!((a.deg[10][0] - 5.0).abs() < 1e-12 && (a.deg[11][0] - 5.5).abs() < 1e-12);
        let smooth = TrackerParams {
            kalman: Some(KalmanParams::default()),
            ..p.clone()
        };
        let (s, _) = finish_angles(&raw, 30.0, &smooth).unwrap().unwrap();
        // A ramp passes a constant-velocity smoother almost unchanged.
        assert!((s.deg[20][0] - 10.0).abs() < 0.05, "{:?}", s.deg[20]);
        assert!(finish_angles(&[None, None], 30.0, &p).is_none());
    }

    #[test]
    fn details_rows_have_every_column() {
        let rec = FrameRecord {
            frame: 3,
            quality: Quality::Incremental,
            angles_deg: Some([1.0, -2.0, 3.5]),
            ellipse: Some(Ellipse {
                cx: 10.0,
                cy: 20.0,
                a: 30.0,
                b: 15.0,
                angle_rad: 0.5,
            }),
            face_source: Some(super::super::tracker::FaceSource::Tracked),
            points: vec![[1.0, 2.0], [3.5, 4.25]],
            n_tracked: 5,
            n_valid_3d: 2,
            rms_residual_mm: Some(0.4),
            base_frame: Some(2),
            note: None,
        };
        let mut out = Vec::new();
        write_details_row(&mut out, &rec, 30.0).unwrap();
        let line = String::from_utf8(out).unwrap();
        let cols: Vec<&str> = line.trim_end().split(',').collect();
        assert_eq!(cols.len(), DETAILS_HEADER.split(',').count());
        assert_eq!(cols[2], "incremental");
        assert_eq!(cols[3], "tracked");
        assert_eq!(cols.last().copied(), Some("1.00 2.00;3.50 4.25"));
    }
}
