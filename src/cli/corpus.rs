//! `headgesture corpus check | from-talking-heads | synth`: the corpus manifest, importing folders of real
//! clips, and the synthetic speaker with planted truth (see `headgesture::corpus`).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use headgesture::corpus::manifest::{CheckOptions, DEFAULT_TOLERANCE_FRAMES, check_manifest};
use headgesture::corpus::synthetic::{self, SynthParams, VoiceKind};
use headgesture::corpus::talking_heads::{
    ClipSource, TalkingHeadsOptions, incomplete_clips, manifest_from_talking_heads,
};
use headgesture::progress::Control;
use headgesture::video::Codec;

use super::{TermProgress, cancel_flag, outguard, print_json};

#[derive(Subcommand)]
pub enum CorpusCommand {
    /// Check a corpus manifest and every file it names; reports every problem at once.
    Check(CheckArgs),
    /// Build a manifest from folders laid out like ../shared/data/talking_heads.
    FromTalkingHeads(FromTalkingHeadsArgs),
    /// Generate the synthetic speaker: manifest, speech, stereo video and planted truth.
    Synth(SynthArgs),
}

#[derive(Args)]
pub struct CheckArgs {
    /// The manifest (corpus.json).
    pub manifest: PathBuf,
    /// Largest allowed disagreement between audio, video and angle lengths, in motion frames. Only
    /// for this check: `analyze`, `evaluate`, `track` and the workbench load a corpus with the
    /// default, so a manifest that passes only with a larger value is refused there.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_FRAMES, value_parser = parse_tolerance, allow_negative_numbers = true)]
    pub tolerance_frames: f64,
    /// Do not probe video files with ffprobe.
    #[arg(long)]
    pub no_probe: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum SourceArg {
    /// head_pose.csv through the talking_heads importer.
    Angles,
    /// video.mp4 as a monocular video.
    Video,
}

#[derive(Args)]
pub struct FromTalkingHeadsArgs {
    /// Folder with one sub-folder per clip (audio.wav, head_pose.csv, video.mp4).
    pub dir: PathBuf,
    /// Where to write the manifest.
    #[arg(long)]
    pub out: PathBuf,
    /// Keep only this speaker's clips (folder name before `_clip`).
    #[arg(long)]
    pub speaker: Option<String>,
    /// Put this clip in the test split (repeatable); default: each speaker's highest-numbered clip (a
    /// speaker with a single clip keeps it in train).
    #[arg(long = "test")]
    pub test: Vec<String>,
    /// Which file becomes the head-motion source.
    #[arg(long, value_enum, default_value_t = SourceArg::Angles)]
    pub source: SourceArg,
    /// Replace `--out` when it already exists (a manifest may have been edited by hand, so it is
    /// not replaced otherwise).
    #[arg(long)]
    pub force: bool,
    /// Print a JSON summary (the manifest written, its stories, the incomplete clips skipped).
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum VoiceArg {
    Male,
    Female,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum CodecArg {
    /// Lossless H.264 RGB (libx264rgb -qp 0), .mkv.
    Lossless,
    /// FFV1, .mkv.
    Ffv1,
    /// H.264 yuv420p CRF 18 (small, lossy), .mp4.
    H264,
}

#[derive(Args)]
pub struct SynthArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of stories (1 to 1000); the last is the test split.
    #[arg(long, default_value_t = 4)]
    pub stories: usize,
    /// Length of each story in seconds (5 to 3600).
    #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
    pub story_seconds: f64,
    /// Seed of everything drawn; the same seed gives byte-identical audio, angles and video.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Video size WIDTHxHEIGHT (even numbers).
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    pub size: [u32; 2],
    /// No video: the manifest's motion source is the true angles CSV. (With video, the default
    /// lossless codec takes about 145 MB per camera per 90-s story at 640x480: 1.2 GB for the default
    /// four stories; `--codec h264` is far smaller.)
    #[arg(long)]
    pub no_video: bool,
    /// The voice's pitch range.
    #[arg(long, value_enum, default_value_t = VoiceArg::Male)]
    pub voice: VoiceArg,
    #[arg(long, value_enum, default_value_t = CodecArg::Lossless)]
    pub codec: CodecArg,
    /// Number of gesture patterns G (1–5).
    #[arg(long, default_value_t = 5)]
    pub gesture_patterns: usize,
    /// Number of prosody patterns P (2–5).
    #[arg(long, default_value_t = 5)]
    pub prosody_patterns: usize,
    /// Number of joint patterns J (G to G·(P−1)).
    #[arg(long, default_value_t = 6)]
    pub joint_patterns: usize,
    /// Probability of each joint pattern's primary prosody pattern, above 0.5 and at most 1 (the rest
    /// goes to one secondary pattern): how strongly the speech predicts the gesture.
    #[arg(long, default_value_t = 0.7, allow_negative_numbers = true)]
    pub coupling: f64,
    /// Stereo baseline in metres.
    #[arg(long, default_value_t = 0.09, allow_negative_numbers = true)]
    pub baseline_m: f64,
    /// Write into `--out` even when it already holds files (they are replaced where the new speaker has
    /// a file of the same name; any others stay as they were).
    #[arg(long)]
    pub force: bool,
    /// Print a JSON summary (the folder, the planted counts, the timing).
    #[arg(long)]
    pub json: bool,
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("`{s}`: a number of frames, 0 or more")),
    }
}

fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 640x480"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("`{w}` is not a width"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("`{h}` is not a height"))?;
    Ok([w, h])
}

pub fn run(cmd: CorpusCommand) -> anyhow::Result<()> {
    match cmd {
        CorpusCommand::Check(a) => check(a),
        CorpusCommand::FromTalkingHeads(a) => from_talking_heads(a),
        CorpusCommand::Synth(a) => synth(a),
    }
}

fn check(a: CheckArgs) -> anyhow::Result<()> {
    let report = check_manifest(
        &a.manifest,
        CheckOptions {
            tolerance_frames: a.tolerance_frames,
            probe_videos: !a.no_probe,
        },
    );
    if a.json {
        print_json(&report)?;
    } else {
        for s in &report.stories {
            println!(
                "{:<24} {:<5} {:<7} audio {:>8} s  motion {:>6} frames at {} Hz",
                s.id,
                format!("{:?}", s.split).to_lowercase(),
                s.motion_kind,
                s.audio_duration_s
                    .map(|d| format!("{d:.3}"))
                    .unwrap_or("?".into()),
                s.motion_frames.map(|f| f.to_string()).unwrap_or("?".into()),
                s.motion_rate_hz
                    .map(|r| format!("{r}"))
                    .unwrap_or("?".into()),
            );
        }
        for w in &report.warnings {
            eprintln!("warning: {w}");
        }
        for p in &report.problems {
            eprintln!("problem: {p}");
        }
    }
    if !report.ok {
        bail!(
            "{}: {} problem(s) found",
            report.manifest.display(),
            report.problems.len()
        );
    }
    Ok(())
}

fn from_talking_heads(a: FromTalkingHeadsArgs) -> anyhow::Result<()> {
    let opts = TalkingHeadsOptions {
        speaker: a.speaker,
        test_ids: a.test,
        source: match a.source {
            SourceArg::Angles => ClipSource::Angles,
            SourceArg::Video => ClipSource::Video,
        },
    };
    // Only scans the folder; nothing is written before the guards.
    let manifest = manifest_from_talking_heads(&a.dir, &a.out, &opts)?;
    outguard::refuse_overwriting_any(&a.out, "--out", &clip_inputs(&a.dir))?;
    outguard::refuse_other_format(&a.out, "--out", "a manifest (JSON)", &["json"])?;
    if !a.force && a.out.exists() {
        bail!(
            "--out {} already exists: a manifest there may hold edits by hand, so it is not replaced. \
             Give another file, or --force to replace it (nothing was written)",
            a.out.display()
        );
    }
    manifest
        .save(&a.out)
        .with_context(|| format!("saving {}", a.out.display()))?;
    let report = check_manifest(&a.out, CheckOptions::default());
    let skipped: Vec<serde_json::Value> = incomplete_clips(&a.dir)
        .into_iter()
        .map(|(folder, missing)| {
            if !a.json {
                eprintln!("skipped {}: no {missing}", folder.display());
            }
            serde_json::json!({ "folder": folder, "missing": missing })
        })
        .collect();
    if a.json {
        print_json(&serde_json::json!({ "manifest": a.out, "check": report, "skipped": skipped }))?;
    } else {
        for s in &manifest.stories {
            println!("{:<24} {}", s.id, format!("{:?}", s.split).to_lowercase());
        }
        println!("wrote {}", a.out.display());
        for p in &report.problems {
            eprintln!("problem: {p}");
        }
    }
    if !report.ok {
        bail!(
            "{}: written, but {} problem(s) found",
            a.out.display(),
            report.problems.len()
        );
    }
    Ok(())
}

/// Whether `path` is a folder with an entry (what a failed `corpus synth` may have left).
fn holds_anything(path: &Path) -> bool {
    std::fs::read_dir(path)
        .map(|mut d| d.next().is_some())
        .unwrap_or(false)
}

fn clip_inputs(dir: &Path) -> Vec<(String, PathBuf)> {
    headgesture::corpus::talking_heads::clip_files(dir)
}

fn synth(a: SynthArgs) -> anyhow::Result<()> {
    // Nothing already saved is lost by accident: a folder with files (an earlier speaker, its model) is
    // written over only when asked.
    if a.out.exists() && !a.out.is_dir() {
        anyhow::bail!(
            "--out {} is a file, not a folder (nothing was written)",
            a.out.display()
        );
    }
    if !a.force
        && let Ok(entries) = std::fs::read_dir(&a.out)
    {
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        if !names.is_empty() {
            names.sort();
            let shown = names.iter().take(3).cloned().collect::<Vec<_>>().join(", ");
            anyhow::bail!(
                "--out {} already holds {} entries ({shown}{}): a new speaker would replace some of \
                 them and leave the others stale. Give a new or empty folder, or --force to write over \
                 it (nothing was written)",
                a.out.display(),
                names.len(),
                if names.len() > 3 { ", …" } else { "" }
            );
        }
    }
    let params = SynthParams {
        stories: a.stories,
        story_seconds: a.story_seconds,
        seed: a.seed,
        size: a.size,
        video: !a.no_video,
        voice: match a.voice {
            VoiceArg::Male => VoiceKind::Male,
            VoiceArg::Female => VoiceKind::Female,
        },
        codec: match a.codec {
            CodecArg::Lossless => Codec::LosslessRgb,
            CodecArg::Ffv1 => Codec::Ffv1,
            CodecArg::H264 => Codec::H264 { crf: 18 },
        },
        gesture_patterns: a.gesture_patterns,
        prosody_patterns: a.prosody_patterns,
        joint_patterns: a.joint_patterns,
        coupling: a.coupling,
        baseline_m: a.baseline_m,
    };
    // A new folder gets the speaker only once it is complete (generated beside it and renamed into
    // place), and an empty one is emptied again when the run fails or is cancelled
    // (`synthesize_new`). One that held files before (--force) is written in place and keeps everything.
    let fresh = !holds_anything(&a.out);
    let bar = TermProgress::new();
    let sink = |p| bar.report(p);
    let ctl = Control::new(&sink, cancel_flag());
    let report = if fresh {
        synthetic::synthesize_new(&a.out, &params, ctl)
            .with_context(|| format!("nothing was kept in {}", a.out.display()))
    } else {
        synthetic::synthesize(&a.out, &params, ctl).map_err(anyhow::Error::from)
    };
    bar.finish();
    let report = report?;
    if a.json {
        print_json(&report)?;
    } else {
        for s in &report.stories {
            println!(
                "{:<8} {:<5} {:>6.1} s  {:>3} events  max |angle| {:.1}/{:.1}/{:.1} deg  voiced {:.0}%",
                s.id,
                format!("{:?}", s.split).to_lowercase(),
                s.duration_s,
                s.events,
                s.max_abs_angle_deg[0],
                s.max_abs_angle_deg[1],
                s.max_abs_angle_deg[2],
                100.0 * s.voiced_fraction
            );
        }
        println!(
            "wrote {} ({:.2} s)",
            report.manifest.display(),
            report.total_s
        );
    }
    for l in &report.leftovers {
        eprintln!(
            "note: {} was left by a run into the same folder that was stopped before it finished; \
             nothing reads it (remove it with rm -r, unless another corpus synth into that folder \
             is still running)",
            l.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerances_are_finite_and_not_negative() {
        assert_eq!(parse_tolerance("2.5"), Ok(2.5));
        assert_eq!(parse_tolerance("0"), Ok(0.0));
        for bad in ["NaN", "inf", "-1", "x"] {
            assert!(parse_tolerance(bad).is_err(), "{bad}");
        }
    }
}
