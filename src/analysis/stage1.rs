//! Stage I (§3.1): Λg on f^g and Λp on f^p, swept over M with α and β (eqs. 14–16, Figs. 6 and 8),
//! the chosen models, the frame labels ℓ^g and ℓ^p (eqs. 11–13) with ℓ^p downsampled to the video rate,
//! and the per-pattern trajectories of Figs. 7 and 9.
//!
//! Sweeps run every (M, restart) fit in parallel ([`crate::hmm::HmmParams::sweep`]); then, M by M, the
//! fit of M is replaced by a refined split of the model of M − 1 when that has the higher likelihood
//! (`split`: smooth, nearly monotone α, fewer local-optimum jumps in β). The gesture and
//! prosody sweeps run side by side. The sweep keeps
//! every M's model in memory, so choosing another M in the sweep's range needs no refit; an M outside it
//! is fitted with the same settings ("choose M and retrain").

use serde::{Deserialize, Serialize};

use super::data::{CorpusData, StoryData};
use super::model::{PatternTrajectory, SweepSummary};
use super::select::{CurvePoint, normalise_curve, suggest_stage1};
use super::{
    AnalysisError, AnalysisParams, MRange, PatternChoice, Stream, frames_needed, max_supported_m,
};
use crate::hmm::{ParallelGaussianHmm, Segment, SweepPoint};
use crate::progress::Control;
use crate::time::{PROSODY_RATE_HZ, resample_nearest};

/// The sweep of one Stage I stream: its curve (as stored in the model) and every M's fitted model.
#[derive(Debug, Clone)]
pub struct StreamSweep {
    pub stream: Stream,
    pub curve: SweepSummary,
    models: Vec<(usize, ParallelGaussianHmm)>,
}

impl StreamSweep {
    /// The fitted model of a swept M.
    pub fn model(&self, m: usize) -> Option<&ParallelGaussianHmm> {
        self.models.iter().find(|(k, _)| *k == m).map(|(_, h)| h)
    }

    /// The fitted model of every swept M.
    pub fn models(&self) -> &[(usize, ParallelGaussianHmm)] {
        &self.models
    }

    /// A sweep as a saved model keeps it (its curve and its models), so that a re-choice of M after
    /// loading needs no new sweep.
    pub fn from_saved(
        stream: Stream,
        curve: SweepSummary,
        models: Vec<(usize, ParallelGaussianHmm)>,
    ) -> Self {
        Self {
            stream,
            curve,
            models,
        }
    }

    /// The M values swept.
    pub fn swept(&self) -> Vec<usize> {
        self.curve.points.iter().map(|p| p.m).collect()
    }
}

/// Both Stage I sweeps.
#[derive(Debug, Clone)]
pub struct Stage1Sweep {
    pub gesture: StreamSweep,
    pub prosody: StreamSweep,
}

impl Stage1Sweep {
    /// Both suggestions made again by `rule` (the rule only reads the curves, so a change of rule
    /// needs no new sweep).
    pub fn resuggest(&mut self, rule: super::select::MRule) {
        for s in [&mut self.gesture, &mut self.prosody] {
            s.curve.suggestion = suggest_stage1(&s.curve.points, rule);
        }
    }
}

/// One chosen Stage I model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenStream {
    pub stream: Stream,
    /// The chosen M.
    pub m: usize,
    /// True when the user overrode the suggestion.
    pub chosen_by_user: bool,
    #[serde(with = "super::model::hmm_json")]
    pub model: ParallelGaussianHmm,
}

/// The labels of one training story after Stage I (and Stage II, once chosen).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoryLabels {
    pub id: String,
    /// Video rate of the gesture-rate streams.
    pub rate_hz: f64,
    /// ℓ^g per video frame.
    pub gesture: Vec<usize>,
    /// Λg segments ε^g (eq. 10), video frames.
    pub gesture_segments: Vec<Segment>,
    /// ℓ^p per 10 ms frame.
    pub prosody_100hz: Vec<usize>,
    /// Λp segments ε^p, 10 ms frames.
    pub prosody_segments: Vec<Segment>,
    /// ℓ^p downsampled to the video rate (§3.1).
    pub prosody: Vec<usize>,
    /// Γgp branch per video frame (filled by Stage II).
    #[serde(default)]
    pub joint: Vec<usize>,
    /// Γgp segments, video frames (filled by Stage II).
    #[serde(default)]
    pub joint_segments: Vec<Segment>,
}

/// Checks one label stream: every label below `m`.
fn check_labels(name: &str, labels: &[usize], m: usize) -> Result<(), String> {
    match labels.iter().position(|&l| l >= m) {
        Some(k) => Err(format!(
            "{name} frame {k} has label {}, but there are {m} patterns",
            labels[k]
        )),
        None => Ok(()),
    }
}

/// Checks segments against the stream they cut: each non-empty, inside `frames`, branch below `m`.
fn check_segments(name: &str, segs: &[Segment], frames: usize, m: usize) -> Result<(), String> {
    match segs
        .iter()
        .position(|s| !s.lies_within(frames) || s.branch >= m)
    {
        Some(k) => {
            let s = &segs[k];
            Err(format!(
                "{name} segment {k} is frames {}..{} of pattern {} ({frames} frames, {m} patterns)",
                s.start, s.end, s.branch
            ))
        }
        None => Ok(()),
    }
}

impl StoryLabels {
    /// Checks a loaded story's labels against the pattern counts [M_Λg, M_Λp, M_Γgp] (a saved model is
    /// user data): labels and segment branches in range, segments inside their streams, the video-rate
    /// streams of one length.
    pub(crate) fn validate(&self, mg: usize, mp: usize, mgp: usize) -> Result<(), String> {
        if !crate::gesture::angles::rate_is_valid(self.rate_hz) {
            return Err(format!(
                "rate_hz {} (at least {} Hz, at most {} Hz)",
                self.rate_hz,
                crate::gesture::angles::MIN_RATE_HZ,
                crate::gesture::angles::MAX_RATE_HZ
            ));
        }
        let t = self.gesture.len();
        if self.prosody.len() != t || !(self.joint.is_empty() || self.joint.len() == t) {
            return Err(format!(
                "the video-rate streams differ in length (gesture {t}, prosody {}, joint {})",
                self.prosody.len(),
                self.joint.len()
            ));
        }
        check_labels("gesture", &self.gesture, mg)?;
        check_labels("prosody", &self.prosody, mp)?;
        check_labels("prosody_100hz", &self.prosody_100hz, mp)?;
        check_labels("joint", &self.joint, mgp)?;
        check_segments("gesture", &self.gesture_segments, t, mg)?;
        check_segments(
            "prosody",
            &self.prosody_segments,
            self.prosody_100hz.len(),
            mp,
        )?;
        check_segments("joint", &self.joint_segments, t, mgp)?;
        Ok(())
    }

    /// The joint label stream ℓ^gp_k = [ℓ^g_k, ℓ^p_k] (§3.2).
    pub fn joint_stream(&self) -> Vec<[usize; 2]> {
        self.gesture
            .iter()
            .zip(&self.prosody)
            .map(|(&g, &p)| [g, p])
            .collect()
    }
}

/// Stage I after choosing M for both streams.
#[derive(Debug, Clone)]
pub struct Stage1 {
    pub gesture: ChosenStream,
    pub prosody: ChosenStream,
    /// One entry per training story, in corpus order.
    pub labels: Vec<StoryLabels>,
    /// Figs. 7 and 9.
    pub gesture_patterns: Vec<PatternTrajectory>,
    pub prosody_patterns: Vec<PatternTrajectory>,
}

fn gesture_seqs(data: &CorpusData) -> Vec<&[[f64; 6]]> {
    data.train().iter().map(|s| s.gesture.as_slice()).collect()
}

fn prosody_seqs(data: &CorpusData) -> Vec<Vec<[f64; 3]>> {
    data.train().iter().map(|s| s.prosody.frames()).collect()
}

fn check_range(name: &'static str, r: MRange) -> Result<(), AnalysisError> {
    if r.min == 0 || r.min > r.max {
        return Err(AnalysisError::InvalidParameter {
            name,
            reason: format!(
                "{}..={} is empty or starts at 0; give e.g. 2..=12",
                r.min, r.max
            ),
        });
    }
    Ok(())
}

/// Most seeded restarts per fit accepted (the default is 4; every restart is a full Baum–Welch run).
pub const MAX_RESTARTS: usize = 1000;

/// The largest stream weight κ of eq. 18 accepted.
pub const MAX_STREAM_WEIGHT: f64 = 100.0;

pub(crate) fn check_params(p: &AnalysisParams) -> Result<(), AnalysisError> {
    check_range("gesture range", p.gesture_range)?;
    check_range("prosody range", p.prosody_range)?;
    check_range("joint range", p.joint_range)?;
    for (name, n) in [
        ("gesture states", p.gesture_states),
        ("prosody states", p.prosody_states),
        ("joint states", p.joint_states),
    ] {
        if n == 0 {
            return Err(AnalysisError::InvalidParameter {
                name,
                reason: "N must be at least 1".into(),
            });
        }
    }
    if !(1..=MAX_RESTARTS).contains(&p.restarts) {
        return Err(AnalysisError::InvalidParameter {
            name: "restarts",
            reason: format!("{}: 1 to {MAX_RESTARTS}", p.restarts),
        });
    }
    // The exponents of eq. 18: a huge one turns every emission probability into 0 (underflow), which
    // the fit would then blame on the pseudocount.
    if let Some(k) = p
        .stream_weights
        .iter()
        .find(|k| !(k.is_finite() && **k > 0.0 && **k <= MAX_STREAM_WEIGHT))
    {
        return Err(AnalysisError::InvalidParameter {
            name: "stream weights",
            reason: format!(
                "κ = {k}: each must be above 0 and at most {MAX_STREAM_WEIGHT} (eq. 18; the paper's \
                 are 1)"
            ),
        });
    }
    // Stage II's held-out ε_n synthesizes with these, and the saved model keeps them for the
    // evaluation: refused here, before any fit, rather than in a model that would not load.
    crate::synthesis::check_params(&p.synthesis)?;
    Ok(())
}

/// The range a stream's data supports, or the error for its smallest M.
pub(crate) fn supported_range(
    stream: Stream,
    requested: MRange,
    n: usize,
    frames: usize,
) -> Result<MRange, AnalysisError> {
    let max_m = max_supported_m(frames, n);
    if requested.min > max_m {
        return Err(too_little(stream, requested.min, n, frames));
    }
    Ok(MRange::new(requested.min, requested.max.min(max_m)))
}

/// The M of a choice and whether the user made it; an error when the data cannot support it.
pub(crate) fn resolve_choice(
    choice: PatternChoice,
    stream: Stream,
    curve: &SweepSummary,
) -> Result<(usize, bool), AnalysisError> {
    let (m, by_user) = match choice {
        PatternChoice::Auto => (curve.suggestion.m, false),
        PatternChoice::Fixed(m) => (m, true),
    };
    if m == 0 || m > curve.max_supported_m {
        return Err(too_little(stream, m.max(1), curve.n_states, curve.frames));
    }
    Ok((m, by_user))
}

pub(crate) fn too_little(stream: Stream, m: usize, n: usize, frames: usize) -> AnalysisError {
    AnalysisError::TooLittleData {
        stream,
        m,
        n,
        frames,
        needed: frames_needed(m, n),
        max_m: max_supported_m(frames, n),
    }
}

pub(crate) fn curve_points<E: crate::hmm::Emissions>(sweep: &[SweepPoint<E>]) -> Vec<CurvePoint> {
    let mut points: Vec<CurvePoint> = sweep
        .iter()
        .map(|p| CurvePoint {
            m: p.n_branches,
            alpha: p.alpha,
            beta: p.beta,
            alpha_norm: 0.0,
            beta_norm: 0.0,
            log_likelihood: p.model.report().map_or(f64::NAN, |r| r.log_likelihood),
            segments: p.fitness.segments,
            eps_n: None,
        })
        .collect();
    points.sort_by_key(|p| p.m);
    normalise_curve(&mut points);
    points
}

fn gaussian_params(
    m: usize,
    n: usize,
    params: &AnalysisParams,
    stream: Stream,
) -> crate::hmm::GaussianHmmParams {
    let stream_seed = match stream {
        Stream::Gesture => 0x6e57,
        Stream::Prosody => 0x9705,
        Stream::Joint => 0x1017,
    };
    ParallelGaussianHmm::params(m, n)
        .restarts(params.restarts)
        .max_iterations(params.max_iterations)
        .tolerance(params.tolerance)
        .seed(params.seed ^ stream_seed)
}

fn sweep_one<F: AsRef<[f64]> + Sync, S: AsRef<[F]> + Sync>(
    stream: Stream,
    seqs: &[S],
    requested: MRange,
    n: usize,
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<StreamSweep, AnalysisError> {
    let frames: usize = seqs.iter().map(|s| s.as_ref().len()).sum();
    let range = supported_range(stream, requested, n, frames)?;
    ctl.report(&format!("Stage I {stream} sweep"), 0, 1);
    let fresh =
        gaussian_params(range.min, n, params, stream).sweep(range.min..=range.max, seqs, ctl)?;
    let sweep = grow_by_splits(stream, fresh, seqs, params, ctl)?;
    let points = curve_points(&sweep);
    let suggestion = suggest_stage1(&points, params.m_rule);
    Ok(StreamSweep {
        stream,
        curve: SweepSummary {
            n_states: n,
            requested,
            max_supported_m: max_supported_m(frames, n),
            frames,
            points,
            suggestion,
        },
        models: sweep.into_iter().map(|p| (p.n_branches, p.model)).collect(),
    })
}

/// Log-likelihood of a fit (its report), −∞ without one.
fn fit_log_likelihood(h: &ParallelGaussianHmm) -> f64 {
    h.report().map_or(f64::NEG_INFINITY, |r| r.log_likelihood)
}

/// Replaces, M by M in increasing order, the fresh fit of M by the best refined split of the model
/// kept for M − 1 when that split has the higher log-likelihood ([`super::split`]).
fn grow_by_splits<F: AsRef<[f64]> + Sync, S: AsRef<[F]> + Sync>(
    stream: Stream,
    mut sweep: Vec<SweepPoint<crate::hmm::GaussianEmissions>>,
    seqs: &[S],
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<Vec<SweepPoint<crate::hmm::GaussianEmissions>>, AnalysisError> {
    sweep.sort_by_key(|p| p.n_branches);
    let settings = super::split::Refine {
        tolerance: params.tolerance,
        max_iterations: params.max_iterations,
        seed: params.seed,
    };
    let total = sweep.len().saturating_sub(1) as u64;
    let stage = format!("Stage I {stream} sweep: splits");
    for i in 1..sweep.len() {
        ctl.report(&stage, i as u64 - 1, total);
        let Some(split) =
            super::split::best_split(&sweep[i - 1].model, seqs, params.restarts, settings, ctl)?
        else {
            continue;
        };
        if fit_log_likelihood(&split) > fit_log_likelihood(&sweep[i].model) {
            let fitness = split.fitness(seqs)?;
            sweep[i] = SweepPoint {
                n_branches: sweep[i].n_branches,
                alpha: fitness.alpha,
                beta: fitness.beta,
                fitness,
                model: split,
            };
        }
    }
    ctl.report(&stage, total, total);
    Ok(sweep)
}

/// The Stage I sweeps of Λg and Λp over the training stories (§3.1, Figs. 6 and 8).
pub fn stage1_sweep(
    data: &CorpusData,
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<Stage1Sweep, AnalysisError> {
    check_params(params)?;
    let g = gesture_seqs(data);
    let p = prosody_seqs(data);
    // Both streams at once: each sweep has sequential stretches (the splits grow M one at a time), so
    // running them side by side keeps both cores busy.
    let (gesture, prosody) = rayon::join(
        || {
            sweep_one(
                Stream::Gesture,
                &g,
                params.gesture_range,
                params.gesture_states,
                params,
                ctl,
            )
        },
        || {
            sweep_one(
                Stream::Prosody,
                &p,
                params.prosody_range,
                params.prosody_states,
                params,
                ctl,
            )
        },
    );
    // The HMM engine numbers its sequences; the user knows the stories.
    let ids: Vec<&str> = data.train().iter().map(|s| s.id.as_str()).collect();
    let gesture = gesture.map_err(|e| e.in_story(&ids, "head-gesture features"))?;
    let prosody = prosody.map_err(|e| e.in_story(&ids, "prosody features"))?;
    Ok(Stage1Sweep { gesture, prosody })
}

/// The model for a choice: the sweep's when M was swept, otherwise a new fit (after the data check).
fn chosen_model<F: AsRef<[f64]> + Sync, S: AsRef<[F]> + Sync>(
    sweep: &StreamSweep,
    choice: PatternChoice,
    seqs: &[S],
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<ChosenStream, AnalysisError> {
    let (m, by_user) = resolve_choice(choice, sweep.stream, &sweep.curve)?;
    let model = match sweep.model(m) {
        Some(h) => h.clone(),
        None => {
            ctl.report(&format!("Stage I {} fit, M = {m}", sweep.stream), 0, 1);
            gaussian_params(m, sweep.curve.n_states, params, sweep.stream).fit(seqs, ctl)?
        }
    };
    Ok(ChosenStream {
        stream: sweep.stream,
        m,
        chosen_by_user: by_user,
        model,
    })
}

/// Decodes one story with the chosen Λg and Λp (ℓ^p downsampled to the video rate).
pub fn decode_story(
    story: &StoryData,
    gesture: &ParallelGaussianHmm,
    prosody: &ParallelGaussianHmm,
) -> Result<StoryLabels, AnalysisError> {
    let g = gesture.decode(&story.gesture)?;
    let p = prosody.decode(&story.prosody.frames())?;
    let rate = story.gesture_rate_hz();
    let prosody_video = resample_nearest(&p.labels, PROSODY_RATE_HZ, rate, g.labels.len());
    Ok(StoryLabels {
        id: story.id.clone(),
        rate_hz: rate,
        gesture: g.labels,
        gesture_segments: g.segments,
        prosody_100hz: p.labels,
        prosody_segments: p.segments,
        prosody: prosody_video,
        joint: Vec::new(),
        joint_segments: Vec::new(),
    })
}

/// Chooses M for both streams (suggested or given), decodes every training story and computes the
/// pattern trajectories.
pub fn stage1_choose(
    data: &CorpusData,
    sweep: &Stage1Sweep,
    gesture: PatternChoice,
    prosody: PatternChoice,
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<Stage1, AnalysisError> {
    let g = chosen_model(&sweep.gesture, gesture, &gesture_seqs(data), params, ctl)?;
    let p = chosen_model(&sweep.prosody, prosody, &prosody_seqs(data), params, ctl)?;
    ctl.check()?;
    let train = data.train();
    let labels: Vec<StoryLabels> = train
        .iter()
        .map(|s| decode_story(s, &g.model, &p.model))
        .collect::<Result<_, _>>()?;
    let gesture_patterns = super::model::gesture_trajectories(&train, &labels, g.m);
    let prosody_patterns =
        super::model::prosody_trajectories(&train, &labels, p.m, &data.prosody_stats);
    Ok(Stage1 {
        gesture: g,
        prosody: p,
        labels,
        gesture_patterns,
        prosody_patterns,
    })
}
