//! `headgesture gui [WORKSPACE.json]`: opens the workbench on a saved workspace (or, without one, on the
//! built-in demo workspace, as `headgesture` with no arguments does).

use std::path::PathBuf;

use anyhow::bail;
use clap::Args as ClapArgs;
use headgesture::app::workbench::CENTRAL_FILL;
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
    #[arg(long, default_value_t = 420.0, allow_negative_numbers = true)]
    pub story_seconds: f64,
    /// Frames timed per panel (the median is reported).
    #[arg(long, default_value_t = 60, value_parser = super::parse_count)]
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
    /// Tessellation, median.
    tessellate_ms: f64,
    /// Uploading the meshes, encoding and running the render pass on the wgpu adapter into a window-sized
    /// target kept across frames, until the adapter is done (what a window's redraw costs before the
    /// swap), median.
    paint_ms: f64,
    /// pass + tessellation + paint: the redraw of one frame, median. The goal is < 16 ms.
    frame_ms: f64,
    /// Area of the frame's triangles over the window's area (1 = every pixel shaded once), median; the
    /// paint time on a software rasteriser grows with it.
    overdraw: f64,
    /// The same frame rendered by egui_kittest's own renderer, which makes a new target every frame and
    /// copies the image back to the CPU (snapshot tests need that; a window does not), median. Reported
    /// for comparison only.
    kittest_render_ms: f64,
}

/// An estimate of the area (points²) the triangles of a frame cover (vertices clamped to each clip
/// rectangle, which approximates clipping): about what the rasteriser shades. Divided by the window's area it is the frame's overdraw (1 = every pixel once).
fn covered_points(prims: &[egui::ClippedPrimitive]) -> f64 {
    let mut area = 0.0;
    for p in prims {
        let egui::epaint::Primitive::Mesh(mesh) = &p.primitive else {
            continue;
        };
        let clip = p.clip_rect;
        let at = |i: u32| {
            let v = mesh.vertices[i as usize].pos;
            (
                f64::from(v.x.clamp(clip.min.x, clip.max.x)),
                f64::from(v.y.clamp(clip.min.y, clip.max.y)),
            )
        };
        for t in mesh.indices.chunks_exact(3) {
            let (a, b, c) = (at(t[0]), at(t[1]), at(t[2]));
            area += 0.5 * ((b.0 - a.0) * (c.1 - a.1) - (c.0 - a.0) * (b.1 - a.1)).abs();
        }
    }
    area
}

/// Paints egui output into one render target kept across frames, as a window's surface is.
struct FramePainter {
    view: wgpu::TextureView,
    size: [u32; 2],
}

impl FramePainter {
    fn new(rs: &egui_wgpu::RenderState, size: [u32; 2]) -> Self {
        let texture = rs.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("bench frame target"),
            size: wgpu::Extent3d {
                width: size[0],
                height: size[1],
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: rs.target_format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        Self {
            view: texture.create_view(&wgpu::TextureViewDescriptor::default()),
            size,
        }
    }

    /// Tessellates and paints one frame; returns (tessellation, paint) seconds and the frame's overdraw.
    fn paint(
        &self,
        rs: &egui_wgpu::RenderState,
        ctx: &egui::Context,
        output: &egui::FullOutput,
    ) -> anyhow::Result<(f64, f64, f64)> {
        let t0 = std::time::Instant::now();
        let ppp = ctx.pixels_per_point();
        let prims = ctx.tessellate(output.shapes.clone(), ppp);
        let t1 = std::time::Instant::now();
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: self.size,
            pixels_per_point: ppp,
        };
        let mut renderer = rs.renderer.write();
        let mut encoder = rs
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("bench frame"),
            });
        let user = renderer.update_buffers(&rs.device, &rs.queue, &mut encoder, &prims, &screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("bench frame pass"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &self.view,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            // What eframe clears a window to: the workbench's clear colour.
                            load: wgpu::LoadOp::Clear({
                                let [r, g, b, a] = CENTRAL_FILL.to_normalized_gamma_f32();
                                wgpu::Color {
                                    r: r as f64,
                                    g: g as f64,
                                    b: b as f64,
                                    a: a as f64,
                                }
                            }),
                            store: wgpu::StoreOp::Store,
                        },
                        depth_slice: None,
                    })],
                    ..Default::default()
                })
                .forget_lifetime();
            renderer.render(&mut pass, &prims, &screen);
        }
        let index = rs.queue.submit(user.into_iter().chain([encoder.finish()]));
        rs.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: Some(std::time::Duration::from_secs(60)),
            })
            .map_err(|e| anyhow::anyhow!("waiting for the adapter: {e}"))?;
        let t2 = std::time::Instant::now();
        let overdraw = covered_points(&prims) / (self.size[0] as f64 * self.size[1] as f64)
            * f64::from(ppp * ppp);
        Ok(((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), overdraw))
    }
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
        .and_then(|(w, h)| Some((w.trim().parse::<f32>().ok()?, h.trim().parse::<f32>().ok()?)))
        .filter(|(w, h)| (320.0..=8192.0).contains(w) && (240.0..=8192.0).contains(h))
    else {
        bail!(
            "--size {}: expected WIDTHxHEIGHT, from 320x240 to 8192x8192",
            args.size
        );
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
            // As in the window: the background is the clear colour (see `FramePainter::paint`).
            background_by_clear_color: true,
            ..Options::default()
        },
        [w, h],
    );
    // egui_kittest wraps the UI in a central-panel frame filled with the style's panel colour, a
    // full-window layer that eframe's window does not have: make it transparent so the frames timed are
    // the window's (the workbench paints its own panels with explicit fills).
    harness
        .ctx
        .all_styles_mut(|s| s.visuals.panel_fill = egui::Color32::TRANSPARENT);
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
    let ppp = harness.ctx.pixels_per_point();
    let painter = FramePainter::new(
        &render_state,
        [(w * ppp).round() as u32, (h * ppp).round() as u32],
    );
    // The adapter's floor: clearing the target with nothing drawn.
    let empty = egui::FullOutput::default();
    let mut clear = Vec::new();
    for _ in 0..frames {
        clear.push(painter.paint(&render_state, &harness.ctx, &empty)?.1 * 1e3);
    }
    let clear_ms = super::bench::median(&clear);
    // The adapter's fill rate: one rectangle over the whole window (the workbench's panels tile the window
    // with their backgrounds, so no frame paints less than this).
    let mut fill_ms = Vec::new();
    {
        for layers in [1usize, 2] {
            let mut out = egui::FullOutput::default();
            for _ in 0..layers {
                out.shapes.push(egui::epaint::ClippedShape::new(
                    egui::Rect::EVERYTHING,
                    egui::Shape::rect_filled(
                        egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(w, h)),
                        0.0,
                        egui::Color32::from_rgba_unmultiplied(40, 60, 80, 200),
                    ),
                ));
            }
            let mut t = Vec::new();
            for _ in 0..5 {
                t.push(painter.paint(&render_state, &harness.ctx, &out)?.1 * 1e3);
            }
            fill_ms.push(super::bench::median(&t));
        }
    }
    let full_window_rect_ms = fill_ms[1] - fill_ms[0];
    eprintln!("bench gui: one more full-window rectangle: {full_window_rect_ms:.2} ms");
    eprintln!("bench gui: clearing the target: {clear_ms:.2} ms");
    let mut panels = Vec::new();
    for panel in Panel::ALL {
        eprintln!("bench gui: {} …", panel.title());
        headless::workbench(&mut harness).panel = panel;
        // Warm-up: the panel loads its clip, textures and GPU targets.
        for _ in 0..5 {
            harness.step();
            painter.paint(&render_state, &harness.ctx, harness.output())?;
        }
        // Play, so that play heads move and heads animate in every frame.
        headless::workbench(&mut harness).player.play();
        let (mut ui, mut pass, mut tess, mut paint, mut frame, mut over) = (
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
        );
        for _ in 0..frames {
            let t0 = Instant::now();
            harness.step();
            let t1 = Instant::now();
            let (ts, ps, od) = painter.paint(&render_state, &harness.ctx, harness.output())?;
            over.push(od);
            let wb = headless::workbench(&mut harness);
            ui.push(wb.frame_times.last().copied().unwrap_or(0.0) * 1e3);
            let p = (t1 - t0).as_secs_f64() * 1e3;
            pass.push(p);
            tess.push(ts * 1e3);
            paint.push(ps * 1e3);
            frame.push(p + (ts + ps) * 1e3);
        }
        // For comparison: kittest's renderer (new target and read-back every frame) on the same frames.
        let mut kittest = Vec::new();
        for _ in 0..frames.min(10) {
            harness.step();
            let t = Instant::now();
            harness
                .render()
                .map_err(|e| anyhow::anyhow!("rendering: {e}"))?;
            kittest.push(t.elapsed().as_secs_f64() * 1e3);
        }
        headless::workbench(&mut harness).player.pause();
        panels.push(PanelTiming {
            panel: panel.key(),
            ui_ms: super::bench::median(&ui),
            pass_ms: super::bench::median(&pass),
            tessellate_ms: super::bench::median(&tess),
            paint_ms: super::bench::median(&paint),
            frame_ms: super::bench::median(&frame),
            overdraw: super::bench::median(&over),
            kittest_render_ms: super::bench::median(&kittest),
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
            "clear_ms": clear_ms,
            "full_window_rect_ms": full_window_rect_ms,
            "panels": panels,
        }))?;
    } else {
        println!(
            "{:<12} {:>7} {:>8} {:>8} {:>9} {:>9} {:>9} {:>10}   ({} frames, {:.0} s story, {}x{} points, {}; \
             clearing {clear_ms:.2} ms, one full-window rectangle {full_window_rect_ms:.2} ms)",
            "panel",
            "ui ms",
            "pass ms",
            "tess ms",
            "paint ms",
            "frame ms",
            "overdraw",
            "kittest ms",
            frames,
            args.story_seconds,
            w,
            h,
            adapter.name
        );
        for p in &panels {
            println!(
                "{:<12} {:>7.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>9.2} {:>10.2}",
                p.panel,
                p.ui_ms,
                p.pass_ms,
                p.tessellate_ms,
                p.paint_ms,
                p.frame_ms,
                p.overdraw,
                p.kittest_render_ms
            );
        }
    }
    Ok(())
}
