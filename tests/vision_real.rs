//! The tracker on real talking-head video from `../shared/data` (skipped when the folder is absent):
//! the Haar cascade on real faces, the monocular tracker against the clips' model-fitted `head_pose.csv`
//! (per-axis correlation), and the SadTalker clip tracked with no lost frames.

#![cfg(feature = "vision")]

use std::path::{Path, PathBuf};

use headgesture::gesture::angles::HeadAngles;
use headgesture::progress::Control;
use headgesture::vision::evaluate::score;
use headgesture::vision::face::{FaceDetector, default_cascade_path};
use headgesture::vision::input::FrameSource;
use headgesture::vision::{TrackInput, TrackOptions, track_video};

fn data() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if d.is_dir() && default_cascade_path().is_file() {
        Some(d)
    } else {
        eprintln!("skipping: {} or the Haar cascade is absent", d.display());
        None
    }
}

/// `head_pose.csv` converted to the project's frame and convention by the corpus importer (the rotation
/// is rebuilt, not relabelled; see `corpus::import`).
fn reference_angles(path: &Path) -> Vec<[f64; 3]> {
    headgesture::corpus::import::import_angles(
        path,
        headgesture::corpus::import::AngleFormat::TalkingHeads,
    )
    .unwrap()
    .angles
    .deg
}

#[test]
fn haar_cascade_finds_the_real_faces() {
    let Some(d) = data() else { return };
    let mut det = FaceDetector::load(&default_cascade_path()).unwrap();
    let mut clips: Vec<PathBuf> = std::fs::read_dir(d.join("talking_heads"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path().join("video.mp4")))
        .filter(|p| p.is_file())
        .collect();
    clips.push(d.join("sadtalker/talking_head_512.mp4"));
    clips.sort();
    for clip in &clips {
        let mut src = FrameSource::mono(clip).unwrap();
        let f = src.read().unwrap().unwrap();
        let gray = headgesture::vision::flow::gray(&f.left).unwrap();
        let face = det.detect(&gray, None).unwrap();
        let Some(r) = face else {
            panic!("no face found in the first frame of {}", clip.display());
        };
        let s = opencv::prelude::MatTraitConst::size(&f.left).unwrap();
        // A face-crop clip: the face is large and roughly central.
        assert!(r.width > s.width / 4, "{}: {r:?}", clip.display());
        let cx = r.x + r.width / 2;
        assert!(
            (cx - s.width / 2).abs() < s.width / 4,
            "{}: {r:?}",
            clip.display()
        );
        // Searching a window around it finds it again.
        let again = det.detect(&gray, Some(r)).unwrap().unwrap();
        assert!((again.x - r.x).abs() < r.width / 5, "{again:?} vs {r:?}");
    }
}

#[test]
fn monocular_tracking_follows_the_talking_heads_reference() {
    let Some(d) = data() else { return };
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(d.join("talking_heads"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("video.mp4").is_file() && p.join("head_pose.csv").is_file())
        .collect();
    dirs.sort();
    let mut corr_sum = [0.0; 3];
    let mut lost = 0;
    let mut frames = 0;
    for dir in &dirs {
        let out = track_video(
            &TrackInput::Mono(dir.join("video.mp4")),
            &TrackOptions::default(),
            Control::none(),
            &mut |_, _, _| Ok(()),
        )
        .unwrap();
        let reference = HeadAngles::new(30.0, reference_angles(&dir.join("head_pose.csv")));
        let s = score(&out.angles, &reference, out.summary.reference_frame);
        eprintln!(
            "{}: {} frames, {} lost, {} incremental; correlation θ {:.2} φ {:.2} ψ {:.2}; MAE {:.1}° {:.1}° {:.1}°",
            dir.file_name().unwrap().to_string_lossy(),
            out.summary.frames,
            out.summary.lost_frames,
            out.summary.incremental_frames,
            s.correlation[0],
            s.correlation[1],
            s.correlation[2],
            s.mean_abs_error_deg[0],
            s.mean_abs_error_deg[1],
            s.mean_abs_error_deg[2],
        );
        for (sum, c) in corr_sum.iter_mut().zip(s.correlation) {
            *sum += c;
        }
        lost += out.summary.lost_frames;
        frames += out.summary.frames;
    }
    let n = dirs.len() as f64;
    let mean = [corr_sum[0] / n, corr_sum[1] / n, corr_sum[2] / n];
    eprintln!(
        "mean correlation over {} clips: θ {:.2} φ {:.2} ψ {:.2}; {lost} of {frames} frames lost",
        dirs.len(),
        mean[0],
        mean[1],
        mean[2]
    );
    // Measured: θ 0.34, φ 0.85, ψ 0.91 (pitch moves little in these clips: 1.4–1.7° s.d.).
    assert!(
        mean[1] > 0.75 && mean[2] > 0.8 && mean[0] > 0.15,
        "{mean:?}"
    );
}

#[test]
fn sadtalker_clip_runs_through_without_lost_frames() {
    let Some(d) = data() else { return };
    let out = track_video(
        &TrackInput::Mono(d.join("sadtalker/talking_head_512.mp4")),
        &TrackOptions::default(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap();
    eprintln!("sadtalker: {:?}", out.summary);
    assert_eq!(out.summary.frames, 200);
    assert_eq!(out.summary.lost_frames, 0);
}
