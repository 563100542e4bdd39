//! OpenCV's FFmpeg backend reads the synthetic speaker's lossless stereo videos back exactly: every frame,
//! pixel for pixel (feature `vision`).
#![cfg(feature = "vision")]

use headgesture::corpus::synthetic::{self, Scratch, SynthParams};
use headgesture::progress::Control;
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio;

#[test]
fn opencv_reads_the_lossless_stereo_videos_exactly() {
    if !headgesture::video::ffmpeg_available() {
        eprintln!("skipping: ffmpeg is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = SynthParams {
        stories: 1,
        story_seconds: 5.0,
        size: [160, 120],
        ..SynthParams::default()
    };
    synthetic::synthesize(dir.path(), &p, Control::none()).unwrap();
    let scene = synthetic::build_scene(&p);
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    let mut scratch = Scratch::default();
    for (view, file) in [(0usize, "left.mkv"), (1, "right.mkv")] {
        let path = dir.path().join("story1").join(file);
        let mut cap =
            videoio::VideoCapture::from_file(path.to_str().unwrap(), videoio::CAP_FFMPEG).unwrap();
        assert!(
            cap.is_opened().unwrap(),
            "OpenCV cannot open {}",
            path.display()
        );
        let mut frame = Mat::default();
        let mut k = 0usize;
        let mut worst = 0u8;
        while cap.read(&mut frame).unwrap() {
            assert_eq!((frame.cols(), frame.rows()), (160, 120));
            assert_eq!(frame.typ(), opencv::core::CV_8UC3);
            let bgr = frame.data_bytes().unwrap();
            let rgb = &scene.render_pair(&synthetic::pose_at(&plan, k), &mut scratch)[view];
            for (px, want) in bgr.chunks_exact(3).zip(rgb.chunks_exact(3)) {
                for (a, b) in [(px[2], want[0]), (px[1], want[1]), (px[0], want[2])] {
                    worst = worst.max(a.abs_diff(b));
                }
            }
            k += 1;
        }
        eprintln!("{file}: {k} frames read, largest pixel difference {worst}");
        assert_eq!(k, plan.n_frames, "{file}: frame count");
        assert_eq!(worst, 0, "{file}: lossless");
    }
}

/// The rendered head is a face to OpenCV's Haar cascade (the detector of §2.1.1), in both views, where the
/// head projects.
#[test]
fn haar_cascade_finds_the_synthetic_face() {
    use opencv::core::{Rect, Size, Vector};
    use opencv::{imgproc, objdetect};
    let cascade = [
        "/usr/share/opencv4/haarcascades",
        "/usr/share/opencv/haarcascades",
    ]
    .iter()
    .map(|d| std::path::Path::new(d).join("haarcascade_frontalface_alt.xml"))
    .find(|p| p.is_file());
    let Some(cascade) = cascade else {
        eprintln!("skipping: no haarcascade_frontalface_alt.xml (install opencv-data)");
        return;
    };
    let mut det = objdetect::CascadeClassifier::new(cascade.to_str().unwrap()).unwrap();
    let p = SynthParams::default();
    let scene = synthetic::build_scene(&p);
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    let (w, h) = (scene.width() as i32, scene.height() as i32);
    let mut found = 0;
    let frames = [0usize, 45, 90, 200, 300];
    for &k in &frames {
        let pair = scene.render_pair(&synthetic::pose_at(&plan, k), &mut Scratch::default());
        for (view, rgb) in pair.iter().enumerate() {
            let mat = Mat::new_rows_cols_with_data(h, 3 * w, rgb).unwrap();
            let mat = mat.reshape(3, h).unwrap();
            let mut grey = Mat::default();
            imgproc::cvt_color_def(&mat, &mut grey, imgproc::COLOR_RGB2GRAY).unwrap();
            let mut faces = Vector::<Rect>::new();
            det.detect_multi_scale(
                &grey,
                &mut faces,
                1.1,
                3,
                0,
                Size::new(60, 60),
                Size::new(0, 0),
            )
            .unwrap();
            let c = scene.project(view, plan.translation_m[k]).unwrap();
            let hit = faces.iter().any(|r| {
                (r.x as f64) < c[0]
                    && c[0] < (r.x + r.width) as f64
                    && (r.y as f64) < c[1] + 40.0
                    && c[1] < (r.y + r.height) as f64
            });
            eprintln!(
                "frame {k} view {view}: angles {:?}, detections {:?}, on the head: {hit}",
                plan.angles_deg[k],
                faces.to_vec()
            );
            found += hit as usize;
        }
    }
    assert_eq!(
        found,
        2 * frames.len(),
        "the face was found in only {found} views"
    );
}

/// `track --corpus` tracks the synthetic speaker's stereo videos with the manifest's calibration into
/// `tracked/<story>.csv`, the tracked angles are close to the planted truth, and the corpus then loads
/// them as the story's angles (until the video is newer than them).
#[test]
fn track_corpus_feeds_the_stereo_story_to_the_analysis() {
    if !headgesture::video::ffmpeg_available() {
        eprintln!("skipping: ffmpeg is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = SynthParams {
        stories: 1,
        story_seconds: 6.0,
        seed: 3,
        ..SynthParams::default()
    };
    synthetic::synthesize(dir.path(), &p, Control::none()).unwrap();
    let manifest = dir.path().join("corpus.json");
    let corpus = headgesture::corpus::Corpus::load(&manifest).unwrap();
    let story = &corpus.manifest.stories[0];
    let before = corpus.load_angles(story).unwrap_err().to_string();
    assert!(
        before.contains("track --corpus"),
        "untracked video story: {before}"
    );

    let out = std::process::Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(["track", "--corpus"])
        .arg(&manifest)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "track --corpus failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let s = &report["stories"][0];
    assert_eq!(s["status"], "tracked");
    let mae: Vec<f64> = s["truth"]["mean_abs_error_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(mae.len(), 3);
    for (axis, e) in ["theta", "phi", "psi"].iter().zip(&mae) {
        assert!(
            *e < 1.0,
            "{axis}: mean absolute error {e:.3}° against the truth"
        );
    }

    // The corpus now reads the tracked angles; they match the truth's length and rate.
    let tracked = corpus.load_angles(story).unwrap().angles;
    let truth = headgesture::gesture::angles::HeadAngles::read_csv(
        &corpus.truth_dir(story).unwrap().join("angles.csv"),
    )
    .unwrap();
    assert_eq!(tracked.deg.len(), truth.deg.len());
    assert!((tracked.rate_hz - truth.rate_hz).abs() < 1e-9);

    // A second run skips the story; other tracker settings, or another calibration in the manifest,
    // track it again (they were once taken as up to date); a newer video makes the tracking stale.
    let track = |extra: &[&str]| -> (String, String) {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_headgesture"))
            .args(["track", "--json", "--corpus"])
            .arg(&manifest)
            .args(extra)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{stderr}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (
            v["stories"][0]["status"].as_str().unwrap().to_owned(),
            stderr,
        )
    };
    assert_eq!(track(&[]).0, "up_to_date");
    let (status, stderr) = track(&["--no-smooth"]);
    assert_eq!(status, "tracked", "{stderr}");
    assert!(stderr.contains("other tracker settings"), "{stderr}");
    assert_eq!(track(&["--no-smooth"]).0, "up_to_date");
    let record = dir.path().join("tracked/story1.tracking.json");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert!(
        saved["tracker"]["kalman"].is_null(),
        "no smoothing recorded: {saved}"
    );
    let text = std::fs::read_to_string(&manifest).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let focal = &mut m["stories"][0]["motion"]["calibration"]["focal_px"];
    *focal = serde_json::json!(focal.as_f64().unwrap() * 0.8);
    std::fs::write(&manifest, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let recalibrated = headgesture::corpus::Corpus::load(&manifest).unwrap();
    let refused = recalibrated
        .load_angles(&recalibrated.manifest.stories[0])
        .unwrap_err()
        .to_string();
    assert!(
        refused.contains("tracked from another entry") && refused.contains("track it again"),
        "{refused}"
    );
    let (status, stderr) = track(&["--no-smooth"]);
    assert_eq!(status, "tracked", "{stderr}");
    assert!(
        recalibrated
            .load_angles(&recalibrated.manifest.stories[0])
            .is_ok()
    );
    // A declared rate, which tracking does not use, may change.
    m["stories"][0]["motion"]["rate_hz"] = serde_json::json!(30.0);
    std::fs::write(&manifest, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let rated = headgesture::corpus::Corpus::load(&manifest).unwrap();
    assert!(rated.load_angles(&rated.manifest.stories[0]).is_ok());
    std::fs::write(&manifest, text).unwrap();
    std::fs::write(&record, "{ damaged").unwrap();
    let damaged = corpus.load_angles(story).unwrap_err().to_string();
    assert!(
        damaged.contains("story1.tracking.json") && damaged.contains("cannot be read"),
        "{damaged}"
    );
    assert_eq!(track(&[]).0, "tracked");
    assert_eq!(track(&[]).0, "up_to_date");
    std::thread::sleep(std::time::Duration::from_millis(20));
    let left = dir.path().join("story1").join("left.mkv");
    let f = std::fs::OpenOptions::new()
        .append(true)
        .open(&left)
        .unwrap();
    f.set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(5))
        .unwrap();
    let stale = corpus.load_angles(story).unwrap_err().to_string();
    assert!(stale.contains("older than the video"), "{stale}");
}
