//! `headgesture bench pitch [--json]`: seconds of CPU per minute of audio for the pitch tracker, median
//! over repeats, on the Keele recordings (floor 50, ceiling 500, as Praat was timed: 0.24 s per minute of
//! 20 kHz audio) and the `praat_reference` recordings (floor 75, ceiling 600). One thread; CPU time from
//! `/proc/thread-self/schedstat` (wall time where that is unavailable).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use headgesture::audio::load_wav;
use headgesture::progress::Control;
use headgesture::signal::pitch::{PitchParams, to_pitch_ac};

use super::bench::median;
use super::print_json;

/// Praat 6.1.38's pitch analysis on the Keele files, measured in `shared/data/SOURCES.md`.
const PRAAT_CPU_S_PER_MIN: f64 = 0.24;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder holding `keele/` and `praat_reference/` (default: the shared data beside the worktree).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Repeats per file (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = super::parse_count)]
    pub repeats: usize,
    /// Print machine-readable JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct FileResult {
    file: String,
    duration_s: f64,
    sample_rate_hz: u32,
    floor_hz: f64,
    ceiling_hz: f64,
    median_cpu_s: f64,
    cpu_s_per_min: f64,
}

#[derive(serde::Serialize)]
struct Report {
    clock: &'static str,
    repeats: usize,
    files: Vec<FileResult>,
    keele_cpu_s_per_min: f64,
    all_cpu_s_per_min: f64,
    praat_keele_cpu_s_per_min: f64,
    speedup_vs_praat_keele: f64,
}

/// CPU time of the calling thread in seconds, if the kernel reports it.
fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn time_once(f: impl FnOnce()) -> f64 {
    let (c0, t0) = (thread_cpu_s(), Instant::now());
    f();
    match (c0, thread_cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => t0.elapsed().as_secs_f64(),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let data = args
        .data
        .clone()
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    let mut jobs: Vec<(PathBuf, f64, f64)> = Vec::new();
    for n in [
        "f1nw0000", "f2nw0000", "f3nw0000", "m1nw0000", "m2nw0000", "m3nw0000",
    ] {
        jobs.push((data.join(format!("keele/{n}.wav")), 50.0, 500.0));
    }
    for n in ["arctic_a0007", "espeak_60s"] {
        jobs.push((data.join(format!("praat_reference/{n}.wav")), 75.0, 600.0));
    }
    let repeats = args.repeats;
    let mut files = Vec::new();
    for (wav, floor, ceiling) in jobs {
        let audio = load_wav(&wav).context(
            "benchmark data missing (pass --data DIR holding keele/ and praat_reference/)",
        )?;
        let params = PitchParams::with_range(floor, ceiling);
        let mut times = Vec::with_capacity(repeats);
        for _ in 0..repeats {
            let mut result = Ok(());
            times.push(time_once(|| {
                result = to_pitch_ac(&audio, &params, &Control::none()).map(|_| ());
            }));
            result.with_context(|| format!("{}: pitch analysis failed", wav.display()))?;
        }
        let m = median(&times);
        files.push(FileResult {
            file: wav
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            duration_s: audio.duration_s(),
            sample_rate_hz: audio.sample_rate_hz,
            floor_hz: floor,
            ceiling_hz: ceiling,
            median_cpu_s: m,
            cpu_s_per_min: m / (audio.duration_s() / 60.0),
        });
    }
    let per_min = |fs: &[&FileResult]| {
        fs.iter().map(|f| f.median_cpu_s).sum::<f64>()
            / (fs.iter().map(|f| f.duration_s).sum::<f64>() / 60.0)
    };
    let keele: Vec<&FileResult> = files
        .iter()
        .filter(|f| f.sample_rate_hz == 20_000)
        .collect();
    let all: Vec<&FileResult> = files.iter().collect();
    let keele_rate = per_min(&keele);
    let report = Report {
        clock: if thread_cpu_s().is_some() {
            "thread CPU time (/proc/thread-self/schedstat)"
        } else {
            "wall time"
        },
        repeats,
        keele_cpu_s_per_min: keele_rate,
        all_cpu_s_per_min: per_min(&all),
        praat_keele_cpu_s_per_min: PRAAT_CPU_S_PER_MIN,
        speedup_vs_praat_keele: PRAAT_CPU_S_PER_MIN / keele_rate,
        files,
    };
    if args.json {
        print_json(&report)?;
    } else {
        for f in &report.files {
            println!(
                "{:>18}: {:.3} s CPU per minute of audio ({} Hz, floor {}, ceiling {})",
                f.file, f.cpu_s_per_min, f.sample_rate_hz, f.floor_hz, f.ceiling_hz
            );
        }
        println!(
            "Keele: {:.3} s CPU per minute (Praat {:.2}): {:.1}x faster",
            report.keele_cpu_s_per_min, PRAAT_CPU_S_PER_MIN, report.speedup_vs_praat_keele
        );
    }
    Ok(())
}
