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
    // Nothing half-written is left behind.
    assert!(std::fs::read_dir(dir.path()).unwrap().count() == 1);
}
