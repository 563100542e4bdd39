//! The objective evaluation of §5.3 (Table 1) and the measures modern work adds.
//!
//! For every story of the evaluated split (the test split by default) the speech is turned into ℓ^p by
//! the model's Λp (normalised with the story's own statistics, or the training speaker's:
//! [`EvaluateParams::speech_stats`]), and four ways of producing the head
//! motion are compared with the original angles:
//! - **`gamma_gp`** — the paper's synthesis (§4): Γp Viterbi → eq. 19 → Λg generation → smoothing;
//! - **`iohmm`** — the baseline of §5.3: a fully connected discrete IOHMM (Bengio–Frasconi, EM;
//!   [`crate::hmm::iohmm`]) with M_Γgp·N_Γgp states (24 in the paper) replaces Γgp: input ℓ^p, output ℓ^g,
//!   trained on the same training label streams (stored in the model) and decoding ℓ^g by its posterior
//!   ([`crate::hmm::iohmm::Iohmm::predict`]); the *same* Λg generation and smoothing follow, so only the
//!   prosody→gesture mapping differs;
//! - **`random_segments`** — a reference that ignores the speech: gesture patterns drawn from their prior
//!   (the entry probabilities π of Λg) with durations drawn from that pattern's Stage I segment durations
//!   in the training data, then the same generation and smoothing;
//! - **`mean_pose`** — the constant mean training pose (what a still head scores);
//! - **`oracle_labels`** — a ceiling, not a method: the same generation from the Λg Viterbi labels of the
//!   *original* test motion, i.e. what any prosody→gesture mapping would score if it predicted ℓ^g
//!   perfectly. The gap between it and `gamma_gp` is the mapping's; its gap to zero is Λg generation's.
//! - **`oracle_degraded`** — beyond the paper, a yardstick between those two: the oracle labels with each
//!   oracle segment kept with probability `keep` ([`EvaluateParams::oracle_keep`], default 0.75, 0.5,
//!   0.25) and otherwise replaced by *another* pattern, drawn in proportion to the training frame shares
//!   of the other patterns (a fresh draw every trial), then the same generation. Each row reports the
//!   frame agreement it reached with the oracle labels, so `label_agreement.gamma_gp` can be read against
//!   it: how well a prosody→gesture mapping must label the frames before its generated motion beats,
//!   say, the mean pose on ε_e on this corpus.
//!
//! - **`gamma_gp_expected`** — beyond the paper, a yardstick for the squared-error measures: the
//!   frame-wise mean, over the trials, of Γgp's motion with its gesture labels read along a state path
//!   *drawn* from Γp's posterior ([`crate::synthesis::LabelDecoding::Sampled`]; the Γgp row's own
//!   draws when its rule is already that one), then the same generation. It estimates the model's
//!   expected motion given the speech, E[angles | ℓ^p], which no single trial is. A generator that draws
//!   full-size gestures from even the right distribution is charged for that distribution's spread:
//!   in squared error twice as much as its mean is, and in the mean distances ε_m and ε_e at least as
//!   much (they are convex in the motion). So it says whether Γgp *knows* more about the motion
//!   than a still head does, where the Γgp row says how well its lively motion scores. It is one
//!   motion (std 0) and it is damped (see its diversity): not an animation.
//! - **`iohmm_expected`** — the same yardstick for the IOHMM, so that the two mappings are compared
//!   like for like: the mean of its motion along state paths *drawn* from P(s | ℓ^p), each state read
//!   as its most probable gesture label as eq. 19 reads Γgp's ([`Iohmm::sample_outputs`] with
//!   [`OutputDraw::MostLikely`]), rather than the frame-wise posterior decoding of the `iohmm` row.
//!
//! Each method is run `trials` times (default 100; trial t uses seed `seed + t`, one ChaCha8 stream per
//! method), and every measure is reported as [mean, std] over trials (std with n − 1) — Table 1's layout:
//! ε_n (eq. 20), ε_m (eq. 21, Σ = covariance of the original angles of the whole split), ε_e (degrees).
//! Stories are synthesized one by one and the measures are computed over their concatenation. Beyond the
//! paper: per-axis diversity (std synthesized / std original), the ratio of mean absolute angular
//! velocities, and the lag (s) maximising the correlation between motion energy ‖e_k − e_{k−1}‖ and
//! speech intensity (dB at the video rate, floored 30 dB below the speaker's mean so silence does not
//! dominate), searched within ±`max_lag_s`, with the original angles' lag for reference.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::data::{StoryData, load_split};
use super::{AnalysisError, AnalysisModel};
use crate::corpus::{Corpus, Split};
use crate::hmm::iohmm::{Iohmm, IohmmParams, OutputDraw};
use crate::metrics::{self, MeanStd};
use crate::progress::Control;
use crate::synthesis::{
    LabelDecoding, SpeechStats, SynthesisParams, generate_angles, predict_gesture_labels,
    prosody_labels,
};
use crate::time::{PROSODY_RATE_HZ, resample_nearest};

/// Settings of the evaluation (defaults in brackets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluateParams {
    /// Synthesis trials per method (default 100).
    pub trials: usize,
    /// Base seed; trial t uses `seed + t` (default 0).
    pub seed: u64,
    /// Synthesis settings (Δ, filters, duration rule); the seed field is ignored [model's].
    pub synthesis: SynthesisParams,
    /// IOHMM states; None = M_Γgp · N_Γgp (the paper: 24 = 6 · 4).
    pub iohmm_states: Option<usize>,
    /// Largest lag searched for the motion–intensity correlation (s) (default 1.0).
    pub max_lag_s: f64,
    /// Keep probabilities of the degraded-oracle rows (module docs) [0.75, 0.5, 0.25]; empty = none.
    pub oracle_keep: Vec<f64>,
    /// Whose statistics normalise each test story's speech in [`evaluate_corpus`] [its own, as
    /// [`crate::synthesis::synthesize`] normalises it; `Model` = the training speaker's pooled
    /// statistics]; [`evaluate`] scores the stories as they were read. Measured (`evaluate --speech-stats own|model`): on the synthetic
    /// speaker, seeds 1–6, Γgp's mean ε_n is 0.582 either way and its mean ε_e 9.42° (own) against
    /// 9.63°; on talking_heads andrew (clip 1 → clip 2) Γgp's label agreement is 37 % against 16 %.
    /// (`synthesis.speech_stats` is not read here.)
    #[serde(default)]
    pub speech_stats: SpeechStats,
}

impl Default for EvaluateParams {
    fn default() -> Self {
        Self {
            trials: 100,
            seed: 0,
            synthesis: SynthesisParams::default(),
            iohmm_states: None,
            max_lag_s: 1.0,
            oracle_keep: vec![0.75, 0.5, 0.25],
            speech_stats: SpeechStats::Own,
        }
    }
}

/// The measures of one method, [mean, std] over trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodScores {
    pub eps_n: [f64; 2],
    pub eps_m: [f64; 2],
    /// Degrees.
    pub eps_e: [f64; 2],
    /// Per axis θ, φ, ψ: std synthesized / std original.
    pub diversity: [[f64; 2]; 3],
    pub velocity_ratio: [f64; 2],
    /// Lag (s) of the best motion-energy/intensity correlation (None for a still head).
    pub lag_s: Option<[f64; 2]>,
    pub lag_correlation: Option<[f64; 2]>,
}

/// Reference numbers of the original motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OriginalStats {
    pub std_deg: [f64; 3],
    /// Mean absolute angular velocity per axis (°/s).
    pub velocity_deg_s: [f64; 3],
    pub lag_s: Option<f64>,
    pub lag_correlation: Option<f64>,
}

/// The evaluation (the `evaluate --json` output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub split: Split,
    pub stories: Vec<String>,
    pub frames: usize,
    pub rate_hz: f64,
    pub trials: usize,
    pub seed: u64,
    pub gamma_gp: MethodScores,
    pub iohmm: MethodScores,
    pub random_segments: MethodScores,
    pub mean_pose: MethodScores,
    pub oracle_labels: MethodScores,
    /// The mean over the trials of Γgp's motion along sampled label paths (module docs); one motion,
    /// so every std is 0. None in evaluations saved before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_gp_expected: Option<MethodScores>,
    /// The same for the IOHMM: the mean over the trials of its motion along drawn state paths, each
    /// state read as its most probable label (module docs), so that the two mappings' expected
    /// motions can be compared like for like. None in evaluations saved before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iohmm_expected: Option<MethodScores>,
    /// The oracle labels degraded segment by segment, one row per [`EvaluateParams::oracle_keep`].
    #[serde(default)]
    pub oracle_degraded: Vec<DegradedOracle>,
    pub original: OriginalStats,
    pub iohmm_states: usize,
    /// Per-frame training log-likelihood of the IOHMM.
    pub iohmm_train_loglik: f64,
    /// Fraction of frames where the predicted ℓ^g of Γgp and of the IOHMM agree with the Stage I labels
    /// of the original motion (Λg Viterbi on the test angles).
    pub label_agreement: LabelAgreement,
    /// How often each gesture pattern is predicted, against the test motion's own labels and the
    /// training labels: a mapping that agrees poorly often over-predicts one pattern.
    #[serde(default)]
    pub label_shares: LabelShares,
    /// What in the test stories evaluated without error but deserves a look (silent speech, a still
    /// head): [`super::data::story_warnings`]. Always in the JSON (an empty list when there are none), as
    /// in `analyze --json`.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// How the test speech was normalised, when [`evaluate_corpus`] read it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speech_stats: Option<SpeechStats>,
}

/// Share of frames per gesture label (index = Λg pattern), each summing to 1 over the patterns.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LabelShares {
    /// Γgp's predicted ℓ^g on the test split (for a sampled label rule: the base seed's draw).
    pub gamma_gp: Vec<f64>,
    /// The IOHMM's predicted ℓ^g on the test split.
    pub iohmm: Vec<f64>,
    /// Λg's Viterbi labels of the test motion (what `label_agreement` compares with).
    pub oracle: Vec<f64>,
    /// The Stage I labels of the training stories.
    pub training: Vec<f64>,
}

/// One degraded-oracle row (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DegradedOracle {
    /// Probability that an oracle segment keeps its label.
    pub keep: f64,
    /// Fraction of frames whose label equals the oracle label, [mean, std] over trials.
    pub agreement: [f64; 2],
    pub scores: MethodScores,
}

/// Agreement of predicted gesture labels with the Λg decoding of the original motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelAgreement {
    /// Γgp's (for a sampled label rule: the mean over the trials' draws).
    pub gamma_gp: f64,
    pub iohmm: f64,
    /// The frequency of the most common training label: what always guessing it scores.
    pub majority: f64,
}

/// Evaluates a model on a split of a corpus (the stories' speech normalised as
/// [`EvaluateParams::speech_stats`] says).
pub fn evaluate_corpus(
    model: &AnalysisModel,
    corpus: &Corpus,
    split: Split,
    params: &EvaluateParams,
    ctl: &Control,
) -> Result<Evaluation, AnalysisError> {
    let prosody = params.speech_stats.prosody_params(&model.prosody_params);
    let stories = load_split(corpus, split, &prosody, ctl)?;
    let mut e = evaluate(model, &stories, split, params, ctl)?;
    e.speech_stats = Some(params.speech_stats);
    Ok(e)
}

/// Per test story: what every trial needs.
struct Prepared<'a> {
    story: &'a StoryData,
    /// ℓ^p at the video rate.
    prosody: Vec<usize>,
    gamma_labels: Vec<usize>,
    iohmm_labels: Vec<usize>,
    oracle_labels: Vec<usize>,
    intensity: Vec<f64>,
}

/// Most IOHMM states accepted.
pub const MAX_IOHMM_STATES: usize = 1000;

/// The most synthesis trials one evaluation runs (each trial synthesizes the whole test split).
pub const MAX_TRIALS: usize = 100_000;

/// The most degraded-oracle rows one evaluation runs; their random streams (5, 6, …) then stay below
/// the expected motions' ones.
pub const MAX_ORACLE_KEEP: usize = 100;

/// The random stream of the expected motion's generation (the methods use 1, 2, …).
const EXPECTED_STREAM: u64 = 0xE0;

/// The random stream of the IOHMM's expected motion (its state-path draws and its generation).
const IOHMM_EXPECTED_STREAM: u64 = 0xE1;

/// Trials run side by side before their motions are added to the expected motion's sum.
const EXPECTED_CHUNK: usize = 32;

fn trained_iohmm(model: &AnalysisModel, states: usize, seed: u64) -> Result<Iohmm, AnalysisError> {
    let [mg, mp, _] = model.pattern_counts();
    let mut p = IohmmParams::new(states, mp, mg);
    p.seed = seed;
    let data: Vec<(&[usize], &[usize])> = model
        .labels
        .iter()
        .map(|l| (l.prosody.as_slice(), l.gesture.as_slice()))
        .collect();
    Ok(p.fit(&data)?)
}

/// Draws gesture labels for `t` frames: patterns from `prior`, durations from `durations[pattern]`.
fn random_segments<R: Rng>(
    t: usize,
    prior: &[f64],
    durations: &[Vec<usize>],
    rng: &mut R,
) -> Vec<usize> {
    let total: f64 = prior
        .iter()
        .zip(durations)
        .filter(|(_, d)| !d.is_empty())
        .map(|(p, _)| p)
        .sum();
    let mut out = Vec::with_capacity(t);
    while out.len() < t {
        let mut u = rng.random::<f64>() * total;
        let mut pick = None;
        for (m, (p, d)) in prior.iter().zip(durations).enumerate() {
            if d.is_empty() {
                continue;
            }
            pick = Some(m);
            if u < *p {
                break;
            }
            u -= p;
        }
        let Some(m) = pick else {
            // No pattern has a segment (cannot happen for a fitted model): a single pattern.
            out.resize(t, 0);
            break;
        };
        let d = durations[m][rng.random_range(0..durations[m].len())];
        out.extend(std::iter::repeat_n(m, d.max(1)));
    }
    out.truncate(t);
    out
}

/// Frames on which two label streams agree.
fn agreeing(a: &[usize], b: &[usize]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x == y).count()
}

/// Adds one to `counts[l]` for every label `l` (labels outside the counts are skipped).
fn tally(counts: &mut [usize], labels: impl IntoIterator<Item = usize>) {
    for l in labels {
        if let Some(c) = counts.get_mut(l) {
            *c += 1;
        }
    }
}

/// The oracle labels with each segment kept with probability `keep`, otherwise relabelled with another
/// pattern drawn in proportion to `share` (the training frame shares) over the other patterns. A pattern
/// with no share is never drawn; when no other pattern has any, the segment keeps its label.
fn degrade<R: Rng>(labels: &[usize], keep: f64, share: &[f64], rng: &mut R) -> Vec<usize> {
    let mut out = labels.to_vec();
    for seg in crate::synthesis::label_segments(labels) {
        if rng.random::<f64>() < keep {
            continue;
        }
        let own = seg.branch;
        let total: f64 = (0..share.len())
            .filter(|&m| m != own)
            .map(|m| share[m])
            .sum();
        if total <= 0.0 {
            continue;
        }
        let mut u = rng.random::<f64>() * total;
        let mut pick = own;
        for (m, &w) in share.iter().enumerate() {
            if m == own || w <= 0.0 {
                continue;
            }
            pick = m;
            if u < w {
                break;
            }
            u -= w;
        }
        out[seg.start..seg.end].iter_mut().for_each(|l| *l = pick);
    }
    out
}

fn scores(per_trial: &[TrialMeasures]) -> MethodScores {
    let col = |f: &dyn Fn(&TrialMeasures) -> f64| {
        MeanStd::of(&per_trial.iter().map(f).collect::<Vec<_>>()).pair()
    };
    let lag_known = per_trial.iter().all(|t| t.lag.is_some());
    MethodScores {
        eps_n: col(&|t| t.eps_n),
        eps_m: col(&|t| t.eps_m),
        eps_e: col(&|t| t.eps_e),
        diversity: [0, 1, 2].map(|a| col(&|t| t.diversity[a])),
        velocity_ratio: col(&|t| t.velocity_ratio),
        lag_s: lag_known.then(|| col(&|t| t.lag.map_or(f64::NAN, |l| l.0))),
        lag_correlation: lag_known.then(|| col(&|t| t.lag.map_or(f64::NAN, |l| l.1))),
    }
}

struct TrialMeasures {
    eps_n: f64,
    eps_m: f64,
    eps_e: f64,
    diversity: [f64; 3],
    velocity_ratio: f64,
    lag: Option<(f64, f64)>,
}

/// Motion–intensity lag over stories (concatenated; lags searched per concatenation).
fn lag_of(
    synth: &[[f64; 3]],
    intensity: &[f64],
    rate_hz: f64,
    max_lag_s: f64,
) -> Option<(f64, f64)> {
    let energy = metrics::motion_energy(synth);
    if energy.iter().all(|&e| e == 0.0) {
        return None;
    }
    let max_lag = (max_lag_s * rate_hz).round() as usize;
    metrics::best_lag(&energy, intensity, max_lag).map(|(l, c)| (l as f64 / rate_hz, c))
}

fn measure(
    original: &[[f64; 3]],
    synth: &[[f64; 3]],
    cov: &nalgebra::Matrix3<f64>,
    intensity: &[f64],
    rate_hz: f64,
    max_lag_s: f64,
) -> Result<TrialMeasures, AnalysisError> {
    Ok(TrialMeasures {
        eps_n: metrics::eps_n(original, synth)?,
        eps_m: metrics::eps_m_with(original, synth, cov)?,
        eps_e: metrics::eps_e(original, synth)?,
        diversity: metrics::diversity(original, synth),
        velocity_ratio: metrics::velocity_ratio(original, synth, rate_hz),
        lag: lag_of(synth, intensity, rate_hz, max_lag_s),
    })
}

/// Evaluates a model on already loaded stories (normalised with the model's prosody statistics).
pub fn evaluate(
    model: &AnalysisModel,
    stories: &[StoryData],
    split: Split,
    params: &EvaluateParams,
    ctl: &Control,
) -> Result<Evaluation, AnalysisError> {
    if stories.is_empty() {
        return Err(AnalysisError::NoStoriesInSplit {
            split: match split {
                Split::Train => "train",
                Split::Test => "test",
            },
        });
    }
    if !(1..=MAX_TRIALS).contains(&params.trials) {
        return Err(AnalysisError::InvalidParameter {
            name: "trials",
            reason: format!(
                "{}: 1 to {MAX_TRIALS} (the paper's Table 1 uses 100)",
                params.trials
            ),
        });
    }
    if let Some(n) = params.iohmm_states
        && !(1..=MAX_IOHMM_STATES).contains(&n)
    {
        return Err(AnalysisError::InvalidParameter {
            name: "IOHMM states",
            reason: format!(
                "{n}: 1 to {MAX_IOHMM_STATES} (the paper's is 24; its transition tables grow with the \
                 square of it for every input label)"
            ),
        });
    }
    if let Some(k) = params
        .oracle_keep
        .iter()
        .find(|k| !(0.0..=1.0).contains(*k))
    {
        return Err(AnalysisError::InvalidParameter {
            name: "oracle_keep",
            reason: format!("a probability in [0, 1], got {k}"),
        });
    }
    if params.oracle_keep.len() > MAX_ORACLE_KEEP {
        return Err(AnalysisError::InvalidParameter {
            name: "oracle_keep",
            reason: format!(
                "{} rows: at most {MAX_ORACLE_KEEP} (each is a synthesis per trial)",
                params.oracle_keep.len()
            ),
        });
    }
    let rate = model.gesture_rate_hz;
    if let Some(s) = stories
        .iter()
        .find(|s| (s.gesture_rate_hz() - rate).abs() > 1e-6)
    {
        return Err(AnalysisError::MixedRates {
            story: s.id.clone(),
            rate_hz: s.gesture_rate_hz(),
            expected_hz: rate,
        });
    }
    let [_, _, mgp] = model.pattern_counts();
    let iohmm_states = params
        .iohmm_states
        .unwrap_or(mgp * model.gamma_gp().n_states());
    ctl.report("training the IOHMM baseline", 0, 1);
    let iohmm = trained_iohmm(model, iohmm_states, params.seed ^ 0x10)?;
    ctl.check()?;
    let floor_db = model
        .prosody_params
        .fixed_stats
        .as_ref()
        .and_then(|s| s.intensity_mean_db)
        .unwrap_or(0.0)
        - 30.0;

    let (mut agree_g, mut agree_i, mut total) = (0usize, 0usize, 0usize);
    let n_labels = model.pattern_counts()[0];
    let mut counts = [
        vec![0usize; n_labels],
        vec![0usize; n_labels],
        vec![0usize; n_labels],
    ];
    let mut prepared = Vec::with_capacity(stories.len());
    // Under a sampled label rule every story draws from its own seed (the trial's, moved by the story's
    // index), so that the stories of one trial are not driven by the same numbers.
    let story_seed = |seed: u64, i: usize| seed ^ ((i as u64) << 40);
    for (i, story) in stories.iter().enumerate() {
        let t = story.gesture_frames();
        let (_, pv) = prosody_labels(model.lambda_p(), &story.prosody, rate, t)
            .map_err(|e| e.for_story(&story.id, "prosody features"))?;
        // A sampled rule draws another path every trial (below), and its agreement is the mean over the
        // trials' draws; this draw (the base seed's) only fills the deterministic rules' slot.
        let (_, gamma_labels) = predict_gesture_labels(
            model.gamma_gp(),
            &pv,
            params.synthesis.label_decoding,
            story_seed(params.seed, i),
        )
        .map_err(|e| e.for_story(&story.id, "prosody labels"))?;
        let iohmm_labels = iohmm
            .predict(&pv)
            .map_err(|e| AnalysisError::from(e).for_story(&story.id, "IOHMM input labels"))?;
        let truth = model
            .lambda_g()
            .decode(&story.gesture)
            .map_err(|e| AnalysisError::from(e).for_story(&story.id, "head-gesture features"))?
            .labels;
        agree_g += agreeing(&truth, &gamma_labels);
        agree_i += agreeing(&truth, &iohmm_labels);
        total += t;
        for (c, labels) in counts
            .iter_mut()
            .zip([&gamma_labels, &iohmm_labels, &truth])
        {
            tally(c, labels.iter().copied());
        }
        let db: Vec<f64> = story
            .prosody
            .intensity_db
            .iter()
            .map(|&d| d.max(floor_db))
            .collect();
        prepared.push(Prepared {
            story,
            prosody: pv.clone(),
            gamma_labels,
            iohmm_labels,
            oracle_labels: truth,
            intensity: resample_nearest(&db, PROSODY_RATE_HZ, rate, t),
        });
    }
    // Training frame shares of the gesture patterns (the majority baseline and the degraded oracle's
    // replacement draws).
    let share: Vec<f64> = {
        let mut counts = vec![0usize; n_labels];
        tally(
            &mut counts,
            model.labels.iter().flat_map(|l| l.gesture.iter().copied()),
        );
        let n: usize = counts.iter().sum();
        counts.iter().map(|&c| c as f64 / n.max(1) as f64).collect()
    };
    let majority = share.iter().copied().fold(0.0, f64::max);
    let original: Vec<[f64; 3]> = stories.iter().flat_map(|s| s.angles.deg.clone()).collect();
    let intensity: Vec<f64> = prepared.iter().flat_map(|p| p.intensity.clone()).collect();
    let cov = metrics::covariance(&original)?;
    let prior = model.lambda_g().topology().entries().to_vec();
    let mut durations = vec![Vec::new(); model.pattern_counts()[0]];
    for l in &model.labels {
        for s in &l.gesture_segments {
            durations[s.branch].push(s.len());
        }
    }
    let bounds = Some(model.angle_range_deg);
    let lambda_g = model.lambda_g();
    let stage = "evaluation trials";
    let done = std::sync::atomic::AtomicU64::new(0);
    ctl.report(stage, 0, params.trials as u64);

    // Methods: 0 Γgp, 1 IOHMM, 2 random segments, 3 oracle, then one degraded oracle per keep. Then
    // the expected motions' runs: `methods` = Γgp along sampled label paths (unless Γgp's own labels
    // are already drawn, when run 0 is it), `methods + 1` = the IOHMM along drawn state paths.
    let methods = 4 + params.oracle_keep.len();
    let decoding = params.synthesis.label_decoding;
    let gamma_expected_run = if decoding.is_random() { 0 } else { methods };
    let iohmm_expected_run = methods + 1;
    let runs: Vec<usize> = (0..methods)
        .chain((!decoding.is_random()).then_some(methods))
        .chain([iohmm_expected_run])
        .collect();
    let frames = original.len();
    type Trial = (Vec<TrialMeasures>, Vec<f64>, [Vec<[f64; 3]>; 2]);
    let run_trial = |trial: usize| -> Result<Trial, AnalysisError> {
        ctl.check()?;
        let seed = params.seed.wrapping_add(trial as u64);
        let mut out: Vec<TrialMeasures> = Vec::with_capacity(methods);
        let mut agreement = Vec::with_capacity(1 + params.oracle_keep.len());
        let mut expected = [Vec::new(), Vec::new()];
        for &method in &runs {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            // Streams of their own for the expected motions, whatever the number of degraded rows.
            rng.set_stream(if method == methods {
                EXPECTED_STREAM
            } else if method == iohmm_expected_run {
                IOHMM_EXPECTED_STREAM
            } else {
                method as u64 + 1
            });
            let mut synth = Vec::with_capacity(frames);
            let mut same = 0usize;
            for (i, p) in prepared.iter().enumerate() {
                let labels = match method {
                    0 if decoding.is_random() => {
                        let (_, l) = predict_gesture_labels(
                            model.gamma_gp(),
                            &p.prosody,
                            decoding,
                            story_seed(seed, i),
                        )?;
                        same += agreeing(&l, &p.oracle_labels);
                        l
                    }
                    0 => p.gamma_labels.clone(),
                    1 => p.iohmm_labels.clone(),
                    2 => random_segments(p.story.gesture_frames(), &prior, &durations, &mut rng),
                    3 => p.oracle_labels.clone(),
                    k if k == iohmm_expected_run => iohmm
                        .sample_outputs(&p.prosody, OutputDraw::MostLikely, &mut rng)
                        .map_err(|e| {
                            AnalysisError::from(e).for_story(&p.story.id, "IOHMM input labels")
                        })?,
                    k if k == methods => {
                        predict_gesture_labels(
                            model.gamma_gp(),
                            &p.prosody,
                            LabelDecoding::Sampled,
                            story_seed(seed, i),
                        )?
                        .1
                    }
                    k => {
                        let l = degrade(
                            &p.oracle_labels,
                            params.oracle_keep[k - 4],
                            &share,
                            &mut rng,
                        );
                        same += agreeing(&l, &p.oracle_labels);
                        l
                    }
                };
                let g = generate_angles(lambda_g, &labels, bounds, &params.synthesis, &mut rng)?;
                synth.extend(g.smoothed_deg);
            }
            if method == gamma_expected_run {
                expected[0].clone_from(&synth);
            }
            // An expected motion's own run is summed, not scored by itself.
            if method >= methods {
                if method == iohmm_expected_run {
                    expected[1] = synth;
                }
                continue;
            }
            // Slot 0: Γgp's agreement (sampled rules only); then one per degraded row.
            if method == 0 || method >= 4 {
                agreement.push(same as f64 / frames.max(1) as f64);
            }
            out.push(measure(
                &original,
                &synth,
                &cov,
                &intensity,
                rate,
                params.max_lag_s,
            )?);
        }
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        ctl.report(stage, d, params.trials as u64);
        Ok((out, agreement, expected))
    };
    let mut per: Vec<Vec<TrialMeasures>> = (0..methods).map(|_| Vec::new()).collect();
    let mut agree: Vec<Vec<f64>> = vec![Vec::new(); 1 + params.oracle_keep.len()];
    // The expected motion is summed in trial order (the same bytes for the same seed on any number of
    // threads), a chunk of trials at a time, so that at most a chunk of motions is held.
    let mut sums = [vec![[0.0f64; 3]; frames], vec![[0.0f64; 3]; frames]];
    let all: Vec<usize> = (0..params.trials).collect();
    for chunk in all.chunks(EXPECTED_CHUNK) {
        let trials: Vec<Result<Trial, AnalysisError>> =
            chunk.par_iter().map(|&t| run_trial(t)).collect();
        for t in trials {
            let (measures, agreement, expected) = t?;
            for (k, m) in measures.into_iter().enumerate() {
                per[k].push(m);
            }
            for (k, a) in agreement.into_iter().enumerate() {
                agree[k].push(a);
            }
            for (sum, expected) in sums.iter_mut().zip(&expected) {
                for (acc, e) in sum.iter_mut().zip(expected) {
                    for (a, v) in acc.iter_mut().zip(e) {
                        *a += v;
                    }
                }
            }
        }
    }
    let n = params.trials as f64;
    let expected_row = |sum: &[[f64; 3]]| -> Result<MethodScores, AnalysisError> {
        let expected: Vec<[f64; 3]> = sum.iter().map(|a| a.map(|v| v / n)).collect();
        let m = measure(
            &original,
            &expected,
            &cov,
            &intensity,
            rate,
            params.max_lag_s,
        )?;
        Ok(scores(std::slice::from_ref(&m)))
    };
    let gamma_gp_expected = Some(expected_row(&sums[0])?);
    let iohmm_expected = Some(expected_row(&sums[1])?);
    let oracle_degraded = params
        .oracle_keep
        .iter()
        .enumerate()
        .map(|(k, &keep)| DegradedOracle {
            keep,
            agreement: MeanStd::of(&agree[1 + k]).pair(),
            scores: scores(&per[4 + k]),
        })
        .collect();
    let still = vec![model.mean_pose_deg; original.len()];
    let mean_pose = measure(&original, &still, &cov, &intensity, rate, params.max_lag_s)?;
    let orig_lag = lag_of(&original, &intensity, rate, params.max_lag_s);
    Ok(Evaluation {
        split,
        stories: stories.iter().map(|s| s.id.clone()).collect(),
        frames: original.len(),
        rate_hz: rate,
        trials: params.trials,
        seed: params.seed,
        gamma_gp: scores(&per[0]),
        iohmm: scores(&per[1]),
        random_segments: scores(&per[2]),
        mean_pose: scores(std::slice::from_ref(&mean_pose)),
        oracle_labels: scores(&per[3]),
        gamma_gp_expected,
        iohmm_expected,
        oracle_degraded,
        original: OriginalStats {
            std_deg: metrics::axis_std(&original),
            velocity_deg_s: metrics::mean_abs_velocity(&original, rate),
            lag_s: orig_lag.map(|l| l.0),
            lag_correlation: orig_lag.map(|l| l.1),
        },
        iohmm_states,
        iohmm_train_loglik: iohmm.train_loglik,
        label_agreement: LabelAgreement {
            gamma_gp: if decoding.is_random() {
                MeanStd::of(&agree[0]).pair()[0]
            } else {
                agree_g as f64 / total.max(1) as f64
            },
            iohmm: agree_i as f64 / total.max(1) as f64,
            majority,
        },
        label_shares: {
            let frac = |c: &[usize]| -> Vec<f64> {
                c.iter().map(|&x| x as f64 / total.max(1) as f64).collect()
            };
            LabelShares {
                gamma_gp: frac(&counts[0]),
                iohmm: frac(&counts[1]),
                oracle: frac(&counts[2]),
                training: share,
            }
        },
        warnings: stories
            .iter()
            .flat_map(super::data::story_warnings)
            .collect(),
        speech_stats: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_use_the_covariance_of_the_original_by_hand() {
        // Original: the three unit vectors and (−1, −1, −1), mean 0, Σ = (I + J)/3 (n − 1 = 3), so
        // Σ⁻¹ = 3 (I − J/4). A still head at 0: every frame gives eᵀΣ⁻¹e = 3 (1 − 1/4) = 9/4 → ε_m = 1.5;
        // ε_e = (3 + √3)/4; ε_n = Σ‖e‖² / Σ‖e‖² = 1.
        let original = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [-1.0, -1.0, -1.0],
        ];
        let still = [[0.0; 3]; 4];
        let cov = metrics::covariance(&original).unwrap();
        let m = measure(&original, &still, &cov, &[1.0, 2.0, 1.0, 2.0], 30.0, 0.1).unwrap();
        assert!((m.eps_m - 1.5).abs() < 1e-12, "{}", m.eps_m);
        assert!((m.eps_e - (3.0 + 3f64.sqrt()) / 4.0).abs() < 1e-12);
        assert!((m.eps_n - 1.0).abs() < 1e-12);
        assert_eq!(m.velocity_ratio, 0.0);
        assert!(m.lag.is_none());
        // Trial statistics: mean and n − 1 standard deviation.
        let trials: Vec<TrialMeasures> = [1.0, 2.0, 4.0]
            .iter()
            .map(|&v| TrialMeasures {
                eps_n: v,
                eps_m: 2.0 * v,
                eps_e: v,
                diversity: [v; 3],
                velocity_ratio: v,
                lag: Some((v, 0.5)),
            })
            .collect();
        let s = scores(&trials);
        // mean 7/3; deviations 4/3, 1/3, 5/3 → variance (16 + 1 + 25)/9/2 = 7/3.
        assert!((s.eps_n[0] - 7.0 / 3.0).abs() < 1e-12);
        assert!((s.eps_n[1] - (7.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((s.eps_m[0] - 14.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.lag_correlation.unwrap()[1], 0.0);
    }

    #[test]
    fn degraded_oracle_keeps_or_relabels_whole_segments() {
        // Segments [0 0 0][1 1][2 2 2 2][0]; pattern 3 has no training frames.
        let labels = [0, 0, 0, 1, 1, 2, 2, 2, 2, 0];
        let share = [0.5, 0.25, 0.25, 0.0];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(degrade(&labels, 1.0, &share, &mut rng), labels);
        let mut drawn = [0usize; 4];
        for _ in 0..4000 {
            let d = degrade(&labels, 0.0, &share, &mut rng);
            for seg in crate::synthesis::label_segments(&labels) {
                let new = d[seg.start];
                // Whole segments move together, always to another pattern, never to an unseen one.
                assert!(d[seg.start..seg.end].iter().all(|&l| l == new));
                assert_ne!(new, seg.branch);
                assert_ne!(new, 3);
                if seg.branch == 1 {
                    drawn[new] += 1;
                }
            }
        }
        // From pattern 1 the others are drawn 0.5 : 0.25, i.e. 2/3 pattern 0.
        let f = drawn[0] as f64 / (drawn[0] + drawn[2]) as f64;
        assert!((f - 2.0 / 3.0).abs() < 0.03, "{f}");
        // keep = 0.5: about half of the segments keep their label.
        let kept: usize = (0..4000)
            .map(|_| {
                let d = degrade(&labels, 0.5, &share, &mut rng);
                crate::synthesis::label_segments(&labels)
                    .iter()
                    .filter(|s| d[s.start] == s.branch)
                    .count()
            })
            .sum();
        let f = kept as f64 / 16000.0;
        assert!((f - 0.5).abs() < 0.02, "{f}");
        // Pattern 3 (no share) moves to pattern 0; pattern 0, the only one with a share, has nowhere
        // else to go and keeps its label.
        assert_eq!(
            degrade(&[3, 3, 0], 0.0, &[1.0, 0.0, 0.0, 0.0], &mut rng),
            vec![0, 0, 0]
        );
    }

    #[test]
    fn random_segments_follow_prior_and_durations() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        // Pattern 1 has no segments: never drawn. Pattern 0 always lasts 3 frames, pattern 2 lasts 5.
        let labels = random_segments(
            3000,
            &[0.25, 0.5, 0.25],
            &[vec![3], vec![], vec![5]],
            &mut rng,
        );
        assert_eq!(labels.len(), 3000);
        assert!(!labels.contains(&1));
        let segs = crate::synthesis::label_segments(&labels);
        // Adjacent draws of the same pattern merge, so runs are multiples of the duration.
        for s in &segs[..segs.len() - 1] {
            let unit = if s.branch == 0 { 3 } else { 5 };
            assert_eq!(s.len() % unit, 0, "{s:?}");
        }
        let f0 = labels.iter().filter(|&&l| l == 0).count() as f64 / 3000.0;
        // Equal prior, durations 3 vs 5: expected frame share of pattern 0 = 3/8.
        assert!((f0 - 0.375).abs() < 0.05, "{f0}");
    }
}
