//! Tracking the video stories of a corpus: each into `tracked/<story>.csv` next to the manifest (the angles
//! the analysis reads, [`crate::corpus::Corpus::load_angles`]), `tracked/<story>.frames.csv` (the
//! per-frame details: quality, ellipse, tracked points) and `tracked/<story>.tracking.json` (what they
//! were tracked from and with, [`crate::corpus::TrackingRecord`]). `headgesture track --corpus` and the
//! workbench's Tracking panel both run [`track_story`].

use std::io::Write;
use std::path::Path;

use super::overlay::OverlayWriter;
use super::run::{DETAILS_HEADER, write_angles_csv, write_details_row};
use super::{
    FrameRecord, Result, TrackInput, TrackOptions, TrackOutput, TrackerParams, VisionError,
};
use crate::corpus::manifest::TRACKING_RECORD_VERSION;
use crate::corpus::{Corpus, Motion, Story, TrackingRecord};
use crate::fsutil::{FileError, atomic_write, atomic_write_with};
use crate::gesture::camera::CameraIntrinsics;
use crate::progress::Control;

/// A video story's input and options from its manifest entry (the calibration of a stereo pair, the
/// intrinsics of a single video); None for a story whose motion is an angles file.
fn story_input(
    corpus: &Corpus,
    story: &Story,
    mut params: TrackerParams,
) -> Option<(TrackInput, TrackOptions)> {
    let (input, calibration) = match &story.motion {
        Motion::Stereo {
            left,
            right,
            calibration,
            ..
        } => (
            TrackInput::Stereo {
                left: corpus.resolve(left),
                right: corpus.resolve(right),
            },
            Some(calibration.to_camera()),
        ),
        Motion::Video {
            path, intrinsics, ..
        } => {
            if let Some(i) = intrinsics {
                params.intrinsics = Some(CameraIntrinsics {
                    focal_px: i.focal_px,
                    cx: i.principal_point_px[0],
                    cy: i.principal_point_px[1],
                });
            }
            (TrackInput::Mono(corpus.resolve(path)), None)
        }
        Motion::Angles { .. } => return None,
    };
    Some((
        input,
        TrackOptions {
            params,
            calibration,
            ..TrackOptions::default()
        },
    ))
}

/// Tracks `input` into the angle CSV `out_path` and the details CSV `frames_csv` (streamed while
/// tracking, moved into place when tracking succeeds; nothing is replaced when it fails or is
/// cancelled), with an optional overlay video.
pub fn track_to_files(
    input: &TrackInput,
    opts: &TrackOptions,
    out_path: &Path,
    frames_csv: &Path,
    overlay_path: Option<&Path>,
    ctl: Control<'_>,
) -> Result<TrackOutput> {
    let mut overlay: Option<OverlayWriter> = None;
    let mut result = None;
    let written = atomic_write_with(frames_csv, |w| {
        writeln!(w, "{DETAILS_HEADER}")?;
        let mut on_frame =
            |rec: &FrameRecord, f: &super::input::Frames, rate_hz: f64| -> Result<()> {
                if rec.frame == 0
                    && let Some(p) = &overlay_path
                {
                    overlay = Some(OverlayWriter::new(p, rate_hz));
                }
                write_details_row(w, rec, rate_hz)
                    .map_err(|e| VisionError::File(FileError::new("writing", frames_csv, e)))?;
                if let Some(o) = overlay.as_mut() {
                    o.push(&f.left, rec)?;
                }
                Ok(())
            };
        let r = super::track_video(input, opts, ctl, &mut on_frame);
        let failed = r.is_err();
        result = Some(r);
        if failed {
            Err(std::io::Error::other("tracking failed"))
        } else {
            Ok(())
        }
    });
    let out = match result {
        Some(Ok(out)) => out,
        // The tracker's own error (the details file was not moved into place).
        Some(Err(e)) => return Err(e),
        None => {
            return Err(written.err().map(VisionError::File).unwrap_or_else(|| {
                VisionError::Param {
                    name: "tracking",
                    reason: "did not run".into(),
                }
            }));
        }
    };
    written.map_err(VisionError::File)?;
    if let Some(o) = overlay {
        o.finish()?;
    }
    write_angles_csv(out_path, &out)?;
    Ok(out)
}

/// What [`track_story`] records of a tracking with `params` of `story` as the manifest has it now;
/// `track --corpus` compares it with the record kept to tell whether the angles are up to date. The
/// parameters go through JSON text, as the record file does, so that a number compares equal to
/// itself read back from the file.
pub fn tracking_record(story: &Story, params: &TrackerParams) -> Result<TrackingRecord> {
    let err = |e: serde_json::Error| VisionError::Param {
        name: "tracking record",
        reason: format!("the tracker parameters cannot be written as JSON: {e}"),
    };
    let text = serde_json::to_string(params).map_err(err)?;
    Ok(TrackingRecord {
        format_version: TRACKING_RECORD_VERSION,
        motion: story.motion.clone(),
        tracker: serde_json::from_str(&text).map_err(err)?,
    })
}

/// Tracks one video story of `corpus` into `tracked/<story>.csv`, its details CSV and its
/// [`TrackingRecord`] (written last, each file atomically), creating the folder; None for a story
/// whose motion is an angles file. A tracking that fails or is cancelled replaces none of the three.
pub fn track_story(
    corpus: &Corpus,
    story: &Story,
    params: TrackerParams,
    ctl: Control<'_>,
) -> Result<Option<TrackOutput>> {
    let record = tracking_record(story, &params)?;
    let Some((input, opts)) = story_input(corpus, story, params) else {
        return Ok(None);
    };
    let out_path = corpus.tracked_angles_path(story);
    if let Some(dir) = out_path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| VisionError::File(FileError::new("creating", dir, e)))?;
    }
    let details = corpus.tracked_details_path(story);
    let out = track_to_files(&input, &opts, &out_path, &details, None, ctl)?;
    let record_path = corpus.tracking_record_path(story);
    let text = serde_json::to_string_pretty(&record).map_err(|e| VisionError::Param {
        name: "tracking record",
        reason: e.to_string(),
    })?;
    atomic_write(&record_path, format!("{text}\n").as_bytes()).map_err(VisionError::File)?;
    Ok(Some(out))
}
