//! `headgesture track`: head tracking of §2.1 from stereo video (a left/right pair or one side-by-side file,
//! with the rectified calibration) or from one monocular video, to the angle CSV.
//!
//! ```text
//! headgesture track --left L.mp4 --right R.mp4 --calib calib.json --out angles.csv [--overlay o.mp4] [--truth t.csv] [--json]
//! headgesture track --mono video.mp4 --out angles.csv
//! ```
//! Writes `angles.csv` (the shared `HeadAngles` layout plus first differences and flags) and a per-frame
//! details CSV (`<out>.frames.csv`: quality, counts, ellipse, tracked points).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args as ClapArgs, ValueEnum};
use headgesture::corpus::{Corpus, CorpusError, Story};
use headgesture::gesture::angles::HeadAngles;
use headgesture::gesture::camera::{CameraIntrinsics, StereoCalibration};
use headgesture::gesture::rigid::RigidSolver;
use headgesture::gesture::tracker_settings::TrackerSettings;
use headgesture::progress::{Control, Progress};
use headgesture::vision::evaluate::{AxisScores, score};
use headgesture::vision::{TrackInput, TrackOptions, TrackSummary, TrackerParams};

use super::{TermProgress, cancel_flag, outguard, print_json};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Solver {
    /// Closed-form SVD (default).
    Kabsch,
    /// The Appendix's Newton method on the Stiefel manifold.
    StiefelNewton,
}

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Left view of a rectified stereo pair.
    #[arg(long, requires = "right", conflicts_with_all = ["mono", "side_by_side"])]
    pub left: Option<PathBuf>,
    /// Right view of a rectified stereo pair.
    #[arg(long, requires = "left")]
    pub right: Option<PathBuf>,
    /// One file with the left view in the left half and the right view in the right half.
    #[arg(long = "side-by-side", conflicts_with = "mono")]
    pub side_by_side: Option<PathBuf>,
    /// A monocular video (generic head shape + solvePnPRansac).
    #[arg(long)]
    pub mono: Option<PathBuf>,
    /// Stereo calibration JSON: focal_px, cx, cy, baseline_m, width, height; or the manifest's form,
    /// focal_px, principal_point_px [cx, cy], baseline_m, image_size [width, height].
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Output angle CSV (required unless --corpus).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Track every video story of a corpus manifest into `tracked/<story>.csv` next to it, where
    /// `analyze` and `evaluate` read them (the calibration and intrinsics come from the manifest; true
    /// angles of synthetic stories are scored).
    #[arg(long, conflicts_with_all = ["left", "right", "side_by_side", "mono", "calib", "out", "overlay", "truth", "frames_csv"])]
    pub corpus: Option<PathBuf>,
    /// With --corpus: only these stories (repeatable).
    #[arg(long, requires = "corpus")]
    pub story: Vec<String>,
    /// With --corpus: track again even when the tracked angles are newer than the video.
    #[arg(long, requires = "corpus")]
    pub force: bool,
    /// Per-frame details CSV (default: the output path with `.frames.csv`).
    #[arg(long)]
    pub frames_csv: Option<PathBuf>,
    /// Overlay video with the tracked points and ellipse (needs ffmpeg).
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// True angles (HeadAngles CSV) to score against: mean absolute error per axis.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Haar cascade XML (default: Debian's haarcascade_frontalface_default.xml).
    #[arg(long)]
    pub cascade: Option<PathBuf>,
    /// Initial face rectangle x,y,w,h when the cascade finds no face.
    #[arg(long, value_delimiter = ',')]
    pub face_rect: Option<Vec<i32>>,
    /// Skin samples: a rectangle x,y,w,h of the first frame to learn the skin colour from.
    #[arg(long, value_delimiter = ',')]
    pub skin_rect: Option<Vec<i32>>,
    /// Monocular focal length in pixels (default: the larger image side).
    #[arg(long, allow_negative_numbers = true)]
    pub focal_px: Option<f64>,
    /// Monocular head ellipsoid: depth semi-axis over the half width.
    #[arg(long, default_value_t = TrackerSettings::default().head_depth_ratio, allow_negative_numbers = true)]
    pub head_depth_ratio: f64,
    /// Rigid-motion solver.
    #[arg(long, value_enum, default_value = "kabsch")]
    pub solver: Solver,
    /// Gaps up to this many frames are interpolated.
    #[arg(long, default_value_t = TrackerSettings::default().max_gap_frames)]
    pub max_gap: usize,
    /// Skip the Kalman smoothing.
    #[arg(long)]
    pub no_smooth: bool,
    /// Kalman model noise on the angles (deg/frame).
    #[arg(long, default_value_t = TrackerSettings::default().kalman_angle_noise_deg, allow_negative_numbers = true)]
    pub kalman_angle_noise: f64,
    /// Kalman model noise on the first differences (deg/frame).
    #[arg(long, default_value_t = TrackerSettings::default().kalman_rate_noise_deg, allow_negative_numbers = true)]
    pub kalman_rate_noise: f64,
    /// Kalman measurement noise (deg).
    #[arg(long, default_value_t = TrackerSettings::default().kalman_measurement_noise_deg, allow_negative_numbers = true)]
    pub kalman_measurement_noise: f64,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Report {
    input: TrackInput,
    out: PathBuf,
    frames_csv: PathBuf,
    overlay: Option<PathBuf>,
    #[serde(flatten)]
    summary: TrackSummary,
    truth: Option<TruthReport>,
}

#[derive(serde::Serialize)]
struct CorpusReport {
    corpus: PathBuf,
    stories: Vec<CorpusStoryReport>,
}

#[derive(serde::Serialize)]
struct CorpusStoryReport {
    id: String,
    /// `tracked`, or `up_to_date` (skipped: the tracked angles are newer than the video).
    status: &'static str,
    out: PathBuf,
    #[serde(skip_serializing_if = "Option::is_none")]
    summary: Option<TrackSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    truth: Option<TruthReport>,
}

#[derive(serde::Serialize)]
struct TruthReport {
    path: PathBuf,
    /// Per-axis scores; `mean_abs_error_deg` is the goal's number.
    #[serde(flatten)]
    scores: AxisScores,
}

/// `x,y,w,h` as four integers.
fn rect_arg(name: &str, v: &Option<Vec<i32>>) -> anyhow::Result<Option<[i32; 4]>> {
    match v.as_deref() {
        None => Ok(None),
        Some([x, y, w, h]) => Ok(Some([*x, *y, *w, *h])),
        Some(other) => anyhow::bail!(
            "{name} takes x,y,w,h (four integers), got {} values",
            other.len()
        ),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(corpus) = &args.corpus {
        return run_corpus(&args, corpus);
    }
    let Some(out_path) = args.out.clone() else {
        anyhow::bail!("give --out angles.csv (or --corpus corpus.json to track a corpus's videos)");
    };
    let input = match (&args.left, &args.right, &args.side_by_side, &args.mono) {
        (Some(l), Some(r), None, None) => TrackInput::Stereo {
            left: l.clone(),
            right: r.clone(),
        },
        (None, None, Some(s), None) => TrackInput::SideBySide(s.clone()),
        (None, None, None, Some(m)) => TrackInput::Mono(m.clone()),
        _ => anyhow::bail!(
            "give one input: --left L --right R, --side-by-side FILE, or --mono VIDEO"
        ),
    };
    let frames_csv = args
        .frames_csv
        .clone()
        .unwrap_or_else(|| headgesture::corpus::manifest::details_csv_path(&out_path));
    let inputs: Vec<(&str, &Path)> = [
        ("--left", &args.left),
        ("--right", &args.right),
        ("--side-by-side", &args.side_by_side),
        ("--mono", &args.mono),
        ("--calib", &args.calib),
        ("--truth", &args.truth),
        ("--cascade", &args.cascade),
    ]
    .into_iter()
    .filter_map(|(label, p)| p.as_deref().map(|p| (label, p)))
    .collect();
    outguard::refuse_overwriting(&out_path, "--out", &inputs)?;
    outguard::refuse_overwriting(&frames_csv, "--frames-csv", &inputs)?;
    let mut outputs: Vec<(&str, &Path)> = vec![("--out", &out_path), ("--frames-csv", &frames_csv)];
    if let Some(overlay) = &args.overlay {
        outguard::refuse_overwriting(overlay, "--overlay", &inputs)?;
        outputs.push(("--overlay", overlay));
    }
    outguard::refuse_same_outputs(&outputs)?;
    outguard::refuse_other_format(&out_path, "--out", "an angle CSV", &["csv"])?;
    outguard::refuse_other_format(&frames_csv, "--frames-csv", "a CSV", &["csv"])?;
    if let Some(overlay) = &args.overlay {
        outguard::refuse_other_format(
            overlay,
            "--overlay",
            "a video",
            headgesture::video::WRITTEN_EXTENSIONS,
        )?;
    }
    let calibration = match (&args.calib, input.is_stereo()) {
        (Some(c), _) => Some(StereoCalibration::load(c)?),
        (None, true) => anyhow::bail!("stereo tracking needs --calib calib.json"),
        (None, false) => None,
    };
    let mut params = tracker_params(&args)?;
    if let Some(f) = args.focal_px {
        // NaN principal point: the image centre, set on the first frame.
        params.intrinsics = Some(CameraIntrinsics {
            focal_px: f,
            cx: f64::NAN,
            cy: f64::NAN,
        });
    }
    // Before any video is opened: a bad option is named at once.
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("{e} (from the command-line options)"))?;
    let truth = match &args.truth {
        Some(p) => Some(HeadAngles::read_csv(p)?),
        None => None,
    };
    let opts = TrackOptions {
        params,
        calibration,
        ..TrackOptions::default()
    };
    let out = track_to_files(
        &input,
        &opts,
        &out_path,
        &frames_csv,
        args.overlay.as_deref(),
    )?;
    let truth_report = truth.map(|t| {
        let s = score(&out.angles, &t, out.summary.reference_frame);
        TruthReport {
            path: args.truth.clone().unwrap_or_default(),
            scores: s,
        }
    });
    let report = Report {
        input,
        out: out_path,
        frames_csv,
        overlay: args.overlay.clone(),
        summary: out.summary.clone(),
        truth: truth_report,
    };
    if args.json {
        print_json(&report)?;
    } else {
        print_summary(&report.summary, &report.out, report.truth.as_ref());
    }
    Ok(())
}

fn print_summary(s: &TrackSummary, out: &Path, truth: Option<&TruthReport>) {
    eprintln!(
        "tracked {} frames ({} lost, {} interpolated, {} incremental, {} re-initialisations) at {:.1} frames/s; wrote {}",
        s.frames,
        s.lost_frames,
        s.interpolated_frames,
        s.incremental_frames,
        s.reinitialisations,
        s.fps,
        out.display()
    );
    if let Some(t) = truth {
        eprintln!(
            "mean absolute error vs {}: theta {:.2}°, phi {:.2}°, psi {:.2}°",
            t.path.display(),
            t.scores.mean_abs_error_deg[0],
            t.scores.mean_abs_error_deg[1],
            t.scores.mean_abs_error_deg[2]
        );
    }
}

/// `track --corpus`: every video story (or the chosen ones) into `tracked/<id>.csv`.
fn run_corpus(args: &Args, manifest: &Path) -> anyhow::Result<()> {
    let corpus = Corpus::load(manifest)?;
    for id in &args.story {
        if !corpus.manifest.stories.iter().any(|s| &s.id == id) {
            anyhow::bail!("{}: no story `{id}`", manifest.display());
        }
    }
    // The tracked files are outputs here; every other file of the corpus (and the cascade) is an input.
    let mut inputs = outguard::corpus_inputs(&corpus, "--corpus", false);
    if let Some(c) = &args.cascade {
        inputs.push(("--cascade".to_owned(), c.clone()));
    }
    for story in &corpus.manifest.stories {
        if (!args.story.is_empty() && !args.story.contains(&story.id))
            || corpus.video_paths(story).is_empty()
        {
            continue;
        }
        let what = format!("story `{}`'s tracked file", story.id);
        outguard::refuse_overwriting_any(&corpus.tracked_angles_path(story), &what, &inputs)?;
        outguard::refuse_overwriting_any(&corpus.tracked_details_path(story), &what, &inputs)?;
        outguard::refuse_overwriting_any(&corpus.tracking_record_path(story), &what, &inputs)?;
    }
    let params = tracker_params(args)?;
    let mut stories = Vec::new();
    for story in &corpus.manifest.stories {
        if !args.story.is_empty() && !args.story.contains(&story.id) {
            continue;
        }
        let Some(video) = corpus.video_paths(story).into_iter().next() else {
            continue; // an angles file: nothing to track
        };
        let out_path = corpus.tracked_angles_path(story);
        if !args.force {
            match up_to_date(&corpus, story, &params) {
                Ok(how) => {
                    eprintln!(
                        "{}: {} is up to date{how} (--force tracks again)",
                        story.id,
                        out_path.display()
                    );
                    stories.push(CorpusStoryReport {
                        id: story.id.clone(),
                        status: "up_to_date",
                        out: out_path,
                        summary: None,
                        truth: None,
                    });
                    continue;
                }
                Err(Some(why)) => eprintln!("{why}"),
                Err(None) => {}
            }
        }
        eprintln!("{}: tracking {}", story.id, video.display());
        let out = with_progress(|ctl| {
            headgesture::vision::corpus::track_story(&corpus, story, params.clone(), ctl)
        })
        .with_context(|| format!("story `{}`: tracking {}", story.id, video.display()))?
        .with_context(|| format!("story `{}` has no video", story.id))?;
        print_warnings(&out);
        let truth_path = corpus
            .truth_dir(story)
            .map(|d| d.join("angles.csv"))
            .filter(|p| p.is_file());
        let truth = match truth_path {
            Some(p) => {
                let t = HeadAngles::read_csv(&p)?;
                Some(TruthReport {
                    scores: score(&out.angles, &t, out.summary.reference_frame),
                    path: p,
                })
            }
            None => None,
        };
        if !args.json {
            print_summary(&out.summary, &out_path, truth.as_ref());
        }
        stories.push(CorpusStoryReport {
            id: story.id.clone(),
            status: "tracked",
            out: out_path,
            summary: Some(out.summary.clone()),
            truth,
        });
    }
    if stories.is_empty() {
        eprintln!(
            "{}: no video stories to track (every story's motion source is an angles file)",
            manifest.display()
        );
    }
    if args.json {
        print_json(&CorpusReport {
            corpus: manifest.to_path_buf(),
            stories,
        })?;
    }
    Ok(())
}

/// Whether a video story's tracked angles can be kept: `Ok` (with a note for angles tracked before
/// records were kept, whose settings are unknown) when the corpus reads them and their record names
/// this source and these tracker parameters; else `Err` with the reason to track again (a sentence
/// naming the story), if there is one worth printing (none for a story never tracked).
fn up_to_date(
    corpus: &Corpus,
    story: &Story,
    params: &TrackerParams,
) -> Result<&'static str, Option<String>> {
    match corpus.load_angles(story) {
        Ok(_) => {}
        Err(CorpusError::NotTracked { .. }) => return Err(None),
        Err(e) => return Err(Some(e.to_string())),
    }
    let fresh = headgesture::vision::corpus::tracking_record(story, params)
        .map_err(|e| Some(format!("story `{}`: {e}", story.id)))?;
    match corpus.tracking_record(story) {
        Ok(None) => Ok(" (tracked by an older version, which kept no record of its settings)"),
        Ok(Some(r)) if r.same_source(&story.motion) && r.tracker == fresh.tracker => Ok(""),
        Ok(Some(_)) => Err(Some(format!(
            "story `{}`: {} was tracked with other tracker settings than these",
            story.id,
            corpus.tracked_angles_path(story).display()
        ))),
        Err(e) => Err(Some(e.to_string())),
    }
}

/// The tracker parameters from the command line.
fn tracker_params(args: &Args) -> anyhow::Result<TrackerParams> {
    let settings = TrackerSettings {
        solver: match args.solver {
            Solver::Kabsch => RigidSolver::Kabsch,
            Solver::StiefelNewton => RigidSolver::StiefelNewton,
        },
        max_gap_frames: args.max_gap,
        smooth: !args.no_smooth,
        kalman_angle_noise_deg: args.kalman_angle_noise,
        kalman_rate_noise_deg: args.kalman_rate_noise,
        kalman_measurement_noise_deg: args.kalman_measurement_noise,
        head_depth_ratio: args.head_depth_ratio,
        face_rect: rect_arg("--face-rect", &args.face_rect)?,
        skin_rect: rect_arg("--skin-rect", &args.skin_rect)?,
        cascade: args.cascade.clone(),
    };
    Ok(TrackerParams::with_settings(&settings))
}

/// Runs `work` with a progress bar on stderr (when it is a terminal) and Ctrl-C as the cancel flag.
fn with_progress<T>(work: impl FnOnce(Control<'_>) -> T) -> T {
    let bar = TermProgress::new();
    let sink = |p: Progress| bar.report(p);
    let out = work(Control::new(&sink, cancel_flag()));
    bar.finish();
    out
}

fn print_warnings(out: &headgesture::vision::TrackOutput) {
    for w in &out.summary.warnings {
        eprintln!("warning: {w}");
    }
}

/// Tracks `input` into the angle CSV `out` and the per-frame details CSV (see
/// [`headgesture::vision::corpus::track_to_files`]), with a progress bar and Ctrl-C.
fn track_to_files(
    input: &TrackInput,
    opts: &TrackOptions,
    out_path: &Path,
    frames_csv: &Path,
    overlay_path: Option<&Path>,
) -> anyhow::Result<headgesture::vision::TrackOutput> {
    let out = with_progress(|ctl| {
        headgesture::vision::corpus::track_to_files(
            input,
            opts,
            out_path,
            frames_csv,
            overlay_path,
            ctl,
        )
    })
    .with_context(|| format!("tracking {}", input.main_path().display()))?;
    print_warnings(&out);
    Ok(out)
}
