//! The workspace file: one JSON document (`format_version`) holding what an analyst chose — the corpus
//! manifest, every parameter, the trained models, tracked angle files and the user's label names. Paths
//! inside are relative to the workspace file's folder. Saved atomically ([`crate::fsutil::atomic_write`]);
//! an autosave copy (`<name>.autosave.json`) is written while there are unsaved changes and offered for
//! recovery when the workspace is opened again; parameter edits have undo/redo ([`History`]).
//!
//! ```json
//! { "format_version": 1,
//!   "corpus": "corpus/corpus.json",
//!   "params": { "prosody": { … }, "stage1": { "gesture_m": 5, … }, "stage2": { … }, "splits": {} },
//!   "models": { "analysis": "models/analysis.json", "fingerprint": "fnv1a64:…" },
//!   "tracked": { "story1": "tracks/story1.csv" },
//!   "labels": { "gesture": { "0": "Nod" }, "prosody": {}, "joint": {} } }
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::analysis::AnalysisParams;
use crate::corpus::Split;
use crate::fsutil::{self, FileError};
use crate::prosody::ProsodyParams;

/// The workspace layout version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum WorkspaceError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{}: not a workspace file: {reason}", path.display())]
    Parse { path: PathBuf, reason: String },
    #[error(
        "{}: workspace format_version {found} is not supported (this build reads {FORMAT_VERSION}); \
         open it with a newer headgesture",
        path.display()
    )]
    Version { path: PathBuf, found: u32 },
}

/// Stage I (§3.1): one parallel HMM per stream, M branches of N states, chosen by α/β against M.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Stage1Params {
    /// States per branch of Λg (paper: 10, the shortest gesture is 1/3 s).
    pub gesture_states: usize,
    /// States per branch of Λp (paper: 5).
    pub prosody_states: usize,
    /// Model orders swept, inclusive (of Λg, and of Λp unless its own range is set).
    pub m_min: usize,
    pub m_max: usize,
    /// The swept range of Λp when it differs from Λg's.
    pub prosody_m_min: Option<usize>,
    pub prosody_m_max: Option<usize>,
    /// The chosen number of gesture patterns (None: the suggested one).
    pub gesture_m: Option<usize>,
    pub prosody_m: Option<usize>,
    pub restarts: usize,
    pub seed: u64,
    /// How the suggested M is found (the knee of α, or the α–β crossing of §5.2). A workspace saved
    /// without the field had the crossing, the only rule then, and keeps it: its analysis gives the
    /// same M's as before, so the names given to its patterns stay on the same patterns.
    #[serde(default = "crate::analysis::select::MRule::of_older_files")]
    pub m_rule: crate::analysis::select::MRule,
}

/// A new workspace analyses a corpus as `headgesture analyze` does with its defaults (the same
/// model; the workbench adds its inputs' fingerprint): every default below is the core's. The demo
/// workspace narrows the sweeps to fill its panels sooner ([`super::demo`]).
impl Default for Stage1Params {
    fn default() -> Self {
        let a = AnalysisParams::default();
        let (g, p) = (a.gesture_range, a.prosody_range);
        Self {
            gesture_states: a.gesture_states,
            prosody_states: a.prosody_states,
            m_min: g.min,
            m_max: g.max,
            prosody_m_min: (p != g).then_some(p.min),
            prosody_m_max: (p != g).then_some(p.max),
            gesture_m: None,
            prosody_m: None,
            restarts: a.restarts,
            seed: a.seed,
            m_rule: a.m_rule,
        }
    }
}

/// Stage II (§3.2): the joint multistream discrete HMM Γgp.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Stage2Params {
    /// States per branch (paper: 4).
    pub states: usize,
    pub m_min: usize,
    pub m_max: usize,
    pub joint_m: Option<usize>,
    /// Stream weights κg, κp of eq. 18.
    pub kappa_gesture: f64,
    pub kappa_prosody: f64,
    /// Written by earlier versions, and never used: the analysis has one seed, Stage I's
    /// (`stage1.seed`, as `headgesture analyze --seed`), from which Stage II's fits derive theirs.
    /// Read, so that those files open; not written.
    #[serde(rename = "seed", skip_serializing)]
    unused_seed: Option<u64>,
}

/// Every field but the unused seed, which is not written: a file read with it equals its copy saved
/// without it (no edit to undo, no autosave to recover).
impl PartialEq for Stage2Params {
    fn eq(&self, other: &Self) -> bool {
        // Spelt out, so that a new field must be added here (the pattern would not compile).
        let key = |p: &Self| {
            let Self {
                states,
                m_min,
                m_max,
                joint_m,
                kappa_gesture,
                kappa_prosody,
                unused_seed: _,
            } = *p;
            (states, m_min, m_max, joint_m, kappa_gesture, kappa_prosody)
        };
        key(self) == key(other)
    }
}

impl Stage2Params {
    /// The defaults, with the chosen M kept (the settings' "Defaults" button).
    pub fn reset_keeping_choice(&mut self) {
        *self = Self {
            joint_m: self.joint_m,
            unused_seed: self.unused_seed,
            ..Self::default()
        };
    }
}

impl Default for Stage2Params {
    fn default() -> Self {
        let a = AnalysisParams::default();
        Self {
            states: a.joint_states,
            m_min: a.joint_range.min,
            m_max: a.joint_range.max,
            joint_m: None,
            kappa_gesture: a.stream_weights[0],
            kappa_prosody: a.stream_weights[1],
            unused_seed: None,
        }
    }
}

/// Synthesis (§4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthesisParams {
    /// Overlap Δ at segment boundaries (frames, §4.1.4).
    pub overlap_frames: usize,
    /// Median filter length (frames, §4.1.5: 11).
    pub median_frames: usize,
    /// Gaussian smoothing length (frames, §4.1.5: 15).
    pub gaussian_frames: usize,
    pub trials: usize,
    pub seed: u64,
    /// How ℓ^g is read off Γgp (the paper's Viterbi, or frame-wise posteriors).
    pub label_decoding: crate::synthesis::LabelDecoding,
    /// Whose statistics normalise the speech of a synthesis (its own, or the training speaker's).
    pub speech_stats: crate::synthesis::SpeechStats,
}

/// The defaults of `headgesture synthesize` and `evaluate`.
impl Default for SynthesisParams {
    fn default() -> Self {
        let s = crate::synthesis::SynthesisParams::default();
        Self {
            overlap_frames: s.overlap_frames,
            median_frames: s.median_width,
            gaussian_frames: s.gaussian_width,
            trials: crate::analysis::evaluate::EvaluateParams::default().trials,
            seed: s.seed,
            label_decoding: s.label_decoding,
            speech_stats: s.speech_stats,
        }
    }
}

/// Every parameter the analyst can change (the undo history covers exactly this).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    pub prosody: ProsodyParams,
    pub stage1: Stage1Params,
    pub stage2: Stage2Params,
    pub synthesis: SynthesisParams,
    /// The tracker settings of the Tracking panel (those `headgesture track` takes).
    pub tracking: crate::gesture::tracker_settings::TrackerSettings,
    /// Per-story train/test split chosen here (overrides the manifest's split).
    pub splits: BTreeMap<String, Split>,
}

/// Where the trained model of a workspace named `workspace.json` is kept, relative to its folder
/// (other workspaces: [`model_file`]).
pub const MODEL_FILE: &str = "models/analysis.json";

/// Where the trained model of the workspace file `ws` is kept, relative to its folder:
/// [`MODEL_FILE`] for `workspace.json`, `models/<name>.analysis.json` for `<name>.json`, so that two
/// workspaces in one folder (a "Save as" to compare settings) do not write over each other's model.
pub fn model_file(ws: &std::path::Path) -> String {
    match ws.file_stem().and_then(|s| s.to_str()) {
        None | Some("workspace") => MODEL_FILE.to_owned(),
        Some(stem) => format!("models/{stem}.analysis.json"),
    }
}

/// The scratch file beside the model file `rel` ([`model_file`]): where a training saves its model
/// while the workspace has unsaved edits, so that the model the saved file records is not replaced by
/// one trained from settings that may never be saved. "Save" moves it into place
/// ([`Workspace::save`]); after "Don't save" it is simply not recorded.
pub fn scratch_model_file(rel: &str) -> String {
    format!(
        "{}{SCRATCH_SUFFIX}",
        rel.strip_suffix(".json").unwrap_or(rel)
    )
}

/// Before a model is saved at `path`: a file there that is not the model the workspace records
/// (`recorded`) is moved aside rather than replaced (one that cannot be read as a model to
/// `*.unreadable.json`, another model to `*.replaced.json`): it may be one from a newer build, or a
/// model another workspace or `headgesture analyze --out` put there. `Ok(Some(_))` says what was
/// done, in words; `Err` when it could not be moved (then nothing may be saved there).
pub fn set_aside_unrecorded(
    path: &Path,
    recorded: Option<&Path>,
) -> Result<Option<String>, String> {
    if !path.exists() || recorded.is_some_and(|r| crate::fsutil::same_target(r, path)) {
        return Ok(None);
    }
    let (tag, what) = match crate::analysis::AnalysisModel::load(path) {
        Ok(_) => ("replaced", "a model this workspace does not record"),
        Err(_) => ("unreadable", "a file that cannot be read as a model"),
    };
    match crate::fsutil::move_aside(path, tag) {
        Ok(aside) => Ok(Some(format!(
            "{} held {what}; it is kept as {}",
            path.display(),
            aside.display()
        ))),
        Err(e) => Err(format!(
            "{} holds {what}, which could not be moved aside ({e}), so nothing was saved over it",
            path.display()
        )),
    }
}

/// Whether `rel` names a scratch model file ([`scratch_model_file`]).
pub fn is_scratch_model_file(rel: &str) -> bool {
    rel.ends_with(SCRATCH_SUFFIX)
}

const SCRATCH_SUFFIX: &str = ".unsaved.json";

/// Trained models saved next to the workspace (relative paths).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Models {
    pub gesture: Option<String>,
    pub prosody: Option<String>,
    pub joint: Option<String>,
    /// The trained analysis model (Stages I and II, the `headgesture analyze` format), saved when the
    /// analysis finishes and reloaded on open instead of re-running it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub analysis: Option<String>,
    /// The inputs `analysis` was trained from (corpus, splits, parameters, chosen M's), hashed; a model
    /// whose fingerprint differs from the current inputs is stale.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<String>,
}

/// Where a story's angle file came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AnglesSource {
    /// The head tracker of §2.1 on the story's video.
    Tracker,
    /// The synthetic speaker's true angles (the demo, until the tracker has run).
    GroundTruth,
}

/// An angle CSV ([`crate::gesture::angles::HeadAngles`] layout) for one story, relative path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackedAngles {
    pub path: String,
    pub source: AnglesSource,
    /// Frames the tracker lost (0-based), marked in the plots.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lost_frames: Vec<usize>,
}

/// The user's names for pattern labels, by label index ("Nod", "Tilt left").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct LabelNames {
    pub gesture: BTreeMap<usize, String>,
    pub prosody: BTreeMap<usize, String>,
    pub joint: BTreeMap<usize, String>,
}

/// Which stream a label belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stream {
    Gesture,
    Prosody,
    Joint,
}

impl Stream {
    pub fn title(self) -> &'static str {
        match self {
            Stream::Gesture => "gesture",
            Stream::Prosody => "prosody",
            Stream::Joint => "joint",
        }
    }
    fn prefix(self) -> &'static str {
        match self {
            Stream::Gesture => "G",
            Stream::Prosody => "P",
            Stream::Joint => "J",
        }
    }
}

impl LabelNames {
    fn map(&self, stream: Stream) -> &BTreeMap<usize, String> {
        match stream {
            Stream::Gesture => &self.gesture,
            Stream::Prosody => &self.prosody,
            Stream::Joint => &self.joint,
        }
    }

    pub fn map_mut(&mut self, stream: Stream) -> &mut BTreeMap<usize, String> {
        match stream {
            Stream::Gesture => &mut self.gesture,
            Stream::Prosody => &mut self.prosody,
            Stream::Joint => &mut self.joint,
        }
    }

    /// The display name of a label: the user's name, else `G3` style (1-based, as in the paper's figures).
    pub fn name(&self, stream: Stream, label: usize) -> String {
        match self.map(stream).get(&label) {
            Some(n) if !n.trim().is_empty() => n.trim().to_owned(),
            _ => format!("{}{}", stream.prefix(), label + 1),
        }
    }

    /// Names for labels `0..count` (for exports such as TextGrid).
    pub fn names(&self, stream: Stream, count: usize) -> Vec<String> {
        (0..count).map(|l| self.name(stream, l)).collect()
    }
}

/// The workspace document as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceFile {
    pub format_version: u32,
    /// The corpus manifest, relative to the workspace folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corpus: Option<String>,
    #[serde(default)]
    pub params: Params,
    #[serde(default)]
    pub models: Models,
    /// Head angles per story for stories whose motion source is video: made by tracking (or, for the
    /// synthetic demo before tracking, its true angles).
    #[serde(default)]
    pub tracked: BTreeMap<String, TrackedAngles>,
    #[serde(default)]
    pub labels: LabelNames,
    /// A speech file to synthesize from (Synthesis panel), relative.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub synthesis_wav: Option<String>,
    /// A second head mesh (glTF/OBJ) for the gesture transplant, relative; None = the built-in head.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_mesh: Option<String>,
}

impl Default for WorkspaceFile {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            corpus: None,
            params: Params::default(),
            models: Models::default(),
            tracked: BTreeMap::new(),
            labels: LabelNames::default(),
            synthesis_wav: None,
            second_mesh: None,
        }
    }
}

impl WorkspaceFile {
    /// Every file path the workspace stores as text (relative to its folder when possible), with what
    /// it is. The tracker's cascade file is the one path kept elsewhere (`params.tracking.cascade`).
    fn stored_paths_mut(&mut self) -> impl Iterator<Item = (&'static str, &mut String)> {
        let m = &mut self.models;
        [
            ("corpus manifest", self.corpus.as_mut()),
            ("gesture model", m.gesture.as_mut()),
            ("prosody model", m.prosody.as_mut()),
            ("joint model", m.joint.as_mut()),
            ("analysis model", m.analysis.as_mut()),
            ("synthesis speech", self.synthesis_wav.as_mut()),
            ("second head mesh", self.second_mesh.as_mut()),
        ]
        .into_iter()
        .filter_map(|(what, p)| p.map(|p| (what, p)))
        .chain(
            self.tracked
                .values_mut()
                .map(|t| ("tracked angles", &mut t.path)),
        )
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, WorkspaceError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| WorkspaceError::Parse {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        let found = value
            .get("format_version")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| WorkspaceError::Parse {
                path: path.to_path_buf(),
                reason: "no `format_version` number".into(),
            })?;
        if found != u64::from(FORMAT_VERSION) {
            return Err(WorkspaceError::Version {
                path: path.to_path_buf(),
                found: found.min(u64::from(u32::MAX)) as u32,
            });
        }
        // Parsed again from the text (not from `value`), so that an error gives its field, line and
        // column.
        crate::jsonpath::from_str(text).map_err(|reason| WorkspaceError::Parse {
            path: path.to_path_buf(),
            reason,
        })
    }

    pub fn load(path: &Path) -> Result<Self, WorkspaceError> {
        let text = fsutil::read_to_string(path)?;
        Self::parse(&text, path)
    }

    pub fn to_json(&self) -> serde_json::Result<String> {
        let mut text = serde_json::to_string_pretty(self)?;
        text.push('\n');
        Ok(text)
    }

    /// Writes the file atomically; a document that cannot be serialised writes nothing (never an empty
    /// stand-in over the user's file).
    pub fn save(&self, path: &Path) -> Result<(), FileError> {
        let text = self
            .to_json()
            .map_err(|e| FileError::new("saving the workspace", path, std::io::Error::other(e)))?;
        fsutil::atomic_write(path, text.as_bytes())
    }
}

/// The autosave copy of a workspace file.
pub fn autosave_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "workspace".into());
    path.with_file_name(format!("{stem}.autosave.json"))
}

/// A path relative to `base` when it lies under it, else absolute (as given).
pub fn relative_to(base: &Path, target: &Path) -> String {
    let rel = crate::corpus::talking_heads::relative_path(base, target);
    rel.to_string_lossy().replace('\\', "/")
}

/// Whether a model file must be copied to go with a workspace ([`model_copy_needed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ModelCopyNeeded {
    Yes,
    /// Nothing to copy: it is there already (the same file, or one with the same bytes), or there is
    /// no model file to take along and nothing at the new name.
    No,
    /// No model file to take along, and another file at the new name: no model is recorded (naming
    /// that file would let the workspace's next training write over it as its own).
    Forget,
}

/// Whether the model file `from` can be copied to `to` (a workspace's own model file), which must
/// not be one of the `forbidden` files (those the workspace reads, the workspace files themselves).
/// A file already at `to` with other bytes is not written over, unless it is the model the
/// workspace records (`recorded`): it may be a model another workspace names, or one from a newer
/// build that could not be read. (A training of a workspace that does not record it moves it aside
/// before saving there: `engine::save_trained`.) `Err` says why not, in words.
fn model_copy_needed(
    from: &Path,
    to: &Path,
    recorded: Option<&Path>,
    forbidden: &[PathBuf],
) -> Result<ModelCopyNeeded, String> {
    if fsutil::same_target(from, to) {
        return Ok(ModelCopyNeeded::No);
    }
    if forbidden.iter().any(|p| fsutil::same_target(to, p)) {
        return Err(format!(
            "its trained model was not copied: {} is a file the workspace reads or is",
            to.display()
        ));
    }
    if !from.exists() {
        // No model file to take along (deleted, or moved aside as unreadable): the new file names
        // its own, which its next training writes, unless another file is there.
        return Ok(if to.exists() {
            ModelCopyNeeded::Forget
        } else {
            ModelCopyNeeded::No
        });
    }
    if !to.exists() || recorded.is_some_and(|r| fsutil::same_target(r, to)) {
        return Ok(ModelCopyNeeded::Yes);
    }
    let same_bytes = || {
        let len = |p: &Path| {
            std::fs::metadata(p)
                .ok()
                .filter(|m| m.is_file())
                .map(|m| m.len())
        };
        len(from).is_some()
            && len(from) == len(to)
            && matches!(
                (
                    fsutil::read_file_capped(from, fsutil::MAX_TEXT_BYTES),
                    fsutil::read_file_capped(to, fsutil::MAX_TEXT_BYTES),
                ),
                (Ok(a), Ok(b)) if a == b
            )
    };
    if same_bytes() {
        return Ok(ModelCopyNeeded::No);
    }
    Err(format!(
        "its trained model was not copied: {} already holds another file (the workspace's next \
         training sets it aside)",
        to.display()
    ))
}

/// The files a workspace's model copy must not be written over: those the workspace reads (but its
/// model), and each of `workspaces` with its autosave copy.
fn model_copy_forbidden(
    referenced: &[(&'static str, PathBuf)],
    workspaces: &[&Path],
) -> Vec<PathBuf> {
    referenced
        .iter()
        .filter(|(what, _)| *what != "analysis model")
        .map(|(_, p)| p.clone())
        .chain(
            workspaces
                .iter()
                .flat_map(|w| [w.to_path_buf(), autosave_path(w)]),
        )
        .collect()
}

/// What [`Workspace::save_as`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SavedAs {
    /// The workspace file.
    pub path: PathBuf,
    /// The trained model's copy beside it, or, as a sentence, why there is none and which model file
    /// the saved file names. `None` when no model was recorded, the recorded model file is not there
    /// (nothing to take along: the saved file names its own), or the new file's own model file is
    /// already it.
    pub model: Option<Result<PathBuf, String>>,
}

/// An open workspace: the document, where it lives, what was last saved, and the edit history.
#[derive(Debug, Clone)]
pub struct Workspace {
    pub file: WorkspaceFile,
    /// None until first saved ("Save as").
    pub path: Option<PathBuf>,
    saved: Option<WorkspaceFile>,
    pub history: History,
    /// When the document first differed from the saved one (for autosave).
    dirty_since: Option<std::time::Instant>,
    autosaved: Option<WorkspaceFile>,
    /// Why the file at `path` must not be written by [`Workspace::save`], autosave or
    /// [`Workspace::record_model`]: it could not be read when opened (damaged, or from a newer build),
    /// and this document is not its content. Only "Save as" (to any path) lifts it.
    protected: Option<String>,
    /// What a save did beside writing the file, for the status bar ([`Workspace::take_notes`]).
    notes: Vec<String>,
}

impl Workspace {
    pub fn new(file: WorkspaceFile, path: Option<PathBuf>) -> Self {
        let history = History::new(file.params.clone());
        Self {
            saved: path.is_some().then(|| file.clone()),
            file,
            path,
            history,
            dirty_since: None,
            autosaved: None,
            protected: None,
            notes: Vec::new(),
        }
    }

    pub fn open(path: &Path) -> Result<Self, WorkspaceError> {
        Ok(Self::new(
            WorkspaceFile::load(path)?,
            Some(path.to_path_buf()),
        ))
    }

    /// An empty document in place of the file at `path`, which exists but could not be opened
    /// (`error`): relative paths still resolve from its folder, but nothing writes over the file or its
    /// autosave copy (which may be the only good one, and is offered by [`Workspace::recoverable`])
    /// until the user chooses "Save as".
    pub fn unreadable(path: &Path, error: &WorkspaceError) -> Self {
        Self::placeholder(path, &format!("the file could not be opened ({error})"))
    }

    /// A stand-in document for the file at `path`, which is not to be written (`why`: it could not be
    /// read, or the demo's generation is about to write it): relative paths resolve from its folder,
    /// but nothing saves it until "Save as".
    pub fn placeholder(path: &Path, why: &str) -> Self {
        let mut ws = Self::new(WorkspaceFile::default(), Some(path.to_path_buf()));
        ws.protected = Some(why.to_owned());
        ws
    }

    /// Why the file is not written (see [`Workspace::unreadable`]).
    pub fn protected(&self) -> Option<&str> {
        self.protected.as_deref()
    }

    fn refuse_protected(&self, path: &Path) -> Result<(), FileError> {
        match &self.protected {
            None => Ok(()),
            Some(why) => Err(FileError::new(
                "saving the workspace",
                path,
                std::io::Error::other(format!(
                    "{why}, so it is left as it is; use \"Save as…\" in the Workspace menu to write this \
                     workspace (nothing was written)"
                )),
            )),
        }
    }

    /// The folder relative paths are resolved against.
    pub fn dir(&self) -> PathBuf {
        match self.path.as_deref().and_then(Path::parent) {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    pub fn resolve(&self, rel: &str) -> PathBuf {
        self.dir().join(rel)
    }

    pub fn corpus_path(&self) -> Option<PathBuf> {
        self.file.corpus.as_deref().map(|c| self.resolve(c))
    }

    /// Every file the workspace names, resolved, with what it is.
    pub fn referenced_files(&self) -> Vec<(&'static str, PathBuf)> {
        // A copy, for the one list of stored paths (only "Save as…" asks).
        let mut f = self.file.clone();
        let mut v: Vec<(&'static str, PathBuf)> = f
            .stored_paths_mut()
            .map(|(what, rel)| (what, self.resolve(rel)))
            .collect();
        if let Some(c) = &f.params.tracking.cascade {
            v.push(("Haar cascade", self.resolve(&c.to_string_lossy())));
        }
        v
    }

    /// The model file the workspace records, as a path.
    pub fn recorded_model(&self) -> Option<PathBuf> {
        self.file
            .models
            .analysis
            .as_deref()
            .map(|r| self.resolve(r))
    }

    /// A path to store: relative to the workspace folder when possible.
    pub fn store_path(&self, p: &Path) -> String {
        relative_to(&self.dir(), p)
    }

    pub fn is_dirty(&self) -> bool {
        self.saved.as_ref() != Some(&self.file)
    }

    pub fn save(&mut self) -> Result<PathBuf, FileError> {
        self.save_keeping(false)
    }

    /// [`Workspace::save`]; with `keep_autosave`, the autosave copy is left in place (it may be the
    /// only readable copy of what the file held).
    fn save_keeping(&mut self, keep_autosave: bool) -> Result<PathBuf, FileError> {
        let path = self
            .path
            .clone()
            .unwrap_or_else(|| PathBuf::from("workspace.json"));
        self.refuse_protected(&path)?;
        // The saved file never names a scratch model: the workbench moves one into place first when
        // it was trained from what is saved (`engine::prepare_save`); otherwise the saved record stays.
        if self
            .file
            .models
            .analysis
            .as_deref()
            .is_some_and(is_scratch_model_file)
        {
            self.keep_saved_record();
        }
        self.file.save(&path)?;
        self.saved = Some(self.file.clone());
        self.path = Some(path.clone());
        self.dirty_since = None;
        let auto = autosave_path(&path);
        if !keep_autosave && auto.exists() {
            // A stale autosave would be offered for recovery next time; failing to remove it is harmless.
            let _ = std::fs::remove_file(&auto);
        }
        Ok(path)
    }

    /// When the document records the scratch model of the workspace file `path`
    /// ([`scratch_model_file`]), moves it onto the model file ([`model_file`]) and records that in the
    /// document (the caller has checked that its inputs are those to be saved). A file there that the
    /// saved workspace does not record (put there by `analyze --out`, say) is first moved aside
    /// ([`set_aside_unrecorded`]: to `*.replaced.json`, or `*.unreadable.json` if it is no model; the
    /// note says so). A scratch
    /// file that is gone is recorded no more (the next training makes another).
    pub fn promote_scratch(&mut self, path: &Path) -> Result<(), FileError> {
        let own = model_file(path);
        let scratch = scratch_model_file(&own);
        if self.file.models.analysis.as_deref() != Some(scratch.as_str()) {
            return Ok(());
        }
        let dir = self.dir();
        let (from, to) = (dir.join(&scratch), dir.join(&own));
        if !from.is_file() {
            self.file.models.analysis = None;
            self.file.models.fingerprint = None;
            self.notes.push(format!(
                "the model trained from the unsaved settings ({}) is gone; the next analysis trains \
                 another",
                from.display()
            ));
            return Ok(());
        }
        let recorded_by_saved = self
            .saved
            .as_ref()
            .and_then(|f| f.models.analysis.as_deref())
            .map(|r| self.resolve(r));
        let kept = set_aside_unrecorded(&to, recorded_by_saved.as_deref()).map_err(|e| {
            FileError::new(
                "moving the trained model into place",
                &to,
                std::io::Error::other(e),
            )
        })?;
        self.notes.extend(kept);
        std::fs::rename(&from, &to)
            .map_err(|e| FileError::new("moving the trained model into place", &from, e))?;
        self.file.models.analysis = Some(own);
        Ok(())
    }

    /// The document's model record becomes the saved file's again (none before the first save).
    pub fn keep_saved_record(&mut self) {
        self.file.models.analysis = self.saved.as_ref().and_then(|f| f.models.analysis.clone());
        self.file.models.fingerprint = self
            .saved
            .as_ref()
            .and_then(|f| f.models.fingerprint.clone());
    }

    /// What the last saves did beside writing the file (a model moved aside, say), for the status bar.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// The workspace as last saved (None before its first save).
    pub fn saved_file(&self) -> Option<&WorkspaceFile> {
        self.saved.as_ref()
    }

    /// Records the trained model (`rel`, relative to the workspace folder) and the fingerprint of its
    /// inputs, in the document and in the saved file (only those two fields: other unsaved edits stay
    /// unsaved). A scratch model ([`scratch_model_file`], trained from unsaved settings) is recorded in
    /// the document only, so the saved file keeps naming the model of its own settings.
    pub fn record_model(&mut self, rel: &str, fingerprint: &str) -> Result<(), FileError> {
        let set = |f: &mut WorkspaceFile| {
            f.models.analysis = Some(rel.to_owned());
            f.models.fingerprint = Some(fingerprint.to_owned());
        };
        set(&mut self.file);
        if self.protected.is_some() || is_scratch_model_file(rel) {
            // Recorded in the document only; "Save" ("Save as") writes it.
            return Ok(());
        }
        if let (Some(path), Some(saved)) = (self.path.as_ref(), self.saved.as_mut()) {
            set(saved);
            saved.save(path)?;
        }
        Ok(())
    }

    /// Saves under a new path; relative paths are rewritten to stay valid from the new folder. The
    /// trained model goes with the workspace: the recorded model file is copied to the new file's own
    /// model file ([`model_file`], in the new folder), which the saved file then names, so the copy
    /// does not depend on the original's model file (which the original's next training replaces) nor
    /// on the two folders staying where they are. The model file carries the fingerprint of its inputs,
    /// so a copy of a stale model is found stale on open, as the original would be. When it cannot be
    /// copied, the saved file names the original's model file, as seen from the new folder, and
    /// [`SavedAs::model`] says why.
    pub fn save_as(&mut self, path: &Path) -> Result<SavedAs, FileError> {
        // Never over a file the workspace reads (the corpus manifest, a model, a tracked file, …).
        let referenced = self.referenced_files();
        if let Some((what, _)) = referenced
            .iter()
            .find(|(_, p)| crate::fsutil::same_file(path, p))
        {
            return Err(FileError::new(
                "saving the workspace as",
                path,
                std::io::Error::other(format!(
                    "it is the workspace's {what}: choose another file (nothing was written)"
                )),
            ));
        }
        // Changed on a copy of the document, kept only when the save succeeds: a failed "Save as"
        // leaves the workspace where it was (its paths, its file, its protection).
        let before = (self.file.clone(), self.path.clone(), self.protected.clone());
        let old_dir = self.dir();
        let new_dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let rebase = |rel: &mut String| {
            *rel = relative_to(&new_dir, &old_dir.join(&*rel));
        };
        let f = &mut self.file;
        for (_, p) in f.stored_paths_mut() {
            rebase(p);
        }
        // The tracker's cascade file, when the user chose one relative to the workspace.
        if let Some(c) = f.params.tracking.cascade.as_mut()
            && c.is_relative()
        {
            let mut rel = c.to_string_lossy().into_owned();
            rebase(&mut rel);
            *c = rel.into();
        }
        // Over the very file that could not be opened: its autosave copy is kept, not deleted as a
        // stale one (the user may not have recovered it).
        let keep_autosave = before.2.is_some()
            && before
                .1
                .as_deref()
                .is_some_and(|old| crate::fsutil::same_file(path, old));
        // The model's copy: decided now, made once the workspace is saved (a failed save writes
        // nothing), from the recorded model file to the new file's own.
        // (Never another workspace's scratch model, which that workspace replaces and moves.)
        let fallback = self
            .file
            .models
            .analysis
            .clone()
            .filter(|r| !is_scratch_model_file(r));
        let workspaces: Vec<&Path> = before
            .1
            .iter()
            .map(PathBuf::as_path)
            .chain([path])
            .collect();
        let forbidden = model_copy_forbidden(&referenced, &workspaces);
        let before_model = before
            .0
            .models
            .analysis
            .as_deref()
            .map(|rel| old_dir.join(rel));
        let copy = before_model.clone().map(|from| {
            let own = model_file(path);
            let to = new_dir.join(&own);
            // (The recorded model is `from` itself, not a file at the new name.)
            model_copy_needed(&from, &to, None, &forbidden).map(|needed| (from, to, own, needed))
        });
        match &copy {
            Some(Ok((_, _, _, ModelCopyNeeded::Forget))) => {
                self.file.models.analysis = None;
                self.file.models.fingerprint = None;
            }
            Some(Ok((_, _, own, _))) => self.file.models.analysis = Some(own.clone()),
            _ => {}
        }
        self.path = Some(path.to_path_buf());
        self.protected = None;
        let saved = match self.save_keeping(keep_autosave) {
            Ok(p) => p,
            Err(e) => {
                (self.file, self.path, self.protected) = before;
                return Err(e);
            }
        };
        let model = match copy {
            None | Some(Ok((_, _, _, ModelCopyNeeded::No))) => None,
            Some(Ok((from, to, _, ModelCopyNeeded::Forget))) => Some(Err(format!(
                "its recorded model file {} is not there, and {} holds another file: no model is \
                 recorded (the next analysis moves that file aside and saves its model there)",
                from.display(),
                to.display()
            ))),
            Some(Ok((from, to, _, ModelCopyNeeded::Yes))) => {
                Some(match fsutil::atomic_copy(&from, &to) {
                    Ok(()) => Ok(to),
                    Err(e) => {
                        // Not copied: the saved file names the original's model file instead.
                        self.file.models.analysis = fallback;
                        Err(match self.save_keeping(keep_autosave) {
                            Ok(_) => format!(
                                "its trained model could not be copied beside it ({e}), so it \
                                 names the original's model file {}",
                                from.display()
                            ),
                            Err(again) => format!(
                                "its trained model could not be copied beside it ({e}), and \
                                 naming the original's model file instead failed ({again}): the \
                                 saved file names {}, which does not hold the model",
                                to.display()
                            ),
                        })
                    }
                })
            }
            Some(Err(why)) => Some(Err(format!(
                "{why}, so it names the original's model file {}",
                before_model
                    .as_deref()
                    .map(Path::display)
                    .map(|d| d.to_string())
                    .unwrap_or_default()
            ))),
        };
        Ok(SavedAs { path: saved, model })
    }

    /// Takes the model file `from` along to this workspace's own model file ([`model_file`]), as
    /// [`Self::save_as`] does, and records it with `fingerprint`: for a model that finished training
    /// for the workspace's old folder after a "Save as". Where it cannot (see `model_copy_needed`),
    /// `from` is recorded as it is, and the reason is returned.
    pub fn take_model_along(
        &mut self,
        from: &Path,
        fingerprint: &str,
    ) -> Result<Option<String>, FileError> {
        let path = self
            .path
            .clone()
            .unwrap_or_else(|| PathBuf::from("workspace.json"));
        let own = model_file(&path);
        let to = self.dir().join(&own);
        let forbidden = model_copy_forbidden(&self.referenced_files(), &[&path]);
        let recorded = self.recorded_model();
        let why = match model_copy_needed(from, &to, recorded.as_deref(), &forbidden) {
            Ok(ModelCopyNeeded::No) => None,
            // (`from` was just saved, so it is there; were it not, it is recorded as it is.)
            Ok(ModelCopyNeeded::Forget) => Some(format!("{} is not there", from.display())),
            Ok(ModelCopyNeeded::Yes) => fsutil::atomic_copy(from, &to)
                .err()
                .map(|e| format!("its trained model could not be copied beside it ({e})")),
            Err(why) => Some(why),
        };
        let rel = match &why {
            None => own,
            Some(_) => relative_to(&self.dir(), from),
        };
        self.record_model(&rel, fingerprint)?;
        Ok(why)
    }

    /// Call once per frame: records parameter edits in the history and writes the autosave copy after
    /// `autosave_after` of unsaved changes. Returns an error message when the autosave failed.
    pub fn tick(
        &mut self,
        now: std::time::Instant,
        autosave_after: std::time::Duration,
    ) -> Option<String> {
        self.history.observe(&self.file.params, now);
        if !self.is_dirty() {
            self.dirty_since = None;
            return None;
        }
        let since = *self.dirty_since.get_or_insert(now);
        if self.protected.is_some() {
            // The autosave copy of an unreadable file may be the only good copy: never replaced.
            return None;
        }
        let path = self.path.as_ref()?;
        if now.duration_since(since) >= autosave_after
            && self.autosaved.as_ref() != Some(&self.file)
        {
            self.autosaved = Some(self.file.clone());
            if let Err(e) = self.file.save(&autosave_path(path)) {
                return Some(e.to_string());
            }
        }
        None
    }

    /// An autosave copy newer than the file and different from it, when there is one (of a file that
    /// could not be opened, whatever its age: it is then the only readable copy).
    pub fn recoverable(&self) -> Option<WorkspaceFile> {
        let copy = self.autosave_copy()?.1.ok()?;
        (copy != self.file).then_some(copy)
    }

    /// An autosave copy that would be offered (see [`Self::recoverable`]) but cannot be read (damaged,
    /// or written by a newer headgesture), moved to `*.autosave.unreadable.json` (see
    /// [`fsutil::move_aside_unreadable`]) so that the next autosave does not replace it: where it went
    /// and why it could not be read. `Err` when it could not be moved (it is then left where it is).
    pub fn set_aside_unreadable_autosave(&self) -> Result<Option<(PathBuf, String)>, FileError> {
        match self.autosave_copy() {
            Some((auto, Err(e))) => {
                let aside = fsutil::move_aside_unreadable(&auto)?;
                Ok(Some((aside, e.to_string())))
            }
            _ => Ok(None),
        }
    }

    /// The autosave copy that is newer than the file (any, for a file that could not be opened): its
    /// path, read.
    fn autosave_copy(&self) -> Option<(PathBuf, Result<WorkspaceFile, WorkspaceError>)> {
        let path = self.path.as_ref()?;
        let auto = autosave_path(path);
        // No copy, nothing to offer or report.
        let a = std::fs::metadata(&auto).ok()?;
        let newer = self.protected.is_some()
            || match std::fs::metadata(path) {
                Ok(f) => match (a.modified(), f.modified()) {
                    (Ok(am), Ok(fm)) => am >= fm,
                    _ => true,
                },
                Err(_) => true,
            };
        if !newer {
            return None;
        }
        let read = WorkspaceFile::load(&auto);
        Some((auto, read))
    }

    pub fn discard_autosave(&self) {
        if self.protected.is_some() {
            return;
        }
        if let Some(p) = &self.path {
            let _ = std::fs::remove_file(autosave_path(p));
        }
    }

    pub fn undo(&mut self) -> bool {
        match self.history.undo(&self.file.params) {
            Some(p) => {
                self.file.params = p;
                true
            }
            None => false,
        }
    }

    pub fn redo(&mut self) -> bool {
        match self.history.redo(&self.file.params) {
            Some(p) => {
                self.file.params = p;
                true
            }
            None => false,
        }
    }
}

/// Undo/redo of parameter edits. Panels edit `Params` in place; [`History::observe`] notices changes and
/// records one undo step per burst of edits (a slider drag or typing in a field is one step: edits less
/// than [`History::COALESCE`] apart merge).
#[derive(Debug, Clone)]
pub struct History {
    undo: Vec<Params>,
    redo: Vec<Params>,
    /// The state before the current burst of edits, and the burst's last edit time.
    committed: Params,
    burst: Option<std::time::Instant>,
    last_seen: Params,
}

impl History {
    pub const COALESCE: std::time::Duration = std::time::Duration::from_millis(600);
    const LIMIT: usize = 200;

    pub fn new(params: Params) -> Self {
        Self {
            undo: Vec::new(),
            redo: Vec::new(),
            committed: params.clone(),
            burst: None,
            last_seen: params,
        }
    }

    pub fn observe(&mut self, current: &Params, now: std::time::Instant) {
        if *current != self.last_seen {
            let continuing = self
                .burst
                .is_some_and(|t| now.duration_since(t) < Self::COALESCE);
            if !continuing {
                self.close_burst();
                self.committed = self.last_seen.clone();
            }
            self.burst = Some(now);
            self.last_seen = current.clone();
            self.redo.clear();
        } else if self
            .burst
            .is_some_and(|t| now.duration_since(t) >= Self::COALESCE)
        {
            self.close_burst();
        }
    }

    fn close_burst(&mut self) {
        if self.burst.take().is_some() && self.committed != self.last_seen {
            self.undo.push(self.committed.clone());
            if self.undo.len() > Self::LIMIT {
                self.undo.remove(0);
            }
            self.committed = self.last_seen.clone();
        }
    }

    /// True while a burst of edits is open (the user is still dragging or typing).
    pub fn is_editing(&self, now: std::time::Instant) -> bool {
        self.burst
            .is_some_and(|t| now.duration_since(t) < Self::COALESCE)
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty() || (self.burst.is_some() && self.committed != self.last_seen)
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The parameters before the last edit (and records `current` for redo).
    pub fn undo(&mut self, current: &Params) -> Option<Params> {
        self.close_burst();
        let prev = self.undo.pop()?;
        self.redo.push(current.clone());
        self.committed = prev.clone();
        self.last_seen = prev.clone();
        Some(prev)
    }

    pub fn redo(&mut self, current: &Params) -> Option<Params> {
        self.close_burst();
        let next = self.redo.pop()?;
        self.undo.push(current.clone());
        self.committed = next.clone();
        self.last_seen = next.clone();
        Some(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::time::{Duration, Instant};

    #[test]
    fn a_workspace_saved_before_the_m_rule_keeps_the_crossing() {
        use crate::analysis::select::MRule;
        let old: Stage1Params = serde_json::from_str(r#"{ "m_min": 3, "m_max": 9 }"#).unwrap();
        assert_eq!((old.m_rule, old.m_min), (MRule::Crossing, 3));
        assert_eq!(Stage1Params::default().m_rule, MRule::AlphaKnee);
        let text = serde_json::to_string(&Stage1Params::default()).unwrap();
        let back: Stage1Params = serde_json::from_str(&text).unwrap();
        assert_eq!(back.m_rule, MRule::AlphaKnee);
    }

    #[test]
    fn round_trips_and_rejects_other_versions() {
        let mut f = WorkspaceFile {
            corpus: Some("corpus/corpus.json".into()),
            ..Default::default()
        };
        f.params.stage1.gesture_m = Some(5);
        f.labels.gesture.insert(2, "Nod".into());
        f.params.splits.insert("story1".into(), Split::Test);
        let p = Path::new("w.json");
        let back = WorkspaceFile::parse(&f.to_json().unwrap(), p).unwrap();
        assert_eq!(back, f);
        let v2 = f
            .to_json()
            .unwrap()
            .replace("\"format_version\": 1", "\"format_version\": 2");
        assert!(matches!(
            WorkspaceFile::parse(&v2, p),
            Err(WorkspaceError::Version { found: 2, .. })
        ));
        let typo = f.to_json().unwrap().replace("\"tracked\"", "\"trakced\"");
        let e = WorkspaceFile::parse(&typo, p).unwrap_err().to_string();
        assert!(e.contains("trakced"), "{e}");
        assert!(WorkspaceFile::parse("{}", p).is_err());
    }

    #[test]
    fn label_names_fall_back_to_paper_style() {
        let mut l = LabelNames::default();
        l.gesture.insert(0, "Nod".into());
        l.gesture.insert(1, "  ".into());
        assert_eq!(l.name(Stream::Gesture, 0), "Nod");
        assert_eq!(l.name(Stream::Gesture, 1), "G2");
        assert_eq!(l.name(Stream::Prosody, 4), "P5");
        assert_eq!(l.names(Stream::Gesture, 3), vec!["Nod", "G2", "G3"]);
    }

    #[test]
    fn history_coalesces_bursts_and_undoes_redoes() {
        let t0 = Instant::now();
        let mut p = Params::default();
        let mut h = History::new(p.clone());
        // A drag: three edits 100 ms apart form one step.
        for (k, m) in [3usize, 4, 5].into_iter().enumerate() {
            p.stage1.gesture_m = Some(m);
            h.observe(&p, t0 + Duration::from_millis(100 * k as u64));
        }
        h.observe(&p, t0 + Duration::from_secs(2));
        // A second, separate edit.
        p.stage2.joint_m = Some(6);
        h.observe(&p, t0 + Duration::from_secs(3));
        h.observe(&p, t0 + Duration::from_secs(4));
        assert!(h.can_undo());
        let a = h.undo(&p).unwrap();
        assert_eq!((a.stage1.gesture_m, a.stage2.joint_m), (Some(5), None));
        let b = h.undo(&a).unwrap();
        assert_eq!(b.stage1.gesture_m, None);
        assert!(h.undo(&b).is_none());
        let c = h.redo(&b).unwrap();
        assert_eq!(c.stage1.gesture_m, Some(5));
        // A new edit clears the redo list.
        let mut d = c.clone();
        d.synthesis.seed = 9;
        h.observe(&d, t0 + Duration::from_secs(10));
        assert!(!h.can_redo());
        // Undo inside an open burst goes back to before the burst.
        let e = h.undo(&d).unwrap();
        assert_eq!(e, c);
    }

    #[test]
    fn an_unreadable_workspace_is_never_written_until_save_as() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ws.json");
        // A good autosave copy beside a file that was cut mid-object.
        let mut good = WorkspaceFile {
            corpus: Some("corpus/corpus.json".into()),
            ..Default::default()
        };
        good.params.stage1.gesture_m = Some(4);
        good.save(&autosave_path(&path)).unwrap();
        let damaged = good.to_json().unwrap()[..60].to_owned();
        std::fs::write(&path, &damaged).unwrap();
        let e = Workspace::open(&path).unwrap_err();
        assert!(matches!(e, WorkspaceError::Parse { .. }), "{e}");
        let mut ws = Workspace::unreadable(&path, &e);
        assert_eq!(
            ws.dir(),
            dir.path(),
            "relative paths still resolve from its folder"
        );
        assert_eq!(
            ws.recoverable(),
            Some(good.clone()),
            "the autosave copy is offered"
        );
        // Edits, Save, autosave, a recorded model and "Don't save" leave both files as they were.
        ws.file.params.stage1.m_max = 9;
        let err = ws.save().unwrap_err().to_string();
        assert!(
            err.contains("\"Save as…\" in the Workspace menu") && err.contains("ws.json"),
            "{err}"
        );
        let t0 = Instant::now();
        assert!(ws.tick(t0, Duration::from_secs(1)).is_none());
        assert!(
            ws.tick(t0 + Duration::from_secs(5), Duration::from_secs(1))
                .is_none()
        );
        ws.record_model("models/analysis.json", "fp").unwrap();
        ws.discard_autosave();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), damaged);
        assert_eq!(WorkspaceFile::load(&autosave_path(&path)).unwrap(), good);
        // A failed "Save as" keeps the protection.
        std::fs::write(dir.path().join("file"), "x").unwrap();
        assert!(ws.save_as(&dir.path().join("file/ws.json")).is_err());
        assert!(ws.protected().is_some());
        assert!(ws.save().is_err());
        // "Save as" writes, and lifts the protection.
        let mut twin = ws.clone();
        let other = dir.path().join("mended.json");
        ws.save_as(&other).unwrap();
        assert_eq!(WorkspaceFile::load(&other).unwrap().params.stage1.m_max, 9);
        assert!(ws.protected().is_none());
        ws.save().unwrap();
        // "Save as" over the very file that could not be opened writes it, and keeps its autosave
        // copy (which may hold the only readable version).
        twin.save_as(&path).unwrap();
        assert_eq!(WorkspaceFile::load(&path).unwrap().params.stage1.m_max, 9);
        assert_eq!(WorkspaceFile::load(&autosave_path(&path)).unwrap(), good);
    }

    #[test]
    fn a_failed_save_as_leaves_the_workspace_where_it_was() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("a")).unwrap();
        let path = dir.path().join("a/ws.json");
        let mut ws = Workspace::new(
            WorkspaceFile {
                corpus: Some("corpus/corpus.json".into()),
                ..Default::default()
            },
            Some(path.clone()),
        );
        ws.save().unwrap();
        ws.file.params.stage1.m_max = 7;
        // Under a file, where no folder can be made: the save fails.
        std::fs::write(dir.path().join("file"), "x").unwrap();
        let e = ws.save_as(&dir.path().join("file/ws.json"));
        assert!(e.is_err());
        assert_eq!(ws.path.as_deref(), Some(path.as_path()));
        assert_eq!(
            ws.file.corpus.as_deref(),
            Some("corpus/corpus.json"),
            "paths not rebased"
        );
        assert_eq!(ws.file.params.stage1.m_max, 7, "the edit is kept");
        ws.save().unwrap();
        assert_eq!(WorkspaceFile::load(&path).unwrap().params.stage1.m_max, 7);
    }

    /// Earlier versions wrote a Stage II seed that nothing used: their files still open, and it is no
    /// longer written.
    #[test]
    fn the_unused_stage_two_seed_of_older_files_is_read_and_dropped() {
        let mut v: serde_json::Value =
            serde_json::from_str(&WorkspaceFile::default().to_json().unwrap()).unwrap();
        assert!(v["params"]["stage2"].get("seed").is_none());
        v["params"]["stage2"]["seed"] = 7.into();
        let f = WorkspaceFile::parse(&v.to_string(), Path::new("old.json")).unwrap();
        let again: serde_json::Value = serde_json::from_str(&f.to_json().unwrap()).unwrap();
        assert!(again["params"]["stage2"].get("seed").is_none());
        let saved = WorkspaceFile::parse(&again.to_string(), Path::new("new.json")).unwrap();
        assert_eq!(
            saved, f,
            "the same document, with or without the unused seed"
        );
        assert_eq!(
            again["params"]["stage2"]["m_max"],
            v["params"]["stage2"]["m_max"]
        );
        assert!(
            WorkspaceFile::parse(
                &v.to_string().replace("\"seed\":7", "\"seeds\":7"),
                Path::new("old.json")
            )
            .is_err()
        );
    }

    #[test]
    fn a_field_of_the_wrong_type_is_named_with_its_line() {
        let f = WorkspaceFile::default();
        let text = f
            .to_json()
            .unwrap()
            .replace("\"m_max\": 12", "\"m_max\": \"twelve\"");
        assert_ne!(text, f.to_json().unwrap(), "the test's edit applies");
        let e = WorkspaceFile::parse(&text, Path::new("w.json"))
            .unwrap_err()
            .to_string();
        let line = text.lines().position(|l| l.contains("twelve")).unwrap() + 1;
        assert!(
            e.contains("params.stage1.m_max: invalid type: string \"twelve\"")
                && e.contains(&format!("line {line}")),
            "{e}"
        );
    }

    #[test]
    fn save_autosave_recover() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ws.json");
        let mut ws = Workspace::new(WorkspaceFile::default(), None);
        assert!(ws.is_dirty(), "never saved");
        ws.path = Some(path.clone());
        ws.save().unwrap();
        assert!(!ws.is_dirty());
        ws.file.params.stage1.m_max = 11;
        assert!(ws.is_dirty());
        let t0 = Instant::now();
        assert!(ws.tick(t0, Duration::from_secs(5)).is_none());
        assert!(!autosave_path(&path).exists(), "not yet");
        ws.tick(t0 + Duration::from_secs(6), Duration::from_secs(5));
        assert!(autosave_path(&path).exists());
        // Reopening offers the autosaved edit.
        let reopened = Workspace::open(&path).unwrap();
        let rec = reopened.recoverable().expect("autosave offered");
        assert_eq!(rec.params.stage1.m_max, 11);
        // Saving removes the autosave copy.
        ws.save().unwrap();
        assert!(!autosave_path(&path).exists());
        assert!(Workspace::open(&path).unwrap().recoverable().is_none());
    }

    #[test]
    fn an_unreadable_autosave_copy_is_set_aside_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ws.json");
        WorkspaceFile::default().save(&path).unwrap();
        let auto = autosave_path(&path);
        let cut = "{ \"format_version\": 1, \"params\": {";
        std::fs::write(&auto, cut).unwrap();
        // Newer than the file (a copy older than the file is not offered, readable or not).
        let later = std::time::SystemTime::now() + Duration::from_secs(5);
        std::fs::File::options()
            .write(true)
            .open(&auto)
            .unwrap()
            .set_modified(later)
            .unwrap();
        let mut ws = Workspace::open(&path).unwrap();
        assert!(ws.recoverable().is_none());
        let (aside, why) = ws
            .set_aside_unreadable_autosave()
            .unwrap()
            .expect("reported");
        assert_eq!(aside, dir.path().join("ws.autosave.unreadable.json"));
        assert!(why.contains("ws.autosave.json"), "{why}");
        assert_eq!(std::fs::read_to_string(&aside).unwrap(), cut);
        assert!(!auto.exists());
        // The next autosave writes a fresh copy; the damaged one stays aside.
        ws.file.params.stage1.m_max = 9;
        let t0 = Instant::now();
        ws.tick(t0, Duration::from_secs(1));
        assert!(
            ws.tick(t0 + Duration::from_secs(2), Duration::from_secs(1))
                .is_none()
        );
        assert_eq!(WorkspaceFile::load(&auto).unwrap().params.stage1.m_max, 9);
        assert_eq!(std::fs::read_to_string(&aside).unwrap(), cut);
        // Nothing to set aside once the copy reads.
        assert!(ws.set_aside_unreadable_autosave().unwrap().is_none());
        // A second damaged copy does not replace the first one set aside.
        std::fs::write(&auto, "[").unwrap();
        let why = WorkspaceFile::load(&dir.path().join("none.json")).unwrap_err();
        let protected = Workspace::unreadable(&path, &why);
        let (second, _) = protected
            .set_aside_unreadable_autosave()
            .unwrap()
            .expect("reported");
        assert_eq!(second, dir.path().join("ws.autosave.unreadable.2.json"));
        assert_eq!(std::fs::read_to_string(&second).unwrap(), "[");
        assert_eq!(std::fs::read_to_string(&aside).unwrap(), cut);
        // No copy at all: nothing to report, for a readable or an unreadable workspace.
        assert!(protected.set_aside_unreadable_autosave().unwrap().is_none());
        assert!(ws.set_aside_unreadable_autosave().unwrap().is_none());
    }

    #[test]
    fn save_as_never_writes_over_a_file_the_workspace_reads() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("corpus")).unwrap();
        let corpus = dir.path().join("corpus/corpus.json");
        std::fs::write(&corpus, "{ \"the\": \"corpus\" }").unwrap();
        let mut ws = Workspace::new(
            WorkspaceFile {
                corpus: Some("corpus/corpus.json".into()),
                ..Default::default()
            },
            Some(dir.path().join("ws.json")),
        );
        // Spelt another way than the workspace spells it.
        let e = ws
            .save_as(&dir.path().join("corpus/../corpus/corpus.json"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("corpus manifest") && e.contains("nothing was written"),
            "{e}"
        );
        assert_eq!(
            std::fs::read_to_string(&corpus).unwrap(),
            "{ \"the\": \"corpus\" }"
        );
        assert_eq!(
            ws.path.as_deref(),
            Some(dir.path().join("ws.json").as_path())
        );
        assert!(ws.save_as(&dir.path().join("other.json")).is_ok());
    }

    #[test]
    fn save_as_rebases_relative_paths() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("a/corpus")).unwrap();
        std::fs::create_dir_all(dir.path().join("b/deeper")).unwrap();
        std::fs::write(dir.path().join("a/corpus/corpus.json"), "{}").unwrap();
        let mut ws = Workspace::new(
            WorkspaceFile {
                corpus: Some("corpus/corpus.json".into()),
                ..Default::default()
            },
            Some(dir.path().join("a/ws.json")),
        );
        ws.file.params.tracking.cascade = Some("corpus/face.xml".into());
        ws.save().unwrap();
        ws.save_as(&dir.path().join("b/deeper/ws.json")).unwrap();
        let c = ws.corpus_path().unwrap();
        assert!(c.exists(), "{} resolves", c.display());
        assert_eq!(
            ws.file.corpus.as_deref(),
            Some("../../a/corpus/corpus.json")
        );
        assert_eq!(
            ws.file.params.tracking.cascade.as_deref(),
            Some(Path::new("../../a/corpus/face.xml")),
            "the cascade follows the workspace"
        );
    }

    /// A workspace in `a/ws.json` whose recorded model `a/models/ws.analysis.json` holds `model`.
    fn workspace_with_a_model(dir: &Path, model: &str) -> Workspace {
        std::fs::create_dir_all(dir.join("a/models")).unwrap();
        std::fs::write(dir.join("a/models/ws.analysis.json"), model).unwrap();
        let mut ws = Workspace::new(
            WorkspaceFile {
                models: Models {
                    analysis: Some("models/ws.analysis.json".into()),
                    fingerprint: Some("fnv1a64:0123".into()),
                    ..Default::default()
                },
                ..Default::default()
            },
            Some(dir.join("a/ws.json")),
        );
        ws.save().unwrap();
        ws
    }

    #[test]
    fn a_file_the_workspace_does_not_record_is_set_aside_before_a_model_is_saved_there() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("models/ws.analysis.json");
        assert_eq!(set_aside_unrecorded(&path, None), Ok(None), "nothing there");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, "{ from a newer build").unwrap();
        // The workspace's own recorded model is simply replaced by the next training.
        assert_eq!(set_aside_unrecorded(&path, Some(&path)), Ok(None));
        assert!(path.is_file());
        // Recorded elsewhere (or not at all): kept aside, and said so.
        let other = dir.path().join("elsewhere.json");
        let said = set_aside_unrecorded(&path, Some(&other))
            .unwrap()
            .expect("set aside");
        assert!(said.contains("cannot be read as a model"), "{said}");
        let aside = dir.path().join("models/ws.analysis.unreadable.json");
        assert!(said.contains(&aside.display().to_string()), "{said}");
        assert!(!path.exists());
        assert_eq!(
            std::fs::read_to_string(&aside).unwrap(),
            "{ from a newer build"
        );
    }

    /// A model trained from unsaved settings (the scratch file) goes into place on Save: over the
    /// saved workspace's own model, and a file there that the saved workspace does not record is
    /// moved aside first, not written over. Until then the saved file names its own model. A scratch
    /// file that is gone does not stop the save.
    #[test]
    fn save_moves_the_scratch_model_into_place() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut ws = workspace_with_a_model(d, "saved settings' model");
        let (own, scratch) = (
            d.join("a/models/ws.analysis.json"),
            d.join("a/models/ws.analysis.unsaved.json"),
        );
        assert_eq!(
            scratch_model_file("models/ws.analysis.json"),
            "models/ws.analysis.unsaved.json"
        );
        ws.file.params.stage1.seed += 1;
        std::fs::write(&scratch, "edited settings' model").unwrap();
        ws.record_model("models/ws.analysis.unsaved.json", "fnv1a64:4567")
            .unwrap();
        let on_disk = WorkspaceFile::load(&d.join("a/ws.json")).unwrap();
        assert_eq!(
            on_disk.models.analysis.as_deref(),
            Some("models/ws.analysis.json")
        );
        assert_eq!(on_disk.models.fingerprint.as_deref(), Some("fnv1a64:0123"));
        // Saved without moving it (the workbench moves it only when it was trained from what is
        // saved): the saved record stays, and so does the scratch file.
        ws.save().unwrap();
        let on_disk = WorkspaceFile::load(&d.join("a/ws.json")).unwrap();
        assert_eq!(on_disk.models.fingerprint.as_deref(), Some("fnv1a64:0123"));
        assert!(scratch.exists());
        ws.record_model("models/ws.analysis.unsaved.json", "fnv1a64:4567")
            .unwrap();
        let path = d.join("a/ws.json");
        ws.promote_scratch(&path).unwrap();
        ws.save().unwrap();
        assert!(
            ws.take_notes().is_empty(),
            "its own model is replaced without a note"
        );
        assert_eq!(
            std::fs::read_to_string(&own).unwrap(),
            "edited settings' model"
        );
        assert!(!scratch.exists());
        let on_disk = WorkspaceFile::load(&d.join("a/ws.json")).unwrap();
        assert_eq!(
            on_disk.models.analysis.as_deref(),
            Some("models/ws.analysis.json")
        );
        assert_eq!(on_disk.models.fingerprint.as_deref(), Some("fnv1a64:4567"));

        // A file the saved workspace does not record is kept aside, by the rule a training's save
        // used (`set_aside_unrecorded`): this one is no model, so as `*.unreadable.json` (a model
        // goes to `*.replaced.json`: tests/gui_analysis.rs, the export that sets one aside).
        let mut ws = Workspace::new(WorkspaceFile::default(), Some(d.join("a/ws.json")));
        ws.save().unwrap();
        std::fs::write(&own, "analyze --out").unwrap();
        std::fs::write(&scratch, "trained here").unwrap();
        ws.record_model("models/ws.analysis.unsaved.json", "fnv1a64:89")
            .unwrap();
        ws.promote_scratch(&path).unwrap();
        ws.save().unwrap();
        let notes = ws.take_notes();
        assert!(
            notes
                .iter()
                .any(|n| n.contains("ws.analysis.unreadable.json")),
            "{notes:?}"
        );
        assert_eq!(
            std::fs::read_to_string(d.join("a/models/ws.analysis.unreadable.json")).unwrap(),
            "analyze --out"
        );
        assert_eq!(std::fs::read_to_string(&own).unwrap(), "trained here");

        // A scratch model that is gone: saved all the same, with no model recorded.
        ws.record_model("models/ws.analysis.unsaved.json", "fnv1a64:ab")
            .unwrap();
        ws.promote_scratch(&path).unwrap();
        ws.save().unwrap();
        assert!(ws.take_notes().iter().any(|n| n.contains("is gone")));
        let on_disk = WorkspaceFile::load(&d.join("a/ws.json")).unwrap();
        assert_eq!(on_disk.models.analysis, None);
    }

    #[test]
    fn save_as_takes_the_trained_model_along() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::create_dir_all(d.join("b")).unwrap();
        // Into another folder: the copy has its own model file, with the same bytes.
        let saved = ws.save_as(&d.join("b/copy.json")).unwrap();
        let own = d.join("b/models/copy.analysis.json");
        assert_eq!(saved.model, Some(Ok(own.clone())));
        assert_eq!(std::fs::read_to_string(&own).unwrap(), "the model");
        let written = WorkspaceFile::load(&d.join("b/copy.json")).unwrap();
        assert_eq!(
            written.models.analysis.as_deref(),
            Some("models/copy.analysis.json")
        );
        assert_eq!(written.models.fingerprint.as_deref(), Some("fnv1a64:0123"));
        assert_eq!(ws.file, written);
        // Another model written by the original now is not the copy's.
        std::fs::write(d.join("a/models/ws.analysis.json"), "retrained").unwrap();
        assert_eq!(std::fs::read_to_string(&own).unwrap(), "the model");
        // Into the same folder under another name, then over itself (no copy onto itself).
        let saved = ws.save_as(&d.join("b/second.json")).unwrap();
        assert_eq!(
            saved.model,
            Some(Ok(d.join("b/models/second.analysis.json")))
        );
        assert_eq!(ws.save_as(&d.join("b/second.json")).unwrap().model, None);
        assert_eq!(
            std::fs::read_to_string(d.join("b/models/second.analysis.json")).unwrap(),
            "the model"
        );
    }

    #[test]
    fn a_model_that_cannot_be_copied_is_named_where_it_is_and_a_failed_save_copies_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let original = d.join("a/models/ws.analysis.json");
        let names_original = |ws: &Workspace, at: &str| {
            let written = WorkspaceFile::load(&d.join(at)).unwrap();
            assert_eq!(ws.file, written);
            assert!(!ws.is_dirty());
            assert!(fsutil::same_file(
                &ws.resolve(written.models.analysis.as_deref().unwrap()),
                &original
            ));
        };
        // The new folder's `models` is a file: the model cannot go there. The saved file names the
        // original's model file, as seen from the new folder.
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::create_dir_all(d.join("b")).unwrap();
        std::fs::write(d.join("b/models"), "not a folder").unwrap();
        let why = ws.save_as(&d.join("b/copy.json")).unwrap().model;
        let why = why.unwrap().unwrap_err();
        assert!(
            why.contains("could not be copied")
                && why.contains(&d.join("b/models").display().to_string())
                && why.contains(&original.display().to_string()),
            "{why}"
        );
        names_original(&ws, "b/copy.json");
        assert_eq!(
            std::fs::read_to_string(d.join("b/models")).unwrap(),
            "not a folder"
        );

        // Another file already at the new name (another workspace's model, say) is not written over.
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::create_dir_all(d.join("c/models")).unwrap();
        std::fs::write(d.join("c/models/copy.analysis.json"), "another model").unwrap();
        let why = ws.save_as(&d.join("c/copy.json")).unwrap().model;
        let why = why.unwrap().unwrap_err();
        assert!(why.contains("already holds another file"), "{why}");
        names_original(&ws, "c/copy.json");
        assert_eq!(
            std::fs::read_to_string(d.join("c/models/copy.analysis.json")).unwrap(),
            "another model"
        );
        // The same bytes there already: nothing to copy, and the copy names its own.
        std::fs::write(d.join("c/models/same.analysis.json"), "the model").unwrap();
        assert_eq!(ws.save_as(&d.join("c/same.json")).unwrap().model, None);
        assert_eq!(
            ws.file.models.analysis.as_deref(),
            Some("models/same.analysis.json")
        );

        // The new name is a file the workspace reads (here its tracked angles): not written over.
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::create_dir_all(d.join("f/models")).unwrap();
        std::fs::write(d.join("f/models/copy.analysis.json"), "t,yaw\n").unwrap();
        ws.file.tracked.insert(
            "story1".into(),
            TrackedAngles {
                path: "../f/models/copy.analysis.json".into(),
                source: AnglesSource::Tracker,
                lost_frames: Vec::new(),
            },
        );
        let why = ws.save_as(&d.join("f/copy.json")).unwrap().model;
        let why = why.unwrap().unwrap_err();
        assert!(why.contains("a file the workspace reads"), "{why}");
        names_original(&ws, "f/copy.json");
        assert_eq!(
            std::fs::read_to_string(d.join("f/models/copy.analysis.json")).unwrap(),
            "t,yaw\n"
        );

        // No model file where one is recorded (deleted, or moved aside): nothing to take along, no
        // message, and the copy names its own, which its next training writes.
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::remove_file(&original).unwrap();
        std::fs::create_dir_all(d.join("g")).unwrap();
        assert_eq!(ws.save_as(&d.join("g/copy.json")).unwrap().model, None);
        assert!(!d.join("g/models").exists());
        assert_eq!(
            ws.file.models.analysis.as_deref(),
            Some("models/copy.analysis.json")
        );

        // No model file to take along, and another file at the new name: no model is recorded, and
        // that file is left as it is.
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::remove_file(&original).unwrap();
        std::fs::create_dir_all(d.join("h/models")).unwrap();
        std::fs::write(d.join("h/models/copy.analysis.json"), "another model").unwrap();
        let why = ws.save_as(&d.join("h/copy.json")).unwrap().model;
        assert!(why.unwrap().unwrap_err().contains("no model is recorded"));
        let written = WorkspaceFile::load(&d.join("h/copy.json")).unwrap();
        assert_eq!(
            (written.models.analysis, written.models.fingerprint),
            (None, None)
        );
        assert_eq!(
            std::fs::read_to_string(d.join("h/models/copy.analysis.json")).unwrap(),
            "another model"
        );

        // A save that fails (the name is a folder) writes no model either.
        let mut ws = workspace_with_a_model(d, "the model");
        std::fs::create_dir_all(d.join("e/ws.json")).unwrap();
        assert!(ws.save_as(&d.join("e/ws.json")).is_err());
        assert!(!d.join("e/models").exists());
        assert_eq!(
            ws.file.models.analysis.as_deref(),
            Some("models/ws.analysis.json")
        );
    }

    #[test]
    fn a_model_trained_for_the_old_folder_is_taken_along_or_named_where_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut ws = workspace_with_a_model(d, "old");
        std::fs::create_dir_all(d.join("b")).unwrap();
        ws.save_as(&d.join("b/copy.json")).unwrap();
        // The model that finished training for the old folder, after the "Save as" (which took the
        // old one along): it replaces the copy's own model file.
        assert_eq!(
            std::fs::read_to_string(d.join("b/models/copy.analysis.json")).unwrap(),
            "old"
        );
        std::fs::write(d.join("a/models/ws.analysis.json"), "new").unwrap();
        let why = ws
            .take_model_along(&d.join("a/models/ws.analysis.json"), "fnv1a64:4567")
            .unwrap();
        assert_eq!(why, None);
        let own = d.join("b/models/copy.analysis.json");
        assert_eq!(std::fs::read_to_string(&own).unwrap(), "new");
        let written = WorkspaceFile::load(&d.join("b/copy.json")).unwrap();
        assert_eq!(
            written.models.analysis.as_deref(),
            Some("models/copy.analysis.json")
        );
        assert_eq!(written.models.fingerprint.as_deref(), Some("fnv1a64:4567"));
        // Another file at the new name that the workspace does not record is not written over,
        // neither by the "Save as" nor after it.
        let mut other = workspace_with_a_model(d, "new");
        std::fs::create_dir_all(d.join("c/models")).unwrap();
        std::fs::write(d.join("c/models/other.analysis.json"), "another model").unwrap();
        let why = other.save_as(&d.join("c/other.json")).unwrap().model;
        assert!(
            why.unwrap()
                .unwrap_err()
                .contains("already holds another file")
        );
        let why = other
            .take_model_along(&d.join("a/models/ws.analysis.json"), "fnv1a64:4567")
            .unwrap()
            .expect("not taken along");
        assert!(why.contains("already holds another file"), "{why}");
        assert_eq!(
            std::fs::read_to_string(d.join("c/models/other.analysis.json")).unwrap(),
            "another model"
        );
        let written = WorkspaceFile::load(&d.join("c/other.json")).unwrap();
        assert_eq!(
            written.models.analysis.as_deref(),
            Some("../a/models/ws.analysis.json")
        );
        assert_eq!(written.models.fingerprint.as_deref(), Some("fnv1a64:4567"));
        assert_eq!(other.file, written);
        // Where it cannot go (a folder in the way), it is recorded where it is.
        std::fs::remove_file(&own).unwrap();
        std::fs::create_dir_all(&own).unwrap();
        let why = ws
            .take_model_along(&d.join("a/models/ws.analysis.json"), "fnv1a64:89ab")
            .unwrap()
            .expect("not taken along");
        assert!(why.contains("copy.analysis.json"), "{why}");
        let written = WorkspaceFile::load(&d.join("b/copy.json")).unwrap();
        assert_eq!(
            written.models.analysis.as_deref(),
            Some("../a/models/ws.analysis.json")
        );
        assert_eq!(written.models.fingerprint.as_deref(), Some("fnv1a64:89ab"));
    }

    #[test]
    fn old_files_without_a_model_load_and_record_model_saves_only_the_model() {
        // A workspace written before the trained-model fields existed.
        let old = r#"{ "format_version": 1, "corpus": "c.json",
            "models": { "gesture": "models/gesture.json" } }"#;
        let f = WorkspaceFile::parse(old, Path::new("old.json")).unwrap();
        assert_eq!(f.models.gesture.as_deref(), Some("models/gesture.json"));
        assert_eq!((f.models.analysis, f.models.fingerprint), (None, None));

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.json");
        WorkspaceFile::default().save(&path).unwrap();
        let mut ws = Workspace::open(&path).unwrap();
        ws.file.params.stage1.seed = 99; // an unsaved edit
        ws.record_model("models/analysis.json", "fp1").unwrap();
        let on_disk = WorkspaceFile::load(&path).unwrap();
        assert_eq!(
            on_disk.models.analysis.as_deref(),
            Some("models/analysis.json")
        );
        assert_eq!(on_disk.models.fingerprint.as_deref(), Some("fp1"));
        assert_eq!(on_disk.params.stage1.seed, Stage1Params::default().seed);
        assert_eq!(ws.file.models.fingerprint.as_deref(), Some("fp1"));
        assert!(ws.is_dirty(), "the unsaved edit is still unsaved");
    }
}
