//! `headgesture render` end to end: a short clip with the speech muxed in and a side-by-side clip, checked
//! with ffprobe. Skips with a printed reason when ffmpeg/ffprobe or a GPU adapter is missing.

#![cfg(feature = "gui")]

use std::process::Command;

use headgesture::audio::{Audio, write_wav};
use headgesture::gesture::angles::HeadAngles;
use headgesture::render::Gpu;

mod render_support;
use render_support::video::{decode_frame, pane_difference, probe, video_and_gpu_or_skip};

#[test]
fn renders_a_clip_with_audio_and_a_side_by_side_clip() {
    if !video_and_gpu_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    let b = dir.path().join("b.csv");
    HeadAngles::new(
        30.0,
        (0..15).map(|k| [k as f64, 2.0 * k as f64, 0.0]).collect(),
    )
    .write_csv(&a)
    .unwrap();
    HeadAngles::new(15.0, (0..8).map(|k| [0.0, 0.0, 3.0 * k as f64]).collect())
        .write_csv(&b)
        .unwrap();
    let wav = dir.path().join("speech.wav");
    let samples = (0..16_000).map(|i| (i as f32 * 0.05).sin() * 0.2).collect();
    write_wav(
        &wav,
        &Audio {
            sample_rate_hz: 16_000,
            samples,
        },
    )
    .unwrap();
    let clip = dir.path().join("clip.mp4");
    let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(["render", "--json", "--size", "160x120", "--angles"])
        .arg(&a)
        .arg("--audio")
        .arg(&wav)
        .arg("--out")
        .arg(&clip)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["frames"], 15);
    let p = probe(&clip).unwrap();
    assert!(
        p.contains("codec_type=video|width=160|height=120|nb_frames=15"),
        "{p}"
    );
    assert!(p.contains("codec_type=audio"), "{p}");

    let sbs = dir.path().join("sbs.mp4");
    let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(["render", "--size", "160x120", "--angles"])
        .arg(&a)
        .arg("--side-by-side")
        .arg(&b)
        .arg("--out")
        .arg(&sbs)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p = probe(&sbs).unwrap();
    assert!(p.contains("width=320|height=120|nb_frames=15"), "{p}");
    // Nothing but the two clips is left in the folder (atomic writes).
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".mp4") || n.contains("tmp"))
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    // Speech shorter than the motion: the clip ends with the speech (it used to fail with a broken
    // pipe when ffmpeg stopped reading at the end of the audio).
    let long = dir.path().join("long.csv");
    HeadAngles::new(30.0, (0..75).map(|k| [k as f64 * 0.2, 0.0, 0.0]).collect())
        .write_csv(&long)
        .unwrap();
    let short = dir.path().join("short.mp4");
    let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(["render", "--json", "--size", "160x120", "--angles"])
        .arg(&long)
        .arg("--audio")
        .arg(&wav)
        .arg("--out")
        .arg(&short)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["frames"], 30, "1 s of speech at 30 fps");
    assert_eq!(j["duration_s"], 1.0);
    let p = probe(&short).unwrap();
    assert!(
        p.contains("codec_type=video|width=160|height=120|nb_frames=30"),
        "{p}"
    );
}

/// The names of the files in `dir`.
fn names_in(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn a_clip_shows_each_series_in_its_pane_on_the_clock_pane_and_a_cancel_leaves_nothing() {
    use headgesture::progress::{Control, Progress};
    use headgesture::render::clip::{ClipError, ClipPane, ClipSpec, render_clip};
    use headgesture::render::{HeadView, MeshHandle, OffscreenRenderer, side_by_side};
    use std::sync::atomic::{AtomicBool, Ordering};

    if !video_and_gpu_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Left: a turn at 15 Hz (8 frames); right, the clock: a nod at 30 Hz (15 frames).
    let a = HeadAngles::new(15.0, (0..8).map(|k| [0.0, 6.0 * k as f64, 0.0]).collect());
    let b = HeadAngles::new(
        30.0,
        (0..15).map(|k| [4.0 * k as f64 - 20.0, 0.0, 0.0]).collect(),
    );
    let view = HeadView::new(MeshHandle::new(headgesture::mesh::builtin::head()));
    let (w, h) = (160u32, 120u32);
    let spec = ClipSpec {
        panes: vec![
            ClipPane {
                view: view.clone(),
                angles: &a,
            },
            ClipPane {
                view: view.clone(),
                angles: &b,
            },
        ],
        clock: 1,
        pane_width: w,
        pane_height: h,
        msaa: None,
        audio: None,
        crf: 18,
    };
    let clip = dir.path().join("two.mp4");
    let report = render_clip(&spec, &clip, &Control::none()).unwrap();
    assert_eq!(report.frames, 15);
    assert_eq!(report.rate_hz, 30.0);
    let p = probe(&clip).unwrap();
    assert!(p.contains("width=320|height=120|nb_frames=15"), "{p}");
    // Frame 10 (t = 1/3 s): the turn's frame 5 on the left, the nod's frame 10 on the right. Each pane
    // matches a render of those angles much better than one of the wrong frame.
    let frame = decode_frame(&clip, 10);
    assert_eq!(frame.len(), (2 * w * h * 3) as usize);
    let mut r = OffscreenRenderer::new(Gpu::headless().unwrap(), 2 * w, h).unwrap();
    let rects = side_by_side(2, 2 * w, h);
    let render = |r: &mut OffscreenRenderer, left: [f64; 3], right: [f64; 3]| {
        r.render_image(&[
            (view.clone().with_angles(left), rects[0]),
            (view.clone().with_angles(right), rects[1]),
        ])
        .unwrap()
    };
    let right_img = render(&mut r, a.deg[5], b.deg[10]);
    let wrong_img = render(&mut r, a.deg[7], b.deg[5]);
    let (good_l, bad_l) = (
        pane_difference(&frame, &right_img, 0, w),
        pane_difference(&frame, &wrong_img, 0, w),
    );
    let (good_r, bad_r) = (
        pane_difference(&frame, &right_img, w, 2 * w),
        pane_difference(&frame, &wrong_img, w, 2 * w),
    );
    eprintln!(
        "pane differences: left {good_l:.2} (wrong frame {bad_l:.2}), right {good_r:.2} ({bad_r:.2})"
    );
    assert!(good_l < 0.5 * bad_l, "left pane: {good_l} vs {bad_l}");
    assert!(good_r < 0.5 * bad_r, "right pane: {good_r} vs {bad_r}");
    assert!(good_l < 3.0 && good_r < 3.0, "{good_l} {good_r}");

    // Cancelled after the fourth frame: a cancellation, and neither the clip nor a temporary file.
    let cancel = AtomicBool::new(false);
    let sink = |p: Progress| {
        if p.done >= 4 {
            cancel.store(true, Ordering::Relaxed);
        }
    };
    let ctl = Control::new(&sink, &cancel);
    let stopped = dir.path().join("stopped.mp4");
    let e = render_clip(&spec, &stopped, &ctl).unwrap_err();
    assert!(matches!(e, ClipError::Cancelled(_)), "{e}");
    assert_eq!(names_in(dir.path()), ["two.mp4"]);

    // Cancelled once the last frame is delivered (while the encoder flushes): still no file.
    let cancel = AtomicBool::new(false);
    let sink = |p: Progress| {
        if p.done == p.total {
            cancel.store(true, Ordering::Relaxed);
        }
    };
    let ctl = Control::new(&sink, &cancel);
    let e = render_clip(&spec, &stopped, &ctl).unwrap_err();
    assert!(matches!(e, ClipError::Cancelled(_)), "{e}");
    assert_eq!(names_in(dir.path()), ["two.mp4"]);
}
