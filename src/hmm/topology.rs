//! The parallel left-to-right topology Λ of Fig. 2 (§3.1, eq. 11), shared by the Gaussian model Λ and the
//! discrete multistream model Γ (§3.2).
//!
//! M branches λ_1..λ_M, each of N emitting states s_{m,1}..s_{m,N} in left-to-right order: state n stays
//! with probability `a_{m,n}` (the self-loop) and moves on with `1 − a_{m,n}`; from the last state, moving on
//! means leaving the branch into the non-emitting end state s_e. The non-emitting start state s_s enters
//! the first state of branch m with probability π_m, and s_e loops back to s_s (probability 1), so a
//! sequence is a concatenation of complete branch segments — exactly the segmentations that eq. 11
//! maximises over.
//!
//! The end of a sequence is governed by [`SequenceEnd`]: [`SequenceEnd::Complete`] (the default, the
//! paper's model) requires the last frame to sit in a last state and multiplies in its exit probability
//! (the path is absorbed in s_e); [`SequenceEnd::Free`] lets the sequence stop in any state, the
//! convention of ordinary HMM software (hmmlearn), useful when a recording cuts a pattern short.
//!
//! Also here: the exact dense equivalent of the topology ([`Topology::dense`]), the d-step transition
//! matrix and expected state occupancies of a branch for a duration d, and sampling a branch path of a
//! given duration (Stage-I synthesis, §4.1.4).

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::error::HmmError;

/// How a sequence may end (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SequenceEnd {
    /// The last frame is in the last state of a branch, which then exits to s_e (the paper's Λ).
    #[default]
    Complete,
    /// The sequence may stop in any state (no exit probability at the end).
    Free,
}

/// One emitting state: `state` (0-based, left to right) of `branch` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct StateRef {
    pub branch: usize,
    pub state: usize,
}

/// A temporal segment ε_l (eq. 10): frames `start..end` (end exclusive) modelled by branch `branch`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Segment {
    pub start: usize,
    pub end: usize,
    pub branch: usize,
}

impl Segment {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// True for a zero-length segment (never produced by decoding).
    pub fn is_empty(&self) -> bool {
        self.end <= self.start
    }

    /// True when the segment is non-empty and ends within a sequence of `frames` frames.
    pub fn lies_within(&self, frames: usize) -> bool {
        !self.is_empty() && self.end <= frames
    }
}

/// Transition structure of a parallel left-to-right HMM: self-loop probabilities of every state and
/// entry probabilities π of every branch.
///
/// States are numbered `m * N + n` (branch-major) wherever a flat index is used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Topology {
    n_branches: usize,
    n_states: usize,
    /// `self_loop[m * N + n]` = a_{m,n}.
    self_loop: Vec<f64>,
    /// `entry[m]` = π_m = P(s_s → s_{m,1}).
    entry: Vec<f64>,
    end: SequenceEnd,
}

/// The maximum number of emitting states M·N (Viterbi stores 32-bit state indices).
pub const MAX_STATES: usize = 1 << 20;

impl Topology {
    /// A topology from explicit probabilities. `self_loop` has M·N values in [0, 1], `entry` has M values
    /// ≥ 0 summing to 1 (renormalised if within 1e-6 of 1).
    pub fn new(
        n_branches: usize,
        n_states: usize,
        self_loop: Vec<f64>,
        entry: Vec<f64>,
        end: SequenceEnd,
    ) -> Result<Self, HmmError> {
        check_sizes(n_branches, n_states)?;
        let s = n_branches * n_states;
        if self_loop.len() != s {
            return Err(HmmError::InvalidModel(format!(
                "{} self-loop probabilities for {s} states",
                self_loop.len()
            )));
        }
        if entry.len() != n_branches {
            return Err(HmmError::InvalidModel(format!(
                "{} entry probabilities for {n_branches} branches",
                entry.len()
            )));
        }
        if let Some((i, a)) = self_loop
            .iter()
            .enumerate()
            .find(|(_, a)| !(0.0..=1.0).contains(*a))
        {
            return Err(HmmError::InvalidModel(format!(
                "self-loop probability of state {i} is {a}, outside [0, 1]"
            )));
        }
        if let Some((m, p)) = entry
            .iter()
            .enumerate()
            .find(|(_, p)| !(p.is_finite() && **p >= 0.0))
        {
            return Err(HmmError::InvalidModel(format!(
                "entry probability of branch {m} is {p}"
            )));
        }
        let total: f64 = entry.iter().sum();
        if (total - 1.0).abs() > 1e-6 {
            return Err(HmmError::InvalidModel(format!(
                "entry probabilities sum to {total}, not 1"
            )));
        }
        let entry = entry.iter().map(|p| p / total).collect();
        Ok(Self {
            n_branches,
            n_states,
            self_loop,
            entry,
            end,
        })
    }

    /// Every state with self-loop `a`, every branch entered with probability 1/M.
    pub fn uniform(
        n_branches: usize,
        n_states: usize,
        self_loop: f64,
        end: SequenceEnd,
    ) -> Result<Self, HmmError> {
        check_sizes(n_branches, n_states)?;
        Self::new(
            n_branches,
            n_states,
            vec![self_loop; n_branches * n_states],
            vec![1.0 / n_branches as f64; n_branches],
            end,
        )
    }

    /// Checks the invariants (used after deserialising).
    pub(crate) fn validate(&self) -> Result<(), HmmError> {
        Self::new(
            self.n_branches,
            self.n_states,
            self.self_loop.clone(),
            self.entry.clone(),
            self.end,
        )
        .map(|_| ())
    }

    /// M, the number of branches.
    pub fn n_branches(&self) -> usize {
        self.n_branches
    }

    /// N, the number of emitting states per branch.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// M·N, the number of emitting states.
    pub fn total_states(&self) -> usize {
        self.n_branches * self.n_states
    }

    /// How sequences end.
    pub fn end(&self) -> SequenceEnd {
        self.end
    }

    /// The flat index `m * N + n` of a state.
    pub fn index(&self, s: StateRef) -> usize {
        s.branch * self.n_states + s.state
    }

    /// The state with flat index `i`.
    pub fn state_ref(&self, i: usize) -> StateRef {
        StateRef {
            branch: i / self.n_states,
            state: i % self.n_states,
        }
    }

    /// a_{m,n}: probability of staying in state n of branch m.
    pub fn self_loop(&self, branch: usize, state: usize) -> f64 {
        self.self_loop[branch * self.n_states + state]
    }

    /// All self-loop probabilities, flat (`m * N + n`).
    pub fn self_loops(&self) -> &[f64] {
        &self.self_loop
    }

    /// π_m: probability that a segment is modelled by branch m.
    pub fn entry(&self, branch: usize) -> f64 {
        self.entry[branch]
    }

    /// All entry probabilities π.
    pub fn entries(&self) -> &[f64] {
        &self.entry
    }

    /// Probability of leaving branch m from its last state (1 − a_{m,N}).
    pub fn exit(&self, branch: usize) -> f64 {
        1.0 - self.self_loop(branch, self.n_states - 1)
    }

    fn check_branch(&self, branch: usize) -> Result<(), HmmError> {
        if branch >= self.n_branches {
            Err(HmmError::BranchOutOfRange {
                branch,
                branches: self.n_branches,
            })
        } else {
            Ok(())
        }
    }

    /// The N×N transition matrix A_{λ_m} of branch m on its own (row = from, column = to). The last row
    /// holds only the self-loop: the missing mass `1 − a_{m,N}` is the exit to s_e.
    pub fn branch_matrix(&self, branch: usize) -> Result<Vec<Vec<f64>>, HmmError> {
        self.check_branch(branch)?;
        let n = self.n_states;
        let mut a = vec![vec![0.0; n]; n];
        for (i, row) in a.iter_mut().enumerate() {
            let stay = self.self_loop(branch, i);
            row[i] = stay;
            if i + 1 < n {
                row[i + 1] = 1.0 - stay;
            }
        }
        Ok(a)
    }

    /// The d-step transition matrix (A_{λ_m})^d of branch m (rows: from, columns: to; paths that leave the
    /// branch are dropped). Its diagonal `(A^d)_{nn} = a_{m,n}^d` is what §4.1.4 calls "the diagonal terms of
    /// the d_l-step transition matrix". `d = 0` gives the identity.
    pub fn transition_power(&self, branch: usize, d: usize) -> Result<Vec<Vec<f64>>, HmmError> {
        let a = self.branch_matrix(branch)?;
        let n = self.n_states;
        let mut result: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        let mut base = a;
        let mut e = d;
        while e > 0 {
            if e & 1 == 1 {
                result = matmul(&result, &base);
            }
            e >>= 1;
            if e > 0 {
                base = matmul(&base, &base);
            }
        }
        Ok(result)
    }

    /// Scaled backward messages of branch m over `duration` frames: `g[t][n]` ∝ P(rest of the constraint |
    /// state n at frame t), each row normalised to max 1. With `end = Complete` the path must be in the last
    /// state at the final frame and exit; with `Free` it must only stay inside the branch.
    fn branch_backward(
        &self,
        branch: usize,
        duration: usize,
        end: SequenceEnd,
    ) -> Result<Vec<Vec<f64>>, HmmError> {
        self.check_branch(branch)?;
        let n = self.n_states;
        if end == SequenceEnd::Complete && duration < n {
            return Err(HmmError::DurationTooShort {
                duration,
                states: n,
            });
        }
        if duration == 0 {
            return Ok(Vec::new());
        }
        let mut g = vec![vec![0.0; n]; duration];
        match end {
            SequenceEnd::Complete => g[duration - 1][n - 1] = self.exit(branch),
            SequenceEnd::Free => g[duration - 1].iter_mut().for_each(|v| *v = 1.0),
        }
        normalise_max(&mut g[duration - 1]);
        for t in (0..duration - 1).rev() {
            let (head, tail) = g.split_at_mut(t + 1);
            let next = &tail[0];
            let row = &mut head[t];
            for i in 0..n {
                let stay = self.self_loop(branch, i);
                row[i] = stay * next[i]
                    + if i + 1 < n {
                        (1.0 - stay) * next[i + 1]
                    } else {
                        0.0
                    };
            }
            normalise_max(row);
        }
        if g[0][0] <= 0.0 {
            return Err(HmmError::InvalidModel(format!(
                "branch {branch} cannot produce a segment of {duration} frames (a self-loop is 0 or 1)"
            )));
        }
        Ok(g)
    }

    /// Expected number of frames spent in each state of branch m during a segment of `duration` frames that
    /// starts in the first state (and, with `end = Complete`, finishes the branch exactly at the last frame).
    /// The values sum to `duration`. Errors if `duration < N` with `Complete`.
    pub fn expected_occupancy(
        &self,
        branch: usize,
        duration: usize,
        end: SequenceEnd,
    ) -> Result<Vec<f64>, HmmError> {
        let g = self.branch_backward(branch, duration, end)?;
        let n = self.n_states;
        let mut occ = vec![0.0; n];
        let mut f = vec![0.0; n];
        f[0] = 1.0;
        for (t, gt) in g.iter().enumerate() {
            if t > 0 {
                let mut next = vec![0.0; n];
                for i in 0..n {
                    let stay = self.self_loop(branch, i);
                    next[i] += f[i] * stay;
                    if i + 1 < n {
                        next[i + 1] += f[i] * (1.0 - stay);
                    }
                }
                normalise_max(&mut next);
                f = next;
            }
            let z: f64 = f.iter().zip(gt).map(|(a, b)| a * b).sum();
            if z > 0.0 {
                for i in 0..n {
                    occ[i] += f[i] * gt[i] / z;
                }
            }
        }
        Ok(occ)
    }

    /// Samples the state path (0-based state indices within the branch) of a segment of `duration` frames of
    /// branch m, starting in its first state; with `end = Complete` the path ends in the last state (a
    /// complete pass, conditioned on lasting exactly `duration` frames), with `Free` it may stop anywhere.
    pub fn sample_branch_path<R: Rng + ?Sized>(
        &self,
        branch: usize,
        duration: usize,
        end: SequenceEnd,
        rng: &mut R,
    ) -> Result<Vec<usize>, HmmError> {
        let g = self.branch_backward(branch, duration, end)?;
        let n = self.n_states;
        let mut path = Vec::with_capacity(duration);
        let mut s = 0usize;
        for (t, gt) in g.iter().enumerate() {
            if t > 0 {
                let stay = self.self_loop(branch, s);
                let w_stay = stay * gt[s];
                let w_next = if s + 1 < n {
                    (1.0 - stay) * gt[s + 1]
                } else {
                    0.0
                };
                let total = w_stay + w_next;
                if !(total > 0.0) {
                    return Err(HmmError::InvalidModel(format!(
                        "branch {branch} cannot produce a segment of {duration} frames"
                    )));
                }
                if rng.random::<f64>() * total >= w_stay {
                    s += 1;
                }
            }
            path.push(s);
        }
        Ok(path)
    }

    /// Samples a state path of `n_segments` complete segments from Λ: each segment's branch is drawn from
    /// π, then the branch is walked from its first state with its self-loops until it exits.
    pub fn sample_path<R: Rng + ?Sized>(
        &self,
        n_segments: usize,
        rng: &mut R,
    ) -> Result<(Vec<StateRef>, Vec<Segment>), HmmError> {
        let mut states = Vec::new();
        let mut segments = Vec::with_capacity(n_segments);
        for _ in 0..n_segments {
            let mut u = rng.random::<f64>();
            let mut branch = self.n_branches - 1;
            for (m, p) in self.entry.iter().enumerate() {
                if u < *p {
                    branch = m;
                    break;
                }
                u -= p;
            }
            let start = states.len();
            for state in 0..self.n_states {
                let stay = self.self_loop(branch, state);
                if stay >= 1.0 {
                    return Err(HmmError::InvalidModel(format!(
                        "state {state} of branch {branch} never leaves (self-loop 1)"
                    )));
                }
                loop {
                    states.push(StateRef { branch, state });
                    if rng.random::<f64>() >= stay {
                        break;
                    }
                }
            }
            segments.push(Segment {
                start,
                end: states.len(),
                branch,
            });
        }
        Ok((states, segments))
    }

    /// The exact dense (ordinary HMM) equivalent of this topology, with the non-emitting states folded in.
    ///
    /// With S = M·N emitting states, flat index `m * N + n`:
    /// - `start[m*N] = π_m` (s_s enters the first state of each branch), 0 elsewhere;
    /// - `transitions[i][i] += a_i`; for a non-last state `transitions[i][i+1] = 1 − a_i`;
    /// - for the last state of branch m, the path s_{m,N} → s_e → s_s → s_{m',1} has probability
    ///   `(1 − a_{m,N}) · 1 · π_{m'}`, so `transitions[m*N+N−1][m'*N] += (1 − a_{m,N}) π_{m'}` (added to the
    ///   self-loop when N = 1 and m' = m). Every row sums to 1.
    /// - `end_weights[i]`: the factor applied after the last frame, `1 − a_{m,N}` on last states and 0
    ///   elsewhere for [`SequenceEnd::Complete`], 1 everywhere for [`SequenceEnd::Free`].
    ///
    /// Then P(F|Λ) = Σ over state paths of `start[s_1] Π_t transitions[s_t][s_{t+1}] Π_t b_{s_t}(f_t) ·
    /// end_weights[s_T]`, and the best path is the same. With `Free`, this is exactly the model an ordinary
    /// HMM library (hmmlearn's `startprob_`, `transmat_`) computes.
    pub fn dense(&self) -> DenseChain {
        let (mm, n) = (self.n_branches, self.n_states);
        let s = mm * n;
        let mut start = vec![0.0; s];
        let mut trans = vec![vec![0.0; s]; s];
        let mut end_weights = vec![0.0; s];
        for m in 0..mm {
            start[m * n] = self.entry[m];
            for k in 0..n {
                let i = m * n + k;
                let stay = self.self_loop[i];
                trans[i][i] += stay;
                if k + 1 < n {
                    trans[i][i + 1] += 1.0 - stay;
                } else {
                    for m2 in 0..mm {
                        trans[i][m2 * n] += (1.0 - stay) * self.entry[m2];
                    }
                }
                end_weights[i] = match self.end {
                    SequenceEnd::Free => 1.0,
                    SequenceEnd::Complete if k + 1 == n => 1.0 - stay,
                    SequenceEnd::Complete => 0.0,
                };
            }
        }
        DenseChain {
            start,
            transitions: trans,
            end_weights,
        }
    }

    /// Per-state lookup tables for the lattice recursions.
    pub(crate) fn tables(&self) -> Tables {
        let (mm, n) = (self.n_branches, self.n_states);
        let s = mm * n;
        let sp = s.div_ceil(PAD) * PAD;
        let mut lead_in = vec![0.0; sp + 1];
        let mut start = vec![0.0; sp];
        let mut end_w = vec![0.0; sp];
        let mut exit_at = vec![0.0; sp];
        let mut stay = self.self_loop.clone();
        stay.resize(sp, 0.0);
        for m in 0..mm {
            start[m * n] = self.entry[m];
            exit_at[m * n + n - 1] = self.exit(m);
            for k in 0..n {
                let i = m * n + k;
                if k > 0 {
                    lead_in[i] = 1.0 - self.self_loop[i - 1];
                }
                end_w[i] = match self.end {
                    SequenceEnd::Free => 1.0,
                    SequenceEnd::Complete if k + 1 == n => 1.0 - self.self_loop[i],
                    SequenceEnd::Complete => 0.0,
                };
            }
        }
        let exit: Vec<f64> = (0..mm).map(|m| self.exit(m)).collect();
        let ln_lead: Vec<f64> = (0..s)
            .map(|i| {
                if i % n == 0 {
                    self.entry[i / n].ln()
                } else {
                    lead_in[i].ln()
                }
            })
            .collect();
        let ln_adv = (0..s)
            .map(|i| {
                if i % n + 1 == n {
                    f64::NEG_INFINITY
                } else {
                    (1.0 - self.self_loop[i]).ln()
                }
            })
            .collect();
        Tables {
            s,
            sp,
            m: mm,
            n,
            ln_adv,
            ln_stay: self.self_loop.iter().map(|a| a.ln()).collect(),
            ln_exit: exit.iter().map(|e| e.ln()).collect(),
            ln_lead,
            stay,
            lead_in,
            start,
            exit,
            exit_at,
            end_w,
            complete: self.end == SequenceEnd::Complete,
        }
    }

    /// Re-estimates the transitions from expected (or hard) counts. Each probability is the constrained
    /// maximiser of the EM auxiliary function with all probabilities ≥ `floor`, so EM stays monotone.
    pub(crate) fn m_step(&mut self, c: &TransitionCounts, floor: f64) {
        let n = self.n_states;
        for i in 0..self.total_states() {
            let mut leave = c.occupancy[i] - c.self_count[i];
            if self.end == SequenceEnd::Free {
                leave -= c.last[i];
            }
            let stay = c.self_count[i].max(0.0);
            let leave = leave.max(0.0);
            if stay + leave > 0.0 {
                self.self_loop[i] = (stay / (stay + leave)).clamp(floor, 1.0 - floor);
            }
        }
        let entries: Vec<f64> = (0..self.n_branches)
            .map(|m| (c.occupancy[m * n] - c.self_count[m * n]).max(0.0))
            .collect();
        if entries.iter().sum::<f64>() > 0.0 {
            self.entry = project_floor(&entries, floor);
        }
    }

    /// Replaces the entry probability of branch m by `p` and renormalises the others (re-seeding).
    pub(crate) fn set_entry(&mut self, branch: usize, p: f64) {
        let rest: f64 = (0..self.n_branches)
            .filter(|&m| m != branch)
            .map(|m| self.entry[m])
            .sum();
        for m in 0..self.n_branches {
            self.entry[m] = if m == branch {
                p
            } else if rest > 0.0 {
                self.entry[m] * (1.0 - p) / rest
            } else {
                (1.0 - p) / (self.n_branches - 1).max(1) as f64
            };
        }
    }
}

/// The dense equivalent of a [`Topology`] (see [`Topology::dense`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DenseChain {
    pub start: Vec<f64>,
    pub transitions: Vec<Vec<f64>>,
    pub end_weights: Vec<f64>,
}

/// Precomputed per-state coefficients used by the forward, backward and Viterbi recursions.
#[derive(Clone, Debug)]
pub(crate) struct Tables {
    pub s: usize,
    /// S rounded up to a multiple of [`PAD`]: the row length of the scaled passes' buffers. The tables
    /// below marked "padded" have SP entries (zeros past S), so padding states never carry mass.
    pub sp: usize,
    pub m: usize,
    pub n: usize,
    /// a_s (padded).
    pub stay: Vec<f64>,
    /// `lead_in[s]` = 1 − a_{s−1} if s is not a first state, else 0 (padded; length SP + 1).
    pub lead_in: Vec<f64>,
    /// π_m on first states, 0 elsewhere (padded).
    pub start: Vec<f64>,
    /// 1 − a of the last state, per branch.
    pub exit: Vec<f64>,
    /// 1 − a on last states, 0 elsewhere (padded).
    pub exit_at: Vec<f64>,
    /// Terminal weight per state (padded).
    pub end_w: Vec<f64>,
    pub ln_stay: Vec<f64>,
    /// ln(1 − a_{s−1}) for non-first states, ln π_m for first states.
    pub ln_lead: Vec<f64>,
    /// ln(1 − a_s) for non-last states (move right), −∞ for last states.
    pub ln_adv: Vec<f64>,
    pub ln_exit: Vec<f64>,
    pub complete: bool,
}

/// Row padding of the scaled passes (states per pair of 4-lane or one 8-lane f64 vector).
pub(crate) const PAD: usize = 8;

/// Expected (or hard) transition counts of one or more sequences.
#[derive(Clone, Debug, Default)]
pub(crate) struct TransitionCounts {
    /// Σ_t γ_t(s) over all frames.
    pub occupancy: Vec<f64>,
    /// Σ_{t<T} ξ_t(s → s).
    pub self_count: Vec<f64>,
    /// γ_T(s) at the last frame of each sequence.
    pub last: Vec<f64>,
}

impl TransitionCounts {
    pub fn new(s: usize) -> Self {
        Self {
            occupancy: vec![0.0; s],
            self_count: vec![0.0; s],
            last: vec![0.0; s],
        }
    }

    pub fn add(&mut self, other: &Self) {
        for (a, b) in [
            (&mut self.occupancy, &other.occupancy),
            (&mut self.self_count, &other.self_count),
            (&mut self.last, &other.last),
        ] {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }
}

fn check_sizes(n_branches: usize, n_states: usize) -> Result<(), HmmError> {
    if n_branches == 0 {
        return Err(HmmError::ZeroBranches);
    }
    if n_states == 0 {
        return Err(HmmError::ZeroStates);
    }
    match n_branches.checked_mul(n_states) {
        Some(s) if s <= MAX_STATES => Ok(()),
        _ => Err(HmmError::TooManyStates {
            states: n_branches.saturating_mul(n_states),
            max: MAX_STATES,
        }),
    }
}

fn matmul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = a.len();
    let mut c = vec![vec![0.0; n]; n];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i][k];
            if aik != 0.0 {
                for j in 0..n {
                    c[i][j] += aik * b[k][j];
                }
            }
        }
    }
    c
}

fn normalise_max(v: &mut [f64]) {
    let mx = v.iter().cloned().fold(0.0, f64::max);
    if mx > 0.0 {
        v.iter_mut().for_each(|x| *x /= mx);
    }
}

/// argmax of Σ c_m ln p_m subject to Σ p = 1 and p_m ≥ floor: p_m = max(floor, c_m / λ).
pub(crate) fn project_floor(counts: &[f64], floor: f64) -> Vec<f64> {
    let k = counts.len();
    let mut fixed = vec![false; k];
    loop {
        let n_fixed = fixed.iter().filter(|f| **f).count();
        let mass = 1.0 - floor * n_fixed as f64;
        let total: f64 = (0..k).filter(|&i| !fixed[i]).map(|i| counts[i]).sum();
        let free = (k - n_fixed).max(1) as f64;
        let p: Vec<f64> = (0..k)
            .map(|i| {
                if fixed[i] {
                    floor
                } else if total > 0.0 {
                    mass * counts[i] / total
                } else {
                    mass / free
                }
            })
            .collect();
        let mut changed = false;
        for i in 0..k {
            if !fixed[i] && p[i] < floor {
                fixed[i] = true;
                changed = true;
            }
        }
        if !changed {
            return p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn topo() -> Topology {
        Topology::new(
            2,
            3,
            vec![0.5, 0.6, 0.7, 0.2, 0.3, 0.4],
            vec![0.25, 0.75],
            SequenceEnd::Complete,
        )
        .unwrap()
    }

    #[test]
    fn dense_rows_sum_to_one() {
        for n in [1, 3] {
            let t = Topology::uniform(3, n, 0.4, SequenceEnd::Complete).unwrap();
            let d = t.dense();
            for row in &d.transitions {
                assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
            assert!((d.start.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn transition_power_diagonal_is_self_loop_power() {
        let t = topo();
        let p = t.transition_power(1, 5).unwrap();
        for (k, row) in p.iter().enumerate() {
            assert!((row[k] - t.self_loop(1, k).powi(5)).abs() < 1e-14);
        }
        // Paths of 5 steps from state 0 to state 2 of branch 0: C choices of when to advance.
        let brute: f64 = {
            let a = [0.5, 0.6, 0.7];
            let mut total = 0.0;
            for mask in 0u32..32 {
                let mut s = 0usize;
                let mut p = 1.0;
                for step in 0..5 {
                    if mask >> step & 1 == 1 {
                        if s == 2 {
                            p = 0.0;
                            break;
                        }
                        p *= 1.0 - a[s];
                        s += 1;
                    } else {
                        p *= a[s];
                    }
                }
                if s == 2 {
                    total += p;
                }
            }
            total
        };
        let p0 = t.transition_power(0, 5).unwrap();
        assert!((p0[0][2] - brute).abs() < 1e-14);
    }

    #[test]
    fn occupancy_sums_to_duration_and_matches_sampling() {
        let t = topo();
        let occ = t.expected_occupancy(0, 12, SequenceEnd::Complete).unwrap();
        assert!((occ.iter().sum::<f64>() - 12.0).abs() < 1e-9);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut counts = [0.0; 3];
        let trials = 20000;
        for _ in 0..trials {
            let p = t
                .sample_branch_path(0, 12, SequenceEnd::Complete, &mut rng)
                .unwrap();
            assert_eq!(p[0], 0);
            assert_eq!(*p.last().unwrap(), 2);
            assert!(p.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1));
            for s in p {
                counts[s] += 1.0;
            }
        }
        for k in 0..3 {
            let mc = counts[k] / trials as f64;
            assert!((mc - occ[k]).abs() < 0.05, "state {k}: {mc} vs {}", occ[k]);
        }
        assert!(matches!(
            t.expected_occupancy(0, 2, SequenceEnd::Complete),
            Err(HmmError::DurationTooShort { .. })
        ));
        let free = t.expected_occupancy(0, 2, SequenceEnd::Free).unwrap();
        assert!((free.iter().sum::<f64>() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn floor_projection_is_feasible() {
        let p = project_floor(&[10.0, 0.0, 1e-9, 5.0], 0.01);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(p.iter().all(|&x| x >= 0.01 - 1e-15));
        assert!((p[0] / p[3] - 2.0).abs() < 1e-12);
    }
}
