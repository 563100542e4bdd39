//! `headgesture track` argument and input errors: clear messages naming the file, non-zero exit, no panic.

#![cfg(feature = "vision")]

use std::process::Command;

fn track(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .arg("track")
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out.status.success(), stderr)
}

#[test]
fn input_errors_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.csv");
    let out = out.to_str().unwrap();
    let (ok, e) = track(&["--out", out]);
    assert!(!ok && e.contains("give one input"), "{e}");
    let (ok, e) = track(&[
        "--left",
        "/nonexistent/l.mkv",
        "--right",
        "/nonexistent/r.mkv",
        "--out",
        out,
    ]);
    assert!(!ok && e.contains("--calib"), "{e}");
    let calib = dir.path().join("calib.json");
    std::fs::write(&calib, "{\"focal_px\": 1}").unwrap();
    let (ok, e) = track(&[
        "--left",
        "/nonexistent/l.mkv",
        "--right",
        "/nonexistent/r.mkv",
        "--calib",
        calib.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert!(!ok && e.contains("calib.json"), "{e}");
    let (ok, e) = track(&["--mono", "/nonexistent/video.mp4", "--out", out]);
    assert!(!ok && e.contains("/nonexistent/video.mp4"), "{e}");
    // A folder where a video belongs.
    let (ok, e) = track(&["--mono", dir.path().to_str().unwrap(), "--out", out]);
    assert!(!ok && e.contains("is a folder"), "{e}");
    // Monocular options that no lens or head has, named before any video is read.
    for (opt, value, name) in [
        ("--focal-px", "nan", "focal_px"),
        ("--focal-px", "0", "focal_px"),
        ("--focal-px", "-1", "focal_px"),
        ("--head-depth-ratio", "0", "head_depth_ratio"),
        ("--head-depth-ratio", "-1", "head_depth_ratio"),
        ("--head-depth-ratio", "1e9", "head_depth_ratio"),
    ] {
        let (ok, e) = track(&["--mono", "/nonexistent/video.mp4", opt, value, "--out", out]);
        assert!(!ok && e.contains(name), "{opt} {value}: {e}");
    }
    // The same file as both views of a stereo pair (it used to track, losing nearly every frame).
    let good_calib = dir.path().join("good_calib.json");
    std::fs::write(
        &good_calib,
        r#"{"focal_px": 500, "cx": 160, "cy": 120, "baseline_m": 0.1, "width": 320, "height": 240}"#,
    )
    .unwrap();
    let view = dir.path().join("view.mkv");
    std::fs::write(&view, b"not decoded: refused before opening").unwrap();
    let view = view.to_str().unwrap();
    let (ok, e) = track(&[
        "--left",
        view,
        "--right",
        &format!("{}/./view.mkv", dir.path().display()),
        "--calib",
        good_calib.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert!(!ok && e.contains("same file as the left view"), "{e}");
    std::fs::remove_file(&good_calib).unwrap();
    std::fs::remove_file(view).unwrap();
    // Nothing half-written is left behind.
    assert!(std::fs::read_dir(dir.path()).unwrap().count() == 1);
}
