//! Stage II (§3.2, §5.2.3): Γgp, a discrete two-stream parallel HMM (N = 4) on the joint label stream
//! ℓ^gp_k = [ℓ^g_k, ℓ^p_k] of the training stories, swept over M with α, β (eqs. 14–15) and ε_n (eq. 20,
//! Fig. 10); the suggested M is no smaller than M_Λg ([`super::select::suggest_joint`]).
//!
//! **Where ε_n is measured during the sweep.** Never on the test split (that would choose M on the data
//! Table 1 reports), and not on the stories Γgp was fitted to (in-sample ε_n rewards memorising the
//! training label streams and would favour ever larger M). It is measured by **leave-one-story-out**
//! cross-validation over the training stories: for every M and every training story, Γgp is fitted to the
//! joint streams of the *other* training stories, the held-out story is synthesized from its own ℓ^p
//! (Γp Viterbi → eq. 19 → Λg generation → smoothing, exactly as §4), and ε_n compares the result with its
//! original angles, pooled over the held-out stories and averaged over `eps_n_trials` seeded trials.
//! The held-out story's ℓ^p is its Stage I labelling, from the pooled training statistics, while
//! `evaluate` reads a test story with its own; decoding the held-out ℓ^p from the story's own
//! statistics instead was measured (stop 20, synthetic seeds 1–6): five seeds chose the same M, seed 1
//! moved from 7 to 5 and its Γgp ε_n from 0.478 to 0.967, so it was not kept.
//! With a single training story the two halves of that story serve as the folds. Λg and Λp are the
//! Stage I models fitted on all training stories (Stage I is unsupervised and never sees a pairing of
//! gesture and prosody, which is what Γgp is chosen for). The α and β curves are those of the Γgp fitted
//! on all training stories, which is the model kept for the chosen M.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::data::CorpusData;
use super::model::SweepSummary;
use super::select::suggest_joint;
use super::stage1::{Stage1, StoryLabels, curve_points, resolve_choice, supported_range};
use super::{AnalysisError, AnalysisParams, PatternChoice, Stream, max_supported_m};
use crate::hmm::{DiscreteHmmParams, MultistreamDiscreteHmm};
use crate::progress::Control;
use crate::synthesis::{generate_angles, predict_gesture_labels};

/// The Stage II sweep: the curve (α, β, normalised values and held-out ε_n per swept M) and the Γgp
/// fitted on all training stories for every M.
#[derive(Debug, Clone)]
pub struct Stage2Sweep {
    pub curve: SweepSummary,
    /// What ε_n was computed on (see the module docs).
    pub eps_n_data: String,
    /// The M of Λg the suggestion respects.
    pub min_m: usize,
    models: Vec<(usize, MultistreamDiscreteHmm)>,
}

impl Stage2Sweep {
    /// The Γgp fitted on all training stories for a swept M.
    pub fn model(&self, m: usize) -> Option<&MultistreamDiscreteHmm> {
        self.models.iter().find(|(k, _)| *k == m).map(|(_, h)| h)
    }

    /// Every swept Γgp.
    pub fn models(&self) -> &[(usize, MultistreamDiscreteHmm)] {
        &self.models
    }

    /// A sweep as a saved model keeps it (see [`crate::analysis::StreamSweep::from_saved`]).
    pub fn from_saved(
        curve: SweepSummary,
        eps_n_data: String,
        min_m: usize,
        models: Vec<(usize, MultistreamDiscreteHmm)>,
    ) -> Self {
        Self {
            curve,
            eps_n_data,
            min_m,
            models,
        }
    }
}

/// Stage II after choosing M.
#[derive(Debug, Clone)]
pub struct Stage2 {
    pub m: usize,
    pub chosen_by_user: bool,
    pub model: MultistreamDiscreteHmm,
    /// Stage I labels with the Γgp branch per frame and its segments filled in.
    pub labels: Vec<StoryLabels>,
}

pub(crate) fn joint_params(m: usize, s1: &Stage1, params: &AnalysisParams) -> DiscreteHmmParams {
    MultistreamDiscreteHmm::params(m, params.joint_states, vec![s1.gesture.m, s1.prosody.m])
        .stream_weights(params.stream_weights.to_vec())
        .restarts(params.restarts)
        .max_iterations(params.max_iterations)
        .tolerance(params.tolerance)
        .seed(params.seed ^ 0x1017)
}

/// One cross-validation fold: training joint streams, and the held-out prosody labels and angles.
struct Fold {
    train: Vec<Vec<[usize; 2]>>,
    prosody: Vec<usize>,
    angles: Vec<[f64; 3]>,
}

fn folds(data: &CorpusData, s1: &Stage1) -> (Vec<Fold>, String) {
    let train = data.train();
    let streams: Vec<Vec<[usize; 2]>> = s1.labels.iter().map(|l| l.joint_stream()).collect();
    if train.len() >= 2 {
        let folds = (0..train.len())
            .map(|k| Fold {
                train: (0..train.len())
                    .filter(|&j| j != k)
                    .map(|j| streams[j].clone())
                    .collect(),
                prosody: s1.labels[k].prosody.clone(),
                angles: train[k].angles.deg.clone(),
            })
            .collect();
        let ids: Vec<&str> = train.iter().map(|s| s.id.as_str()).collect();
        (
            folds,
            format!(
                "leave-one-story-out over the {} training stories ({})",
                train.len(),
                ids.join(", ")
            ),
        )
    } else {
        let t = streams[0].len();
        let h = t / 2;
        let halves = [(0, h), (h, t)];
        let folds = (0..2)
            .map(|k| {
                let (a, b) = halves[k];
                let (c, d) = halves[1 - k];
                Fold {
                    train: vec![streams[0][c..d].to_vec()],
                    prosody: s1.labels[0].prosody[a..b].to_vec(),
                    angles: train[0].angles.deg[a..b].to_vec(),
                }
            })
            .collect();
        (
            folds,
            format!(
                "two-fold over the halves of the single training story `{}`",
                train[0].id
            ),
        )
    }
}

/// ε_n of every M by the cross-validation of the module docs (None where no fold has enough data).
fn held_out_eps_n(
    ms: &[usize],
    folds: &[Fold],
    s1: &Stage1,
    bounds: [[f64; 2]; 3],
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<Vec<Option<f64>>, AnalysisError> {
    let n = params.joint_states;
    let jobs: Vec<(usize, usize)> = ms
        .iter()
        .flat_map(|&m| (0..folds.len()).map(move |f| (m, f)))
        .collect();
    let stage = "Stage II held-out eps_n";
    let total = jobs.len() as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    ctl.report(stage, 0, total);
    let trials = params.eps_n_trials.max(1);
    type Job = Option<Vec<Vec<[f64; 3]>>>;
    let results: Vec<Result<Job, AnalysisError>> = jobs
        .par_iter()
        .map(|&(m, f)| {
            ctl.check()?;
            let fold = &folds[f];
            let frames: usize = fold.train.iter().map(|s| s.len()).sum();
            let out = if m > max_supported_m(frames, n) || fold.prosody.len() < n {
                None
            } else {
                let gamma = joint_params(m, s1, params)
                    .restarts(params.restarts.min(2))
                    .fit(&fold.train, &Control::none())?;
                let decoding = params.synthesis.label_decoding;
                // Deterministic rules decode once; a sampled path is drawn per trial.
                let fixed = if decoding.is_random() {
                    None
                } else {
                    Some(predict_gesture_labels(&gamma, &fold.prosody, decoding, 0)?.1)
                };
                let series = (0..trials)
                    .map(|t| {
                        let seed = params
                            .seed
                            .wrapping_add(0x5eed)
                            .wrapping_add((t * 1000 + f) as u64);
                        let drawn;
                        let labels = match &fixed {
                            Some(l) => l,
                            None => {
                                drawn =
                                    predict_gesture_labels(&gamma, &fold.prosody, decoding, seed)?
                                        .1;
                                &drawn
                            }
                        };
                        let mut rng = ChaCha8Rng::seed_from_u64(seed);
                        let mut p = params.synthesis.clone();
                        p.seed = seed;
                        generate_angles(&s1.gesture.model, labels, Some(bounds), &p, &mut rng)
                            .map(|g| g.smoothed_deg)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                Some(series)
            };
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            ctl.report(stage, d, total);
            Ok(out)
        })
        .collect();
    let mut by_job = Vec::with_capacity(results.len());
    for r in results {
        by_job.push(r?);
    }
    let mut out = Vec::with_capacity(ms.len());
    for (i, _) in ms.iter().enumerate() {
        let parts: Vec<(&Fold, &Vec<Vec<[f64; 3]>>)> = (0..folds.len())
            .filter_map(|f| by_job[i * folds.len() + f].as_ref().map(|s| (&folds[f], s)))
            .collect();
        if parts.is_empty() {
            out.push(None);
            continue;
        }
        let original: Vec<[f64; 3]> = parts.iter().flat_map(|(f, _)| f.angles.clone()).collect();
        let mut eps = Vec::with_capacity(trials);
        for t in 0..trials {
            let synth: Vec<[f64; 3]> = parts.iter().flat_map(|(_, s)| s[t].clone()).collect();
            eps.push(crate::metrics::eps_n(&original, &synth)?);
        }
        out.push(Some(eps.iter().sum::<f64>() / eps.len() as f64));
    }
    Ok(out)
}

/// The Stage II sweep of Γgp over the training stories' joint label streams (Fig. 10).
pub fn stage2_sweep(
    data: &CorpusData,
    s1: &Stage1,
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<Stage2Sweep, AnalysisError> {
    super::stage1::check_params(params)?;
    let n = params.joint_states;
    let streams: Vec<Vec<[usize; 2]>> = s1.labels.iter().map(|l| l.joint_stream()).collect();
    let frames: usize = streams.iter().map(|s| s.len()).sum();
    let range = supported_range(Stream::Joint, params.joint_range, n, frames)?;
    ctl.report("Stage II sweep", 0, 1);
    let ids: Vec<&str> = s1.labels.iter().map(|l| l.id.as_str()).collect();
    let sweep = joint_params(range.min, s1, params)
        .sweep(range.min..=range.max, &streams, ctl)
        .map_err(|e| AnalysisError::from(e).in_story(&ids, "joint labels"))?;
    let mut points = curve_points(&sweep);
    let (folds, eps_n_data) = folds(data, s1);
    let ms: Vec<usize> = points.iter().map(|p| p.m).collect();
    let bounds = super::model::training_angle_range(&data.train());
    let eps = held_out_eps_n(&ms, &folds, s1, bounds, params, ctl)?;
    for (p, e) in points.iter_mut().zip(eps) {
        p.eps_n = e;
    }
    let min_m = s1.gesture.m;
    let suggestion = suggest_joint(&points, min_m);
    Ok(Stage2Sweep {
        curve: SweepSummary {
            n_states: n,
            requested: params.joint_range,
            max_supported_m: max_supported_m(frames, n),
            frames,
            points,
            suggestion,
        },
        eps_n_data,
        min_m,
        models: sweep.into_iter().map(|p| (p.n_branches, p.model)).collect(),
    })
}

/// Chooses M of Γgp (suggested or given; refitted if not swept) and decodes every training story's joint
/// stream.
pub fn stage2_choose(
    s1: &Stage1,
    sweep: &Stage2Sweep,
    choice: PatternChoice,
    params: &AnalysisParams,
    ctl: &Control,
) -> Result<Stage2, AnalysisError> {
    let (m, by_user) = resolve_choice(choice, Stream::Joint, &sweep.curve)?;
    let streams: Vec<Vec<[usize; 2]>> = s1.labels.iter().map(|l| l.joint_stream()).collect();
    let model = match sweep.model(m) {
        Some(h) => h.clone(),
        None => {
            ctl.report(&format!("Stage II fit, M = {m}"), 0, 1);
            let ids: Vec<&str> = s1.labels.iter().map(|l| l.id.as_str()).collect();
            joint_params(m, s1, params)
                .fit(&streams, ctl)
                .map_err(|e| AnalysisError::from(e).in_story(&ids, "joint labels"))?
        }
    };
    let mut labels = s1.labels.clone();
    for (l, s) in labels.iter_mut().zip(&streams) {
        let d = model
            .decode(s)
            .map_err(|e| AnalysisError::from(e).for_story(&l.id, "joint labels"))?;
        l.joint = d.labels;
        l.joint_segments = d.segments;
    }
    Ok(Stage2 {
        m,
        chosen_by_user: by_user,
        model,
        labels,
    })
}
