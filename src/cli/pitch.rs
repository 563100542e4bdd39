//! `headgesture pitch --wav IN.wav --out f0.csv [--floor 75 --ceiling 600]`: Praat-compatible pitch
//! (`signal::pitch`, Boersma's autocorrelation method) written as `time_s,f0_hz` (0 = unvoiced), one row
//! per frame at Praat's frame times.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use headgesture::audio::{Audio, load_wav};
use headgesture::fsutil;
use headgesture::progress::Control;
use headgesture::signal::pitch::{PitchParams, to_pitch_ac};

use super::{TermProgress, cancel_flag, print_json};

/// Praat's "To Pitch (ac)" parameters, with Praat's defaults.
#[derive(clap::Args, Debug, Clone)]
pub struct PitchArgs {
    /// Pitch floor (Hz).
    #[arg(long, default_value_t = 75.0, allow_negative_numbers = true)]
    pub floor: f64,
    /// Pitch ceiling (Hz).
    #[arg(long, default_value_t = 600.0, allow_negative_numbers = true)]
    pub ceiling: f64,
    /// Time step (s); 0 = automatic (0.75 / floor).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub time_step: f64,
    /// Maximum number of candidates per frame.
    #[arg(long, default_value_t = 15)]
    pub max_candidates: usize,
    /// Gaussian window of 6 periods instead of Hanning of 3.
    #[arg(long)]
    pub very_accurate: bool,
    /// Praat's silence threshold: frames whose peak is below this fraction of the file's are unvoiced.
    #[arg(long, default_value_t = 0.03, allow_negative_numbers = true)]
    pub silence_threshold: f64,
    /// Praat's voicing threshold: the autocorrelation strength a candidate needs to count as voiced.
    #[arg(long, default_value_t = 0.45, allow_negative_numbers = true)]
    pub voicing_threshold: f64,
    /// Praat's octave cost (per octave): favours higher candidates.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub octave_cost: f64,
    /// Praat's octave-jump cost of the path finder: penalises jumps between frames.
    #[arg(long, default_value_t = 0.35, allow_negative_numbers = true)]
    pub octave_jump_cost: f64,
    /// Praat's voiced/unvoiced cost of the path finder: penalises voicing changes.
    #[arg(long, default_value_t = 0.14, allow_negative_numbers = true)]
    pub voiced_unvoiced_cost: f64,
}

impl PitchArgs {
    pub fn params(&self) -> PitchParams {
        PitchParams {
            time_step_s: self.time_step,
            pitch_floor_hz: self.floor,
            max_candidates: self.max_candidates,
            very_accurate: self.very_accurate,
            silence_threshold: self.silence_threshold,
            voicing_threshold: self.voicing_threshold,
            octave_cost: self.octave_cost,
            octave_jump_cost: self.octave_jump_cost,
            voiced_unvoiced_cost: self.voiced_unvoiced_cost,
            pitch_ceiling_hz: self.ceiling,
        }
    }
}

/// Input WAV, output CSV and `--json`, shared by the speech subcommands.
#[derive(clap::Args, Debug)]
pub struct SpeechIo {
    /// Input speech (WAV: integer PCM of 8, 16, 24 or 32 bits or 32- or 64-bit float, any channels,
    /// 1 kHz to 1 MHz).
    #[arg(long)]
    pub wav: PathBuf,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

impl SpeechIo {
    /// Refuses an `--out` that is the input `--wav`, or named as another format than CSV (before any
    /// work).
    pub fn refuse_overwriting_input(&self) -> anyhow::Result<()> {
        super::outguard::refuse_overwriting(&self.out, "--out", &[("--wav", &self.wav)])?;
        super::outguard::refuse_other_format(&self.out, "--out", "a CSV", &["csv"])
    }

    /// Runs `analyse` on the decoded WAV with a terminal progress bar and Ctrl-C cancellation; errors
    /// name the file.
    pub fn analyse<T, E>(
        &self,
        what: &str,
        analyse: impl FnOnce(&Audio, &Control) -> Result<T, E>,
    ) -> anyhow::Result<(Audio, T)>
    where
        E: std::error::Error + Send + Sync + 'static,
    {
        let audio = load_wav(&self.wav)?;
        let bar = TermProgress::new();
        let sink = |p| bar.report(p);
        let ctl = Control::new(&sink, cancel_flag());
        let out = analyse(&audio, &ctl)
            .with_context(|| format!("{}: {what} failed", self.wav.display()))?;
        bar.finish();
        Ok((audio, out))
    }

    /// Prints `summary` as JSON with `--json`, else the one-line `line()`.
    pub fn report<T: serde::Serialize>(
        &self,
        summary: &T,
        line: impl FnOnce() -> String,
    ) -> anyhow::Result<()> {
        if self.json {
            print_json(summary)
        } else {
            println!("{}", line());
            Ok(())
        }
    }
}

/// `headgesture pitch`: writes `time_s,f0_hz`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub io: SpeechIo,
    #[command(flatten)]
    pub pitch: PitchArgs,
}

#[derive(serde::Serialize)]
struct Summary {
    wav: PathBuf,
    out: PathBuf,
    duration_s: f64,
    sample_rate_hz: u32,
    frames: usize,
    first_time_s: f64,
    time_step_s: f64,
    voiced_fraction: f64,
    f0_min_hz: Option<f64>,
    f0_max_hz: Option<f64>,
    elapsed_s: f64,
    params: PitchParams,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    args.io.refuse_overwriting_input()?;
    let start = Instant::now();
    let params = args.pitch.params();
    let (audio, track) = args
        .io
        .analyse("pitch analysis", |a, ctl| to_pitch_ac(a, &params, ctl))?;
    fsutil::atomic_write_with(&args.io.out, |w| {
        writeln!(w, "time_s,f0_hz")?;
        for i in 0..track.len() {
            writeln!(w, "{:.6},{:.6}", track.time_s(i), track.f0_hz[i])?;
        }
        Ok(())
    })?;
    let range = track.f0_range_hz();
    let summary = Summary {
        wav: args.io.wav.clone(),
        out: args.io.out.clone(),
        duration_s: audio.duration_s(),
        sample_rate_hz: audio.sample_rate_hz,
        frames: track.len(),
        first_time_s: track.first_time_s,
        time_step_s: track.time_step_s,
        voiced_fraction: track.voiced_fraction(),
        f0_min_hz: range.map(|r| r.0),
        f0_max_hz: range.map(|r| r.1),
        elapsed_s: start.elapsed().as_secs_f64(),
        params,
    };
    args.io.report(&summary, || {
        format!(
            "{}: {} frames ({:.1} % voiced, F0 {}) -> {}",
            args.io.wav.display(),
            summary.frames,
            100.0 * summary.voiced_fraction,
            range.map_or("none".to_owned(), |(a, b)| format!("{a:.1}–{b:.1} Hz")),
            args.io.out.display()
        )
    })
}
