//! `headgesture synthesize --model model.json --wav speech.wav --out angles.csv [--seed N] [--json]`:
//! prosody-driven head motion for new speech (§4, `headgesture::synthesis`), written as the project's
//! angle CSV at the model's video rate. With another speaker's speech this is the prosody transplant.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use headgesture::analysis::AnalysisModel;
use headgesture::audio::load_wav;
use headgesture::progress::Control;
use headgesture::synthesis::{
    DurationRule, LabelDecoding, SpeechStats, SynthesisParams, synthesize,
};

use super::{TermProgress, cancel_flag, print_json};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The analysis model (from `headgesture analyze`).
    #[arg(long)]
    pub model: PathBuf,
    /// The speech.
    #[arg(long)]
    pub wav: PathBuf,
    /// Output angle CSV (time_s,theta_deg,phi_deg,psi_deg).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the Gaussian draws; the same seed gives the same angles.
    #[arg(long, default_value_t = SynthesisParams::default().seed)]
    pub seed: u64,
    /// Δ, overlapping frames at each segment boundary. Default: the model's own setting (3, unless a
    /// workbench with another Δ trained it), as the median and Gaussian filter lengths are.
    #[arg(long)]
    pub overlap: Option<usize>,
    /// Draw the state durations instead of using the expected occupancy.
    #[arg(long)]
    pub sampled_durations: bool,
    /// How the gesture labels are read off Γgp: `viterbi` (the paper, eq. 19 on the best state path),
    /// `posterior` (each frame's most probable label under Γp's state posteriors) or `sampled` (eq. 19
    /// along a state path drawn from Γp's posterior with the seed).
    /// Default: the model's own setting (Viterbi unless it was trained with another).
    #[arg(long, value_parser = parse_label_decoding)]
    pub label_decoding: Option<LabelDecoding>,
    /// Whose mean and spread normalise the speech's pitch and intensity (§2.2): `own` (the speech's
    /// own, as §4 does; needed for another speaker's voice or another recording level: the prosody
    /// transplant) or `model` (the training speaker's pooled statistics, stored in the model). `evaluate`
    /// takes the same option, with the same default.
    #[arg(long, value_parser = parse_speech_stats, default_value = "own")]
    pub speech_stats: SpeechStats,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `viterbi`, `posterior` or `sampled`.
pub fn parse_label_decoding(s: &str) -> Result<LabelDecoding, String> {
    match s {
        "viterbi" => Ok(LabelDecoding::Viterbi),
        "posterior" => Ok(LabelDecoding::Posterior),
        "sampled" => Ok(LabelDecoding::Sampled),
        _ => Err(format!("`{s}`: use `viterbi`, `posterior` or `sampled`")),
    }
}

/// `own` or `model`.
pub fn parse_speech_stats(s: &str) -> Result<SpeechStats, String> {
    match s {
        "own" => Ok(SpeechStats::Own),
        "model" => Ok(SpeechStats::Model),
        _ => Err(format!("`{s}`: use `own` or `model`")),
    }
}

#[derive(serde::Serialize)]
struct Summary {
    model: PathBuf,
    wav: PathBuf,
    out: PathBuf,
    duration_s: f64,
    frames: usize,
    rate_hz: f64,
    seed: u64,
    /// Δ used (given, or the model's).
    overlap_frames: usize,
    /// Whose statistics normalised the speech (`own` or `model`).
    speech_stats: SpeechStats,
    gesture_segments: usize,
    /// Frames per gesture pattern.
    gesture_frames: Vec<usize>,
    /// Frames per prosody pattern (video rate).
    prosody_frames: Vec<usize>,
    min_deg: [f64; 3],
    max_deg: [f64; 3],
    /// What deserves a look in the speech (no utterance, no voiced frame), also on stderr.
    warnings: Vec<String>,
    elapsed_s: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    super::outguard::refuse_overwriting(
        &args.out,
        "--out",
        &[("--model", &args.model), ("--wav", &args.wav)],
    )?;
    super::outguard::refuse_other_format(&args.out, "--out", "an angle CSV", &["csv"])?;
    let start = Instant::now();
    let model = AnalysisModel::load(&args.model)?;
    // Its errors name the file.
    let audio = load_wav(&args.wav)?;
    // The model's synthesis settings (those its Stage II scored ε_n with), with what was asked for.
    let own = &model.params.synthesis;
    let params = SynthesisParams {
        seed: args.seed,
        overlap_frames: args.overlap.unwrap_or(own.overlap_frames),
        durations: if args.sampled_durations {
            DurationRule::Sampled
        } else {
            own.durations
        },
        label_decoding: args.label_decoding.unwrap_or(own.label_decoding),
        speech_stats: args.speech_stats,
        ..own.clone()
    };
    let bar = TermProgress::new();
    let sink = |p| bar.report(p);
    let ctl = Control::new(&sink, cancel_flag());
    let s = synthesize(&model, &audio, &params, &ctl);
    bar.finish();
    let s = s.with_context(|| {
        format!(
            "synthesizing from {} with the model {}",
            args.wav.display(),
            args.model.display()
        )
    })?;
    s.angles.write_csv(&args.out)?;
    let [mg, mp, _] = model.pattern_counts();
    let count = |labels: &[usize], m: usize| {
        let mut c = vec![0; m];
        labels.iter().for_each(|&l| c[l] += 1);
        c
    };
    let mut min_deg = [f64::INFINITY; 3];
    let mut max_deg = [f64::NEG_INFINITY; 3];
    for e in &s.angles.deg {
        for a in 0..3 {
            min_deg[a] = min_deg[a].min(e[a]);
            max_deg[a] = max_deg[a].max(e[a]);
        }
    }
    let warnings: Vec<String> = s
        .warnings
        .iter()
        .map(|w| format!("{}: {w}", args.wav.display()))
        .collect();
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let summary = Summary {
        model: args.model,
        wav: args.wav,
        out: args.out.clone(),
        duration_s: audio.duration_s(),
        frames: s.angles.len(),
        rate_hz: s.angles.rate_hz,
        seed: args.seed,
        overlap_frames: params.overlap_frames,
        speech_stats: args.speech_stats,
        gesture_segments: s.generated.segments.len(),
        gesture_frames: count(&s.gesture_labels, mg),
        prosody_frames: count(&s.prosody_labels, mp),
        min_deg,
        max_deg,
        warnings,
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    if args.json {
        print_json(&summary)
    } else {
        eprintln!(
            "wrote {} ({} frames at {} Hz, {} gesture segments, {:.2} s)",
            args.out.display(),
            summary.frames,
            summary.rate_hz,
            summary.gesture_segments,
            summary.elapsed_s
        );
        Ok(())
    }
}
