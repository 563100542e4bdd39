//! The two-stage analysis of §3 on a corpus, and the saved model a user looks at.
//!
//! - **Stage I** (§3.1, eqs. 10–16): f^g (eq. 1, video rate) and f^p (§2.2, 100 Hz) of the training
//!   stories train Λg (N = 10) and Λp (N = 5), parallel left-to-right HMMs with diagonal Gaussians
//!   ([`crate::hmm::ParallelGaussianHmm`]). Each is swept over M (default 2..=12) with α and β
//!   ([`stage1::stage1_sweep`]); M is suggested at the knee of α, or at the crossing of the
//!   min–max-normalised curves as in §5.2 ([`select`]), and may be overridden; Viterbi decoding
//!   gives the frame labels ℓ^g and ℓ^p, ℓ^p downsampled to the video rate with
//!   [`crate::time::resample_nearest`] ([`stage1::stage1_choose`]).
//! - **Stage II** (§3.2, eqs. 17–18): Γgp (N = 4), a discrete two-stream parallel HMM on the joint label
//!   stream [ℓ^g, ℓ^p], swept over M with α, β and ε_n of held-out synthesis (Fig. 10;
//!   [`stage2::stage2_sweep`]); M suggested no smaller than M_Λg; the chosen Γgp is split into Γg and Γp
//!   for synthesis ([`stage2::stage2_choose`]).
//! - **The model** ([`AnalysisModel`], JSON with a `format_version`): every sweep curve, the chosen M's
//!   and how they were chosen, Λg, Λp, Γgp, the segments and labels of every training story, per-pattern
//!   mean ± std trajectories (Figs. 7 and 9), Γgp's emission matrices (Fig. 11), the pooled prosody
//!   statistics used to normalise new speech, and the pattern names the user gave.
//! - **Evaluation** (§5.3, Table 1): [`evaluate`].
//!
//! The GUI and the CLI call the same few functions, in this order (each long one takes a
//! [`Control`] for progress and cancellation and uses both cores):
//! [`data::load_corpus_data`] → [`stage1::stage1_sweep`] → [`stage1::stage1_choose`] →
//! [`stage2::stage2_sweep`] → [`stage2::stage2_choose`] → [`AnalysisModel::assemble`]; or [`analyze`],
//! which does all of it with the suggested or given M's. Then [`crate::synthesis::synthesize`] and
//! [`evaluate::evaluate`].
//!
//! **How much data an M needs.** A branch is a recurring pattern only if it can be seen several times:
//! with M branches of N states, a stream of T frames gives each state T/(M·N) frames when branches are
//! used equally. M is refused below [`MIN_FRAMES_PER_STATE`] = 5 frames per state (5 complete passes of
//! each branch at its shortest) — T ≥ 5·M·N: with N = 10 at 30 fps that is 1.67·M seconds of head motion,
//! with N = 5 at 100 Hz 0.25·M seconds of speech. A sweep's range is cut to the M's the data supports
//! (reported in the sweep); an explicit M beyond it is an error that says how many frames it needs.

pub mod data;
pub mod evaluate;
pub mod model;
pub mod recovery;
pub mod select;
mod split;
pub mod stage1;
pub mod stage2;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use data::{CorpusData, StoryData, load_corpus_data, prosody_for_speech};
pub use model::{AnalysisModel, MODEL_FORMAT_VERSION, PatternNames, PatternTrajectory};
pub use select::{CurvePoint, Suggestion};
pub use stage1::{Stage1, Stage1Sweep, StreamSweep, stage1_choose, stage1_sweep};
pub use stage2::{Stage2, Stage2Sweep, stage2_choose, stage2_sweep};

use crate::corpus::Corpus;
use crate::progress::{Cancelled, Control};
use crate::prosody::ProsodyParams;
use crate::synthesis::SynthesisParams;

/// Frames per state below which an M is refused (see the module docs).
pub const MIN_FRAMES_PER_STATE: usize = 5;

/// Frames a stream needs for M branches of N states: [`MIN_FRAMES_PER_STATE`] · M · N.
pub fn frames_needed(m: usize, n: usize) -> usize {
    MIN_FRAMES_PER_STATE * m * n
}

/// The largest M a stream of `frames` frames supports with N states (0 if none).
pub fn max_supported_m(frames: usize, n: usize) -> usize {
    frames / (MIN_FRAMES_PER_STATE * n.max(1))
}

/// The three label streams of the analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stream {
    /// ℓ^g, Λg (Stage I).
    Gesture,
    /// ℓ^p, Λp (Stage I).
    Prosody,
    /// ℓ^gp, Γgp (Stage II).
    Joint,
}

impl Stream {
    pub fn name(self) -> &'static str {
        match self {
            Stream::Gesture => "gesture",
            Stream::Prosody => "prosody",
            Stream::Joint => "joint",
        }
    }
}

impl std::fmt::Display for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the number of patterns of a stream is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PatternChoice {
    /// The suggestion of the sweep ([`select`]).
    #[default]
    Auto,
    /// This M, whatever the curves say (retrained if outside the swept range).
    Fixed(usize),
}

impl std::str::FromStr for PatternChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Self::Auto);
        }
        match s.parse::<usize>() {
            Ok(m) if m >= 1 => Ok(Self::Fixed(m)),
            _ => Err(format!(
                "`{s}` is neither `auto` nor a number of patterns >= 1"
            )),
        }
    }
}

/// An inclusive range of M values to sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MRange {
    pub min: usize,
    pub max: usize,
}

impl MRange {
    pub fn new(min: usize, max: usize) -> Self {
        Self { min, max }
    }
}

/// `2..12`, as `analyze --gesture-range` reads it.
impl std::fmt::Display for MRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}..{}", self.min, self.max)
    }
}

/// Every setting of the analysis (defaults in brackets: the paper's values where it gives them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisParams {
    /// N of Λg (default 10): the minimum gesture duration in frames (1/3 s at 30 fps, §3.1).
    pub gesture_states: usize,
    /// N of Λp (default 5; §3.1).
    pub prosody_states: usize,
    /// N of Γgp (default 4; §5.2.3).
    pub joint_states: usize,
    /// Swept M of Λg (default 2..=12).
    pub gesture_range: MRange,
    /// Swept M of Λp (default 2..=12).
    pub prosody_range: MRange,
    /// Swept M of Γgp (default 2..=12).
    pub joint_range: MRange,
    /// Seeded restarts of every HMM fit (default 4).
    pub restarts: usize,
    /// Baum–Welch iteration cap of every HMM fit (default 100).
    pub max_iterations: usize,
    /// Convergence tolerance of every HMM fit, nats per frame (default 1e-4). The restarts of one M differ by
    /// 10⁻¹ nats per frame, so iterating past 10⁻⁴ buys nothing visible and costs half the sweep.
    pub tolerance: f64,
    /// Base seed of every fit (and of the held-out synthesis of Stage II) (default 0).
    pub seed: u64,
    /// Prosody stream settings (§2.2); the pooled statistics are filled in by the analysis.
    pub prosody: ProsodyParams,
    /// Synthesis settings used for the held-out ε_n of the Stage II sweep (§4).
    pub synthesis: SynthesisParams,
    /// Synthesis trials averaged per M for the held-out ε_n (default 5).
    pub eps_n_trials: usize,
    /// Stream weights [κ_g, κ_p] of Γgp's joint emission, eq. 18 [1, 1] ("which may be set to unity").
    /// They weight the gesture and prosody label streams in training Γgp (and its α, β); the one-stream
    /// Γp that synthesis splits off decodes the prosody labels alone, unweighted.
    #[serde(default = "unit_stream_weights", skip_serializing_if = "is_unit")]
    pub stream_weights: [f64; 2],
    /// How Stage I suggests M (default the knee of α; [`select::MRule`]). A model file without the
    /// field was made with the crossing rule, the only one before.
    #[serde(default = "select::MRule::of_older_files")]
    pub m_rule: select::MRule,
}

fn unit_stream_weights() -> [f64; 2] {
    [1.0, 1.0]
}

fn is_unit(w: &[f64; 2]) -> bool {
    *w == [1.0, 1.0]
}

impl Default for AnalysisParams {
    fn default() -> Self {
        Self {
            gesture_states: 10,
            prosody_states: 5,
            joint_states: 4,
            gesture_range: MRange::new(2, 12),
            prosody_range: MRange::new(2, 12),
            joint_range: MRange::new(2, 12),
            restarts: 4,
            max_iterations: 100,
            tolerance: 1e-4,
            seed: 0,
            prosody: ProsodyParams::default(),
            synthesis: SynthesisParams::default(),
            eps_n_trials: 5,
            stream_weights: unit_stream_weights(),
            m_rule: select::MRule::default(),
        }
    }
}

/// The user's choice of M for each stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Choices {
    pub gesture: PatternChoice,
    pub prosody: PatternChoice,
    pub joint: PatternChoice,
}

/// Everything that can go wrong in the analysis, synthesis and evaluation.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error("{}: the corpus has no training story (set `split` to `train` for at least one)", corpus.display())]
    NoTrainingStories { corpus: PathBuf },
    #[error("the corpus has no story in the `{split}` split")]
    NoStoriesInSplit { split: &'static str },
    #[error("story `{story}` has {frames} head-motion frames; at least 2 are needed")]
    StoryTooShort { story: String, frames: usize },
    #[error(
        "story `{story}`: head motion at {rate_hz} Hz, but the other stories are at {expected_hz} Hz; \
         resample it so that every story has the same video rate"
    )]
    MixedRates {
        story: String,
        rate_hz: f64,
        expected_hz: f64,
    },
    #[error(
        "too little {stream} data for M = {m} patterns of N = {n} states: the training data has {frames} \
         frames, M = {m} needs at least {needed} ({MIN_FRAMES_PER_STATE} per state); \
         with this data M can be at most {max_m}"
    )]
    TooLittleData {
        stream: Stream,
        m: usize,
        n: usize,
        frames: usize,
        needed: usize,
        max_m: usize,
    },
    #[error("invalid {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    #[error(
        "the speech is too short: {}{frames} {what} frames, synthesis needs at least {needed}",
        lasting(*.duration_s)
    )]
    SpeechTooShort {
        /// The speech's duration, when the step that found it short knows it.
        duration_s: Option<f64>,
        frames: usize,
        what: &'static str,
        needed: usize,
    },
    #[error("story `{story}` is not in the model (its training stories are: {known})")]
    UnknownStory { story: String, known: String },
    #[error("{path}: not an analysis model: {message}")]
    ModelFormat { path: String, message: String },
    #[error(
        "{path}: analysis model format_version {found} is not supported (this build reads version {supported})"
    )]
    UnsupportedFormatVersion {
        path: String,
        found: u64,
        supported: u32,
    },
    #[error(transparent)]
    Corpus(#[from] crate::corpus::CorpusError),
    #[error(transparent)]
    Prosody(#[from] crate::prosody::ProsodyError),
    #[error(transparent)]
    Hmm(#[from] crate::hmm::HmmError),
    #[error("story `{story}` ({stream}): {source}")]
    HmmInStory {
        story: String,
        stream: &'static str,
        #[source]
        source: crate::hmm::HmmError,
    },
    #[error("story `{story}`: {source}")]
    InStory {
        story: String,
        #[source]
        source: Box<AnalysisError>,
    },
    #[error(transparent)]
    Iohmm(#[from] crate::hmm::iohmm::IohmmError),
    #[error(transparent)]
    Filter(#[from] crate::signal::filters::FilterError),
    #[error(transparent)]
    Metric(#[from] crate::metrics::MetricError),
    #[error(transparent)]
    Audio(#[from] crate::audio::AudioError),
    #[error(transparent)]
    File(#[from] crate::fsutil::FileError),
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// "1.234 s gives " for a known duration, "it gives " otherwise.
fn lasting(duration_s: Option<f64>) -> String {
    duration_s.map_or_else(|| "it gives ".into(), |d| format!("{d:.3} s gives "))
}

impl AnalysisError {
    /// An HMM error about sequence `k` of a fit over `ids`' streams, as an error naming story `ids[k]`
    /// (other errors pass through).
    pub(crate) fn in_story(self, ids: &[&str], stream: &'static str) -> Self {
        match self {
            AnalysisError::Hmm(source) => match source.sequence().and_then(|k| ids.get(k)) {
                Some(id) => AnalysisError::HmmInStory {
                    story: (*id).to_owned(),
                    stream,
                    source,
                },
                None => AnalysisError::Hmm(source),
            },
            other => other,
        }
    }

    /// An error from work on story `id` alone, as an error naming that story: an HMM error with the
    /// stream it was about, any other error as it is (a cancel, or an error that already names a story,
    /// passes through).
    pub(crate) fn for_story(self, id: &str, stream: &'static str) -> Self {
        match self {
            AnalysisError::Hmm(source) => AnalysisError::HmmInStory {
                story: id.to_owned(),
                stream,
                source,
            },
            e @ (AnalysisError::Cancelled(_)
            | AnalysisError::HmmInStory { .. }
            | AnalysisError::InStory { .. }) => e,
            other => AnalysisError::InStory {
                story: id.to_owned(),
                source: Box::new(other),
            },
        }
    }
}

/// The whole analysis of a corpus: features, Stage I sweeps and choice, Stage II sweep and choice, the
/// assembled model. `choices` overrides the suggested M's.
pub fn analyze(
    corpus: &Corpus,
    params: &AnalysisParams,
    choices: Choices,
    ctl: &Control,
) -> Result<AnalysisModel, AnalysisError> {
    let data = load_corpus_data(corpus, &params.prosody, ctl)?;
    analyze_data(&data, params, choices, ctl)
}

/// [`analyze`] on already loaded streams.
pub fn analyze_data(
    data: &CorpusData,
    params: &AnalysisParams,
    choices: Choices,
    ctl: &Control,
) -> Result<AnalysisModel, AnalysisError> {
    let sweep1 = stage1_sweep(data, params, ctl)?;
    let s1 = stage1_choose(data, &sweep1, choices.gesture, choices.prosody, params, ctl)?;
    let sweep2 = stage2_sweep(data, &s1, params, ctl)?;
    let s2 = stage2_choose(&s1, &sweep2, choices.joint, params, ctl)?;
    AnalysisModel::assemble(data, params, &sweep1, &s1, &sweep2, &s2)
}
