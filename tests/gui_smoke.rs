//! CI smoke test: the real `headgesture` binary, with no arguments, under `xvfb-run` opens the demo
//! workspace (a small one prepared in a temporary data folder), reports ready, stays up for a few
//! seconds, and a capture of the screen shows the window (not a blank screen); the demo is not put in
//! the recent list. Skips with a printed reason when `xvfb-run` is not installed.

#![cfg(feature = "gui")]

mod gui_support;

use std::process::{Command, Stdio};
use std::time::Instant;

use headgesture::app::demo;
use headgesture::progress::Control;

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

#[test]
fn the_binary_opens_the_demo_under_xvfb() {
    if !have("xvfb-run") {
        eprintln!("skipping: xvfb-run is not installed (Debian: xvfb)");
        return;
    }
    if gui_support::gpu_or_skip().is_none() {
        return;
    }
    let data = tempfile::tempdir().unwrap();
    // The demo workspace as the first launch leaves it, but small (the real one is 3 × 45 s).
    let ws = data.path().join("demo").join("workspace.json");
    demo::generate(&ws, &gui_support::small_params(), Control::none()).unwrap();
    let ready = data.path().join("ready");
    let png = data.path().join("window.png");
    let capture = have("import");
    // The script inside xvfb-run: start the binary, wait for it to be ready, stay up 3 s, capture, quit.
    let script = format!(
        r#"
        "{bin}" 2>"{log}" & pid=$!
        for i in $(seq 1 600); do [ -f "{ready}" ] && break; kill -0 $pid || exit 3; sleep 0.1; done
        [ -f "{ready}" ] || exit 4
        sleep 3
        kill -0 $pid || exit 5
        {capture}
        kill $pid; wait $pid
        exit 0
        "#,
        bin = env!("CARGO_BIN_EXE_headgesture"),
        log = data.path().join("log.txt").display(),
        ready = ready.display(),
        capture = if capture {
            format!("import -window root \"{}\"", png.display())
        } else {
            String::new()
        },
    );
    let t0 = Instant::now();
    let status = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x800x24", "sh", "-c", &script])
        .env("HEADGESTURE_DATA_DIR", data.path())
        .env("HEADGESTURE_READY_FILE", &ready)
        .status()
        .expect("xvfb-run starts");
    let log = std::fs::read_to_string(data.path().join("log.txt")).unwrap_or_default();
    assert!(
        status.success(),
        "the workbench did not stay up ({status}); its stderr:\n{log}"
    );
    assert!(ready.exists());
    eprintln!(
        "workbench up and ready after {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    // Quitting without changes leaves no autosave behind.
    assert!(!ws.with_file_name("workspace.autosave.json").exists());
    // The demo has its own menu item, so opening it does not list it under "Open recent".
    match std::fs::read_to_string(data.path().join("recent.json")) {
        Ok(text) => {
            let list: serde_json::Value = serde_json::from_str(&text).expect("recent.json is JSON");
            assert_eq!(list["workspaces"], serde_json::json!([]), "{text}");
        }
        Err(e) => assert_eq!(e.kind(), std::io::ErrorKind::NotFound, "{e}"),
    }
    if capture {
        let img = image::open(&png).expect("capture is a PNG").to_rgb8();
        let mut levels = std::collections::HashSet::new();
        for p in img.pixels().step_by(97) {
            levels.insert(p.0);
        }
        assert!(
            levels.len() > 50,
            "the screen shows the window ({} distinct colours)",
            levels.len()
        );
    } else {
        eprintln!("no ImageMagick `import`: window capture not checked");
    }
}

#[test]
fn without_a_display_the_binary_explains_xvfb_and_the_cli() {
    let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .env("HEADGESTURE_DATA_DIR", tempfile::tempdir().unwrap().path())
        .output()
        .expect("run the binary");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("there is no display"), "{err}");
    assert!(err.contains("xvfb-run"), "{err}");
    assert!(err.contains("headgesture --help"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
