//! `headgesture gui [WORKSPACE.json]`: opens the workbench on a saved workspace (or, without one, on the
//! built-in demo workspace, as `headgesture` with no arguments does).

use std::path::PathBuf;

use anyhow::bail;
use clap::Args as ClapArgs;
use headgesture::app::{self, Panel, Start};

#[derive(ClapArgs)]
pub struct Args {
    /// A workspace file (JSON); without it, the built-in demo workspace.
    pub workspace: Option<PathBuf>,
    /// The panel to show first: import, tracking, prosody, patterns, segments, joint, synthesis, transplant.
    #[arg(long)]
    pub panel: Option<String>,
    /// Window size WIDTHxHEIGHT in points (default 1500x920).
    #[arg(long)]
    pub size: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let panel = match args.panel.as_deref() {
        None => None,
        Some(name) => match Panel::ALL
            .into_iter()
            .find(|p| p.key() == name.to_ascii_lowercase())
        {
            Some(p) => Some(p),
            None => bail!(
                "unknown panel `{name}`: use one of {}",
                Panel::ALL.map(|p| p.key()).join(", ")
            ),
        },
    };
    let size = match args.size.as_deref() {
        None => None,
        Some(s) => {
            let parsed = s
                .split_once('x')
                .and_then(|(w, h)| {
                    Some((w.trim().parse::<f32>().ok()?, h.trim().parse::<f32>().ok()?))
                })
                .filter(|(w, h)| *w >= 320.0 && *h >= 240.0);
            match parsed {
                Some((w, h)) => Some([w, h]),
                None => bail!("--size {s}: expected WIDTHxHEIGHT, at least 320x240"),
            }
        }
    };
    let start = match args.workspace {
        Some(p) => Start::File(p),
        None => Start::Demo,
    };
    if let Some(why) = app::no_display() {
        eprintln!("{why}");
        std::process::exit(2);
    }
    app::run_with(start, panel, size)
}

/// `headgesture bench gui`: the workbench driven headless (egui_kittest on wgpu) with one long story.
#[derive(ClapArgs)]
pub struct BenchArgs {
    /// Length of the story loaded (seconds; the goal is stated for 7 minutes).
    #[arg(long, default_value_t = 420.0)]
    pub story_seconds: f64,
    /// Frames timed per panel (the median is reported).
    #[arg(long, default_value_t = 60)]
    pub frames: usize,
    /// Window size WIDTHxHEIGHT in points.
    #[arg(long, default_value = "1600x1000")]
    pub size: String,
    /// Run the analysis (Stages I and II) before timing, so that the Patterns, Segments and Joint model
    /// panels are timed filled (the sweeps of a long story take a while).
    #[arg(long)]
    pub analyse: bool,
    /// Print JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct PanelTiming {
    panel: &'static str,
    /// The workbench's own UI code for one frame (layout, plots, panels), median.
    ui_ms: f64,
    /// One egui pass (`Context::run_ui`: the UI code plus egui's bookkeeping), median.
    pass_ms: f64,
    /// Tessellation, rendering on the wgpu adapter and reading the image back, median.
    render_ms: f64,
    /// pass + render: the redraw of one frame, median.
    frame_ms: f64,
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    use std::time::{Duration, Instant};

    use headgesture::app::headless;
    use headgesture::app::workbench::Options;
    use headgesture::corpus::synthetic::SynthParams;
    use headgesture::progress::Control;

    let Some((w, h)) = args
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<f32>().ok()?, h.parse::<f32>().ok()?)))
    else {
        bail!("--size {}: expected WIDTHxHEIGHT", args.size);
    };
    if !args.story_seconds.is_finite() || args.story_seconds < 5.0 {
        bail!("--story-seconds must be at least 5");
    }
    // One long story (generated once, then reused from the data folder).
    let ws = app::demo::data_dir()
        .join("bench")
        .join(format!("story-{:.0}s", args.story_seconds))
        .join("workspace.json");
    if !app::demo::exists(&ws) {
        eprintln!(
            "bench gui: generating a {:.0} s story in {} …",
            args.story_seconds,
            ws.parent()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        );
        let params = SynthParams {
            stories: 1,
            story_seconds: args.story_seconds,
            seed: 42,
            size: [160, 120],
            video: headgesture::video::ffmpeg_available(),
            codec: headgesture::video::Codec::H264 { crf: 23 },
            ..SynthParams::default()
        };
        let progress = super::TermProgress::new();
        let sink = |p| progress.report(p);
        app::demo::generate(&ws, &params, Control::new(&sink, super::cancel_flag()))?;
        progress.finish();
    }
    let (mut harness, render_state) = headless::harness(
        Options {
            start: Start::File(ws.clone()),
            // The frame-time benchmark measures drawing; the analysis only runs (before timing) on request.
            analyse: args.analyse,
            ..Options::default()
        },
        [w, h],
    );
    let adapter = render_state.adapter.get_info();
    eprintln!(
        "bench gui: loading the story (prosody of {:.0} s of speech) …",
        args.story_seconds
    );
    let timeout_s = if args.analyse { 3600 } else { 600 };
    if !headless::settle(&mut harness, Duration::from_secs(timeout_s)) {
        bail!(
            "the workbench did not become ready: {:?}",
            headless::workbench(&mut harness).jobs.errors()
        );
    }
    let frames = args.frames.max(3);
    let mut panels = Vec::new();
    for panel in Panel::ALL {
        eprintln!("bench gui: {} …", panel.title());
        headless::workbench(&mut harness).panel = panel;
        // Warm-up: the panel loads its clip, textures and GPU targets.
        for _ in 0..5 {
            harness.step();
            harness
                .render()
                .map_err(|e| anyhow::anyhow!("rendering: {e}"))?;
        }
        // Play, so that play heads move and heads animate in every frame.
        headless::workbench(&mut harness).player.play();
        let (mut ui, mut pass, mut render) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..frames {
            let t0 = Instant::now();
            harness.step();
            let t1 = Instant::now();
            harness
                .render()
                .map_err(|e| anyhow::anyhow!("rendering: {e}"))?;
            let t2 = Instant::now();
            let wb = headless::workbench(&mut harness);
            ui.push(wb.frame_times.last().copied().unwrap_or(0.0) * 1e3);
            pass.push((t1 - t0).as_secs_f64() * 1e3);
            render.push((t2 - t1).as_secs_f64() * 1e3);
        }
        headless::workbench(&mut harness).player.pause();
        let frame: Vec<f64> = pass.iter().zip(&render).map(|(a, b)| a + b).collect();
        panels.push(PanelTiming {
            panel: panel.key(),
            ui_ms: super::bench::median(&ui),
            pass_ms: super::bench::median(&pass),
            render_ms: super::bench::median(&render),
            frame_ms: super::bench::median(&frame),
        });
    }
    let errors = headless::workbench(&mut harness).jobs.errors().len();
    if args.json {
        super::print_json(&serde_json::json!({
            "target": "gui",
            "statistic": "median",
            "story_seconds": args.story_seconds,
            "frames_per_panel": frames,
            "size_points": [w, h],
            "adapter": format!("{} ({:?})", adapter.name, adapter.backend),
            "job_errors": errors,
            "analysed": args.analyse,
            "panels": panels,
        }))?;
    } else {
        println!(
            "{:<12} {:>9} {:>9} {:>10} {:>9}   ({} frames, {:.0} s story, {}x{} points, {})",
            "panel",
            "ui ms",
            "pass ms",
            "render ms",
            "frame ms",
            frames,
            args.story_seconds,
            w,
            h,
            adapter.name
        );
        for p in &panels {
            println!(
                "{:<12} {:>9.2} {:>9.2} {:>10.2} {:>9.2}",
                p.panel, p.ui_ms, p.pass_ms, p.render_ms, p.frame_ms
            );
        }
    }
    Ok(())
}
