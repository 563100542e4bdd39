//! The eframe workbench (feature `gui`): the analyst's, annotator's and presenter's window onto every
//! stage of the paper — import (§5.1), tracking (§2.1), prosody (§2.2), Stage I patterns (§3.1, Figs. 6–9),
//! segments, the Stage II joint model (§3.2, Figs. 10–11), synthesis (§4, Table 1) and the transplant
//! demonstrations.
//!
//! - [`Workbench`] (in [`workbench`]): the `eframe::App`; top bar, panel list, status bar with the jobs.
//! - [`panels`]: one file per panel.
//! - [`jobs`]: named background tasks with progress, cancel and an error list; the UI never blocks.
//! - [`motion`]: saving head motion (angle CSV, BVH, glTF, video) from the Synthesis and Transplant panels.
//! - [`workspace`]: the workspace file (format_version, relative paths, atomic save, autosave, undo);
//!   [`recent`]: the list of recently used workspaces.
//! - [`session`]: the loaded corpus; [`demo`]: the built-in demo speaker; [`playback`]: one transport
//!   with sound; [`frames`]: video frames through ffmpeg; [`plots`], [`theme`]: shared drawing.
//!
//! The workbench calls the core through the same functions the CLI calls.

pub mod analysis;
pub mod demo;
pub mod engine;
pub mod frames;
pub mod headless;
pub mod jobs;
pub mod motion;
pub mod panels;
pub mod playback;
pub mod plots;
pub mod recent;
pub mod session;
pub mod theme;
pub mod workbench;
pub mod workspace;

pub use workbench::{Options, Panel, Start, State, Workbench};

/// Why no window can open here, when that is known before trying: on Linux and the BSDs, no X11 or
/// Wayland display is set. The message says what to do instead (`xvfb-run`, or the CLI).
pub fn no_display() -> Option<String> {
    if !cfg!(all(unix, not(target_os = "macos"))) {
        return None;
    }
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") || set("WAYLAND_SOCKET") {
        return None;
    }
    Some(
        "headgesture: there is no display (neither DISPLAY nor WAYLAND_DISPLAY is set), so the workbench \
         window cannot open here.\n\
         Either run it inside a virtual X server:\n\n    \
         xvfb-run -a -s \"-screen 0 1600x1000x24\" headgesture\n\n\
         or use the command-line interface, which does everything the workbench does:\n\n    \
         headgesture --help      (corpus, track, prosody, analyze, synthesize, evaluate, render, export)"
            .to_owned(),
    )
}

/// Opens the workbench window (blocks until it closes).
pub fn run(start: Start) -> anyhow::Result<()> {
    run_with(start, None, None)
}

/// [`run`] with the first panel and the window size (points) chosen.
pub fn run_with(start: Start, panel: Option<Panel>, size: Option<[f32; 2]>) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default()
            .with_title("headgesture")
            .with_app_id("headgesture")
            .with_inner_size(size.unwrap_or([1500.0, 920.0]))
            .with_min_inner_size([900.0, 600.0]),
        centered: true,
        ..Default::default()
    };
    eframe::run_native(
        "headgesture",
        options,
        Box::new(move |cc| {
            let wb = Workbench::new(
                &cc.egui_ctx,
                cc.wgpu_render_state.as_ref(),
                Options {
                    start,
                    panel,
                    ready_file: std::env::var_os("HEADGESTURE_READY_FILE").map(Into::into),
                    background_by_clear_color: true,
                    recent_file: Some(demo::data_dir().join("recent.json")),
                    ..Options::default()
                },
            );
            Ok(Box::new(wb))
        }),
    )
    .map_err(|e| anyhow::anyhow!("cannot open the workbench window: {e}"))
}
