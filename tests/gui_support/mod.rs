//! Shared by the workbench tests: a small synthetic workspace (generated once per test binary) and an
//! egui_kittest harness around the real [`Workbench`] on the wgpu renderer (lavapipe here).

#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Duration;

use headgesture::app::workbench::Options;
use headgesture::app::{Start, Workbench, demo, headless};
use headgesture::corpus::synthetic::SynthParams;
use headgesture::progress::Control;
use headgesture::render::{Gpu, RenderError};
use headgesture::video::Codec;

/// The test demo: 2 stories × 8 s, 64×48 stereo video when ffmpeg is installed.
pub fn small_params() -> SynthParams {
    SynthParams {
        stories: 2,
        story_seconds: 8.0,
        seed: 7,
        size: [64, 48],
        video: headgesture::video::ffmpeg_available(),
        codec: Codec::H264 { crf: 23 },
        ..SynthParams::default()
    }
}

/// A generated workspace (`workspace.json` next to `corpus/`), made once per test binary; tests copy it
/// when they change files.
pub fn shared_workspace() -> PathBuf {
    static WS: OnceLock<PathBuf> = OnceLock::new();
    WS.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temp dir").keep();
        let ws = dir.join("workspace.json");
        demo::generate(&ws, &small_params(), Control::none()).expect("small demo generated");
        ws
    })
    .clone()
}

/// A fresh copy of the shared workspace folder (for tests that save).
pub fn workspace_copy() -> (tempfile::TempDir, PathBuf) {
    let src = shared_workspace();
    let from = src.parent().unwrap().to_path_buf();
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&from, dir.path());
    let ws = dir.path().join("workspace.json");
    (dir, ws)
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

/// None (with the reason printed) when there is no GPU adapter at all.
pub fn gpu_or_skip() -> Option<()> {
    match Gpu::headless() {
        Err(e @ RenderError::NoAdapter(_)) => {
            eprintln!("skipping: {e}");
            None
        }
        _ => Some(()),
    }
}

pub type Bench<'a> = headless::HeadlessHarness;

/// The workbench in a kittest harness, rendered with wgpu; `start` as `headgesture gui` would, but
/// without the background analysis (tests of the other panels need not wait for it).
pub fn harness(start: Start, size: [f32; 2]) -> Bench<'static> {
    harness_with(
        Options {
            start,
            analyse: false,
            ..Options::default()
        },
        size,
    )
}

/// The workbench in a kittest harness with the given options.
pub fn harness_with(opts: Options, size: [f32; 2]) -> Bench<'static> {
    headless::harness(opts, size).0
}

/// Clicks a panel in the panel list.
pub fn nav(h: &mut Bench<'_>, panel: headgesture::app::Panel) {
    use egui_kittest::kittest::Queryable;
    h.get_by_role_and_label(egui::accesskit::Role::Button, panel.title())
        .click();
    h.run_steps(3);
}

/// Clicks the window's close button (the unsaved-changes guard may answer).
pub fn close_window(h: &mut Bench<'_>) {
    h.input_mut()
        .viewports
        .entry(egui::ViewportId::ROOT)
        .or_default()
        .events
        .push(egui::ViewportEvent::Close);
    h.run_steps(3);
}

pub fn wb<'h>(h: &'h mut Bench<'_>) -> &'h mut Workbench {
    headless::workbench(h)
}

/// Steps the harness while pumping jobs until the workbench is ready.
pub fn settle(h: &mut Bench<'_>) {
    assert!(
        headless::settle(h, Duration::from_secs(120)),
        "the workbench never became ready: {:?}",
        wb(h).jobs.errors()
    );
}

/// Steps the harness, pumping jobs, until `done` or 5 s.
pub fn run_until(h: &mut Bench<'_>, done: impl Fn(&mut Bench<'_>) -> bool) {
    for _ in 0..250 {
        wb(h).pump();
        h.run_steps(1);
        if done(h) {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Steps twice (so queued actions start their jobs), settles, and checks that no job failed.
pub fn settle_ok(h: &mut Bench<'_>) {
    h.run_steps(2);
    settle(h);
    assert!(wb(h).jobs.errors().is_empty(), "{:?}", wb(h).jobs.errors());
}
