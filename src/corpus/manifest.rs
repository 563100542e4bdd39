//! The corpus manifest `corpus.json`: one speaker's stories, each with a split, an audio WAV and one source
//! of head motion (a rectified stereo pair with its calibration — the paper's setup, §2.1.1 and §5.1 — a
//! single video, or head angles measured elsewhere). Paths are relative to the manifest's folder.
//!
//! [`check_manifest`] never stops at the first problem: it parses each story on its own and reports every
//! problem it finds (missing or unreadable files, wrong rates, lengths that disagree by more than the
//! tolerance, bad calibrations, duplicate ids), each naming the story and the file. [`Corpus::load`] is the
//! same check, returning the usable corpus only when there is no problem.
//!
//! ```json
//! { "format_version": 1, "speaker": "synthetic",
//!   "stories": [
//!     { "id": "story1", "split": "train", "audio": "story1/audio.wav",
//!       "motion": { "kind": "stereo", "left": "story1/left.mkv", "right": "story1/right.mkv",
//!                   "rate_hz": 30,
//!                   "calibration": { "focal_px": 800, "principal_point_px": [319.5, 239.5],
//!                                    "baseline_m": 0.09, "image_size": [640, 480] } } },
//!     { "id": "clip2", "split": "test", "audio": "clip2/audio.wav",
//!       "motion": { "kind": "angles", "path": "clip2/head_pose.csv", "format": "talking_heads" } },
//!     { "id": "mono", "split": "train", "audio": "mono.wav",
//!       "motion": { "kind": "video", "path": "mono.mp4" } } ] }
//! ```

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::audio::{self, Audio};
use crate::corpus::import::{self, AngleFormat, ImportError, ImportedAngles};
use crate::corpus::probe::{self, VideoInfo};
use crate::fsutil::{self, FileError};
use crate::gesture::angles::{MAX_RATE_HZ, MIN_RATE_HZ, rate_is_valid};

/// The manifest layout version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// Default tolerance between audio, video and angle lengths, in motion frames.
pub const DEFAULT_TOLERANCE_FRAMES: f64 = 2.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Test,
}

/// Calibration of a rectified stereo rig: identical pinhole cameras, the right one `baseline_m` along +x of
/// the left one. Pixel centres at integer coordinates (OpenCV).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoCalibration {
    pub focal_px: f64,
    pub principal_point_px: [f64; 2],
    pub baseline_m: f64,
    /// `[width, height]` in pixels.
    pub image_size: [u32; 2],
}

impl StereoCalibration {
    /// The tracker's form of this calibration.
    pub fn to_camera(&self) -> crate::gesture::camera::StereoCalibration {
        crate::gesture::camera::StereoCalibration {
            focal_px: self.focal_px,
            cx: self.principal_point_px[0],
            cy: self.principal_point_px[1],
            baseline_m: self.baseline_m,
            width: self.image_size[0],
            height: self.image_size[1],
        }
    }
}

/// Pinhole intrinsics of a single camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub focal_px: f64,
    pub principal_point_px: [f64; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_size: Option<[u32; 2]>,
}

/// Where a story's head motion comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Motion {
    /// A rectified stereo pair (the paper's recording setup).
    Stereo {
        left: String,
        right: String,
        calibration: StereoCalibration,
        /// Expected frame rate; checked against the files when given.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_hz: Option<f64>,
    },
    /// A single (monocular) video.
    Video {
        path: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        intrinsics: Option<Intrinsics>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_hz: Option<f64>,
    },
    /// Head angles measured elsewhere, converted by the importer of `format`.
    Angles {
        path: String,
        format: AngleFormat,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_hz: Option<f64>,
    },
}

impl Motion {
    pub fn kind(&self) -> &'static str {
        match self {
            Motion::Stereo { .. } => "stereo",
            Motion::Video { .. } => "video",
            Motion::Angles { .. } => "angles",
        }
    }

    fn declared_rate_hz(&self) -> Option<f64> {
        match self {
            Motion::Stereo { rate_hz, .. }
            | Motion::Video { rate_hz, .. }
            | Motion::Angles { rate_hz, .. } => *rate_hz,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Story {
    pub id: String,
    pub split: Split,
    /// The speech WAV.
    pub audio: String,
    pub motion: Motion,
    /// Folder with ground truth (the synthetic speaker's `truth/<story>`), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<String>,
}

impl Story {
    /// The recordings the story reads, as the manifest spells them, each with what it is: the speech
    /// (`"audio"`), then the motion source (`"video"`, one or two, or `"angles"`).
    pub fn data_files(&self) -> Vec<(&'static str, &str)> {
        let mut v = vec![("audio", self.audio.as_str())];
        match &self.motion {
            Motion::Stereo { left, right, .. } => {
                v.extend([("video", left.as_str()), ("video", right.as_str())]);
            }
            Motion::Video { path, .. } => v.push(("video", path.as_str())),
            Motion::Angles { path, .. } => v.push(("angles", path.as_str())),
        }
        v
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format_version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speaker: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    pub stories: Vec<Story>,
}

impl Manifest {
    pub fn new(speaker: Option<String>, stories: Vec<Story>) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            speaker,
            description: None,
            stories,
        }
    }

    /// Saves as pretty JSON, atomically.
    /// Saves a new manifest where no file is yet: "New corpus" never writes an empty manifest over an
    /// existing corpus (or any other file).
    pub fn create(&self, path: &Path) -> Result<(), FileError> {
        if std::fs::symlink_metadata(path).is_ok() {
            return Err(FileError::new(
                "creating the corpus",
                path,
                std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "a file is already there (open it as the corpus, or choose a new name)",
                ),
            ));
        }
        self.save(path)
    }

    pub fn save(&self, path: &Path) -> Result<(), FileError> {
        let mut text = serde_json::to_string_pretty(self)
            .map_err(|e| FileError::new("encoding", path, std::io::Error::other(e)))?;
        text.push('\n');
        fsutil::atomic_write(path, text.as_bytes())
    }
}

/// The class of a manifest problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProblemKind {
    /// The manifest itself cannot be read.
    ManifestFile,
    /// Not JSON.
    BadJson,
    /// `format_version` missing or not one this build knows.
    FormatVersion,
    /// A field is missing, misspelt or of the wrong type.
    BadField,
    MissingFile,
    UnreadableFile,
    WrongRate,
    LengthMismatch,
    BadCalibration,
    DuplicateId,
    /// Not an error (warnings only): e.g. no test story, videos not probed.
    Notice,
}

/// One problem, naming the story and the file it concerns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Problem {
    pub kind: ProblemKind,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub story: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    pub message: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(s) = &self.story {
            write!(f, "story `{s}`: ")?;
        }
        if let Some(p) = &self.file {
            write!(f, "{}: ", p.display())?;
        }
        f.write_str(&self.message)
    }
}

/// What was measured for one story.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StorySummary {
    pub id: String,
    pub split: Split,
    pub motion_kind: &'static str,
    /// For angle sources: the importer and which source column becomes which paper angle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_format: Option<AngleFormat>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axes: Option<&'static str>,
    pub audio_rate_hz: Option<u32>,
    pub audio_duration_s: Option<f64>,
    pub motion_rate_hz: Option<f64>,
    pub motion_frames: Option<usize>,
    pub motion_duration_s: Option<f64>,
}

/// The result of checking a manifest: every problem found, plus warnings and what was measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    pub manifest: PathBuf,
    pub ok: bool,
    pub stories: Vec<StorySummary>,
    pub problems: Vec<Problem>,
    pub warnings: Vec<Problem>,
}

impl std::fmt::Display for CheckReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} problem(s)",
            self.manifest.display(),
            self.problems.len()
        )?;
        for p in &self.problems {
            write!(f, "\n  - {p}")?;
        }
        Ok(())
    }
}

/// Options of [`check_manifest`].
#[derive(Debug, Clone, Copy)]
pub struct CheckOptions {
    /// Largest allowed disagreement between audio, video and angle lengths, in motion frames.
    pub tolerance_frames: f64,
    /// Probe video files with `ffprobe` (when installed) for rate, size and frame count.
    pub probe_videos: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            tolerance_frames: DEFAULT_TOLERANCE_FRAMES,
            probe_videos: true,
        }
    }
}

/// A checked corpus: the manifest plus its folder, for resolving paths.
#[derive(Debug, Clone)]
pub struct Corpus {
    pub path: PathBuf,
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub report: CheckReport,
}

#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    #[error("{0}")]
    Invalid(Box<CheckReport>),
    #[error(
        "story `{story}` has no angles yet (its motion source is {}): run \
         `headgesture track --corpus {}` to track it into {}",
        if *kind == "stereo" { "a stereo video pair" } else { "a video" },
        manifest.display(),
        tracked.display()
    )]
    NotTracked {
        story: String,
        kind: &'static str,
        manifest: PathBuf,
        tracked: PathBuf,
    },
    #[error(
        "story `{story}`: the tracked angles {} are older than the video {}; track again with \
         `headgesture track --corpus {} --force`",
        tracked.display(),
        video.display(),
        manifest.display()
    )]
    StaleTracking {
        story: String,
        tracked: PathBuf,
        video: PathBuf,
        manifest: PathBuf,
    },
    #[error(
        "story `{story}`: the tracked angles {} were tracked from another entry of the manifest (its \
         videos or calibration have changed since, {}); track it again (`headgesture track --corpus \
         {}`, or \"Track this story\" in the workbench)",
        tracked.display(),
        record.display(),
        manifest.display()
    )]
    TrackedFromOtherEntry {
        story: String,
        tracked: PathBuf,
        record: PathBuf,
        manifest: PathBuf,
    },
    #[error(
        "story `{story}`: {} (the record of how its angles were tracked) cannot be read: {reason}; \
         track it again (`headgesture track --corpus {}`, or \"Track this story\" in the workbench)",
        record.display(),
        manifest.display()
    )]
    TrackingRecord {
        story: String,
        record: PathBuf,
        manifest: PathBuf,
        reason: String,
    },
    #[error(transparent)]
    Import(#[from] ImportError),
    #[error(transparent)]
    Audio(#[from] audio::AudioError),
}

impl Corpus {
    /// Loads and checks a manifest; fails with the full list of problems when there is any.
    pub fn load(path: &Path) -> Result<Self, CorpusError> {
        Self::load_with(path, CheckOptions::default())
    }

    pub fn load_with(path: &Path, opts: CheckOptions) -> Result<Self, CorpusError> {
        let (report, manifest) = check_inner(path, opts);
        match manifest {
            Some(manifest) if report.ok => Ok(Self {
                path: path.to_path_buf(),
                dir: manifest_dir(path),
                manifest,
                report,
            }),
            _ => Err(CorpusError::Invalid(Box::new(report))),
        }
    }

    /// A path from the manifest, resolved against the manifest's folder.
    pub fn resolve(&self, rel: &str) -> PathBuf {
        self.dir.join(rel)
    }

    /// The story's ground-truth folder (synthetic corpora), resolved.
    pub fn truth_dir(&self, story: &Story) -> Option<PathBuf> {
        story.truth.as_ref().map(|t| self.resolve(t))
    }

    pub fn stories(&self, split: Split) -> impl Iterator<Item = &Story> {
        self.manifest
            .stories
            .iter()
            .filter(move |s| s.split == split)
    }

    pub fn load_audio(&self, story: &Story) -> Result<Audio, CorpusError> {
        Ok(audio::load_wav(&self.resolve(&story.audio))?)
    }

    /// Where the tracked angles of a video story are kept: `tracked/<story id>.csv` next to the manifest
    /// (written by `headgesture track --corpus`, in the [`HeadAngles`](crate::gesture::angles::HeadAngles)
    /// layout).
    pub fn tracked_angles_path(&self, story: &Story) -> PathBuf {
        self.dir.join(TRACKED_DIR).join(format!("{}.csv", story.id))
    }

    /// The tracker's per-frame details beside them: `tracked/<story id>.frames.csv`.
    pub fn tracked_details_path(&self, story: &Story) -> PathBuf {
        details_csv_path(&self.tracked_angles_path(story))
    }

    /// The record of how they were tracked ([`TrackingRecord`]): `tracked/<story id>.tracking.json`.
    pub fn tracking_record_path(&self, story: &Story) -> PathBuf {
        tracking_record_path(&self.tracked_angles_path(story))
    }

    /// The story's [`TrackingRecord`], or None when there is none (angles tracked by a version that
    /// kept no record, or not tracked at all).
    pub fn tracking_record(&self, story: &Story) -> Result<Option<TrackingRecord>, CorpusError> {
        let path = self.tracking_record_path(story);
        let err = |reason: String| CorpusError::TrackingRecord {
            story: story.id.clone(),
            record: path.clone(),
            manifest: self.path.clone(),
            reason,
        };
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(err(e.to_string())),
        };
        let record: TrackingRecord = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        if record.format_version > TRACKING_RECORD_VERSION {
            return Err(err(format!(
                "format_version {} is newer than this build's {TRACKING_RECORD_VERSION}",
                record.format_version
            )));
        }
        Ok(Some(record))
    }

    /// Every file the corpus reads, each with what it is (`story `id` audio`, `… video`, `… angles`,
    /// `… tracked angles`, `… tracking details`, `… tracking record`, `… truth`), the manifest first
    /// (labelled `manifest`): per story the speech, the motion source, the tracked angles, their
    /// details and record of a video story (with `tracked`), and the files of its truth folder. What a command that writes files must never
    /// write over.
    pub fn input_files(&self, tracked: bool) -> Vec<(String, PathBuf)> {
        manifest_input_files(&self.path, &self.manifest, tracked)
    }

    /// The video files of a story whose motion source is video (empty for an angles file).
    pub fn video_paths(&self, story: &Story) -> Vec<PathBuf> {
        story
            .data_files()
            .into_iter()
            .filter(|(what, _)| *what == "video")
            .map(|(_, rel)| self.resolve(rel))
            .collect()
    }

    /// The story's head angles in the paper's convention: the angles file through its importer, or, for a
    /// video story, the angles tracked from it ([`Self::tracked_angles_path`]), which must be at least as
    /// new as the video and, when their [`TrackingRecord`] says what they were tracked from, tracked
    /// from the story's entry as the manifest has it now.
    pub fn load_angles(&self, story: &Story) -> Result<ImportedAngles, CorpusError> {
        match &story.motion {
            Motion::Angles { path, format, .. } => {
                Ok(import::import_angles(&self.resolve(path), *format)?)
            }
            other => {
                let tracked = self.tracked_angles_path(story);
                let Ok(meta) = std::fs::metadata(&tracked) else {
                    return Err(CorpusError::NotTracked {
                        story: story.id.clone(),
                        kind: other.kind(),
                        manifest: self.path.clone(),
                        tracked,
                    });
                };
                let tracked_time = meta.modified().ok();
                for video in self.video_paths(story) {
                    let video_time = std::fs::metadata(&video).and_then(|m| m.modified()).ok();
                    if let (Some(t), Some(v)) = (tracked_time, video_time)
                        && t < v
                    {
                        return Err(CorpusError::StaleTracking {
                            story: story.id.clone(),
                            tracked,
                            video,
                            manifest: self.path.clone(),
                        });
                    }
                }
                if let Some(record) = self.tracking_record(story)?
                    && !record.same_source(&story.motion)
                {
                    return Err(CorpusError::TrackedFromOtherEntry {
                        story: story.id.clone(),
                        tracked,
                        record: self.tracking_record_path(story),
                        manifest: self.path.clone(),
                    });
                }
                Ok(import::import_angles(&tracked, AngleFormat::HeadGesture)?)
            }
        }
    }
}

/// The tracker's per-frame details CSV written beside an angle CSV: `<stem>.frames.csv`.
pub fn details_csv_path(angles_csv: &Path) -> PathBuf {
    beside(angles_csv, "frames.csv")
}

/// The record of a tracking written beside its angle CSV: `<stem>.tracking.json`.
pub fn tracking_record_path(angles_csv: &Path) -> PathBuf {
    beside(angles_csv, "tracking.json")
}

/// `<stem>.<suffix>` in the folder of the angle CSV `angles_csv`.
fn beside(angles_csv: &Path, suffix: &str) -> PathBuf {
    let stem = angles_csv
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "angles".into());
    angles_csv.with_file_name(format!("{stem}.{suffix}"))
}

/// Version of [`TrackingRecord`] files.
pub const TRACKING_RECORD_VERSION: u32 = 1;

/// How a video story's angles in `tracked/` were made, written beside them by the tracker
/// (`tracked/<story id>.tracking.json`): the story's manifest entry then (videos, calibration or
/// intrinsics, rate) and the tracker's parameters. The corpus refuses angles tracked from another
/// source ([`Corpus::load_angles`], [`Self::same_source`]), and `track --corpus` tracks again when
/// the source or the parameters differ. Angles tracked before records were kept have none, and are
/// taken as they are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingRecord {
    pub format_version: u32,
    pub motion: Motion,
    /// The tracker's parameters, as the tracker serialises them (the vision module's type, kept as
    /// JSON so that the corpus needs no tracker).
    pub tracker: serde_json::Value,
}

impl TrackingRecord {
    /// Whether the angles were tracked from `motion` (the story's entry now): the same videos and
    /// calibration or intrinsics. A declared `rate_hz`, which tracking does not use (the videos' own
    /// rate does), may differ.
    pub fn same_source(&self, motion: &Motion) -> bool {
        let source = |m: &Motion| {
            let mut m = m.clone();
            match &mut m {
                Motion::Stereo { rate_hz, .. }
                | Motion::Video { rate_hz, .. }
                | Motion::Angles { rate_hz, .. } => *rate_hz = None,
            }
            m
        };
        source(&self.motion) == source(motion)
    }
}

/// The folder, next to the manifest, that holds the tracked angles of video stories.
pub const TRACKED_DIR: &str = "tracked";

fn manifest_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks a manifest file and everything it names; reports every problem at once.
pub fn check_manifest(path: &Path, opts: CheckOptions) -> CheckReport {
    check_inner(path, opts).0
}

struct Checker {
    problems: Vec<Problem>,
    warnings: Vec<Problem>,
}

impl Checker {
    fn problem(
        &mut self,
        kind: ProblemKind,
        story: Option<&str>,
        file: Option<&Path>,
        msg: String,
    ) {
        self.problems.push(Problem {
            kind,
            story: story.map(str::to_owned),
            file: file.map(Path::to_path_buf),
            message: msg,
        });
    }

    fn warn(&mut self, story: Option<&str>, file: Option<&Path>, msg: String) {
        self.warnings.push(Problem {
            kind: ProblemKind::Notice,
            story: story.map(str::to_owned),
            file: file.map(Path::to_path_buf),
            message: msg,
        });
    }
}

fn check_inner(path: &Path, opts: CheckOptions) -> (CheckReport, Option<Manifest>) {
    let mut c = Checker {
        problems: Vec::new(),
        warnings: Vec::new(),
    };
    let mut summaries = Vec::new();
    let manifest = parse_manifest(path, &mut c);
    if let Some(m) = &manifest {
        let dir = manifest_dir(path);
        let probe_ok = opts.probe_videos && probe::ffprobe_available();
        let has_video = m
            .stories
            .iter()
            .any(|s| !matches!(s.motion, Motion::Angles { .. }));
        if has_video && !probe_ok {
            c.warn(
                None,
                None,
                "video files were not probed (ffprobe not installed or probing disabled): their rates, \
                 sizes and lengths are unchecked"
                    .into(),
            );
        }
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (i, s) in m.stories.iter().enumerate() {
            if s.id.trim().is_empty() {
                c.problem(
                    ProblemKind::BadField,
                    None,
                    Some(path),
                    format!("story {} has an empty id", i + 1),
                );
            } else if let Some(why) = id_is_not_a_file_name(&s.id) {
                // The id names files: `tracked/<id>.csv`, the workbench's `exports/<id>.TextGrid`.
                c.problem(
                    ProblemKind::BadField,
                    Some(&s.id),
                    Some(path),
                    format!(
                        "story {}: the id {:?} {why}; an id names files such as tracked/<id>.csv, so \
                         it must be a plain file name",
                        i + 1,
                        s.id
                    ),
                );
            }
            if let Some(first) = seen.insert(s.id.as_str(), i) {
                c.problem(
                    ProblemKind::DuplicateId,
                    Some(&s.id),
                    Some(path),
                    format!("stories {} and {} share this id", first + 1, i + 1),
                );
            }
            summaries.push(check_story(&dir, s, opts, probe_ok, &mut c));
        }
        shared_files(&dir, m, &mut c);
        for (split, name) in [(Split::Train, "train"), (Split::Test, "test")] {
            if !m.stories.is_empty() && !m.stories.iter().any(|s| s.split == split) {
                c.warn(None, Some(path), format!("no story is in the {name} split"));
            }
        }
    }
    let report = CheckReport {
        manifest: path.to_path_buf(),
        ok: c.problems.is_empty(),
        stories: summaries,
        problems: c.problems,
        warnings: c.warnings,
    };
    (report, manifest)
}

/// Warns when two stories read the same speech or motion file (however the paths are spelt): a test story
/// that shares a training story's data makes the Table 1 evaluation measure memory, not synthesis, and
/// two training stories sharing one count it twice.
fn shared_files(dir: &Path, m: &Manifest, c: &mut Checker) {
    let mut first: HashMap<PathBuf, (&Story, &'static str)> = HashMap::new();
    for s in &m.stories {
        for (what, rel) in s.data_files() {
            let Ok(real) = std::fs::canonicalize(dir.join(rel)) else {
                continue; // a missing file is reported by the story's own check
            };
            match first.get(&real) {
                Some((other, _)) if other.id == s.id => {}
                Some((other, other_what)) => {
                    let leak = if other.split != s.split {
                        format!(
                            " — a {} story sharing a {} story's data: the evaluation would score \
                             what the model was trained on",
                            split_name(s.split),
                            split_name(other.split)
                        )
                    } else {
                        String::new()
                    };
                    c.warn(
                        Some(&s.id),
                        Some(&dir.join(rel)),
                        format!(
                            "its {what} file is also the {other_what} file of story `{}`{leak}",
                            other.id
                        ),
                    );
                }
                None => {
                    first.insert(real, (s, what));
                }
            }
        }
    }
}

fn split_name(s: Split) -> &'static str {
    match s {
        Split::Train => "train",
        Split::Test => "test",
    }
}

/// Parses the manifest story by story so that one bad story does not hide the problems of the others.
/// Returns the stories that parsed (a manifest with problems is still returned for further checks).
fn parse_manifest(path: &Path, c: &mut Checker) -> Option<Manifest> {
    let text = match fsutil::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            c.problem(
                ProblemKind::ManifestFile,
                None,
                Some(path),
                format!("cannot read the manifest: {}", e.source),
            );
            return None;
        }
    };
    let value: serde_json::Value = match serde_json::from_str(&text) {
        Ok(v) => v,
        Err(e) => {
            c.problem(
                ProblemKind::BadJson,
                None,
                Some(path),
                // serde_json's message ends with its own "at line L column C".
                format!("not valid JSON: {e}"),
            );
            return None;
        }
    };
    let Some(obj) = value.as_object() else {
        c.problem(
            ProblemKind::BadField,
            None,
            Some(path),
            "the manifest must be a JSON object with `format_version` and `stories`".into(),
        );
        return None;
    };
    match obj.get("format_version") {
        Some(v) if v.as_u64() == Some(FORMAT_VERSION as u64) => {}
        Some(v) => {
            c.problem(
                ProblemKind::FormatVersion,
                None,
                Some(path),
                format!(
                    "unknown format_version {v}: this build reads format_version {FORMAT_VERSION} \
                     (a newer headgesture may read it)"
                ),
            );
            return None;
        }
        None => {
            c.problem(
                ProblemKind::FormatVersion,
                None,
                Some(path),
                format!("no `format_version` (expected {FORMAT_VERSION})"),
            );
            return None;
        }
    }
    for key in obj.keys() {
        if !["format_version", "speaker", "description", "stories"].contains(&key.as_str()) {
            c.problem(
                ProblemKind::BadField,
                None,
                Some(path),
                format!(
                    "unknown top-level field `{key}` (known: format_version, speaker, description, stories)"
                ),
            );
        }
    }
    let text_field = |k: &str, c: &mut Checker| -> Option<String> {
        match obj.get(k) {
            None | Some(serde_json::Value::Null) => None,
            Some(serde_json::Value::String(s)) => Some(s.clone()),
            Some(_) => {
                c.problem(
                    ProblemKind::BadField,
                    None,
                    Some(path),
                    format!("`{k}` must be a string"),
                );
                None
            }
        }
    };
    let speaker = text_field("speaker", c);
    let description = text_field("description", c);
    let mut stories = Vec::new();
    match obj.get("stories").and_then(|s| s.as_array()) {
        None => c.problem(
            ProblemKind::BadField,
            None,
            Some(path),
            "`stories` must be a list".into(),
        ),
        Some(list) => {
            if list.is_empty() {
                c.problem(
                    ProblemKind::BadField,
                    None,
                    Some(path),
                    "the manifest lists no stories".into(),
                );
            }
            for (i, v) in list.iter().enumerate() {
                let label = v
                    .get("id")
                    .and_then(|x| x.as_str())
                    .map(str::to_owned)
                    .unwrap_or_else(|| format!("#{}", i + 1));
                match Story::deserialize(v) {
                    Ok(s) => {
                        if let Some(r) = s.motion.declared_rate_hz()
                            && !rate_is_valid(r)
                        {
                            c.problem(
                                ProblemKind::BadField,
                                Some(&label),
                                Some(path),
                                format!(
                                    "rate_hz = {r}: a frame rate is within {MIN_RATE_HZ} and \
                                     {MAX_RATE_HZ} Hz"
                                ),
                            );
                        }
                        stories.push(s)
                    }
                    Err(e) => c.problem(
                        ProblemKind::BadField,
                        Some(&label),
                        Some(path),
                        format!("story {} is malformed: {e}", i + 1),
                    ),
                }
            }
        }
    }
    Some(Manifest {
        format_version: FORMAT_VERSION,
        speaker,
        description,
        stories,
    })
}

/// Measured facts of a motion source.
struct MotionFacts {
    rate_hz: f64,
    frames: usize,
    /// The file the facts come from (for messages).
    file: PathBuf,
}

fn check_story(
    dir: &Path,
    s: &Story,
    opts: CheckOptions,
    probe_ok: bool,
    c: &mut Checker,
) -> StorySummary {
    let id = Some(s.id.as_str());
    let audio_path = dir.join(&s.audio);
    let audio = match existing(&audio_path, "audio", id, c) {
        false => None,
        true => match audio::load_wav(&audio_path) {
            Ok(a) => Some(a),
            Err(e) => {
                c.problem(
                    ProblemKind::UnreadableFile,
                    id,
                    Some(&audio_path),
                    format!(
                        "audio unreadable: {}",
                        strip_path(&e.to_string(), &audio_path)
                    ),
                );
                None
            }
        },
    };
    if let Some(t) = &s.truth {
        let p = dir.join(t);
        if !p.is_dir() {
            c.problem(
                ProblemKind::MissingFile,
                id,
                Some(&p),
                "truth folder not found".into(),
            );
        }
    }
    let facts = check_motion(dir, s, probe_ok, opts, c);
    if let Some(f) = &facts
        && let Some(declared) = s.motion.declared_rate_hz()
        && (declared - f.rate_hz).abs() > 1e-3 * declared
    {
        c.problem(
            ProblemKind::WrongRate,
            id,
            Some(&f.file),
            format!(
                "frame rate is {:.4} Hz but the manifest says rate_hz = {declared}",
                f.rate_hz
            ),
        );
    }
    if let (Some(a), Some(f)) = (&audio, &facts) {
        let motion_s = f.frames as f64 / f.rate_hz;
        let diff_frames = (a.duration_s() - motion_s) * f.rate_hz;
        if diff_frames.abs() > opts.tolerance_frames + 1e-9 {
            c.problem(
                ProblemKind::LengthMismatch,
                id,
                Some(&f.file),
                format!(
                    "{} frames at {} Hz last {motion_s:.3} s but the audio {} lasts {:.3} s \
                     ({diff_frames:+.1} frames; tolerance {} frames)",
                    f.frames,
                    f.rate_hz,
                    audio_path.display(),
                    a.duration_s(),
                    opts.tolerance_frames
                ),
            );
        }
    }
    StorySummary {
        id: s.id.clone(),
        split: s.split,
        motion_kind: s.motion.kind(),
        angle_format: match &s.motion {
            Motion::Angles { format, .. } => Some(*format),
            _ => None,
        },
        axes: match &s.motion {
            Motion::Angles { format, .. } => Some(format.axes()),
            _ => None,
        },
        audio_rate_hz: audio.as_ref().map(|a| a.sample_rate_hz),
        audio_duration_s: audio.as_ref().map(Audio::duration_s),
        motion_rate_hz: facts.as_ref().map(|f| f.rate_hz),
        motion_frames: facts.as_ref().map(|f| f.frames),
        motion_duration_s: facts.as_ref().map(|f| f.frames as f64 / f.rate_hz),
    }
}

/// The error text without its leading "path: " (the problem names the file already).
fn strip_path(msg: &str, path: &Path) -> String {
    let prefix = format!("{}: ", path.display());
    msg.strip_prefix(&prefix).unwrap_or(msg).to_owned()
}

fn existing(path: &Path, what: &str, story: Option<&str>, c: &mut Checker) -> bool {
    if path.is_file() {
        return true;
    }
    let msg = if path.exists() {
        format!("{what} file is not a regular file")
    } else {
        format!("{what} file not found")
    };
    c.problem(ProblemKind::MissingFile, story, Some(path), msg);
    false
}

fn check_motion(
    dir: &Path,
    s: &Story,
    probe_ok: bool,
    opts: CheckOptions,
    c: &mut Checker,
) -> Option<MotionFacts> {
    let id = Some(s.id.as_str());
    let probe = |p: &Path, c: &mut Checker| -> Option<VideoInfo> {
        if !probe_ok {
            return None;
        }
        match probe::probe_video(p) {
            Ok(v) => Some(v),
            Err(e) => {
                c.problem(ProblemKind::UnreadableFile, id, Some(p), e);
                None
            }
        }
    };
    match &s.motion {
        Motion::Angles { path, format, .. } => {
            let p = dir.join(path);
            if !existing(&p, "angles", id, c) {
                return None;
            }
            match import::import_angles(&p, *format) {
                Ok(im) => {
                    if im.interpolated_frames > 0 {
                        c.warn(
                            id,
                            Some(&p),
                            format!(
                                "{} untracked frames were filled by interpolation",
                                im.interpolated_frames
                            ),
                        );
                    }
                    Some(MotionFacts {
                        rate_hz: im.angles.rate_hz,
                        frames: im.angles.len(),
                        file: p,
                    })
                }
                Err(e) => {
                    let kind = match e {
                        ImportError::Rate { .. } => ProblemKind::WrongRate,
                        _ => ProblemKind::UnreadableFile,
                    };
                    c.problem(
                        kind,
                        id,
                        Some(&p),
                        format!(
                            "angles unreadable as {format}: {}",
                            strip_path(&e.to_string(), &p)
                        ),
                    );
                    None
                }
            }
        }
        Motion::Video {
            path, intrinsics, ..
        } => {
            let p = dir.join(path);
            if let Some(k) = intrinsics
                && k.focal_px.is_finite()
                && k.focal_px <= 0.0
            {
                c.problem(
                    ProblemKind::BadCalibration,
                    id,
                    None,
                    format!("focal_px must be positive, got {}", k.focal_px),
                );
            }
            if !existing(&p, "video", id, c) {
                return None;
            }
            let v = probe(&p, c)?;
            if let Some(size) = intrinsics.and_then(|k| k.image_size)
                && size != [v.width, v.height]
            {
                c.problem(
                    ProblemKind::BadCalibration,
                    id,
                    Some(&p),
                    format!(
                        "video is {}x{} but the intrinsics say {}x{}",
                        v.width, v.height, size[0], size[1]
                    ),
                );
            }
            Some(MotionFacts {
                rate_hz: v.rate_hz,
                frames: v.frames,
                file: p,
            })
        }
        Motion::Stereo {
            left,
            right,
            calibration: cal,
            ..
        } => {
            check_calibration(cal, id, c);
            let (pl, pr) = (dir.join(left), dir.join(right));
            let (el, er) = (
                existing(&pl, "left video", id, c),
                existing(&pr, "right video", id, c),
            );
            let vl = if el { probe(&pl, c) } else { None };
            let vr = if er { probe(&pr, c) } else { None };
            for (v, p, side) in [(&vl, &pl, "left"), (&vr, &pr, "right")] {
                if let Some(v) = v
                    && [v.width, v.height] != cal.image_size
                {
                    c.problem(
                        ProblemKind::BadCalibration,
                        id,
                        Some(p),
                        format!(
                            "{side} video is {}x{} but the calibration's image_size is {}x{}",
                            v.width, v.height, cal.image_size[0], cal.image_size[1]
                        ),
                    );
                }
            }
            if let (Some(l), Some(r)) = (&vl, &vr) {
                if (l.rate_hz - r.rate_hz).abs() > 1e-3 * l.rate_hz {
                    c.problem(
                        ProblemKind::WrongRate,
                        id,
                        Some(&pr),
                        format!(
                            "right video runs at {} Hz, the left at {} Hz",
                            r.rate_hz, l.rate_hz
                        ),
                    );
                }
                if (l.frames as f64 - r.frames as f64).abs() > opts.tolerance_frames {
                    c.problem(
                        ProblemKind::LengthMismatch,
                        id,
                        Some(&pr),
                        format!(
                            "right video has {} frames, the left {} (tolerance {} frames)",
                            r.frames, l.frames, opts.tolerance_frames
                        ),
                    );
                }
            }
            vl.map(|v| MotionFacts {
                rate_hz: v.rate_hz,
                frames: v.frames,
                file: pl,
            })
        }
    }
}

fn check_calibration(cal: &StereoCalibration, story: Option<&str>, c: &mut Checker) {
    let mut bad = Vec::new();
    if !(cal.focal_px.is_finite() && cal.focal_px > 0.0) {
        bad.push(format!("focal_px must be positive, got {}", cal.focal_px));
    }
    if !(cal.baseline_m.is_finite() && cal.baseline_m > 0.0) {
        bad.push(format!(
            "baseline_m must be positive, got {}",
            cal.baseline_m
        ));
    }
    let [w, h] = cal.image_size;
    if w == 0 || h == 0 {
        bad.push(format!("image_size must be positive, got {w}x{h}"));
    }
    let [cx, cy] = cal.principal_point_px;
    if !(cx >= 0.0 && cy >= 0.0 && cx <= w as f64 && cy <= h as f64) {
        bad.push(format!(
            "principal_point_px [{cx}, {cy}] lies outside the {w}x{h} image"
        ));
    }
    for m in bad {
        c.problem(
            ProblemKind::BadCalibration,
            story,
            None,
            format!("calibration: {m}"),
        );
    }
}

/// [`Corpus::input_files`] of the manifest `manifest` saved at `path` (no check needed).
pub fn manifest_input_files(
    path: &Path,
    manifest: &Manifest,
    tracked: bool,
) -> Vec<(String, PathBuf)> {
    let dir = manifest_dir(path);
    let mut v = vec![("manifest".to_owned(), path.to_path_buf())];
    for story in &manifest.stories {
        let label = |what: &str| format!("story `{}` {what}", story.id);
        for (what, rel) in story.data_files() {
            v.push((label(what), dir.join(rel)));
        }
        if tracked && !matches!(story.motion, Motion::Angles { .. }) {
            let angles = dir.join(TRACKED_DIR).join(format!("{}.csv", story.id));
            v.push((label("tracking details"), details_csv_path(&angles)));
            v.push((label("tracking record"), tracking_record_path(&angles)));
            v.push((label("tracked angles"), angles));
        }
        if let Some(t) = &story.truth {
            let mut files = Vec::new();
            collect_files(&dir.join(t), 3, &mut files);
            v.extend(files.into_iter().map(|p| (label("truth"), p)));
        }
    }
    v
}

/// The files under `dir`, `depth` folders deep at most.
fn collect_files(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if depth > 0 {
                collect_files(&p, depth - 1, out);
            }
        } else {
            out.push(p);
        }
    }
}

/// Why a story id cannot be used as a file name (`None` when it can): ids name files such as
/// `tracked/<id>.csv`, so a separator or a `..` would write outside their folder.
pub fn id_is_not_a_file_name(id: &str) -> Option<&'static str> {
    if id == "." || id == ".." {
        Some("is a folder name")
    } else if id.contains('/') || id.contains('\\') {
        Some("contains a path separator")
    } else if id.chars().any(char::is_control) {
        Some("contains a control character")
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motion_json_layout() {
        let j = r#"{"kind":"angles","path":"a.csv","format":"talking_heads"}"#;
        let m: Motion = serde_json::from_str(j).unwrap();
        assert_eq!(
            m,
            Motion::Angles {
                path: "a.csv".into(),
                format: AngleFormat::TalkingHeads,
                rate_hz: None
            }
        );
        let bad = r#"{"kind":"angles","path":"a.csv","format":"talking_heads","rate":30}"#;
        assert!(serde_json::from_str::<Motion>(bad).is_err(), "typos caught");
        let s = serde_json::to_string(&m).unwrap();
        assert!(s.contains(r#""kind":"angles""#), "{s}");
    }

    #[test]
    fn problems_name_story_and_file() {
        let p = Problem {
            kind: ProblemKind::MissingFile,
            story: Some("s1".into()),
            file: Some(PathBuf::from("x/a.wav")),
            message: "audio file not found".into(),
        };
        assert_eq!(p.to_string(), "story `s1`: x/a.wav: audio file not found");
    }
}
