//! The fitted parallel HMM [`ParallelHmm`] (Λ with Gaussian emissions, Γ with discrete multistream
//! emissions): decoding (eqs. 11–13), segment scores and the fitness measures α and β (eqs. 14–16),
//! likelihoods, sampling, save/load, and the low-level [`Trainer`] (one EM iteration at a time).
//!
//! **Segment scores are best-path scores.** `log P(ε_l | λ_m)` is the log probability of the best state
//! path through branch m alone that starts in its first state at the segment's first frame and leaves its
//! last state after the segment's last frame, including ln π_m and the exit probability. With this
//! choice the scores are exactly the factors of eq. 11: for the Viterbi segmentation
//! Σ_l log P(ε_l | λ_{m_l}) = log P(F | Λ), and m_l = argmax_m log P(ε_l | λ_m) holds exactly (eq. 12;
//! a better branch for a segment would give a better total path), so every β term of eq. 15 is ≥ 0.
//! Forward sums would mix a different criterion into a Viterbi segmentation: eq. 12 could fail and β
//! terms could turn negative.
//!
//! **β and −∞.** All branches share N, and a Viterbi segment passes through all N states of its
//! branch, so every segment has ≥ N frames and can be produced by every other branch too; with the
//! transition floor (> 0 by default) and positive Gaussian densities no score is −∞. A rival score can
//! still be −∞ when M = 1, when a discrete model has zero emission probabilities (pseudocount 0), or
//! when the transition floor is 0 and a branch died. Such a segment has no finite rival: it is left out
//! of the β sum (its separation is unbounded, not informative) and counted in
//! [`Fitness::unrivalled_segments`]; T in eq. 15 stays the total number of frames. With
//! [`SequenceEnd::Free`] the last segment of a sequence may be cut short (even below N frames): it is
//! scored under every branch with a free end, which is finite for every branch.

use std::ops::Range;
use std::path::Path;

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::emission::Emissions;
use super::error::HmmError;
use super::lattice;
use super::topology::{Segment, SequenceEnd, StateRef, Tables, Topology, TransitionCounts};
use crate::fsutil;

/// Version of the model file layout written by [`ParallelHmm::save`].
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// A parallel left-to-right HMM: a [`Topology`] plus one emission distribution per state.
///
/// Use the aliases [`ParallelGaussianHmm`](super::ParallelGaussianHmm) (Λ, §3.1) and
/// [`MultistreamDiscreteHmm`](super::MultistreamDiscreteHmm) (Γ, §3.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParallelHmm<E> {
    pub(crate) topology: Topology,
    pub(crate) emissions: E,
    /// Lower bound on transition probabilities in EM.
    pub(crate) transition_floor: f64,
    pub(crate) report: Option<FitReport>,
}

/// The outcome of Viterbi decoding of one sequence (eqs. 11–13).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decoding {
    /// log P(F | Λ) of eq. 11: the best-path log probability.
    pub log_score: f64,
    /// The best state path, one state per frame.
    pub states: Vec<StateRef>,
    /// Frame labels ℓ_t = m_l (eq. 13): the branch of the segment holding frame t.
    pub labels: Vec<usize>,
    /// The segments ε_l = (t_l, t_{l+1}, m_l) in time order (eq. 10).
    pub segments: Vec<Segment>,
}

/// The fitness measures of §3.1 on a set of sequences.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fitness {
    /// α = log P(F | Λ) / T (eq. 14), P the best-path score of eq. 11, T all frames.
    pub alpha: f64,
    /// β = (1/T) Σ_l [log P(ε_l | λ_{m_l}) − log P(ε_l | λ_{m_l*})] (eqs. 15–16), best-path scores.
    pub beta: f64,
    /// T, the total number of frames.
    pub frames: usize,
    /// L, the total number of segments.
    pub segments: usize,
    /// Segments without a finite second-best branch, left out of β (see the module docs).
    pub unrivalled_segments: usize,
}

/// States, segments and observations drawn from a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample<V> {
    pub states: Vec<StateRef>,
    pub segments: Vec<Segment>,
    /// One frame (D features or K labels) per state.
    pub observations: Vec<Vec<V>>,
}

/// How a fit went (the chosen restart).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// Final forward log-likelihood log Σ_paths P(F, path | Λ) over all sequences.
    pub log_likelihood: f64,
    /// Forward log-likelihood before each Baum–Welch M-step, then of the final model.
    pub history: Vec<f64>,
    /// Baum–Welch iterations (M-steps) done.
    pub iterations: usize,
    /// True if the per-frame gain fell below the tolerance before the iteration cap.
    pub converged: bool,
    /// Re-seeding events: a branch whose expected occupancy fell below N frames was re-initialised from
    /// the worst-fitting segment of another branch (the likelihood may drop at that iteration).
    pub reseeds: Vec<Reseed>,
    /// Final log-likelihood of every restart (the best one is kept).
    pub restart_log_likelihoods: Vec<f64>,
    pub best_restart: usize,
    pub seed: u64,
}

/// One re-seeding event of [`FitReport::reseeds`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reseed {
    /// Index into [`FitReport::history`] after which the branch was re-seeded (None: during the
    /// segmental k-means initialisation).
    pub iteration: Option<usize>,
    pub branch: usize,
}

/// First log-space window (frames) tried when only the complete end defeats the scaled passes.
const FIRST_WINDOW: usize = 256;
/// Frames per block of the lattice passes (log-densities and posteriors of a block stay in cache).
const BLOCK: usize = 64;

/// Reusable buffers of the lattice passes. Per-sequence storage is α (T×S f64), the exponentiated
/// emissions (T×S f32) and the Viterbi back-pointers (T×S bytes); the rest is per block or per state.
#[derive(Default)]
pub(crate) struct Workspace {
    pub alpha: Vec<f64>,
    pub b: Vec<f32>,
    pub scales: Vec<f64>,
    /// 1/c_t of the scaled forward (c_t = Σ_s α̃_t(s), the stored row's sum).
    pub inv_c: Vec<f64>,
    /// One block of log-densities.
    pub block: Vec<f32>,
    /// One block of posteriors.
    pub gamma: Vec<f64>,
    pub work: Vec<f64>,
    pub bp: Vec<u8>,
    pub entry_from: Vec<u32>,
    pub path: Vec<u32>,
    pub starts: Vec<bool>,
    /// Log-space fallback: the window's log-densities and log α / γ.
    pub win_logb: Vec<f32>,
    pub win: Vec<f64>,
}

fn grow<T: Clone + Default>(v: &mut Vec<T>, n: usize) {
    if v.len() < n {
        v.resize(n, T::default());
    }
}

impl Workspace {
    /// Buffers for the scaled passes on T frames of S states.
    pub fn ensure(&mut self, t: usize, s: usize, sp: usize) {
        grow(&mut self.alpha, t * sp);
        grow(&mut self.b, t * sp);
        grow(&mut self.scales, t);
        grow(&mut self.inv_c, t);
        grow(&mut self.block, BLOCK * s);
        grow(&mut self.gamma, BLOCK * sp);
        grow(&mut self.work, lattice::work_len(sp));
    }

    /// Buffers for Viterbi on T frames of S states.
    pub fn ensure_viterbi(&mut self, t: usize, s: usize) {
        grow(&mut self.block, BLOCK * s);
        grow(&mut self.work, 6 * s + 4);
        grow(&mut self.bp, t * s);
        grow(&mut self.entry_from, t);
        grow(&mut self.path, t);
        grow(&mut self.starts, t);
    }
}

/// Receives the posteriors of a forward–backward pass, a block of frames at a time.
pub(crate) trait GammaSink {
    /// Forget everything received so far (the pass is being redone).
    fn reset(&mut self);
    /// Posteriors of frames `rows` (row-major, `rows.len()` rows of `stride` ≥ S values, the first S
    /// of each row are the states).
    fn add(&mut self, rows: Range<usize>, gamma: &[f64], stride: usize);
}

/// Sink accumulating the emission statistics of one sequence.
struct StatsSink<'a, E: Emissions> {
    emissions: &'a E,
    p: &'a E::Prepared,
    stats: E::Stats,
}

impl<E: Emissions> GammaSink for StatsSink<'_, E> {
    fn reset(&mut self) {
        self.stats = self.emissions.new_stats();
    }

    fn add(&mut self, rows: Range<usize>, gamma: &[f64], stride: usize) {
        self.emissions
            .add_soft(&mut self.stats, self.p, rows, gamma, stride);
    }
}

/// Sink collecting the full T×S posterior matrix.
struct MatrixSink {
    s: usize,
    gamma: Vec<f64>,
}

impl GammaSink for MatrixSink {
    fn reset(&mut self) {}

    fn add(&mut self, rows: Range<usize>, gamma: &[f64], stride: usize) {
        let s = self.s;
        let out = &mut self.gamma[rows.start * s..rows.end * s];
        for (o, g) in out.chunks_exact_mut(s).zip(gamma.chunks(stride)) {
            o.copy_from_slice(&g[..s]);
        }
    }
}

fn lattice_error(sequence: usize) -> impl Fn(usize) -> HmmError {
    move |frame| HmmError::NoValidPath { sequence, frame }
}

impl<E: Emissions> ParallelHmm<E> {
    /// A model from a topology and emissions with one distribution per state (M·N of them).
    pub fn new(topology: Topology, emissions: E) -> Result<Self, HmmError> {
        let m = Self {
            topology,
            emissions,
            transition_floor: 0.0,
            report: None,
        };
        m.validate()?;
        Ok(m)
    }

    fn validate(&self) -> Result<(), HmmError> {
        self.topology.validate()?;
        self.emissions.validate()?;
        if self.emissions.n_states() != self.topology.total_states() {
            return Err(HmmError::InvalidModel(format!(
                "{} emission distributions for {} states",
                self.emissions.n_states(),
                self.topology.total_states()
            )));
        }
        if !(self.transition_floor.is_finite() && (0.0..0.5).contains(&self.transition_floor)) {
            return Err(HmmError::InvalidModel(format!(
                "transition floor {}",
                self.transition_floor
            )));
        }
        Ok(())
    }

    /// The transition structure (self-loops a, entry probabilities π, end condition).
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// The emission distributions, one per flat state `m * N + n`.
    pub fn emissions(&self) -> &E {
        &self.emissions
    }

    /// M, the number of branches (patterns).
    pub fn n_branches(&self) -> usize {
        self.topology.n_branches()
    }

    /// N, the number of states per branch.
    pub fn n_states(&self) -> usize {
        self.topology.n_states()
    }

    /// How the fit went (None for a model built by hand).
    pub fn report(&self) -> Option<&FitReport> {
        self.report.as_ref()
    }

    /// Validates and converts sequences; with a complete end every sequence needs ≥ N frames.
    pub(crate) fn prepare_all<F, S>(&self, seqs: &[S]) -> Result<Vec<E::Prepared>, HmmError>
    where
        F: AsRef<[E::Value]>,
        S: AsRef<[F]>,
    {
        if seqs.is_empty() {
            return Err(HmmError::NoSequences);
        }
        seqs.iter()
            .enumerate()
            .map(|(i, s)| self.prepare_one(i, s.as_ref()))
            .collect()
    }

    pub(crate) fn prepare_one<F: AsRef<[E::Value]>>(
        &self,
        index: usize,
        seq: &[F],
    ) -> Result<E::Prepared, HmmError> {
        let p = self.emissions.prepare(index, seq)?;
        check_length(self.topology.end(), self.n_states(), index, E::frames(&p))?;
        Ok(p)
    }

    /// Forward log-likelihood of the prepared sequences; with `stats`, also runs the backward pass and
    /// accumulates transition counts and emission statistics.
    pub(crate) fn e_step(
        &self,
        data: &[E::Prepared],
        ws: &mut Workspace,
        mut stats: Option<(&mut TransitionCounts, &mut E::Stats)>,
    ) -> Result<f64, HmmError> {
        let tab = self.topology.tables();
        let s = tab.s;
        let mut ll = 0.0;
        for (i, p) in data.iter().enumerate() {
            ws.ensure(E::frames(p), s, tab.sp);
            let mut counts = TransitionCounts::new(s);
            if let Some((total, es)) = stats.as_mut() {
                let mut sink = StatsSink {
                    emissions: &self.emissions,
                    p,
                    stats: self.emissions.new_stats(),
                };
                ll += self
                    .forward_backward(&tab, p, ws, Some(&mut sink), &mut counts)
                    .map_err(lattice_error(i))?;
                total.add(&counts);
                E::merge_stats(es, sink.stats);
            } else {
                ll += self
                    .forward_backward(&tab, p, ws, None, &mut counts)
                    .map_err(lattice_error(i))?;
            }
        }
        Ok(ll)
    }

    /// Log-likelihood of one sequence and, with a sink, its posteriors (delivered block by block) and
    /// transition counts: scaled passes, with the log-space window of [`lattice::log_window`] where they
    /// give up. `ws` must be sized by [`Workspace::ensure`].
    fn forward_backward(
        &self,
        tab: &Tables,
        p: &E::Prepared,
        ws: &mut Workspace,
        sink: Option<&mut dyn GammaSink>,
        counts: &mut TransitionCounts,
    ) -> Result<f64, usize> {
        let (s, sp, t) = (tab.s, tab.sp, E::frames(p));
        let kernel = self.emissions.kernel(p);
        // Forward, block by block.
        let mut ll = 0.0;
        let mut failed = None;
        for t0 in (0..t).step_by(BLOCK) {
            let t1 = (t0 + BLOCK).min(t);
            let blk = &mut ws.block[..(t1 - t0) * s];
            self.emissions.log_densities(&kernel, p, t0..t1, blk);
            let alpha = &mut ws.alpha[t0.saturating_sub(1) * sp..t1 * sp];
            let inv_c = &mut ws.inv_c[t0.saturating_sub(1)..t1];
            let (b, scales) = (&mut ws.b[t0 * sp..t1 * sp], &mut ws.scales[t0..t1]);
            match lattice::forward_block(tab, blk, alpha, inv_c, t0 > 0, b, scales, &mut ws.work) {
                Ok(l) => ll += l,
                Err(_) => {
                    failed = Some(t);
                    break;
                }
            }
        }
        if failed.is_none() {
            match lattice::end_log_weight(tab, &ws.alpha[(t - 1) * sp..t * sp], ws.inv_c[t - 1]) {
                Some(l) => ll += l,
                None => failed = Some(FIRST_WINDOW),
            }
        }
        if let Some(window) = failed {
            return self.log_fallback(tab, p, &kernel, ws, sink, counts, window);
        }
        let Some(sink) = sink else { return Ok(ll) };
        lattice::backward_start(tab, &mut ws.work);
        if self.backward_blocks(tab, ws, t, t, sink, counts) {
            return Ok(ll);
        }
        self.log_fallback(tab, p, &kernel, ws, Some(sink), counts, t)
    }

    /// Backward blocks over frames `0..t_end` of a T-frame sequence, feeding `sink`; false if the scaled
    /// representation gives up.
    fn backward_blocks(
        &self,
        tab: &Tables,
        ws: &mut Workspace,
        t_end: usize,
        t_len: usize,
        sink: &mut dyn GammaSink,
        counts: &mut TransitionCounts,
    ) -> bool {
        let sp = tab.sp;
        let mut t1 = t_end;
        while t1 > 0 {
            let t0 = t1.saturating_sub(BLOCK);
            let gamma = &mut ws.gamma[..(t1 - t0) * sp];
            let (o, sc, l) = (
                &mut counts.occupancy,
                &mut counts.self_count,
                &mut counts.last,
            );
            let (b, alpha) = (&ws.b[t0 * sp..t1 * sp], &ws.alpha[t0 * sp..t1 * sp]);
            let inv_c = &ws.inv_c[t0..t1];
            if lattice::backward_block(
                tab,
                b,
                alpha,
                inv_c,
                gamma,
                t0,
                t_len,
                &mut ws.work,
                o,
                sc,
                l,
            )
            .is_err()
            {
                return false;
            }
            sink.add(t0..t1, gamma, sp);
            t1 = t0;
        }
        true
    }

    /// The log-space fallback: a tail window of `window` frames (growing ×4 until it validates), the
    /// scaled backward below it; `window` ≥ T redoes the whole sequence in log space.
    #[allow(clippy::too_many_arguments)]
    fn log_fallback(
        &self,
        tab: &Tables,
        p: &E::Prepared,
        kernel: &E::Kernel,
        ws: &mut Workspace,
        mut sink: Option<&mut dyn GammaSink>,
        counts: &mut TransitionCounts,
        mut window: usize,
    ) -> Result<f64, usize> {
        let (s, sp, t) = (tab.s, tab.sp, E::frames(p));
        loop {
            *counts = TransitionCounts::new(s);
            if let Some(k) = sink.as_mut() {
                k.reset();
            }
            let t0 = t.saturating_sub(window);
            let w = t - t0;
            grow(&mut ws.win_logb, w * s);
            grow(&mut ws.win, w * s);
            let (wl, la) = (&mut ws.win_logb[..w * s], &mut ws.win[..w * s]);
            self.emissions.log_densities(kernel, p, t0..t, wl);
            if t0 > 0 {
                // The window starts from the normalised α̂_{t0}.
                let ic = ws.inv_c[t0];
                for (d, &a) in la[..s].iter_mut().zip(&ws.alpha[t0 * sp..t0 * sp + s]) {
                    *d = a * ic;
                }
            }
            let (o, sc, l) = (
                &mut counts.occupancy,
                &mut counts.self_count,
                &mut counts.last,
            );
            let want = sink.is_some();
            let tail = lattice::log_window(tab, wl, la, &mut ws.work, t0 == 0, want, o, sc, l)
                .map_err(|r| t0 + r)?;
            let Some(tail) = tail else {
                window *= 4;
                continue;
            };
            let ll = if t0 == 0 {
                tail
            } else {
                ws.scales[..=t0].iter().sum::<f64>() + tail
            };
            let Some(k) = sink.as_mut() else {
                return Ok(ll);
            };
            k.add(t0..t, &ws.win[..w * s], s);
            if t0 == 0 {
                return Ok(ll);
            }
            lattice::backward_resume(tab, &ws.b[t0 * sp..(t0 + 1) * sp], &mut ws.work);
            if self.backward_blocks(tab, ws, t0, t, &mut **k, counts) {
                return Ok(ll);
            }
            window *= 4;
        }
    }

    /// Viterbi on one prepared sequence; leaves the path in `ws.path`, `ws.starts`. Returns the
    /// best-path log score.
    pub(crate) fn viterbi_prepared(
        &self,
        p: &E::Prepared,
        index: usize,
        ws: &mut Workspace,
    ) -> Result<f64, HmmError> {
        let tab = self.topology.tables();
        let (s, t) = (tab.s, E::frames(p));
        ws.ensure_viterbi(t, s);
        let kernel = self.emissions.kernel(p);
        let mut total = 0.0;
        for t0 in (0..t).step_by(BLOCK) {
            let t1 = (t0 + BLOCK).min(t);
            let blk = &mut ws.block[..(t1 - t0) * s];
            self.emissions.log_densities(&kernel, p, t0..t1, blk);
            let (bp, ef) = (&mut ws.bp[t0 * s..t1 * s], &mut ws.entry_from[t0..t1]);
            total += lattice::viterbi_block(&tab, blk, t0, &mut ws.work, bp, ef)
                .map_err(lattice_error(index))?;
        }
        let (path, starts) = (&mut ws.path[..t], &mut ws.starts[..t]);
        let last = lattice::viterbi_finish(
            &tab,
            &ws.work,
            &ws.bp[..t * s],
            &ws.entry_from[..t],
            path,
            starts,
        )
        .ok_or(HmmError::NoValidPath {
            sequence: index,
            frame: t - 1,
        })?;
        Ok(total + last)
    }

    /// Segments of the path left in the workspace by [`Self::viterbi_prepared`].
    pub(crate) fn segments_from_ws(&self, ws: &Workspace, t: usize) -> Vec<Segment> {
        let n = self.n_states();
        let mut segs: Vec<Segment> = Vec::new();
        for k in 0..t {
            if ws.starts[k] {
                if let Some(last) = segs.last_mut() {
                    last.end = k;
                }
                segs.push(Segment {
                    start: k,
                    end: t,
                    branch: ws.path[k] as usize / n,
                });
            }
        }
        segs
    }

    /// Best-path scores of segments (inside a sequence of `t` frames) under every branch, or with
    /// `own_only` under each segment's own branch only (one value per segment).
    pub(crate) fn segment_scores(
        &self,
        p: &E::Prepared,
        t: usize,
        segments: &[Segment],
        own_only: bool,
    ) -> Vec<Vec<f64>> {
        let tab = self.topology.tables();
        let free = self.topology.end() == SequenceEnd::Free;
        let kernel = self.emissions.kernel(p);
        let mut d = vec![0.0; tab.n];
        let mut logb: Vec<f32> = Vec::new();
        segments
            .iter()
            .map(|seg| {
                let complete = !(free && seg.end == t);
                logb.resize(seg.len() * tab.s, 0.0);
                self.emissions
                    .log_densities(&kernel, p, seg.start..seg.end, &mut logb);
                let branches = if own_only {
                    seg.branch..seg.branch + 1
                } else {
                    0..tab.m
                };
                branches
                    .map(|m| lattice::segment_score(&tab, &logb, 0, seg.len(), m, complete, &mut d))
                    .collect()
            })
            .collect()
    }

    /// log P(F | Λ) summed over sequences, with the forward algorithm (sum over all state paths; compare
    /// the best-path score of [`Self::decode`]).
    pub fn log_likelihood<F, S>(&self, seqs: &[S]) -> Result<f64, HmmError>
    where
        F: AsRef<[E::Value]>,
        S: AsRef<[F]>,
    {
        let data = self.prepare_all(seqs)?;
        self.e_step(&data, &mut Workspace::default(), None)
    }

    /// State posteriors γ_t(s) = P(s_t = s | F, Λ) of one sequence: T rows of M·N values (flat state
    /// index `m * N + n`), each row summing to 1 (forward–backward).
    pub fn posteriors<F: AsRef<[E::Value]>>(&self, seq: &[F]) -> Result<Vec<Vec<f64>>, HmmError> {
        let p = self.prepare_one(0, seq)?;
        let tab = self.topology.tables();
        let (s, t) = (tab.s, E::frames(&p));
        let mut ws = Workspace::default();
        ws.ensure(t, s, tab.sp);
        let mut sink = MatrixSink {
            s,
            gamma: vec![0.0; t * s],
        };
        let mut counts = TransitionCounts::new(s);
        self.forward_backward(&tab, &p, &mut ws, Some(&mut sink), &mut counts)
            .map_err(lattice_error(0))?;
        Ok(sink.gamma.chunks(s).map(|r| r.to_vec()).collect())
    }

    /// Viterbi segmentation of one sequence (eqs. 11–13).
    pub fn decode<F: AsRef<[E::Value]>>(&self, seq: &[F]) -> Result<Decoding, HmmError> {
        let p = self.prepare_one(0, seq)?;
        let mut ws = Workspace::default();
        self.decode_prepared(&p, 0, &mut ws)
    }

    pub(crate) fn decode_prepared(
        &self,
        p: &E::Prepared,
        index: usize,
        ws: &mut Workspace,
    ) -> Result<Decoding, HmmError> {
        let log_score = self.viterbi_prepared(p, index, ws)?;
        let t = E::frames(p);
        let states: Vec<StateRef> = ws.path[..t]
            .iter()
            .map(|&s| self.topology.state_ref(s as usize))
            .collect();
        let labels = states.iter().map(|s| s.branch).collect();
        let segments = self.segments_from_ws(ws, t);
        Ok(Decoding {
            log_score,
            states,
            labels,
            segments,
        })
    }

    /// log P(ε_l | λ_m) for every given segment (rows) under every branch m (columns): best-path scores
    /// including ln π_m and the exit (see the module docs). Segments must lie inside the sequence; with a
    /// complete end a segment shorter than N scores −∞ under every branch.
    pub fn segment_log_likelihoods<F: AsRef<[E::Value]>>(
        &self,
        seq: &[F],
        segments: &[Segment],
    ) -> Result<Vec<Vec<f64>>, HmmError> {
        let p = self.prepare_one(0, seq)?;
        let t = E::frames(&p);
        if let Some(bad) = segments.iter().find(|g| !g.lies_within(t)) {
            return Err(HmmError::InvalidSegment {
                start: bad.start,
                end: bad.end,
                frames: t,
            });
        }
        Ok(self.segment_scores(&p, t, segments, false))
    }

    /// α (eq. 14) and β (eqs. 15–16) of the model on the given sequences, from their Viterbi
    /// segmentations and best-path segment scores.
    pub fn fitness<F, S>(&self, seqs: &[S]) -> Result<Fitness, HmmError>
    where
        F: AsRef<[E::Value]>,
        S: AsRef<[F]>,
    {
        let data = self.prepare_all(seqs)?;
        self.fitness_prepared(&data, &mut Workspace::default())
    }

    pub(crate) fn fitness_prepared(
        &self,
        data: &[E::Prepared],
        ws: &mut Workspace,
    ) -> Result<Fitness, HmmError> {
        let (mut score, mut beta_sum) = (0.0, 0.0);
        let (mut frames, mut n_segments, mut unrivalled) = (0, 0, 0);
        for (i, p) in data.iter().enumerate() {
            let t = E::frames(p);
            score += self.viterbi_prepared(p, i, ws)?;
            let segments = self.segments_from_ws(ws, t);
            let scores = self.segment_scores(p, t, &segments, false);
            for (seg, row) in segments.iter().zip(&scores) {
                let best = row[seg.branch];
                let rival = row
                    .iter()
                    .enumerate()
                    .filter(|(m, _)| *m != seg.branch)
                    .map(|(_, v)| *v)
                    .fold(f64::NEG_INFINITY, f64::max);
                if rival.is_finite() {
                    beta_sum += best - rival;
                } else {
                    unrivalled += 1;
                }
            }
            frames += t;
            n_segments += segments.len();
        }
        Ok(Fitness {
            alpha: score / frames as f64,
            beta: beta_sum / frames as f64,
            frames,
            segments: n_segments,
            unrivalled_segments: unrivalled,
        })
    }

    /// Draws `n_segments` complete segments from Λ: branches from π, state durations from the
    /// self-loops, one observation per frame from its state's emission distribution.
    pub fn sample<R: Rng>(
        &self,
        n_segments: usize,
        rng: &mut R,
    ) -> Result<Sample<E::Value>, HmmError> {
        let (states, segments) = self.topology.sample_path(n_segments, rng)?;
        let observations = states
            .iter()
            .map(|s| {
                self.emissions
                    .sample_frame(self.topology.index(*s), rng as &mut dyn RngCore)
            })
            .collect();
        Ok(Sample {
            states,
            segments,
            observations,
        })
    }

    /// Stage-I synthesis (§4.1.4): a state path of exactly `duration` frames through branch `branch`
    /// (see [`Topology::sample_branch_path`]) and one observation per frame drawn from its states.
    /// Returns (state indices within the branch, observations).
    #[allow(clippy::type_complexity)]
    pub fn sample_branch<R: Rng>(
        &self,
        branch: usize,
        duration: usize,
        end: SequenceEnd,
        rng: &mut R,
    ) -> Result<(Vec<usize>, Vec<Vec<E::Value>>), HmmError> {
        let path = self
            .topology
            .sample_branch_path(branch, duration, end, rng)?;
        let n = self.n_states();
        let obs = path
            .iter()
            .map(|&k| {
                self.emissions
                    .sample_frame(branch * n + k, rng as &mut dyn RngCore)
            })
            .collect();
        Ok((path, obs))
    }

    /// The model as JSON text with `format_version` and `kind` fields.
    pub fn to_json(&self) -> Result<String, HmmError> {
        #[derive(Serialize)]
        struct File<'a, E> {
            format_version: u32,
            kind: &'static str,
            model: &'a ParallelHmm<E>,
        }
        serde_json::to_string_pretty(&File {
            format_version: MODEL_FORMAT_VERSION,
            kind: E::KIND,
            model: self,
        })
        .map_err(|e| HmmError::ModelFormat {
            path: String::new(),
            message: e.to_string(),
        })
    }

    /// Parses [`Self::to_json`] output; `origin` names the source in errors. Rejects unknown
    /// `format_version`s, the other model kind, and invalid parameters.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, HmmError> {
        let format = |message: String| HmmError::ModelFormat {
            path: origin.to_owned(),
            message,
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format(e.to_string()))?;
        let version = value
            .get("format_version")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| format("no integer format_version field".into()))?;
        if version != MODEL_FORMAT_VERSION as u64 {
            return Err(HmmError::UnsupportedFormatVersion {
                path: origin.to_owned(),
                found: version,
                supported: MODEL_FORMAT_VERSION,
            });
        }
        let kind = value.get("kind").and_then(|v| v.as_str()).unwrap_or("");
        if kind != E::KIND {
            return Err(HmmError::WrongModelKind {
                path: origin.to_owned(),
                found: kind.to_owned(),
                expected: E::KIND.to_owned(),
            });
        }
        let model_value = value
            .get("model")
            .cloned()
            .ok_or_else(|| format("no model field".into()))?;
        let model: Self = crate::jsonpath::from_value(model_value)
            .map_err(|e| format(crate::jsonpath::under("model", &e)))?;
        model.validate().map_err(|e| format(e.to_string()))?;
        Ok(model)
    }

    /// Saves the model as JSON (atomically).
    pub fn save(&self, path: &Path) -> Result<(), HmmError> {
        let text = self.to_json()?;
        fsutil::atomic_write(path, text.as_bytes())?;
        Ok(())
    }

    /// Loads a model saved by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self, HmmError> {
        let text = fsutil::read_to_string(path)?;
        Self::from_json(&text, &path.display().to_string())
    }
}

pub(crate) fn check_length(
    end: SequenceEnd,
    n: usize,
    sequence: usize,
    frames: usize,
) -> Result<(), HmmError> {
    if end == SequenceEnd::Complete && frames < n {
        return Err(HmmError::SequenceTooShort {
            sequence,
            frames,
            needed: n,
        });
    }
    Ok(())
}

/// Baum–Welch one iteration at a time on fixed data, with buffers kept between iterations (the engine
/// of `fit`, exposed for benchmarks, monotonicity tests and custom training loops).
pub struct Trainer<E: Emissions> {
    model: ParallelHmm<E>,
    data: Vec<E::Prepared>,
    ws: Workspace,
    frames: usize,
}

impl<E: Emissions> Trainer<E> {
    /// Validates and converts the sequences for `model`.
    pub fn new<F, S>(model: ParallelHmm<E>, seqs: &[S]) -> Result<Self, HmmError>
    where
        F: AsRef<[E::Value]>,
        S: AsRef<[F]>,
    {
        let data = model.prepare_all(seqs)?;
        Ok(Self::from_prepared(model, data))
    }

    pub(crate) fn from_prepared(model: ParallelHmm<E>, data: Vec<E::Prepared>) -> Self {
        let frames = data.iter().map(|p| E::frames(p)).sum();
        Self {
            model,
            data,
            ws: Workspace::default(),
            frames,
        }
    }

    /// Total number of frames.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The current model.
    pub fn model(&self) -> &ParallelHmm<E> {
        &self.model
    }

    pub(crate) fn model_mut(&mut self) -> &mut ParallelHmm<E> {
        &mut self.model
    }

    pub(crate) fn parts(&mut self) -> (&mut ParallelHmm<E>, &[E::Prepared], &mut Workspace) {
        (&mut self.model, &self.data, &mut self.ws)
    }

    /// The trained model.
    pub fn into_model(self) -> ParallelHmm<E> {
        self.model
    }

    /// Sets the lower bound on transition probabilities used by [`Self::em_step`].
    pub fn set_transition_floor(&mut self, floor: f64) -> Result<(), HmmError> {
        let max = 0.5 / self.model.n_branches() as f64;
        if !(floor.is_finite() && (0.0..max).contains(&floor)) {
            return Err(HmmError::InvalidTransitionFloor {
                value: floor,
                max,
                branches: self.model.n_branches(),
            });
        }
        self.model.transition_floor = floor;
        Ok(())
    }

    /// Forward log-likelihood of the current model.
    pub fn log_likelihood(&mut self) -> Result<f64, HmmError> {
        self.model.e_step(&self.data, &mut self.ws, None)
    }

    /// One Baum–Welch iteration: E-step (forward–backward), M-step of all parameters. Returns the
    /// log-likelihood of the model *before* the update.
    pub fn em_step(&mut self) -> Result<f64, HmmError> {
        let s = self.model.topology.total_states();
        let mut counts = TransitionCounts::new(s);
        let mut stats = self.model.emissions.new_stats();
        let ll = self
            .model
            .e_step(&self.data, &mut self.ws, Some((&mut counts, &mut stats)))?;
        self.model.emissions.m_step(&stats, 0..s, false);
        let floor = self.model.transition_floor;
        self.model.topology.m_step(&counts, floor);
        Ok(ll)
    }

    /// E-step only; returns (log-likelihood, transition counts, emission statistics).
    pub(crate) fn expectations(&mut self) -> Result<(f64, TransitionCounts, E::Stats), HmmError> {
        let s = self.model.topology.total_states();
        let mut counts = TransitionCounts::new(s);
        let mut stats = self.model.emissions.new_stats();
        let ll = self
            .model
            .e_step(&self.data, &mut self.ws, Some((&mut counts, &mut stats)))?;
        Ok((ll, counts, stats))
    }

    /// One Viterbi pass over all sequences; returns the summed best-path log score.
    pub fn viterbi(&mut self) -> Result<f64, HmmError> {
        let mut total = 0.0;
        for (i, p) in self.data.iter().enumerate() {
            total += self.model.viterbi_prepared(p, i, &mut self.ws)?;
        }
        Ok(total)
    }

    /// α and β of the current model on the training data.
    pub fn fitness(&mut self) -> Result<Fitness, HmmError> {
        self.model.fitness_prepared(&self.data, &mut self.ws)
    }
}
