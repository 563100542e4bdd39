//! `headgesture prosody --wav IN.wav --out prosody.csv [--json]`: the §2.2 stream f^p = [V, ΔV, I] at
//! 100 Hz (`prosody`), saved with the raw contours and masks:
//! `time_s,V,dV,I,f0_hz,intensity_db,voiced,active`.

use std::path::PathBuf;
use std::time::Instant;

use headgesture::prosody::{ProsodyParams, Utterance, prosody_features};
use headgesture::signal::pitch::voiced_range_hz;

use super::pitch::{PitchArgs, SpeechIo};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub io: SpeechIo,
    #[command(flatten)]
    pub pitch: PitchArgs,
    /// Seed of the noise that fills the pauses between utterances.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Low-pass cut-off of the mean-removed pitch contour (Hz).
    #[arg(long, default_value_t = 8.0, allow_negative_numbers = true)]
    pub lowpass_hz: f64,
    /// Keep V in Hz and I in dB (only the means removed) instead of unit variance.
    #[arg(long)]
    pub no_normalise: bool,
}

#[derive(serde::Serialize)]
struct Summary {
    wav: PathBuf,
    out: PathBuf,
    duration_s: f64,
    frames: usize,
    rate_hz: f64,
    voiced_fraction: f64,
    active_fraction: f64,
    utterances: Vec<Utterance>,
    f0_min_hz: Option<f64>,
    f0_max_hz: Option<f64>,
    f0_mean_hz: Option<f64>,
    intensity_mean_db: Option<f64>,
    elapsed_s: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    args.io.refuse_overwriting_input()?;
    let start = Instant::now();
    let params = ProsodyParams {
        pitch: args.pitch.params(),
        pitch_lowpass_cutoff_hz: args.lowpass_hz,
        normalise: !args.no_normalise,
        seed: args.seed,
        ..ProsodyParams::default()
    };
    let (audio, f) = args.io.analyse("prosody features", |a, ctl| {
        prosody_features(a, &params, ctl)
    })?;
    f.write_csv(&args.io.out)?;
    let range = voiced_range_hz(&f.f0_hz);
    let summary = Summary {
        wav: args.io.wav.clone(),
        out: args.io.out.clone(),
        duration_s: audio.duration_s(),
        frames: f.len(),
        rate_hz: f.rate_hz,
        voiced_fraction: f.voiced_fraction(),
        active_fraction: f.active_fraction(),
        utterances: f.utterances.clone(),
        f0_min_hz: range.map(|r| r.0),
        f0_max_hz: range.map(|r| r.1),
        f0_mean_hz: f.stats.pitch_mean_hz,
        intensity_mean_db: f.stats.intensity_mean_db,
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    args.io.report(&summary, || {
        format!(
            "{}: {:.2} s, {} frames at {} Hz, {} utterances, {:.1} % voiced -> {}",
            args.io.wav.display(),
            summary.duration_s,
            summary.frames,
            summary.rate_hz,
            summary.utterances.len(),
            100.0 * summary.voiced_fraction,
            args.io.out.display()
        )
    })
}
