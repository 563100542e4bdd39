//! What the analysis panels show, in the workbench's own terms: the Stage I results per stream (the α/β
//! sweep against M with the suggested and the chosen M, frame labels per story, segments with their
//! log-likelihoods, per-pattern mean ± std trajectories — §3.1, Figs. 6–9), the Stage II results (α, β,
//! ε_n against M, the emission matrices of Γgp — §3.2, Figs. 10–11), and synthesis (§4, Table 1).
//!
//! The panels read only these types; [`super::engine`] fills them from the core's analysis API.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::gesture::angles::HeadAngles;

use super::workspace::Stream;

/// One model order of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    pub m: usize,
    pub alpha: f64,
    pub beta: f64,
    /// Stage II only: ε_n of the synthesis with this Γgp (Fig. 10).
    pub eps_n: Option<f64>,
    /// α, β and ε_n min–max normalised over the sweep (the curves of Figs. 6, 8 and 10; Stage II's M is
    /// suggested near their crossing, Stage I's at the knee of α or at the crossing).
    pub alpha_norm: f64,
    pub beta_norm: f64,
    pub eps_n_norm: Option<f64>,
}

/// A sweep over M with the analysis's suggestion and the order in use.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub rows: Vec<SweepRow>,
    pub suggested_m: Option<usize>,
    /// How the suggestion was found, in words (the rule, and what the other Stage I rule gives).
    pub suggestion_rule: String,
    /// Stage I: the other rule and its M, when it differs from `suggested_m` (marked on the plot).
    pub other_rule: Option<(crate::analysis::select::MRule, usize)>,
    pub chosen_m: usize,
}

/// Mean ± std of the features along one pattern, over its segments resampled to a common length
/// (Figs. 7 and 9).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub label: usize,
    /// Segments averaged.
    pub count: usize,
    /// Mean segment duration (s).
    pub mean_duration_s: f64,
    /// `mean[channel][k]`, `std[channel][k]` over normalised time k = 0..len.
    pub mean: Vec<Vec<f64>>,
    pub std: Vec<Vec<f64>>,
}

/// A segment ε_l of a story: frames `start..end` at the stream's rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub story: String,
    pub label: usize,
    pub start: usize,
    pub end: usize,
    /// log P(ε_l | λ_label) on the best path.
    pub log_likelihood: f64,
}

impl Segment {
    pub fn duration_s(&self, rate_hz: f64) -> f64 {
        (self.end - self.start) as f64 / rate_hz
    }
}

/// Stage I of one stream.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamResult {
    pub stream: Stream,
    pub sweep: Sweep,
    /// Frame rate of `labels` and `segments` (the gesture rate; prosody labels are downsampled to it).
    pub rate_hz: f64,
    pub labels: BTreeMap<String, Vec<Option<usize>>>,
    pub segments: Vec<Segment>,
    pub trajectories: Vec<Trajectory>,
    /// Names of the trajectory channels (θ, φ, ψ for gesture; V, I for prosody).
    pub channels: Vec<String>,
}

impl StreamResult {
    pub fn patterns(&self) -> usize {
        self.sweep.chosen_m
    }

    pub fn segments_of(&self, label: usize) -> impl Iterator<Item = (usize, &Segment)> {
        self.segments
            .iter()
            .enumerate()
            .filter(move |(_, s)| s.label == label)
    }
}

/// Stage II: Γgp.
#[derive(Debug, Clone, PartialEq)]
pub struct JointResult {
    pub sweep: Sweep,
    pub states_per_branch: usize,
    /// `gesture[state][label]` = P(ℓ^g = label | state), states in branch order (branch-major).
    pub gesture_emissions: Vec<Vec<f64>>,
    pub prosody_emissions: Vec<Vec<f64>>,
    pub labels: BTreeMap<String, Vec<Option<usize>>>,
}

/// One row of the Table 1 comparison: mean and std over trials.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodScores {
    pub method: String,
    pub eps_n: [f64; 2],
    pub eps_m: [f64; 2],
    pub eps_e: [f64; 2],
}

/// A synthesis from one speech file.
#[derive(Debug, Clone)]
pub struct SynthesisResult {
    /// The story whose speech was used, when it is one of the corpus's.
    pub story: Option<String>,
    pub wav: std::path::PathBuf,
    pub audio: Arc<crate::audio::Audio>,
    pub synthesized: Arc<HeadAngles>,
    /// The recorded angles of that speech, when known.
    pub original: Option<Arc<HeadAngles>>,
    pub seed: u64,
}

/// Everything the analysis panels show for the current workspace.
#[derive(Default, Clone)]
pub struct AnalysisState {
    pub gesture: Option<StreamResult>,
    pub prosody: Option<StreamResult>,
    pub joint: Option<JointResult>,
    pub synthesis: Option<SynthesisResult>,
    /// The evaluation on the test split (Table 1): Γgp, IOHMM and the reference points.
    pub evaluation: Option<Vec<MethodScores>>,
    /// Why the analysis could not run (e.g. no angles yet), for the panels to say.
    pub unavailable: Option<String>,
    /// Why the workspace's saved model was not used (missing, stale or unreadable), for the panels.
    pub model_note: Option<String>,
    /// The core's intermediate results behind these views.
    pub engine: super::engine::EngineState,
}

impl AnalysisState {
    /// Drops every result that depends on Stage I (a new sweep is coming).
    pub fn clear_from_stage1(&mut self) {
        self.gesture = None;
        self.prosody = None;
        self.clear_from_stage2();
    }

    /// Drops every result that depends on Stage II.
    pub fn clear_from_stage2(&mut self) {
        self.joint = None;
        self.synthesis = None;
        self.evaluation = None;
        self.engine.clear_from_stage2();
    }

    pub fn stream(&self, s: Stream) -> Option<&StreamResult> {
        match s {
            Stream::Gesture => self.gesture.as_ref(),
            Stream::Prosody => self.prosody.as_ref(),
            Stream::Joint => None,
        }
    }
}
