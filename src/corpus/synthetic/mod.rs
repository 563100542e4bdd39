//! The synthetic speaker: a corpus whose truth is known at every frame, so that every stage can be measured
//! (tracking error in degrees, pitch error, whether Stage I finds the planted patterns, whether Stage II
//! finds the planted mapping, how close synthesis comes). The MVGL-MASAL database of §5.1 is not public;
//! this plays its part: stories of one speaker with 30 fps rectified stereo video and 16 kHz speech.
//!
//! [`synthesize`] writes, under the output folder ([`synthesize_new`] the same, all at once into a new or
//! empty folder):
//! - `corpus.json` — the manifest (stereo source with its calibration, or with `video = false` the true
//!   angles CSV); the last story is the test split;
//! - `<story>/audio.wav` (16 kHz, [`voice`]), `<story>/left.mkv`, `<story>/right.mkv` ([`scene`]);
//! - `truth/planted.json` — the planted counts and mapping ([`plan::Planted`]), the frame convention, the
//!   calibration and scene layout, per-story label counts;
//! - `truth/<story>/angles.csv` (Euler angles per video frame), `translation.csv` (head centre, m),
//!   `f0.csv` (planted F0 per 10 ms, 0 = unvoiced, with the prosody label), `labels.csv` (gesture, prosody
//!   and joint labels per video frame; −1 = idle / outside any joint event), `events.json`.
//!
//! Deterministic: the same parameters give byte-identical audio, angles and truth files (videos too, for a
//! given ffmpeg build). Random streams are separate per purpose and story (ChaCha8, `seed` + stream id).

pub mod head;
pub mod noise;
pub mod plan;
pub mod scene;
pub mod truth;
pub mod voice;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::sync_channel;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::audio::{Audio, write_wav};
use crate::corpus::import::AngleFormat;
use crate::corpus::manifest::{Manifest, Motion, Split, StereoCalibration, Story};
use crate::fsutil::{self, FileError};
use crate::gesture::angles::HeadAngles;
use crate::gesture::euler::rotation_from_euler;
use crate::progress::{Cancelled, Control};
use crate::time::{GESTURE_RATE_HZ, PROSODY_RATE_HZ};
use crate::video::{Codec, VideoError, VideoWriter};

pub use plan::{Planted, StoryPlan, VoiceKind};
pub use scene::{Pose, Scene, SceneLayout, Scratch};
pub use truth::{PlantedTruth, StoryTruth, TruthError};

/// Parameters of [`synthesize`] (defaults: 4 stories of 90 s, seed 1, 640×480, video on, male voice).
#[derive(Debug, Clone)]
pub struct SynthParams {
    pub stories: usize,
    pub story_seconds: f64,
    pub seed: u64,
    /// `[width, height]`, both even.
    pub size: [u32; 2],
    pub video: bool,
    pub voice: VoiceKind,
    pub codec: Codec,
    pub gesture_patterns: usize,
    pub prosody_patterns: usize,
    pub joint_patterns: usize,
    /// Probability of each joint pattern's primary prosody pattern (above 0.5, at most 1; the rest goes
    /// to one secondary pattern). How much the speech says about the gesture.
    pub coupling: f64,
    pub baseline_m: f64,
}

impl Default for SynthParams {
    fn default() -> Self {
        Self {
            stories: 4,
            story_seconds: 90.0,
            seed: 1,
            size: [640, 480],
            video: true,
            voice: VoiceKind::Male,
            codec: Codec::LosslessRgb,
            gesture_patterns: 5,
            prosody_patterns: 5,
            joint_patterns: 6,
            coupling: 0.7,
            baseline_m: 0.09,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("invalid {name}: {reason}")]
    BadParameter { name: &'static str, reason: String },
    #[error(transparent)]
    File(#[from] FileError),
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    /// [`synthesize_new`]'s folder is not one it may generate into.
    #[error("cannot generate a synthetic speaker into {}: {reason}", dir.display())]
    Target { dir: PathBuf, reason: String },
}

/// The most stories one synthetic speaker has (the paper's 21-minute corpus is 14 stories of 90 s).
pub const MAX_STORIES: usize = 1000;

impl SynthParams {
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |name, reason: String| Err(SynthError::BadParameter { name, reason });
        if !(1..=MAX_STORIES).contains(&self.stories) {
            return bad("stories", format!("{}: 1 to {MAX_STORIES}", self.stories));
        }
        if !(self.story_seconds.is_finite() && (5.0..=3600.0).contains(&self.story_seconds)) {
            return bad(
                "story seconds",
                format!(
                    "{} s: at least 5 s, so that a story holds a few events, and at most an hour",
                    self.story_seconds
                ),
            );
        }
        let [w, h] = self.size;
        if !(64..=4096).contains(&w) || !(48..=4096).contains(&h) || w % 2 == 1 || h % 2 == 1 {
            return bad(
                "size",
                format!("{w}x{h}: width 64 to 4096 and height 48 to 4096, both even"),
            );
        }
        if !(1..=5).contains(&self.gesture_patterns) {
            return bad(
                "gesture patterns",
                format!(
                    "{} (1 to 5: nod, turn left, turn right, tilt left, tilt right)",
                    self.gesture_patterns
                ),
            );
        }
        if !(2..=5).contains(&self.prosody_patterns) {
            return bad(
                "prosody patterns",
                format!(
                    "{} (2 to 5: pause, falling, rising, rise-fall, high-flat)",
                    self.prosody_patterns
                ),
            );
        }
        let jmax = self.gesture_patterns * (self.prosody_patterns - 1);
        if self.joint_patterns < self.gesture_patterns || self.joint_patterns > jmax {
            return bad(
                "joint patterns",
                format!(
                    "{} (from the number of gesture patterns, {}, to {jmax}, so that every gesture is \
                     tied to a prosody distribution and no two joint patterns coincide)",
                    self.joint_patterns, self.gesture_patterns
                ),
            );
        }
        if !(self.coupling.is_finite() && self.coupling > 0.5 && self.coupling <= 1.0) {
            return bad(
                "coupling",
                format!(
                    "{} (the primary prosody pattern's probability: above 0.5, so that it stays the \
                     most likely one, and at most 1)",
                    self.coupling
                ),
            );
        }
        if !(self.baseline_m > 0.0 && self.baseline_m < 1.0) {
            return bad("baseline", format!("{} m", self.baseline_m));
        }
        Ok(())
    }

    /// The rectified stereo calibration of the rig: focal length 1.25 × width, principal point at the
    /// image centre (pixel centres at integer coordinates).
    pub fn calibration(&self) -> StereoCalibration {
        let [w, h] = self.size;
        StereoCalibration {
            focal_px: 1.25 * w as f64,
            principal_point_px: [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0],
            baseline_m: self.baseline_m,
            image_size: [w, h],
        }
    }

    fn story_frames(&self) -> usize {
        (self.story_seconds * GESTURE_RATE_HZ).round() as usize
    }

    fn story_id(i: usize) -> String {
        format!("story{}", i + 1)
    }
}

/// Seconds spent per phase.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    pub plan_s: f64,
    pub audio_s: f64,
    pub truth_s: f64,
    pub video_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct StoryReport {
    pub id: String,
    pub split: Split,
    pub duration_s: f64,
    pub frames: usize,
    pub events: usize,
    pub events_per_joint: Vec<usize>,
    pub max_abs_angle_deg: [f64; 3],
    /// Frames with some |angle| above the tracker's 25° threshold (§2.1.2).
    pub frames_beyond_25_deg: usize,
    pub voiced_fraction: f64,
    pub audio: PathBuf,
    pub left: Option<PathBuf>,
    pub right: Option<PathBuf>,
    pub truth: PathBuf,
    pub timing_s: Timing,
}

#[derive(Debug, Clone, Serialize)]
pub struct SynthReport {
    pub out_dir: PathBuf,
    pub manifest: PathBuf,
    pub planted: PathBuf,
    pub seed: u64,
    pub size: [u32; 2],
    pub video: bool,
    pub codec: String,
    pub gesture_patterns: usize,
    pub prosody_patterns: usize,
    pub joint_patterns: usize,
    /// The primary prosody pattern's probability ([`SynthParams::coupling`]).
    pub coupling: f64,
    pub stories: Vec<StoryReport>,
    pub head_model_s: f64,
    pub total_s: f64,
    /// Hidden folders beside `out_dir` that an earlier run into the same name left when it was killed
    /// ([`synthesize_new`]); nothing reads them, and they are named so that the user can remove them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub leftovers: Vec<PathBuf>,
}

/// `truth/planted.json`.
#[derive(Serialize)]
struct PlantedFile<'a> {
    format_version: u32,
    generator: &'static str,
    seed: u64,
    counts: Counts,
    #[serde(flatten)]
    planted: &'a Planted,
    frame_convention: &'static str,
    label_codes: LabelCodes,
    rates: Rates,
    sample_rate_hz: u32,
    calibration: StereoCalibration,
    layout: SceneLayout,
    stories: Vec<PlantedStory>,
}

#[derive(Serialize)]
struct Counts {
    gesture_patterns: usize,
    prosody_patterns: usize,
    joint_patterns: usize,
}

#[derive(Serialize)]
struct LabelCodes {
    gesture_idle: i32,
    joint_none: i32,
    prosody_gap_is_pause: usize,
}

#[derive(Serialize)]
struct Rates {
    video_hz: f64,
    f0_hz: f64,
}

#[derive(Serialize)]
struct PlantedStory {
    id: String,
    split: Split,
    events: usize,
    events_per_joint: Vec<usize>,
    gesture_frames: Vec<usize>,
    idle_frames: usize,
    prosody_frames_100hz: Vec<usize>,
}

#[derive(Serialize)]
struct EventsFile<'a> {
    story: &'a str,
    duration_s: f64,
    events: &'a [plan::Event],
    prosody_segments: &'a [plan::ProsodySegment],
    syllables: usize,
}

const FRAME_CONVENTION: &str = "R = Rx(theta)*Ry(phi)*Rz(psi) in the left camera frame (x right, y down, \
z away from the camera); theta > 0 nose down, phi > 0 towards the speaker's right (nose to the image left), \
psi > 0 top of the head towards the image right (the speaker's left shoulder). Head pose: \
X_cam = R*X_head + t, t = translation.csv (head centre, m). Frame 0 is the rest pose.";

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// The planted process for these parameters (deterministic in the seed).
pub fn planted_process(p: &SynthParams) -> Planted {
    Planted::new(
        p.gesture_patterns,
        p.prosody_patterns,
        p.joint_patterns,
        p.coupling,
        p.voice,
        &mut rng(p.seed, 1),
    )
}

/// The plan of story `index` (deterministic in the seed): what [`synthesize`] writes for it.
pub fn story_plan(p: &SynthParams, planted: &Planted, index: usize) -> StoryPlan {
    let layout = SceneLayout::for_baseline(p.baseline_m);
    StoryPlan::draw(
        planted,
        p.story_frames(),
        layout.head_rest_centre_m,
        layout.pivot_in_head_m,
        &mut rng(p.seed, 100 + index as u64),
    )
}

/// The speech of story `index` for its plan.
pub fn story_audio(p: &SynthParams, plan: &StoryPlan, index: usize) -> Audio {
    Audio {
        sample_rate_hz: voice::SAMPLE_RATE_HZ,
        samples: voice::synthesize(plan, p.voice, &mut rng(p.seed, 200 + index as u64)),
    }
}

/// The rendered scene (head model, static background) for these parameters.
pub fn build_scene(p: &SynthParams) -> Scene {
    let cal = p.calibration();
    let layout = SceneLayout::for_baseline(p.baseline_m);
    let w = p.size[0] as f64;
    let n_lon = (0.32 * w).round().clamp(64.0, 320.0) as usize;
    let n_lat = (0.6 * n_lon as f64).round() as usize;
    let px_per_m = cal.focal_px / layout.head_rest_centre_m[2];
    let tex = (std::f64::consts::TAU * px_per_m * 0.09 * 1.2).round() as usize;
    let tex = (tex.clamp(64, 2048) / 2) * 2;
    let texture_seed = (p.seed as u32) ^ 0x4ead_0001;
    let head = head::HeadModel::build(n_lon, n_lat, tex, texture_seed);
    Scene::new(&cal, &layout, head, texture_seed ^ 0xb6)
}

/// The head pose of frame `k` of a plan.
pub fn pose_at(plan: &StoryPlan, k: usize) -> Pose {
    let r = rotation_from_euler(plan.angles_deg[k].map(f64::to_radians));
    let t = plan.translation_m[k];
    Pose {
        rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)] as f32)),
        translation: t.map(|v| v as f32),
    }
}

fn video_ext(codec: Codec) -> &'static str {
    match codec {
        Codec::H264 { .. } => "mp4",
        _ => "mkv",
    }
}

fn codec_name(codec: Codec) -> String {
    match codec {
        Codec::LosslessRgb => "lossless_rgb (libx264rgb -qp 0)".into(),
        Codec::Ffv1 => "ffv1".into(),
        Codec::H264 { crf } => format!("h264 crf {crf}"),
    }
}

/// Writes the whole synthetic corpus under `out_dir` (see the module doc).
pub fn synthesize(
    out_dir: &Path,
    p: &SynthParams,
    ctl: Control,
) -> Result<SynthReport, SynthError> {
    p.validate()?;
    let t0 = Instant::now();
    std::fs::create_dir_all(out_dir).map_err(|e| FileError::new("creating folder", out_dir, e))?;
    let planted = planted_process(p);
    let n = p.stories;
    ctl.report("synthesising speech and truth", 0, n as u64);

    // Phase 1 (all stories in parallel): plan, speech, truth files.
    let done = std::sync::atomic::AtomicU64::new(0);
    let phase1: Vec<Result<(StoryPlan, StoryReport), SynthError>> = (0..n)
        .into_par_iter()
        .map(|i| {
            ctl.check()?;
            let r = write_story_speech_and_truth(out_dir, p, &planted, i)?;
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            ctl.report("synthesising speech and truth", d, n as u64);
            Ok(r)
        })
        .collect();
    let mut stories = Vec::with_capacity(n);
    for r in phase1 {
        stories.push(r?);
    }

    // Phase 2: stereo video, story by story (rendering is parallel over frames).
    let mut head_model_s = 0.0;
    if p.video {
        let th = Instant::now();
        let scene = build_scene(p);
        head_model_s = th.elapsed().as_secs_f64();
        for (i, (plan, rep)) in stories.iter_mut().enumerate() {
            ctl.check()?;
            let tv = Instant::now();
            let id = SynthParams::story_id(i);
            let ext = video_ext(p.codec);
            let left = out_dir.join(&id).join(format!("left.{ext}"));
            let right = out_dir.join(&id).join(format!("right.{ext}"));
            let stage = format!("story {}/{n}: rendering stereo video", i + 1);
            write_stereo_video(&scene, plan, &left, &right, p.codec, ctl, &stage)?;
            rep.left = Some(left);
            rep.right = Some(right);
            rep.timing_s.video_s = tv.elapsed().as_secs_f64();
        }
    }

    // The manifest and the planted truth.
    let cal = p.calibration();
    let manifest_stories: Vec<Story> = stories
        .iter()
        .enumerate()
        .map(|(i, (_, rep))| {
            let id = SynthParams::story_id(i);
            let ext = video_ext(p.codec);
            let motion = if p.video {
                Motion::Stereo {
                    left: format!("{id}/left.{ext}"),
                    right: format!("{id}/right.{ext}"),
                    calibration: cal,
                    rate_hz: Some(GESTURE_RATE_HZ),
                }
            } else {
                Motion::Angles {
                    path: format!("truth/{id}/angles.csv"),
                    format: AngleFormat::HeadGesture,
                    rate_hz: Some(GESTURE_RATE_HZ),
                }
            };
            Story {
                id,
                split: rep.split,
                audio: format!("{}/audio.wav", SynthParams::story_id(i)),
                motion,
                truth: Some(format!("truth/{}", SynthParams::story_id(i))),
            }
        })
        .collect();
    let mut manifest = Manifest::new(
        Some(format!("synthetic speaker (seed {})", p.seed)),
        manifest_stories,
    );
    manifest.description = Some(format!(
        "headgesture corpus synth: {n} stories of {} s, seed {}, {} gesture / {} prosody / {} joint \
         patterns, {} voice{}",
        p.story_seconds,
        p.seed,
        p.gesture_patterns,
        p.prosody_patterns,
        p.joint_patterns,
        match p.voice {
            VoiceKind::Male => "male",
            VoiceKind::Female => "female",
        },
        if p.video {
            format!(", {}x{} stereo video", p.size[0], p.size[1])
        } else {
            ", true angles (no video)".into()
        }
    ));
    let manifest_path = out_dir.join("corpus.json");
    manifest.save(&manifest_path)?;

    let planted_path = out_dir.join("truth").join("planted.json");
    let pf = PlantedFile {
        format_version: 1,
        generator: "headgesture corpus synth",
        seed: p.seed,
        counts: Counts {
            gesture_patterns: p.gesture_patterns,
            prosody_patterns: p.prosody_patterns,
            joint_patterns: p.joint_patterns,
        },
        planted: &planted,
        frame_convention: FRAME_CONVENTION,
        label_codes: LabelCodes {
            gesture_idle: plan::NO_LABEL,
            joint_none: plan::NO_LABEL,
            prosody_gap_is_pause: plan::PAUSE,
        },
        rates: Rates {
            video_hz: GESTURE_RATE_HZ,
            f0_hz: PROSODY_RATE_HZ,
        },
        sample_rate_hz: voice::SAMPLE_RATE_HZ,
        calibration: cal,
        layout: SceneLayout::for_baseline(p.baseline_m),
        stories: stories
            .iter()
            .map(|(plan, rep)| PlantedStory {
                id: rep.id.clone(),
                split: rep.split,
                events: rep.events,
                events_per_joint: rep.events_per_joint.clone(),
                gesture_frames: StoryPlan::label_counts(&plan.gesture_label, p.gesture_patterns),
                idle_frames: plan.gesture_label.iter().filter(|&&g| g < 0).count(),
                prosody_frames_100hz: StoryPlan::label_counts(
                    &plan.prosody_label_100hz,
                    p.prosody_patterns,
                ),
            })
            .collect(),
    };
    write_json(&planted_path, &pf)?;

    Ok(SynthReport {
        out_dir: out_dir.to_path_buf(),
        manifest: manifest_path,
        planted: planted_path,
        seed: p.seed,
        size: p.size,
        video: p.video,
        codec: codec_name(p.codec),
        gesture_patterns: p.gesture_patterns,
        prosody_patterns: p.prosody_patterns,
        joint_patterns: p.joint_patterns,
        coupling: p.coupling,
        stories: stories.into_iter().map(|(_, r)| r).collect(),
        head_model_s,
        total_s: t0.elapsed().as_secs_f64(),
        leftovers: Vec::new(),
    })
}

/// [`synthesize`] into `dir`, which must be absent or an empty folder, so that a run that does not finish
/// leaves `dir` as it was.
/// - `dir` absent: the speaker is generated in a hidden folder beside it (`.NAME.synth-PID-K`, a new
///   one; missing parent folders are created) and renamed to `dir` once everything is written. A run
///   that fails or is cancelled, also after the last story started, removes that folder; one killed
///   outright leaves only it, under a name that says what it is.
/// - `dir` an empty folder (perhaps a mount point, `.`, or in a folder this user cannot write): the
///   speaker is written in place, since a rename onto it may not be possible, and a run that fails or
///   is cancelled removes what it wrote there (nothing else). One killed outright leaves what it wrote.
///
/// The report names the files under `dir`, and any hidden folder a killed run into the same name left
/// beside it ([`SynthReport::leftovers`]).
pub fn synthesize_new(
    dir: &Path,
    p: &SynthParams,
    ctl: Control,
) -> Result<SynthReport, SynthError> {
    let target = |reason: String| SynthError::Target {
        dir: dir.to_path_buf(),
        reason,
    };
    if let Some(reason) = target_refusal(dir).map_err(|e| FileError::new("listing", dir, e))? {
        return Err(target(reason.into()));
    }
    // An empty folder, the one existing target that refusal leaves: written in place.
    if std::fs::symlink_metadata(dir).is_ok() {
        let result = synthesize(dir, p, ctl).and_then(|r| {
            ctl.check()?;
            Ok(r)
        });
        if result.is_err() {
            remove_written(dir, p);
        }
        return result;
    }
    let (Some(parent), Some(name)) = (dir.parent(), dir.file_name()) else {
        return Err(target("that path cannot be a folder".into()));
    };
    let parent = if parent.as_os_str().is_empty() {
        Path::new(".")
    } else {
        parent
    };
    std::fs::create_dir_all(parent).map_err(|e| FileError::new("creating folder", parent, e))?;
    // A folder of its own: never one a killed run left behind (a process id repeats, in containers
    // always).
    let mut k = 0u32;
    let tmp = loop {
        let tmp = parent.join(format!(
            ".{}.synth-{}-{k}",
            name.to_string_lossy(),
            std::process::id()
        ));
        match std::fs::create_dir(&tmp) {
            Ok(()) => break tmp,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 10_000 => k += 1,
            Err(e) => return Err(FileError::new("creating folder", &tmp, e).into()),
        }
    };
    let result = synthesize(&tmp, p, ctl).and_then(|mut r| {
        ctl.check()?;
        // Replaces `dir` only while it is absent or still an empty folder.
        std::fs::rename(&tmp, dir).map_err(|e| {
            target(format!(
                "moving the generated speaker there from {} failed ({e}); was something saved \
                 there meanwhile? Nothing was kept",
                tmp.display()
            ))
        })?;
        r.relocate(&tmp, dir);
        r.leftovers = leftovers(parent, &name.to_string_lossy());
        Ok(r)
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// Why `dir` cannot take a new synthetic speaker (a symbolic link, a file, a folder with something in
/// it), or `None` for a new path or an empty folder; an error when the folder cannot be listed. The
/// workbench's typed-path prompt asks this too, so that it refuses what the generation would.
pub fn target_refusal(dir: &Path) -> std::io::Result<Option<&'static str>> {
    Ok(match std::fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => {
            Some("it is a symbolic link; give the folder it points to, or a new name")
        }
        Ok(m) if !m.is_dir() => Some("it is a file, not a folder"),
        Ok(_) if std::fs::read_dir(dir)?.next().is_some() => Some(
            "it is not empty; a synthetic speaker goes into an empty or new folder, so that \
             nothing there is written over",
        ),
        _ => None,
    })
}

/// The hidden folders `.NAME.synth-PID-K` in `parent`: what runs into `parent/NAME` that were killed
/// outright left (a running one's too, which cannot be told apart here), sorted.
fn leftovers(parent: &Path, name: &str) -> Vec<PathBuf> {
    let prefix = format!(".{name}.synth-");
    // PID-K exactly, so that a run into `NAME.synth-x` is not taken for one into `NAME`.
    let ours = |file: &str| {
        file.strip_prefix(&prefix)
            .and_then(|rest| rest.split_once('-'))
            .is_some_and(|(pid, k)| {
                [pid, k]
                    .iter()
                    .all(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
            })
    };
    let mut out: Vec<PathBuf> = std::fs::read_dir(parent)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| ours(&e.file_name().to_string_lossy()))
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .map(|e| e.path())
        .collect();
    out.sort();
    out
}

/// Removes what a run writes into `dir` (the manifest, `truth/`, the story folders), and nothing
/// else: what a failed run left in a folder that was empty, but not a file saved there meanwhile.
fn remove_written(dir: &Path, p: &SynthParams) {
    let names = ["corpus.json".to_owned(), "truth".to_owned()]
        .into_iter()
        .chain((0..p.stories).map(SynthParams::story_id));
    for name in names {
        let path = dir.join(name);
        let _ = if path.is_dir() && !path.is_symlink() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
    }
}

impl SynthReport {
    /// The report of a speaker whose folder moved from `from` to `to`.
    fn relocate(&mut self, from: &Path, to: &Path) {
        let moved = |p: &mut PathBuf| {
            if let Ok(rest) = p.strip_prefix(from) {
                *p = if rest.as_os_str().is_empty() {
                    to.to_path_buf()
                } else {
                    to.join(rest)
                };
            }
        };
        moved(&mut self.out_dir);
        moved(&mut self.manifest);
        moved(&mut self.planted);
        for s in &mut self.stories {
            moved(&mut s.audio);
            moved(&mut s.truth);
            for v in [&mut s.left, &mut s.right].into_iter().flatten() {
                moved(v);
            }
        }
    }
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), FileError> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| FileError::new("encoding", path, std::io::Error::other(e)))?;
    text.push('\n');
    fsutil::atomic_write(path, text.as_bytes())
}

fn write_story_speech_and_truth(
    out_dir: &Path,
    p: &SynthParams,
    planted: &Planted,
    i: usize,
) -> Result<(StoryPlan, StoryReport), SynthError> {
    let id = SynthParams::story_id(i);
    let mut timing = Timing::default();
    let t = Instant::now();
    let plan = story_plan(p, planted, i);
    timing.plan_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let audio = story_audio(p, &plan, i);
    let audio_path = out_dir.join(&id).join("audio.wav");
    write_wav(&audio_path, &audio)?;
    timing.audio_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let truth = out_dir.join("truth").join(&id);
    HeadAngles::new(GESTURE_RATE_HZ, plan.angles_deg.clone())
        .write_csv(&truth.join("angles.csv"))?;
    fsutil::atomic_write_with(&truth.join("translation.csv"), |w| {
        writeln!(
            w,
            "# headgesture true head translation; rate_hz={GESTURE_RATE_HZ}; head centre in the left camera \
             frame (x right, y down, z forward), metres; X_cam = R*X_head + t"
        )?;
        writeln!(w, "time_s,tx_m,ty_m,tz_m")?;
        for (k, t) in plan.translation_m.iter().enumerate() {
            writeln!(
                w,
                "{:.6},{:.6},{:.6},{:.6}",
                k as f64 / GESTURE_RATE_HZ,
                t[0],
                t[1],
                t[2]
            )?;
        }
        Ok(())
    })?;
    fsutil::atomic_write_with(&truth.join("f0.csv"), |w| {
        writeln!(
            w,
            "# headgesture planted F0; rate_hz={PROSODY_RATE_HZ}; f0_hz = 0 when unvoiced; prosody = planted \
             pattern id (truth/planted.json)"
        )?;
        writeln!(w, "time_s,f0_hz,prosody")?;
        for (k, (f, l)) in plan.f0_hz.iter().zip(&plan.prosody_label_100hz).enumerate() {
            writeln!(w, "{:.2},{:.3},{l}", k as f64 / PROSODY_RATE_HZ, f)?;
        }
        Ok(())
    })?;
    fsutil::atomic_write_with(&truth.join("labels.csv"), |w| {
        writeln!(
            w,
            "# headgesture planted labels; rate_hz={GESTURE_RATE_HZ}; gesture -1 = idle motion; joint -1 = \
             outside any joint event; ids as in truth/planted.json"
        )?;
        writeln!(w, "frame,time_s,gesture,prosody,joint")?;
        for k in 0..plan.n_frames {
            writeln!(
                w,
                "{k},{:.6},{},{},{}",
                k as f64 / GESTURE_RATE_HZ,
                plan.gesture_label[k],
                plan.prosody_label[k],
                plan.joint_label[k]
            )?;
        }
        Ok(())
    })?;
    write_json(
        &truth.join("events.json"),
        &EventsFile {
            story: &id,
            duration_s: plan.duration_s,
            events: &plan.events,
            prosody_segments: &plan.prosody,
            syllables: plan.syllables.len(),
        },
    )?;
    timing.truth_s = t.elapsed().as_secs_f64();

    let mut max_abs = [0.0f64; 3];
    let mut beyond = 0;
    for e in &plan.angles_deg {
        for a in 0..3 {
            max_abs[a] = max_abs[a].max(e[a].abs());
        }
        if e.iter().any(|v| v.abs() > 25.0) {
            beyond += 1;
        }
    }
    let mut per_joint = vec![0; p.joint_patterns];
    for e in &plan.events {
        per_joint[e.joint] += 1;
    }
    let voiced = plan.f0_hz.iter().filter(|f| **f > 0.0).count() as f64 / plan.f0_hz.len() as f64;
    let report = StoryReport {
        id,
        split: if i + 1 == p.stories && p.stories > 1 {
            Split::Test
        } else {
            Split::Train
        },
        duration_s: plan.duration_s,
        frames: plan.n_frames,
        events: plan.events.len(),
        events_per_joint: per_joint,
        max_abs_angle_deg: max_abs,
        frames_beyond_25_deg: beyond,
        voiced_fraction: voiced,
        audio: audio_path,
        left: None,
        right: None,
        truth,
        timing_s: timing,
    };
    Ok((plan, report))
}

/// Renders a story's frames in parallel and streams them to two ffmpeg encoders.
fn write_stereo_video(
    scene: &Scene,
    plan: &StoryPlan,
    left: &Path,
    right: &Path,
    codec: Codec,
    ctl: Control,
    stage: &str,
) -> Result<(), SynthError> {
    let (w, h) = (scene.width() as u32, scene.height() as u32);
    let lw = VideoWriter::create(left, w, h, GESTURE_RATE_HZ, codec, None)?;
    let rw = VideoWriter::create(right, w, h, GESTURE_RATE_HZ, codec, None)?;
    let n = plan.n_frames;
    let chunk = 16usize;
    std::thread::scope(|scope| -> Result<(), SynthError> {
        let (ltx, lrx) = sync_channel::<Vec<u8>>(2 * chunk);
        let (rtx, rrx) = sync_channel::<Vec<u8>>(2 * chunk);
        let spawn_writer = |mut wr: VideoWriter, rx: std::sync::mpsc::Receiver<Vec<u8>>| {
            scope.spawn(move || -> Result<VideoWriter, VideoError> {
                for f in rx {
                    wr.write_rgb(&f)?;
                }
                Ok(wr)
            })
        };
        let lh = spawn_writer(lw, lrx);
        let rh = spawn_writer(rw, rrx);
        let mut outcome: Result<(), SynthError> = Ok(());
        'frames: for start in (0..n).step_by(chunk) {
            if let Err(c) = ctl.check() {
                outcome = Err(c.into());
                break;
            }
            let end = (start + chunk).min(n);
            let frames: Vec<[Vec<u8>; 2]> = (start..end)
                .into_par_iter()
                .map_init(Scratch::default, |s, k| {
                    scene.render_pair(&pose_at(plan, k), s)
                })
                .collect();
            for [l, r] in frames {
                if ltx.send(l).is_err() || rtx.send(r).is_err() {
                    break 'frames; // a writer failed; its error is collected below
                }
            }
            ctl.report(stage, end as u64, n as u64);
        }
        drop(ltx);
        drop(rtx);
        let joined = |h: std::thread::ScopedJoinHandle<'_, Result<VideoWriter, VideoError>>| {
            h.join().unwrap_or_else(|_| {
                Err(VideoError::Ffmpeg {
                    path: left.to_path_buf(),
                    message: "the writer thread panicked".into(),
                })
            })
        };
        let (lres, rres) = (joined(lh), joined(rh));
        let (lw, rw) = (lres?, rres?);
        outcome?;
        lw.finish()?;
        rw.finish()?;
        Ok(())
    })
}
