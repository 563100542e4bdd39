//! Hyper-parameters, linfa style: a `…Params` builder, `check()` into `…ValidParams` (one error variant
//! per invalid value), then `fit` (one model) or `sweep` (model-order selection over M, §3.1).

use std::ops::RangeInclusive;

use super::discrete::DiscreteEmissions;
use super::emission::private::EmissionModel;
use super::error::HmmError;
use super::gaussian::GaussianEmissions;
use super::model::{ParallelHmm, check_length};
use super::sweep::{SweepPoint, sweep};
use super::topology::{MAX_STATES, SequenceEnd};
use super::train::{CommonConfig, fit};
use super::{MultistreamDiscreteHmm, ParallelGaussianHmm};
use crate::progress::Control;

/// Settings shared by both model kinds.
#[derive(Clone, Debug, PartialEq)]
struct CommonParams {
    /// M, branches (patterns).
    n_branches: usize,
    /// N, states per branch.
    n_states: usize,
    /// How sequences end (default Complete).
    end: SequenceEnd,
    /// Seeded restarts, best kept (default 4).
    restarts: usize,
    /// Baum–Welch iteration cap (default 100).
    max_iterations: usize,
    /// Stop when the log-likelihood gains less than this many nats per frame (default 1e-5).
    tolerance: f64,
    /// Segmental k-means rounds before Baum–Welch (default 0).
    init_iterations: usize,
    /// Lower bound on every transition probability (default 1e-6).
    transition_floor: f64,
    /// Base seed of the restarts (default 0).
    seed: u64,
}

impl CommonParams {
    fn new(n_branches: usize, n_states: usize) -> Self {
        Self {
            n_branches,
            n_states,
            end: SequenceEnd::Complete,
            restarts: 4,
            max_iterations: 100,
            tolerance: 1e-5,
            init_iterations: 0,
            transition_floor: 1e-6,
            seed: 0,
        }
    }

    /// Validates for every M in `1..=max_branches` (the largest M of a sweep).
    fn check(&self, max_branches: usize) -> Result<CommonConfig, HmmError> {
        if self.n_branches == 0 || max_branches == 0 {
            return Err(HmmError::ZeroBranches);
        }
        if self.n_states == 0 {
            return Err(HmmError::ZeroStates);
        }
        match max_branches.checked_mul(self.n_states) {
            Some(s) if s <= MAX_STATES => {}
            _ => {
                return Err(HmmError::TooManyStates {
                    states: max_branches.saturating_mul(self.n_states),
                    max: MAX_STATES,
                });
            }
        }
        if self.restarts == 0 {
            return Err(HmmError::ZeroRestarts);
        }
        if self.max_iterations == 0 {
            return Err(HmmError::ZeroIterations);
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(HmmError::InvalidTolerance(self.tolerance));
        }
        let max = 0.5 / max_branches as f64;
        if !(self.transition_floor.is_finite() && (0.0..max).contains(&self.transition_floor)) {
            return Err(HmmError::InvalidTransitionFloor {
                value: self.transition_floor,
                max,
                branches: max_branches,
            });
        }
        Ok(CommonConfig {
            n_branches: self.n_branches,
            n_states: self.n_states,
            end: self.end,
            restarts: self.restarts,
            max_iterations: self.max_iterations,
            tolerance: self.tolerance,
            init_iterations: self.init_iterations,
            transition_floor: self.transition_floor,
            seed: self.seed,
        })
    }
}

/// The model kind a set of parameters fits: [`GaussianSettings`] (Λ) or [`DiscreteSettings`] (Γ).
/// Sealed.
pub trait ParamsKind: private::Kind {}

impl<T: private::Kind> ParamsKind for T {}

pub(crate) mod private {
    use super::*;

    pub trait Kind: Clone + std::fmt::Debug + PartialEq + Sync {
        type E: EmissionModel;
        /// What the emission template needs to know about the training data.
        type Summary: Sync;
        /// Validates the kind-specific settings; returns them completed (defaults filled in).
        fn check(&self) -> Result<Self, HmmError>;
        fn summarise<F, S>(&self, seqs: &[S]) -> Result<Self::Summary, HmmError>
        where
            F: AsRef<[<Self::E as EmissionModel>::Value]>,
            S: AsRef<[F]>;
        /// Initial emissions for `n_states` states.
        fn template(&self, summary: &Self::Summary, n_states: usize) -> Self::E;
    }
}

use private::Kind;

/// Hyper-parameters of a fit (each setter names its default). Build with
/// [`ParallelGaussianHmm::params`] or [`MultistreamDiscreteHmm::params`].
#[derive(Clone, Debug, PartialEq)]
pub struct HmmParams<K> {
    common: CommonParams,
    kind: K,
}

/// Checked [`HmmParams`], ready to fit.
#[derive(Clone, Debug, PartialEq)]
pub struct HmmValidParams<K> {
    cfg: CommonConfig,
    kind: K,
}

/// Hyper-parameters of a [`ParallelGaussianHmm`] fit.
pub type GaussianHmmParams = HmmParams<GaussianSettings>;
/// Checked [`GaussianHmmParams`].
pub type GaussianHmmValidParams = HmmValidParams<GaussianSettings>;
/// Hyper-parameters of a [`MultistreamDiscreteHmm`] fit.
pub type DiscreteHmmParams = HmmParams<DiscreteSettings>;
/// Checked [`DiscreteHmmParams`].
pub type DiscreteHmmValidParams = HmmValidParams<DiscreteSettings>;

impl<K: ParamsKind> HmmParams<K> {
    /// M, the number of branches (patterns).
    pub fn n_branches(mut self, m: usize) -> Self {
        self.common.n_branches = m;
        self
    }

    /// N, the number of states per branch (the minimum pattern duration in frames, §3.1).
    pub fn n_states(mut self, n: usize) -> Self {
        self.common.n_states = n;
        self
    }

    /// How sequences may end [`SequenceEnd::Complete`].
    pub fn end(mut self, end: SequenceEnd) -> Self {
        self.common.end = end;
        self
    }

    /// Number of seeded restarts; the best final likelihood is kept (default 4).
    pub fn restarts(mut self, restarts: usize) -> Self {
        self.common.restarts = restarts;
        self
    }

    /// Baum–Welch iteration cap (default 100).
    pub fn max_iterations(mut self, iterations: usize) -> Self {
        self.common.max_iterations = iterations;
        self
    }

    /// Convergence tolerance in nats per frame (default 1e-5).
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.common.tolerance = tolerance;
        self
    }

    /// Segmental k-means (Viterbi training) rounds before Baum–Welch (default 0); see [`train`](super::train)
    /// for why it is off by default.
    pub fn init_iterations(mut self, rounds: usize) -> Self {
        self.common.init_iterations = rounds;
        self
    }

    /// Lower bound on every transition probability, < 1/(2M) (default 1e-6).
    pub fn transition_floor(mut self, floor: f64) -> Self {
        self.common.transition_floor = floor;
        self
    }

    /// Base seed; same seed, same model (default 0).
    pub fn seed(mut self, seed: u64) -> Self {
        self.common.seed = seed;
        self
    }

    /// Validates the hyper-parameters.
    pub fn check(&self) -> Result<HmmValidParams<K>, HmmError> {
        self.check_for(self.common.n_branches)
    }

    fn check_for(&self, max_branches: usize) -> Result<HmmValidParams<K>, HmmError> {
        Ok(HmmValidParams {
            cfg: self.common.check(max_branches)?,
            kind: self.kind.check()?,
        })
    }

    /// `check()` then [`HmmValidParams::fit`].
    pub fn fit<F, S>(&self, seqs: &[S], ctl: &Control) -> Result<ParallelHmm<K::E>, HmmError>
    where
        F: AsRef<[<K::E as EmissionModel>::Value]>,
        S: AsRef<[F]>,
    {
        self.check()?.fit(seqs, ctl)
    }

    /// The model-order sweep of §3.1: fits one model per M in `branches` (the M set here is ignored) and
    /// reports α(M), β(M) with the models. All (M, restart) fits run in parallel (rayon).
    pub fn sweep<F, S>(
        &self,
        branches: RangeInclusive<usize>,
        seqs: &[S],
        ctl: &Control,
    ) -> Result<Vec<SweepPoint<K::E>>, HmmError>
    where
        F: AsRef<[<K::E as EmissionModel>::Value]>,
        S: AsRef<[F]>,
    {
        if branches.is_empty() || *branches.start() == 0 {
            return Err(HmmError::InvalidBranchRange {
                start: *branches.start(),
                end: *branches.end(),
            });
        }
        let valid = self.check_for(*branches.end())?;
        let summary = valid.kind.summarise(seqs)?;
        let n = valid.cfg.n_states;
        let make = |m: usize| valid.kind.template(&summary, m * n);
        let data = prepare(&make(1), &valid.cfg, seqs)?;
        sweep(&valid.cfg, branches, make, &data, ctl)
    }
}

impl<K: ParamsKind> HmmValidParams<K> {
    /// M.
    pub fn n_branches(&self) -> usize {
        self.cfg.n_branches
    }

    /// N.
    pub fn n_states(&self) -> usize {
        self.cfg.n_states
    }

    /// Fits the model to one or more sequences (stories): frames of D features for Λ, frames of K labels
    /// (one per stream) for Γ.
    pub fn fit<F, S>(&self, seqs: &[S], ctl: &Control) -> Result<ParallelHmm<K::E>, HmmError>
    where
        F: AsRef<[<K::E as EmissionModel>::Value]>,
        S: AsRef<[F]>,
    {
        let summary = self.kind.summarise(seqs)?;
        let template = self
            .kind
            .template(&summary, self.cfg.n_branches * self.cfg.n_states);
        let data = prepare(&template, &self.cfg, seqs)?;
        fit(&self.cfg, &template, &data, ctl)
    }
}

fn prepare<E: EmissionModel, F: AsRef<[E::Value]>, S: AsRef<[F]>>(
    template: &E,
    cfg: &CommonConfig,
    seqs: &[S],
) -> Result<Vec<E::Prepared>, HmmError> {
    if seqs.is_empty() {
        return Err(HmmError::NoSequences);
    }
    seqs.iter()
        .enumerate()
        .map(|(i, s)| {
            let p = template.prepare(i, s.as_ref())?;
            check_length(cfg.end, cfg.n_states, i, E::frames(&p))?;
            Ok(p)
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------------
// Gaussian (Λ)

/// (mean, variance, absolute variance floor) per dimension of the training data.
type Moments = (Vec<f64>, Vec<f64>, Vec<f64>);

/// Gaussian-specific settings of [`GaussianHmmParams`].
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianSettings {
    variance_floor: f64,
}

impl Kind for GaussianSettings {
    type E = GaussianEmissions;
    type Summary = Moments;

    fn check(&self) -> Result<Self, HmmError> {
        if !(self.variance_floor.is_finite() && self.variance_floor > 0.0) {
            return Err(HmmError::InvalidVarianceFloor(self.variance_floor));
        }
        Ok(self.clone())
    }

    fn summarise<F: AsRef<[f64]>, S: AsRef<[F]>>(
        &self,
        seqs: &[S],
    ) -> Result<Self::Summary, HmmError> {
        global_moments(seqs, self.variance_floor)
    }

    fn template(&self, (mean, var, floor): &Self::Summary, n_states: usize) -> GaussianEmissions {
        GaussianEmissions::template(n_states, mean.clone(), var.clone(), floor.clone())
    }
}

impl GaussianHmmParams {
    /// M branches of N states, other settings at their defaults.
    pub fn new(n_branches: usize, n_states: usize) -> Self {
        Self {
            common: CommonParams::new(n_branches, n_states),
            kind: GaussianSettings {
                variance_floor: 0.01,
            },
        }
    }

    /// Variance floor as a fraction of each dimension's global variance (default 0.01).
    pub fn variance_floor(mut self, fraction: f64) -> Self {
        self.kind.variance_floor = fraction;
        self
    }
}

/// Global mean, variance and absolute variance floor per dimension. Frames of the wrong length are
/// skipped here; `prepare` reports them (and non-finite values) with their sequence and frame.
fn global_moments<F, S>(seqs: &[S], floor_fraction: f64) -> Result<Moments, HmmError>
where
    F: AsRef<[f64]>,
    S: AsRef<[F]>,
{
    let first = seqs.first().ok_or(HmmError::NoSequences)?.as_ref();
    let dim = first
        .first()
        .ok_or(HmmError::EmptySequence { sequence: 0 })?
        .as_ref()
        .len();
    if dim == 0 {
        return Err(HmmError::ZeroDimension);
    }
    let frames = || {
        seqs.iter()
            .flat_map(|s| s.as_ref().iter())
            .map(|f| f.as_ref())
            .filter(|f| f.len() == dim)
    };
    let mut mean = vec![0.0; dim];
    let mut count = 0usize;
    for f in frames() {
        mean.iter_mut().zip(f).for_each(|(m, v)| *m += v);
        count += 1;
    }
    mean.iter_mut().for_each(|m| *m /= count.max(1) as f64);
    let mut var = vec![0.0; dim];
    for f in frames() {
        for ((v, x), m) in var.iter_mut().zip(f).zip(&mean) {
            *v += (x - m) * (x - m);
        }
    }
    let tiny = |m: &f64| 1e-10 * (1.0 + m * m);
    let var: Vec<f64> = var
        .iter()
        .zip(&mean)
        .map(|(v, m)| (v / count.max(1) as f64).max(tiny(m)))
        .collect();
    let floor = var
        .iter()
        .zip(&mean)
        .map(|(v, m)| (floor_fraction * v).max(tiny(m)))
        .collect();
    Ok((mean, var, floor))
}

impl ParallelGaussianHmm {
    /// Hyper-parameters for fitting M branches of N states.
    pub fn params(n_branches: usize, n_states: usize) -> GaussianHmmParams {
        GaussianHmmParams::new(n_branches, n_states)
    }
}

// ---------------------------------------------------------------------------------------------------
// Discrete multistream (Γ)

/// Discrete-specific settings of [`DiscreteHmmParams`].
#[derive(Clone, Debug, PartialEq)]
pub struct DiscreteSettings {
    alphabet: Vec<usize>,
    weights: Option<Vec<f64>>,
    pseudocount: f64,
}

impl Kind for DiscreteSettings {
    type E = DiscreteEmissions;
    type Summary = ();

    fn check(&self) -> Result<Self, HmmError> {
        if self.alphabet.is_empty() {
            return Err(HmmError::ZeroStreams);
        }
        if let Some(stream) = self.alphabet.iter().position(|&v| v == 0) {
            return Err(HmmError::EmptyAlphabet { stream });
        }
        let weights = self
            .weights
            .clone()
            .unwrap_or_else(|| vec![1.0; self.alphabet.len()]);
        if weights.len() != self.alphabet.len() {
            return Err(HmmError::StreamWeightCount {
                expected: self.alphabet.len(),
                got: weights.len(),
            });
        }
        if let Some((stream, &value)) = weights
            .iter()
            .enumerate()
            .find(|(_, w)| !(w.is_finite() && **w > 0.0))
        {
            return Err(HmmError::InvalidStreamWeight { stream, value });
        }
        if !(self.pseudocount.is_finite() && self.pseudocount >= 0.0) {
            return Err(HmmError::InvalidPseudocount(self.pseudocount));
        }
        Ok(Self {
            weights: Some(weights),
            ..self.clone()
        })
    }

    fn summarise<F: AsRef<[usize]>, S: AsRef<[F]>>(&self, _seqs: &[S]) -> Result<(), HmmError> {
        Ok(())
    }

    fn template(&self, _: &(), n_states: usize) -> DiscreteEmissions {
        let weights = self
            .weights
            .clone()
            .unwrap_or_else(|| vec![1.0; self.alphabet.len()]);
        DiscreteEmissions::template(n_states, self.alphabet.clone(), weights, self.pseudocount)
    }
}

impl DiscreteHmmParams {
    /// M branches of N states over K streams with the given alphabet sizes (labels 0..V_i).
    pub fn new(n_branches: usize, n_states: usize, alphabet_sizes: Vec<usize>) -> Self {
        Self {
            common: CommonParams::new(n_branches, n_states),
            kind: DiscreteSettings {
                alphabet: alphabet_sizes,
                weights: None,
                pseudocount: 1e-3,
            },
        }
    }

    /// Stream weights κ_i of eq. 18 (default all 1).
    pub fn stream_weights(mut self, weights: Vec<f64>) -> Self {
        self.kind.weights = Some(weights);
        self
    }

    /// Emission pseudocount ε added to every label count in the M-step (default 1e-3).
    pub fn pseudocount(mut self, pseudocount: f64) -> Self {
        self.kind.pseudocount = pseudocount;
        self
    }
}

impl MultistreamDiscreteHmm {
    /// Hyper-parameters for fitting M branches of N states over streams with the given alphabet sizes.
    pub fn params(
        n_branches: usize,
        n_states: usize,
        alphabet_sizes: Vec<usize>,
    ) -> DiscreteHmmParams {
        DiscreteHmmParams::new(n_branches, n_states, alphabet_sizes)
    }

    /// The single-stream model of stream `stream` (γ_m^g or γ_m^p of §3.2): same A and Π, that stream's
    /// emission matrices, weight 1.
    pub fn split_stream(&self, stream: usize) -> Result<Self, HmmError> {
        Ok(ParallelHmm {
            topology: self.topology.clone(),
            emissions: self.emissions.single_stream(stream)?,
            transition_floor: self.transition_floor,
            report: None,
        })
    }

    /// Viterbi decoding of a single label stream with a single-stream model (e.g. Γp on ℓ^p, §4.1.3).
    pub fn decode_labels(&self, labels: &[usize]) -> Result<super::Decoding, HmmError> {
        if self.emissions.n_streams() != 1 {
            return Err(HmmError::NotSingleStream {
                streams: self.emissions.n_streams(),
            });
        }
        let frames: Vec<[usize; 1]> = labels.iter().map(|&l| [l]).collect();
        self.decode(&frames)
    }
}
