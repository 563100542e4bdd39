//! The Input–Output HMM baseline of §5.3 (Bengio & Frasconi 1996; the paper used Torch's): a fully
//! connected discrete IOHMM that replaces Γgp to predict gesture labels (outputs) from prosody labels
//! (inputs).
//!
//! With discrete inputs u_t ∈ {0..P}, states s_t ∈ {0..S} and outputs y_t ∈ {0..G}:
//! - initial P(s_1 = j | u_1) = `init[u][j]`,
//! - transitions P(s_t = j | s_{t−1} = i, u_t) = `trans[u][i][j]` (fully connected),
//! - emissions P(y_t = y | s_t = j, u_t) = `emit[u][j][y]`.
//!
//! Training is EM (generalised Baum–Welch with scaled forward–backward; with discrete inputs every M-step is
//! closed-form counting, smoothed by a pseudocount). Prediction from inputs alone ([`Iohmm::predict`]) is
//! per-frame posterior decoding with the outputs marginalised: ŷ_t = argmax_y P(y_t | u_1..t). The joint MAP
//! of states and outputs, argmax over (s, y) of P(s, y | u) by Viterbi, is also offered, but it is biased
//! towards low-entropy state paths (a pattern spread over two states loses to one held by a single state)
//! and can lock into the wrong phase of a long sequence; the unit tests show both.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::sampling::draw_index;

/// Format version of the serialized [`Iohmm`].
pub const IOHMM_FORMAT_VERSION: u32 = 1;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IohmmError {
    #[error("the number of states must be at least 1")]
    ZeroStates,
    #[error(
        "the input and output alphabets must have at least one symbol (got {inputs} inputs, {outputs} outputs)"
    )]
    EmptyAlphabet { inputs: usize, outputs: usize },
    #[error("no training data: give at least one non-empty sequence")]
    NoData,
    #[error("sequence {sequence}: {inputs} input labels but {outputs} output labels")]
    LengthMismatch {
        sequence: usize,
        inputs: usize,
        outputs: usize,
    },
    #[error("sequence {sequence}, frame {frame}: {which} label {label} is outside 0..{size}")]
    LabelOutOfRange {
        sequence: usize,
        frame: usize,
        which: &'static str,
        label: usize,
        size: usize,
    },
    #[error("pseudocount must be finite and > 0 (got {0}); try 1e-3")]
    BadPseudocount(f64),
    #[error("unsupported IOHMM format_version {found} (this build reads {IOHMM_FORMAT_VERSION})")]
    FormatVersion { found: u32 },
}

/// Hyper-parameters of IOHMM training.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IohmmParams {
    /// Number of hidden states (the paper: 24, the size of its Γgp).
    pub n_states: usize,
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub max_iter: usize,
    /// Stop when the per-frame log-likelihood improves by less than this.
    pub tol: f64,
    /// Added to every count in the M-step (keeps unseen transitions and emissions possible).
    pub pseudocount: f64,
    /// Random restarts; the best training likelihood is kept.
    pub n_restarts: usize,
    pub seed: u64,
}

impl IohmmParams {
    pub fn new(n_states: usize, n_inputs: usize, n_outputs: usize) -> Self {
        Self {
            n_states,
            n_inputs,
            n_outputs,
            max_iter: 100,
            tol: 1e-6,
            pseudocount: 1e-3,
            n_restarts: 3,
            seed: 1,
        }
    }

    fn validate(&self) -> Result<(), IohmmError> {
        if self.n_states == 0 {
            return Err(IohmmError::ZeroStates);
        }
        if self.n_inputs == 0 || self.n_outputs == 0 {
            return Err(IohmmError::EmptyAlphabet {
                inputs: self.n_inputs,
                outputs: self.n_outputs,
            });
        }
        if !(self.pseudocount.is_finite() && self.pseudocount > 0.0) {
            return Err(IohmmError::BadPseudocount(self.pseudocount));
        }
        Ok(())
    }

    /// Fits an IOHMM to pairs of (input labels, output labels) sequences.
    pub fn fit(&self, data: &[(&[usize], &[usize])]) -> Result<Iohmm, IohmmError> {
        self.validate()?;
        check_data(data, self.n_inputs, Some(self.n_outputs))?;
        let mut best: Option<Iohmm> = None;
        for r in 0..self.n_restarts.max(1) {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed.wrapping_add(r as u64 * 0x9E37_79B9));
            let mut model = Iohmm::random(self, &mut rng);
            model.train(data, self);
            if best
                .as_ref()
                .is_none_or(|b| model.train_loglik > b.train_loglik)
            {
                best = Some(model);
            }
        }
        best.ok_or(IohmmError::NoData)
    }
}

fn check_data(
    data: &[(&[usize], &[usize])],
    n_inputs: usize,
    n_outputs: Option<usize>,
) -> Result<(), IohmmError> {
    if data.iter().all(|(u, _)| u.is_empty()) {
        return Err(IohmmError::NoData);
    }
    for (q, (u, y)) in data.iter().enumerate() {
        if let Some(g) = n_outputs {
            if u.len() != y.len() {
                return Err(IohmmError::LengthMismatch {
                    sequence: q,
                    inputs: u.len(),
                    outputs: y.len(),
                });
            }
            if let Some((frame, &label)) = y.iter().enumerate().find(|(_, l)| **l >= g) {
                return Err(IohmmError::LabelOutOfRange {
                    sequence: q,
                    frame,
                    which: "output",
                    label,
                    size: g,
                });
            }
        }
        if let Some((frame, &label)) = u.iter().enumerate().find(|(_, l)| **l >= n_inputs) {
            return Err(IohmmError::LabelOutOfRange {
                sequence: q,
                frame,
                which: "input",
                label,
                size: n_inputs,
            });
        }
    }
    Ok(())
}

/// How [`Iohmm::sample_outputs`] reads an output off each drawn state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputDraw {
    /// Drawn from the state's output distribution.
    Sampled,
    /// The state's most probable output (as eq. 19 reads Γgp's gesture labels).
    MostLikely,
}

/// A fitted IOHMM. Probabilities are stored flat: `init[u*S + j]`, `trans[(u*S + i)*S + j]`,
/// `emit[(u*S + j)*G + y]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iohmm {
    pub format_version: u32,
    pub n_states: usize,
    pub n_inputs: usize,
    pub n_outputs: usize,
    init: Vec<f64>,
    trans: Vec<f64>,
    emit: Vec<f64>,
    /// Per-frame log-likelihood log P(y | u) / T of the training data at the end of EM.
    pub train_loglik: f64,
    pub iterations: usize,
}

fn normalise(v: &mut [f64]) {
    let s: f64 = v.iter().sum();
    if s > 0.0 {
        v.iter_mut().for_each(|x| *x /= s);
    } else {
        let n = v.len() as f64;
        v.iter_mut().for_each(|x| *x = 1.0 / n);
    }
}

impl Iohmm {
    fn random(p: &IohmmParams, rng: &mut ChaCha8Rng) -> Self {
        let (s, ni, g) = (p.n_states, p.n_inputs, p.n_outputs);
        let mut draw = |n: usize, rows: usize| -> Vec<f64> {
            let mut v: Vec<f64> = (0..n * rows).map(|_| 0.5 + rng.random::<f64>()).collect();
            v.chunks_mut(n).for_each(normalise);
            v
        };
        let init = draw(s, ni);
        let trans = draw(s, ni * s);
        let emit = draw(g, ni * s);
        Self {
            format_version: IOHMM_FORMAT_VERSION,
            n_states: s,
            n_inputs: ni,
            n_outputs: g,
            init,
            trans,
            emit,
            train_loglik: f64::NEG_INFINITY,
            iterations: 0,
        }
    }

    /// P(s_1 = j | u_1 = u).
    pub fn init_prob(&self, u: usize, j: usize) -> f64 {
        self.init[u * self.n_states + j]
    }

    /// P(s_t = j | s_{t−1} = i, u_t = u).
    pub fn trans_prob(&self, u: usize, i: usize, j: usize) -> f64 {
        self.trans[(u * self.n_states + i) * self.n_states + j]
    }

    /// P(y_t = y | s_t = j, u_t = u).
    pub fn emit_prob(&self, u: usize, j: usize, y: usize) -> f64 {
        self.emit[(u * self.n_states + j) * self.n_outputs + y]
    }

    /// Checks a deserialized model.
    pub fn validate_loaded(&self) -> Result<(), IohmmError> {
        if self.format_version != IOHMM_FORMAT_VERSION {
            return Err(IohmmError::FormatVersion {
                found: self.format_version,
            });
        }
        Ok(())
    }

    /// Scaled forward pass. Returns (alpha rows, scales) for one sequence.
    fn forward(&self, u: &[usize], y: &[usize]) -> (Vec<f64>, Vec<f64>) {
        let s = self.n_states;
        let t_len = u.len();
        let mut alpha = vec![0.0; t_len * s];
        let mut scale = vec![0.0; t_len];
        for t in 0..t_len {
            let (ut, yt) = (u[t], y[t]);
            if t == 0 {
                for j in 0..s {
                    alpha[j] = self.init_prob(ut, j) * self.emit_prob(ut, j, yt);
                }
            } else {
                let (prev, cur) = alpha.split_at_mut(t * s);
                let prev = &prev[(t - 1) * s..];
                let cur = &mut cur[..s];
                cur.iter_mut().for_each(|x| *x = 0.0);
                for (i, &a) in prev.iter().enumerate() {
                    if a == 0.0 {
                        continue;
                    }
                    let row = &self.trans[(ut * s + i) * s..(ut * s + i + 1) * s];
                    for (c, &p) in cur.iter_mut().zip(row) {
                        *c += a * p;
                    }
                }
                for (j, c) in cur.iter_mut().enumerate() {
                    *c *= self.emit_prob(ut, j, yt);
                }
            }
            let row = &mut alpha[t * s..(t + 1) * s];
            let c: f64 = row.iter().sum();
            let c = if c > 0.0 { c } else { f64::MIN_POSITIVE };
            row.iter_mut().for_each(|x| *x /= c);
            scale[t] = c;
        }
        (alpha, scale)
    }

    /// log P(y_{1..T} | u_{1..T}) of one sequence.
    pub fn log_likelihood(&self, inputs: &[usize], outputs: &[usize]) -> Result<f64, IohmmError> {
        check_data(&[(inputs, outputs)], self.n_inputs, Some(self.n_outputs))?;
        let (_, scale) = self.forward(inputs, outputs);
        Ok(scale.iter().map(|c| c.ln()).sum())
    }

    fn train(&mut self, data: &[(&[usize], &[usize])], p: &IohmmParams) {
        let (s, ni, g) = (self.n_states, self.n_inputs, self.n_outputs);
        let total_frames: usize = data.iter().map(|(u, _)| u.len()).sum();
        let mut prev_ll = f64::NEG_INFINITY;
        for iter in 0..p.max_iter {
            let mut c_init = vec![p.pseudocount; ni * s];
            let mut c_trans = vec![p.pseudocount; ni * s * s];
            let mut c_emit = vec![p.pseudocount; ni * s * g];
            let mut ll = 0.0;
            for (u, y) in data {
                if u.is_empty() {
                    continue;
                }
                let (alpha, scale) = self.forward(u, y);
                ll += scale.iter().map(|c| c.ln()).sum::<f64>();
                let t_len = u.len();
                let mut beta = vec![1.0; s];
                let mut next = vec![0.0; s];
                for t in (0..t_len).rev() {
                    let a = &alpha[t * s..(t + 1) * s];
                    // γ_t = α_t β_t (already normalised by the scaling).
                    for j in 0..s {
                        let gam = a[j] * beta[j];
                        c_emit[(u[t] * s + j) * g + y[t]] += gam;
                        if t == 0 {
                            c_init[u[0] * s + j] += gam;
                        }
                    }
                    if t == 0 {
                        break;
                    }
                    // ξ_t(i,j) = α_{t−1}(i) A_{u_t}(i,j) B_{u_t}(j,y_t) β_t(j) / c_t, and β_{t−1}.
                    let ut = u[t];
                    let ap = &alpha[(t - 1) * s..t * s];
                    let eb: Vec<f64> = (0..s)
                        .map(|j| self.emit_prob(ut, j, y[t]) * beta[j] / scale[t])
                        .collect();
                    for i in 0..s {
                        let row = &self.trans[(ut * s + i) * s..(ut * s + i + 1) * s];
                        let crow = &mut c_trans[(ut * s + i) * s..(ut * s + i + 1) * s];
                        let mut acc = 0.0;
                        for j in 0..s {
                            let w = row[j] * eb[j];
                            crow[j] += ap[i] * w;
                            acc += w;
                        }
                        next[i] = acc;
                    }
                    std::mem::swap(&mut beta, &mut next);
                }
            }
            let ll = ll / total_frames.max(1) as f64;
            c_init.chunks_mut(s).for_each(normalise);
            c_trans.chunks_mut(s).for_each(normalise);
            c_emit.chunks_mut(g).for_each(normalise);
            // ll is the likelihood of the parameters *before* this update.
            self.train_loglik = ll;
            self.iterations = iter + 1;
            self.init = c_init;
            self.trans = c_trans;
            self.emit = c_emit;
            if ll - prev_ll < p.tol {
                break;
            }
            prev_ll = ll;
        }
        let ll: f64 = data
            .iter()
            .filter(|(u, _)| !u.is_empty())
            .map(|(u, y)| self.forward(u, y).1.iter().map(|c| c.ln()).sum::<f64>())
            .sum();
        self.train_loglik = ll / total_frames.max(1) as f64;
    }

    /// Predicts outputs from inputs: the joint MAP argmax over (s, y) of P(s, y | u), by Viterbi.
    pub fn predict_viterbi(&self, inputs: &[usize]) -> Result<Vec<usize>, IohmmError> {
        check_data(&[(inputs, inputs)], self.n_inputs, None)?;
        let s = self.n_states;
        let t_len = inputs.len();
        // Best output and its log-probability for every (input, state).
        let best_out: Vec<(usize, f64)> = (0..self.n_inputs * s)
            .map(|us| {
                let (y, p) = self.most_likely_output(us / s, us % s);
                (y, p.ln())
            })
            .collect();
        let mut delta: Vec<f64> = (0..s)
            .map(|j| self.init_prob(inputs[0], j).ln() + best_out[inputs[0] * s + j].1)
            .collect();
        let mut back = vec![0u32; t_len * s];
        let mut next = vec![0.0; s];
        for t in 1..t_len {
            let ut = inputs[t];
            for j in 0..s {
                let (mut bi, mut bv) = (0usize, f64::NEG_INFINITY);
                for (i, &d) in delta.iter().enumerate() {
                    let v = d + self.trans_prob(ut, i, j).ln();
                    if v > bv {
                        bv = v;
                        bi = i;
                    }
                }
                next[j] = bv + best_out[ut * s + j].1;
                back[t * s + j] = bi as u32;
            }
            std::mem::swap(&mut delta, &mut next);
        }
        let mut state = delta
            .iter()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |b, (j, &v)| if v > b.1 { (j, v) } else { b },
            )
            .0;
        let mut out = vec![0; t_len];
        for t in (0..t_len).rev() {
            out[t] = best_out[inputs[t] * s + state].0;
            if t > 0 {
                state = back[t * s + state] as usize;
            }
        }
        Ok(out)
    }

    /// Draws a state path from P(s | u), the model's distribution of paths given the inputs alone (s_1
    /// from `init[u_1]`, each s_t from `trans[u_t][s_{t−1}]`: ancestral sampling, since with the
    /// outputs unobserved nothing else constrains the path), and reads an output off each state:
    /// - [`OutputDraw::Sampled`]: y_t drawn from `emit[u_t][s_t]`, so that the sequence is a draw from
    ///   the predictive distribution P(y | u);
    /// - [`OutputDraw::MostLikely`]: y_t = argmax_y `emit[u_t][s_t]`, the counterpart of eq. 19, which
    ///   reads Γgp's gesture label off each state of a Γp path. Draws of this kind do not chatter
    ///   between outputs within a state, as independent draws of y_t do.
    ///
    /// The mean of what the [`OutputDraw::MostLikely`] draws generate is the IOHMM's expected motion in
    /// the evaluation, as Γgp's is the mean over its sampled state paths.
    pub fn sample_outputs<R: Rng + ?Sized>(
        &self,
        inputs: &[usize],
        rule: OutputDraw,
        rng: &mut R,
    ) -> Result<Vec<usize>, IohmmError> {
        check_data(&[(inputs, inputs)], self.n_inputs, None)?;
        let s = self.n_states;
        let mut out = Vec::with_capacity(inputs.len());
        let mut state = 0;
        for (t, &ut) in inputs.iter().enumerate() {
            // The flat rows of `init`, `trans` and `emit` (see the struct's docs).
            state = if t == 0 {
                draw_index(rng, &self.init[ut * s..][..s])
            } else {
                draw_index(rng, &self.trans[(ut * s + state) * s..][..s])
            };
            out.push(match rule {
                OutputDraw::Sampled => draw_index(rng, self.emit_row(ut, state)),
                OutputDraw::MostLikely => self.most_likely_output(ut, state).0,
            });
        }
        Ok(out)
    }

    /// P(y | s = j, u) for every y.
    fn emit_row(&self, u: usize, j: usize) -> &[f64] {
        &self.emit[(u * self.n_states + j) * self.n_outputs..][..self.n_outputs]
    }

    /// argmax_y P(y | s = j, u) and that probability (the first on a tie).
    fn most_likely_output(&self, u: usize, j: usize) -> (usize, f64) {
        self.emit_row(u, j)
            .iter()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |b, (y, &p)| if p > b.1 { (y, p) } else { b },
            )
    }

    /// Predicts outputs from inputs (posterior decoding, see the module docs).
    pub fn predict(&self, inputs: &[usize]) -> Result<Vec<usize>, IohmmError> {
        self.predict_posterior(inputs)
    }

    /// Predicts outputs frame by frame: argmax_y Σ_s P(s_t = s | u_{1..t}) P(y | s, u_t). With the outputs
    /// unobserved the backward pass is trivial, so the state posterior is the filtered one.
    pub fn predict_posterior(&self, inputs: &[usize]) -> Result<Vec<usize>, IohmmError> {
        check_data(&[(inputs, inputs)], self.n_inputs, None)?;
        let s = self.n_states;
        let g = self.n_outputs;
        let mut p: Vec<f64> = (0..s).map(|j| self.init_prob(inputs[0], j)).collect();
        let mut out = Vec::with_capacity(inputs.len());
        for (t, &ut) in inputs.iter().enumerate() {
            if t > 0 {
                let mut q = vec![0.0; s];
                for (i, &pi) in p.iter().enumerate() {
                    for (j, qj) in q.iter_mut().enumerate() {
                        *qj += pi * self.trans_prob(ut, i, j);
                    }
                }
                normalise(&mut q);
                p = q;
            }
            let mut py = vec![0.0; g];
            for (j, &pj) in p.iter().enumerate() {
                for (y, v) in py.iter_mut().enumerate() {
                    *v += pj * self.emit_prob(ut, j, y);
                }
            }
            let y = py
                .iter()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (y, &v)| if v > b.1 { (y, v) } else { b },
                )
                .0;
            out.push(y);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every state sequence of length `t` over `s` states.
    fn all_paths(s: usize, t: usize) -> Vec<Vec<usize>> {
        let mut paths = vec![vec![]];
        for _ in 0..t {
            paths = paths
                .into_iter()
                .flat_map(|p| {
                    (0..s).map(move |j| {
                        let mut q = p.clone();
                        q.push(j);
                        q
                    })
                })
                .collect();
        }
        paths
    }

    fn path_prob(m: &Iohmm, u: &[usize], states: &[usize], y: &[usize]) -> f64 {
        let mut p = m.init_prob(u[0], states[0]) * m.emit_prob(u[0], states[0], y[0]);
        for t in 1..u.len() {
            p *= m.trans_prob(u[t], states[t - 1], states[t]) * m.emit_prob(u[t], states[t], y[t]);
        }
        p
    }

    fn tiny_model(seed: u64) -> Iohmm {
        let p = IohmmParams::new(3, 2, 2);
        Iohmm::random(&p, &mut ChaCha8Rng::seed_from_u64(seed))
    }

    /// The sampler against brute force on a tiny case: every output sequence's share of 200 000 draws
    /// lies within 4.5 standard errors of its probability, P(y | u) = Σ_s P(s, y | u) for drawn
    /// outputs, and Σ_s P(s | u) [y_t = argmax emit(u_t, s_t) for every t] for the most likely ones.
    #[test]
    fn sampled_outputs_follow_the_brute_force_predictive_distribution() {
        // Sharpened rows, so that a draw from the wrong row would show.
        let mut m = tiny_model(7);
        let sharpen = |v: &mut Vec<f64>, n: usize| {
            v.iter_mut().for_each(|x| *x = x.powi(8));
            v.chunks_mut(n).for_each(normalise);
        };
        sharpen(&mut m.init, 3);
        sharpen(&mut m.trans, 3);
        sharpen(&mut m.emit, 2);
        let u = [1, 0, 1, 1];
        let n = 200_000usize;
        // P(s | u) of a state path: the outputs unobserved.
        let state_path_prob = |st: &[usize]| -> f64 {
            (1..u.len()).fold(m.init_prob(u[0], st[0]), |p, t| {
                p * m.trans_prob(u[t], st[t - 1], st[t])
            })
        };
        let argmax = |ut: usize, j: usize| -> usize {
            if m.emit_prob(ut, j, 1) > m.emit_prob(ut, j, 0) {
                1
            } else {
                0
            }
        };
        for rule in [OutputDraw::Sampled, OutputDraw::MostLikely] {
            let mut counts = std::collections::HashMap::new();
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            for _ in 0..n {
                *counts
                    .entry(m.sample_outputs(&u, rule, &mut rng).unwrap())
                    .or_insert(0usize) += 1;
            }
            let mut total = 0.0;
            for y in all_paths(2, u.len()) {
                let p: f64 = all_paths(3, u.len())
                    .iter()
                    .map(|st| match rule {
                        OutputDraw::Sampled => path_prob(&m, &u, st, &y),
                        OutputDraw::MostLikely => {
                            let mapped = (0..u.len()).all(|t| argmax(u[t], st[t]) == y[t]);
                            if mapped { state_path_prob(st) } else { 0.0 }
                        }
                    })
                    .sum();
                total += p;
                let got = counts.get(&y).copied().unwrap_or(0) as f64 / n as f64;
                let se = (p * (1.0 - p) / n as f64).sqrt();
                assert!(
                    (got - p).abs() < 4.5 * se.max(1e-12),
                    "{rule:?}: outputs {y:?}: share {got:.4}, brute force {p:.4} (se {se:.4})"
                );
            }
            assert!(
                (total - 1.0).abs() < 1e-9,
                "{rule:?}: the brute-force shares sum to {total}"
            );
            assert!(
                m.sample_outputs(&[0, 2], rule, &mut rng).is_err(),
                "input 2 of 2"
            );
        }
        // The most likely outputs are not the frame-wise posterior decoding: another draw, another path.
        let long: Vec<usize> = (0..200).map(|t| (t / 7) % 2).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let a = m
            .sample_outputs(&long, OutputDraw::MostLikely, &mut rng)
            .unwrap();
        let b = m
            .sample_outputs(&long, OutputDraw::MostLikely, &mut rng)
            .unwrap();
        assert_ne!(a, b);
        assert_ne!(a, m.predict(&long).unwrap());
    }

    #[test]
    fn likelihood_equals_brute_force_sum() {
        for seed in 0..5 {
            let m = tiny_model(seed);
            let u = [0, 1, 1, 0, 1, 0];
            let y = [1, 0, 1, 1, 0, 0];
            let brute: f64 = all_paths(3, u.len())
                .iter()
                .map(|st| path_prob(&m, &u, st, &y))
                .sum();
            let ll = m.log_likelihood(&u, &y).unwrap();
            assert!(
                (ll - brute.ln()).abs() < 1e-10,
                "seed {seed}: {ll} vs {}",
                brute.ln()
            );
        }
    }

    #[test]
    fn viterbi_equals_brute_force_joint_map() {
        for seed in 0..5 {
            let m = tiny_model(seed + 10);
            let u = [1, 0, 0, 1, 1];
            let mut best = (f64::NEG_INFINITY, vec![]);
            for st in all_paths(3, u.len()) {
                for y in all_paths(2, u.len()) {
                    let p = path_prob(&m, &u, &st, &y);
                    if p > best.0 {
                        best = (p, y.clone());
                    }
                }
            }
            let y = m.predict_viterbi(&u).unwrap();
            let p = all_paths(3, u.len())
                .iter()
                .map(|st| path_prob(&m, &u, st, &y))
                .fold(0.0f64, f64::max);
            assert!(
                (p - best.0).abs() <= 1e-12 * best.0,
                "seed {seed}: {y:?} vs {:?}",
                best.1
            );
        }
    }

    #[test]
    fn em_does_not_decrease_likelihood_and_learns_a_mapping() {
        // The output is a hidden mode that input symbol 2 toggles: it cannot be read off the current input,
        // the IOHMM's state has to remember it.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let u: Vec<usize> = (0..3000).map(|_| rng.random_range(0..3)).collect();
        let mut mode = 0;
        let y: Vec<usize> = u
            .iter()
            .map(|&ut| {
                if ut == 2 {
                    mode = 1 - mode;
                }
                mode
            })
            .collect();
        let mut params = IohmmParams::new(3, 3, 2);
        params.max_iter = 1;
        params.n_restarts = 1;
        let mut last = f64::NEG_INFINITY;
        let mut model = Iohmm::random(&params, &mut ChaCha8Rng::seed_from_u64(3));
        for _ in 0..60 {
            model.train(&[(&u, &y)], &params);
            assert!(
                model.train_loglik >= last - 1e-9,
                "{} < {last}",
                model.train_loglik
            );
            last = model.train_loglik;
        }
        let params = IohmmParams {
            max_iter: 200,
            n_restarts: 3,
            ..IohmmParams::new(3, 3, 2)
        };
        let model = params.fit(&[(&u, &y)]).unwrap();
        let pred = model.predict_posterior(&u).unwrap();
        let acc = pred.iter().zip(&y).filter(|(a, b)| a == b).count() as f64 / y.len() as f64;
        assert!(acc > 0.95, "posterior accuracy {acc}");
        // The joint MAP over (states, outputs) is not the output MAP: here it prefers the mode held by one
        // near-deterministic state over the mode split across two states, so it may lock into the wrong
        // phase. That is why `predict` uses posterior decoding.
        let viterbi = model.predict_viterbi(&u).unwrap();
        assert_eq!(viterbi[..30], y[..30]);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let p = IohmmParams::new(2, 2, 2);
        assert_eq!(p.fit(&[]), Err(IohmmError::NoData));
        assert!(matches!(
            p.fit(&[(&[0, 1], &[0])]),
            Err(IohmmError::LengthMismatch { sequence: 0, .. })
        ));
        assert_eq!(
            p.fit(&[(&[0, 1], &[0, 5])]),
            Err(IohmmError::LabelOutOfRange {
                sequence: 0,
                frame: 1,
                which: "output",
                label: 5,
                size: 2
            })
        );
        assert_eq!(
            IohmmParams::new(0, 2, 2).fit(&[(&[0], &[0])]),
            Err(IohmmError::ZeroStates)
        );
        let m = p.fit(&[(&[0, 1, 0], &[1, 0, 1])]).unwrap();
        assert!(matches!(
            m.predict_viterbi(&[0, 3]),
            Err(IohmmError::LabelOutOfRange { .. })
        ));
        let mut bad = m.clone();
        bad.format_version = 99;
        assert_eq!(
            bad.validate_loaded(),
            Err(IohmmError::FormatVersion { found: 99 })
        );
    }
}
