//! `headgesture render` (feature `gui`): an angle CSV to a video clip of the rendered head, every frame
//! rendered offscreen (no window) and piped to ffmpeg with the speech muxed in; `--side-by-side` puts a
//! second series' head beside the first (the transplant comparison). Also `headgesture bench render`.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Instant;

use anyhow::bail;
use headgesture::progress::Control;
use headgesture::render::clip::{ClipPane, ClipSpec, render_clip};
use headgesture::render::{Gpu, HeadView, MeshHandle, OffscreenRenderer};
use headgesture::video::ffmpeg_available;

use super::export::{MeshArgs, read_angles};

/// `WIDTHxHEIGHT` in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("expected WIDTHxHEIGHT such as 640x480, got `{s}`"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<u32>()
                .ok()
                .filter(|n| (2..=8192).contains(n))
                .ok_or_else(|| format!("`{v}` is not a size in pixels (2 to 8192)"))
        };
        Ok(Self {
            width: parse(w)?,
            height: parse(h)?,
        })
    }
}

#[derive(clap::Args)]
pub struct Args {
    /// Angle series (time_s,theta_deg,phi_deg,psi_deg CSV); its rate is the clip's frame rate.
    #[arg(long)]
    pub angles: PathBuf,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Speech (WAV) muxed into the clip; the clip ends with the shorter of video and audio.
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// Output video (.mp4: H.264, CRF 18).
    #[arg(long)]
    pub out: PathBuf,
    /// Size of one head's picture, WIDTHxHEIGHT (even numbers).
    #[arg(long, default_value = "640x480")]
    pub size: Size,
    /// A second angle series drawn to the right of the first (the clip is twice as wide). It follows the
    /// first series' clock (nearest frame; held at its last frame when shorter); the first sets the length.
    #[arg(long)]
    pub side_by_side: Option<PathBuf>,
    /// MSAA sample count (default: 4 on GPUs, 1 on software rasterisers such as lavapipe, where 4 costs
    /// about 3.5 times the frame time).
    #[arg(long)]
    pub msaa: Option<u32>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Summary {
    out: PathBuf,
    frames: usize,
    rate_hz: f64,
    width: u32,
    height: u32,
    duration_s: f64,
    audio: Option<PathBuf>,
    audio_duration_s: Option<f64>,
    side_by_side: Option<PathBuf>,
    mesh: String,
    adapter: String,
    msaa_samples: u32,
    render_seconds: f64,
    frames_per_second: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut inputs = args.mesh.inputs(&args.angles);
    if let Some(p) = &args.audio {
        inputs.push(("--audio", p));
    }
    if let Some(p) = &args.side_by_side {
        inputs.push(("--side-by-side", p));
    }
    super::outguard::refuse_overwriting(&args.out, "--out", &inputs)?;
    super::outguard::refuse_other_format(
        &args.out,
        "--out",
        "a video",
        headgesture::video::WRITTEN_EXTENSIONS,
    )?;
    let first = read_angles(&args.angles)?;
    let second = args.side_by_side.as_deref().map(read_angles).transpose()?;
    let audio_duration_s = match &args.audio {
        Some(p) => Some(
            // Its errors name the file.
            headgesture::audio::load_wav(p)?.duration_s(),
        ),
        None => None,
    };
    let Size { width, height } = args.size;
    if width % 2 == 1 || height % 2 == 1 {
        bail!("--size {width}x{height}: video sizes must be even (e.g. 640x480)");
    }
    if !ffmpeg_available() {
        bail!(
            "cannot write {}: the `ffmpeg` program is needed to encode video and was not found. \
             Install it (Debian: `apt-get install ffmpeg`, or run scripts/deps)",
            args.out.display()
        );
    }
    let mesh = MeshHandle::new(args.mesh.load()?);
    let base = HeadView::new(mesh.clone());
    let mut panes = vec![ClipPane {
        view: base.clone(),
        angles: &first,
    }];
    if let Some(s) = &second {
        panes.push(ClipPane {
            view: base,
            angles: s,
        });
    }
    let spec = ClipSpec {
        panes,
        clock: 0,
        pane_width: width,
        pane_height: height,
        msaa: args.msaa,
        audio: args.audio.as_deref(),
        crf: 18,
    };
    let progress = super::TermProgress::new();
    let sink = |p| progress.report(p);
    let ctl = Control::new(&sink, super::cancel_flag());
    let report = render_clip(&spec, &args.out, &ctl)?;
    progress.finish();
    let summary = Summary {
        out: report.out,
        frames: report.frames,
        rate_hz: report.rate_hz,
        width: report.width,
        height: report.height,
        duration_s: report.duration_s,
        audio: args.audio.clone(),
        audio_duration_s,
        side_by_side: args.side_by_side.clone(),
        mesh: mesh.mesh().name.clone(),
        adapter: report.adapter,
        msaa_samples: report.msaa_samples,
        render_seconds: report.render_seconds,
        frames_per_second: report.frames_per_second,
    };
    if args.json {
        super::print_json(&summary)
    } else {
        eprintln!(
            "wrote {} ({} frames, {}x{}, {:.1} frames/s)",
            summary.out.display(),
            summary.frames,
            summary.width,
            summary.height,
            summary.frames_per_second
        );
        Ok(())
    }
}

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Frame size.
    #[arg(long, default_value = "640x480")]
    pub size: Size,
    /// Frames per run.
    #[arg(long, default_value_t = 300, value_parser = super::parse_count)]
    pub frames: usize,
    /// Runs (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = super::parse_count)]
    pub runs: usize,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// MSAA sample count (default: 4 on GPUs, 1 on software rasterisers such as lavapipe).
    #[arg(long)]
    pub msaa: Option<u32>,
    /// Print JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct BenchReport {
    benchmark: &'static str,
    width: u32,
    height: u32,
    frames_per_run: usize,
    runs: usize,
    adapter: String,
    msaa_samples: u32,
    triangles: usize,
    frames_per_second_median: f64,
    frames_per_second_min: f64,
    frames_per_second_max: f64,
    ms_per_frame_median: f64,
}

/// Offscreen frames per second (render + read back to RGBA in memory) of a moving head.
pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let Size { width, height } = args.size;
    let mesh = MeshHandle::new(args.mesh.load()?);
    let gpu = Gpu::headless()?;
    let adapter = gpu.describe();
    let mut r = match args.msaa {
        Some(samples) => OffscreenRenderer::with_samples(gpu, width, height, samples)?,
        None => OffscreenRenderer::new(gpu, width, height)?,
    };
    let view = HeadView::new(mesh.clone());
    let rect = [0, 0, width, height];
    let path = |k: usize| {
        let t = k as f64 / 30.0;
        [
            15.0 * (2.1 * t).sin(),
            25.0 * (1.3 * t).sin(),
            10.0 * (3.0 * t).cos(),
        ]
    };
    // Warm-up (pipeline caches, mesh upload).
    r.render_image(&[(view.clone(), rect)])?;
    let mut fps = Vec::with_capacity(args.runs);
    let mut checksum = 0u64;
    for _ in 0..args.runs {
        let t0 = Instant::now();
        r.render_sequence(
            args.frames,
            |k| Ok::<_, anyhow::Error>(vec![(view.clone().with_angles(path(k)), rect)]),
            |_, rgba| {
                // Touch the pixels as a consumer would.
                checksum = checksum.wrapping_add(rgba[rgba.len() / 2] as u64);
                Ok(())
            },
        )?;
        fps.push(args.frames as f64 / t0.elapsed().as_secs_f64());
    }
    std::hint::black_box(checksum);
    let median = super::bench::median(&fps);
    let report = BenchReport {
        benchmark: "render offscreen",
        width,
        height,
        frames_per_run: args.frames,
        runs: fps.len(),
        adapter,
        msaa_samples: r.sample_count(),
        triangles: mesh.mesh().triangle_count(),
        frames_per_second_median: median,
        frames_per_second_min: fps.iter().cloned().fold(f64::INFINITY, f64::min),
        frames_per_second_max: fps.iter().cloned().fold(0.0, f64::max),
        ms_per_frame_median: 1000.0 / median,
    };
    if args.json {
        super::print_json(&report)
    } else {
        eprintln!(
            "offscreen {}x{} on {}: median {:.1} frames/s ({:.2} ms/frame) over {} runs of {} frames",
            width,
            height,
            report.adapter,
            median,
            report.ms_per_frame_median,
            report.runs,
            args.frames
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(
            "640x480".parse::<Size>().unwrap(),
            Size {
                width: 640,
                height: 480
            }
        );
        assert!("640".parse::<Size>().is_err());
        assert!("0x10".parse::<Size>().is_err());
    }
}
