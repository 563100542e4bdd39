//! Discrete multistream emissions of the Stage-II model Γ (§3.2, eqs. 17–18): K label streams share the
//! state path; state s scores the frame label vector ℓ_k = [ℓ_k^1, …, ℓ_k^K] by
//! P(ℓ_k | s) = Π_i P(ℓ_k^i | s)^{κ_i} (eq. 18) with stream weights κ_i.
//!
//! EM re-estimates each stream's emission matrix B_i (S × V_i) from posterior counts with a pseudocount
//! ε: B_i(s, v) = (n_i(s, v) + ε) / (Σ_v n_i(s, v) + V_i ε). Since κ_i only scales stream i's term of the
//! EM auxiliary function, the same update maximises it for any κ; with ε = 0 it is exact ML-EM and
//! never lowers the (κ-weighted) likelihood, with ε > 0 it is MAP-EM under a symmetric Dirichlet(1 + ε)
//! prior and never lowers the penalised likelihood. A single-stream model split from Γ
//! ([`MultistreamDiscreteHmm::split_stream`](super::MultistreamDiscreteHmm::split_stream)) keeps A and Π
//! and uses κ = 1, as γ_m^g and γ_m^p of §3.2.

use std::ops::Range;

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::emission::private::EmissionModel;
use super::error::HmmError;

/// Pseudocount of the hard (initialisation) M-step.
const HARD_PSEUDOCOUNT: f64 = 0.5;

/// Per-state categorical distributions for each of K label streams.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiscreteEmissions {
    n_states: usize,
    /// V_i per stream.
    alphabet: Vec<usize>,
    /// κ_i per stream.
    weights: Vec<f64>,
    /// Per stream, S × V_i row-major: `probs[i][s * V_i + v]` = P(ℓ^i = v | s).
    probs: Vec<Vec<f64>>,
    /// ε of the M-step.
    pseudocount: f64,
}

impl DiscreteEmissions {
    /// Emissions from `probs[i][s][v]` = P(ℓ^i = v | s) (each row sums to 1) and stream weights κ.
    pub fn new(probs: Vec<Vec<Vec<f64>>>, weights: Vec<f64>) -> Result<Self, HmmError> {
        if probs.is_empty() {
            return Err(HmmError::ZeroStreams);
        }
        let n_states = probs[0].len();
        let mut alphabet = Vec::with_capacity(probs.len());
        let mut flat = Vec::with_capacity(probs.len());
        for (i, stream) in probs.iter().enumerate() {
            if stream.len() != n_states {
                return Err(HmmError::InvalidModel(format!(
                    "stream {i} has {} states, stream 0 has {n_states}",
                    stream.len()
                )));
            }
            let v = stream.first().map_or(0, |r| r.len());
            if v == 0 {
                return Err(HmmError::EmptyAlphabet { stream: i });
            }
            if stream.iter().any(|r| r.len() != v) {
                return Err(HmmError::InvalidModel(format!(
                    "stream {i}: rows of different lengths"
                )));
            }
            alphabet.push(v);
            flat.push(stream.concat());
        }
        let e = Self {
            n_states,
            alphabet,
            weights,
            probs: flat,
            pseudocount: 0.0,
        };
        e.validate()?;
        Ok(e)
    }

    /// Every state uniform over every alphabet.
    pub(crate) fn template(
        n_states: usize,
        alphabet: Vec<usize>,
        weights: Vec<f64>,
        pseudocount: f64,
    ) -> Self {
        let probs = alphabet
            .iter()
            .map(|&v| vec![1.0 / v as f64; n_states * v])
            .collect();
        Self {
            n_states,
            alphabet,
            weights,
            probs,
            pseudocount,
        }
    }

    /// K, the number of streams.
    pub fn n_streams(&self) -> usize {
        self.alphabet.len()
    }

    /// V_i, the alphabet size of stream i.
    pub fn alphabet_size(&self, stream: usize) -> usize {
        self.alphabet[stream]
    }

    /// κ_i, the weight of stream i (eq. 18).
    pub fn weight(&self, stream: usize) -> f64 {
        self.weights[stream]
    }

    /// The pseudocount ε used by EM.
    pub fn pseudocount(&self) -> f64 {
        self.pseudocount
    }

    /// Sets the pseudocount ε used by later EM steps.
    pub fn set_pseudocount(&mut self, pseudocount: f64) -> Result<(), HmmError> {
        if !(pseudocount.is_finite() && pseudocount >= 0.0) {
            return Err(HmmError::InvalidPseudocount(pseudocount));
        }
        self.pseudocount = pseudocount;
        Ok(())
    }

    /// P(ℓ^i = v | s) for flat state s.
    pub fn probability(&self, stream: usize, s: usize, symbol: usize) -> f64 {
        self.probs[stream][s * self.alphabet[stream] + symbol]
    }

    /// The emission matrix B_i of stream i: one row per flat state, one column per label (Fig. 11).
    pub fn emission_matrix(&self, stream: usize) -> Result<Vec<Vec<f64>>, HmmError> {
        if stream >= self.n_streams() {
            return Err(HmmError::StreamOutOfRange {
                stream,
                streams: self.n_streams(),
            });
        }
        let v = self.alphabet[stream];
        Ok(self.probs[stream].chunks(v).map(|r| r.to_vec()).collect())
    }

    /// argmax_v P(ℓ^i = v | s): the label state s most likely emits on stream i (eq. 19).
    pub fn most_likely_symbol(&self, stream: usize, s: usize) -> usize {
        let v = self.alphabet[stream];
        let row = &self.probs[stream][s * v..(s + 1) * v];
        let mut best = 0;
        for (k, p) in row.iter().enumerate() {
            if *p > row[best] {
                best = k;
            }
        }
        best
    }

    /// The single-stream emissions of stream i with weight 1 (the split of §3.2).
    pub(crate) fn single_stream(&self, stream: usize) -> Result<Self, HmmError> {
        if stream >= self.n_streams() {
            return Err(HmmError::StreamOutOfRange {
                stream,
                streams: self.n_streams(),
            });
        }
        Ok(Self {
            n_states: self.n_states,
            alphabet: vec![self.alphabet[stream]],
            weights: vec![1.0],
            probs: vec![self.probs[stream].clone()],
            pseudocount: self.pseudocount,
        })
    }

    /// κ_i · ln B_i laid out symbol-major (V_i × S) so that a frame's row is a sum of K contiguous rows.
    fn log_tables(&self) -> Vec<Vec<f64>> {
        let s_n = self.n_states;
        (0..self.n_streams())
            .map(|i| {
                let v_n = self.alphabet[i];
                let mut tab = vec![0.0; v_n * s_n];
                for s in 0..s_n {
                    for v in 0..v_n {
                        let p = self.probs[i][s * v_n + v];
                        tab[v * s_n + s] = if p > 0.0 {
                            self.weights[i] * p.ln()
                        } else {
                            f64::NEG_INFINITY
                        };
                    }
                }
                tab
            })
            .collect()
    }
}

/// A validated label sequence: T × K labels.
#[derive(Debug, Clone)]
pub struct DiscreteSeq {
    t: usize,
    labels: Vec<u32>,
}

/// Posterior label counts per stream, symbol-major (V_i × S).
#[derive(Debug, Clone)]
pub struct DiscreteStats {
    counts: Vec<Vec<f64>>,
}

impl EmissionModel for DiscreteEmissions {
    type Value = usize;
    type Prepared = DiscreteSeq;
    type Stats = DiscreteStats;
    type Kernel = Vec<Vec<f32>>;
    const KIND: &'static str = "multistream_discrete_hmm";

    fn n_states(&self) -> usize {
        self.n_states
    }

    fn prepare<F: AsRef<[usize]>>(
        &self,
        sequence: usize,
        frames: &[F],
    ) -> Result<DiscreteSeq, HmmError> {
        if frames.is_empty() {
            return Err(HmmError::EmptySequence { sequence });
        }
        let k = self.n_streams();
        let mut labels = Vec::with_capacity(frames.len() * k);
        for (frame, f) in frames.iter().enumerate() {
            let f = f.as_ref();
            if f.len() != k {
                return Err(HmmError::DimensionMismatch {
                    sequence,
                    frame,
                    expected: k,
                    got: f.len(),
                });
            }
            for (stream, &symbol) in f.iter().enumerate() {
                if symbol >= self.alphabet[stream] {
                    return Err(HmmError::SymbolOutOfRange {
                        sequence,
                        frame,
                        stream,
                        symbol,
                        alphabet: self.alphabet[stream],
                    });
                }
                labels.push(symbol as u32);
            }
        }
        Ok(DiscreteSeq {
            t: frames.len(),
            labels,
        })
    }

    fn frames(p: &DiscreteSeq) -> usize {
        p.t
    }

    fn kernel(&self, _p: &DiscreteSeq) -> Vec<Vec<f32>> {
        self.log_tables()
            .into_iter()
            .map(|t| t.into_iter().map(|v| v as f32).collect())
            .collect()
    }

    fn log_densities(
        &self,
        tabs: &Vec<Vec<f32>>,
        p: &DiscreteSeq,
        rows: Range<usize>,
        out: &mut [f32],
    ) {
        let (s_n, k) = (self.n_states, self.n_streams());
        for (r, t) in rows.enumerate() {
            let o = &mut out[r * s_n..(r + 1) * s_n];
            for (i, tab) in tabs.iter().enumerate() {
                let v = p.labels[t * k + i] as usize;
                let row = &tab[v * s_n..(v + 1) * s_n];
                if i == 0 {
                    o.copy_from_slice(row);
                } else {
                    o.iter_mut().zip(row).for_each(|(a, b)| *a += b);
                }
            }
        }
    }

    fn new_stats(&self) -> DiscreteStats {
        DiscreteStats {
            counts: self
                .alphabet
                .iter()
                .map(|&v| vec![0.0; v * self.n_states])
                .collect(),
        }
    }

    fn add_soft(
        &self,
        stats: &mut DiscreteStats,
        p: &DiscreteSeq,
        rows: Range<usize>,
        gamma: &[f64],
    ) {
        let (s_n, k) = (self.n_states, self.n_streams());
        for (r, t) in rows.enumerate() {
            let g = &gamma[r * s_n..(r + 1) * s_n];
            for (i, c) in stats.counts.iter_mut().enumerate() {
                let v = p.labels[t * k + i] as usize;
                c[v * s_n..(v + 1) * s_n]
                    .iter_mut()
                    .zip(g)
                    .for_each(|(a, b)| *a += b);
            }
        }
    }

    fn add_hard(
        &self,
        stats: &mut DiscreteStats,
        p: &DiscreteSeq,
        range: Range<usize>,
        states: &[u32],
    ) {
        let (s_n, k) = (self.n_states, self.n_streams());
        for (t, &s) in range.zip(states) {
            for (i, c) in stats.counts.iter_mut().enumerate() {
                let v = p.labels[t * k + i] as usize;
                c[v * s_n + s as usize] += 1.0;
            }
        }
    }

    fn merge_stats(into: &mut DiscreteStats, from: DiscreteStats) {
        for (a, b) in into.counts.iter_mut().zip(from.counts) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }

    fn m_step(&mut self, stats: &DiscreteStats, states: Range<usize>, hard: bool) {
        let s_n = self.n_states;
        let eps = if hard {
            self.pseudocount.max(HARD_PSEUDOCOUNT)
        } else {
            self.pseudocount
        };
        for s in states {
            for (i, c) in stats.counts.iter().enumerate() {
                let v_n = self.alphabet[i];
                let total: f64 = (0..v_n).map(|v| c[v * s_n + s]).sum();
                if !(total > 1e-10) {
                    continue;
                }
                let denom = total + v_n as f64 * eps;
                for v in 0..v_n {
                    self.probs[i][s * v_n + v] = (c[v * s_n + s] + eps) / denom;
                }
            }
        }
    }

    fn descriptors(&self, p: &DiscreteSeq) -> Vec<f64> {
        let k = self.n_streams();
        let width: usize = self.alphabet.iter().sum();
        let mut out = vec![0.0; p.t * width];
        for t in 0..p.t {
            let mut offset = 0;
            for i in 0..k {
                out[t * width + offset + p.labels[t * k + i] as usize] = 1.0;
                offset += self.alphabet[i];
            }
        }
        out
    }

    fn descriptor_dim(&self) -> usize {
        self.alphabet.iter().sum()
    }

    fn sample_frame(&self, s: usize, rng: &mut dyn RngCore) -> Vec<usize> {
        (0..self.n_streams())
            .map(|i| {
                let v_n = self.alphabet[i];
                let row = &self.probs[i][s * v_n..(s + 1) * v_n];
                let mut u: f64 = rng.random();
                for (v, p) in row.iter().enumerate() {
                    if u < *p {
                        return v;
                    }
                    u -= p;
                }
                v_n - 1
            })
            .collect()
    }

    fn validate(&self) -> Result<(), HmmError> {
        if self.alphabet.is_empty() {
            return Err(HmmError::ZeroStreams);
        }
        if self.weights.len() != self.alphabet.len() {
            return Err(HmmError::StreamWeightCount {
                expected: self.alphabet.len(),
                got: self.weights.len(),
            });
        }
        for (i, &w) in self.weights.iter().enumerate() {
            if !(w.is_finite() && w > 0.0) {
                return Err(HmmError::InvalidStreamWeight {
                    stream: i,
                    value: w,
                });
            }
        }
        if !(self.pseudocount.is_finite() && self.pseudocount >= 0.0) {
            return Err(HmmError::InvalidPseudocount(self.pseudocount));
        }
        if self.probs.len() != self.alphabet.len() {
            return Err(HmmError::InvalidModel(
                "one emission matrix per stream".into(),
            ));
        }
        for (i, (p, &v)) in self.probs.iter().zip(&self.alphabet).enumerate() {
            if v == 0 {
                return Err(HmmError::EmptyAlphabet { stream: i });
            }
            if p.len() != v * self.n_states {
                return Err(HmmError::InvalidModel(format!(
                    "stream {i}: emission matrix has {} entries, expected {}",
                    p.len(),
                    v * self.n_states
                )));
            }
            for (s, row) in p.chunks(v).enumerate() {
                let total: f64 = row.iter().sum();
                if row.iter().any(|x| !(0.0..=1.0).contains(x)) || (total - 1.0).abs() > 1e-6 {
                    return Err(HmmError::InvalidModel(format!(
                        "stream {i}, state {s}: emission probabilities are not a distribution (sum {total})"
                    )));
                }
            }
        }
        Ok(())
    }
}
