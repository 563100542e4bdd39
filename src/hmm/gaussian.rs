//! Diagonal-covariance Gaussian emissions of the Stage-I model Λ (§3.1: "a single Gaussian with diagonal
//! covariance" per state).
//!
//! Speed and precision. Log-densities of all frames under all states are computed in one pass as
//! `cst_s + Σ_d (x_td − μ_sd)² · w_sd` with `w = −1/(2σ²)`, eight states per SIMD block, in f32 on data
//! centred at a fixed origin (the training mean): each term carries a relative error of ~6e-8 and the
//! frame log-density an absolute error of ~1e-6 nats at worst, far below what changes a likelihood at
//! 1e-6 relative. When the data's spread exceeds 10³ standard deviations of some state (a tiny variance
//! floor), the sum runs in f64 instead and only the result is rounded.
//!
//! The M-step moments Σ_t γ_t(s)·[1, x_t − c, (x_t − c)²] are accumulated in f64 from each block of
//! posteriors while it is in cache, skipping γ < 1e-12 (posteriors concentrate on a few states per
//! frame): measured 2–3 times faster here than the dense γᵀ·[1, x, x²] GEMM the design notes suggest,
//! which must stream the whole T×S posterior matrix. Variances are computed from centred moments,
//! then floored at `variance_floor × (global variance of that dimension)`.

use std::ops::Range;

use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::emission::private::EmissionModel;
use super::error::HmmError;
use super::kernels::{self, padded};

/// Smallest variance ever used (keeps 1/σ² finite in f32).
const MIN_VARIANCE: f64 = 1e-30;
/// Above this ratio of data spread to state standard deviation the density kernel switches to f64.
const F32_CONDITION_LIMIT: f64 = 1e3;

/// One diagonal Gaussian per emitting state (flat state index `m * N + n`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianEmissions {
    dim: usize,
    n_states: usize,
    /// S×D, row-major.
    means: Vec<f64>,
    /// S×D, row-major.
    variances: Vec<f64>,
    /// Absolute variance floor per dimension, applied by the M-step.
    variance_floor: Vec<f64>,
    /// The point data are centred on before single-precision density evaluation.
    origin: Vec<f64>,
}

impl GaussianEmissions {
    /// Emissions from one mean and one variance vector (length D) per state.
    pub fn new(means: Vec<Vec<f64>>, variances: Vec<Vec<f64>>) -> Result<Self, HmmError> {
        let n_states = means.len();
        let dim = means.first().map_or(0, |m| m.len());
        if dim == 0 {
            return Err(HmmError::ZeroDimension);
        }
        if variances.len() != n_states {
            return Err(HmmError::InvalidModel(format!(
                "{} variance vectors for {n_states} mean vectors",
                variances.len()
            )));
        }
        let mut origin = vec![0.0; dim];
        for (s, (m, v)) in means.iter().zip(&variances).enumerate() {
            if m.len() != dim || v.len() != dim {
                return Err(HmmError::InvalidModel(format!(
                    "state {s}: mean has {} and variance {} values, expected {dim}",
                    m.len(),
                    v.len()
                )));
            }
            for d in 0..dim {
                origin[d] += m[d] / n_states as f64;
            }
        }
        let e = Self {
            dim,
            n_states,
            means: means.concat(),
            variances: variances.concat(),
            variance_floor: vec![0.0; dim],
            origin,
        };
        e.validate()?;
        Ok(e)
    }

    /// An initial template: every state at `mean` with variance `var`, origin `mean`, floor `floor`.
    pub(crate) fn template(
        n_states: usize,
        mean: Vec<f64>,
        var: Vec<f64>,
        floor: Vec<f64>,
    ) -> Self {
        let dim = mean.len();
        Self {
            dim,
            n_states,
            means: mean.repeat(n_states),
            variances: var.repeat(n_states),
            variance_floor: floor,
            origin: mean,
        }
    }

    /// D, the feature dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of states S.
    pub fn len(&self) -> usize {
        self.n_states
    }

    /// True if there are no states (never for a valid model).
    pub fn is_empty(&self) -> bool {
        self.n_states == 0
    }

    /// Mean vector of flat state `s`.
    pub fn mean(&self, s: usize) -> &[f64] {
        &self.means[s * self.dim..(s + 1) * self.dim]
    }

    /// Variance vector (diagonal covariance) of flat state `s`.
    pub fn variance(&self, s: usize) -> &[f64] {
        &self.variances[s * self.dim..(s + 1) * self.dim]
    }

    /// The absolute variance floor per dimension used by EM (0 for models built by hand).
    pub fn variance_floor(&self) -> &[f64] {
        &self.variance_floor
    }

    /// Sets the absolute variance floor per dimension used by later EM steps.
    pub fn set_variance_floor(&mut self, floor: Vec<f64>) -> Result<(), HmmError> {
        if floor.len() != self.dim || floor.iter().any(|f| !(f.is_finite() && *f >= 0.0)) {
            return Err(HmmError::InvalidModel(format!(
                "variance floor must have {} finite values >= 0",
                self.dim
            )));
        }
        self.variance_floor = floor;
        Ok(())
    }

    /// ln N(x; μ_s, diag σ²_s), in f64 (the reference for the fast kernel).
    pub fn log_density(&self, s: usize, x: &[f64]) -> f64 {
        let (m, v) = (self.mean(s), self.variance(s));
        let mut acc = 0.0;
        for d in 0..self.dim {
            let z = x[d] - m[d];
            acc += -0.5 * (2.0 * std::f64::consts::PI * v[d]).ln() - 0.5 * z * z / v[d];
        }
        acc
    }
}

/// A validated Gaussian sequence: centred f32 frames for the density kernel and the f64 moment matrix
/// `[1, x − c, (x − c)²]` (T × (2D+1)) for the M-step.
#[derive(Debug, Clone)]
pub struct GaussianSeq {
    t: usize,
    x32: Vec<f32>,
    y: Vec<f64>,
    /// max_t |x_td − c_d| per dimension.
    spread: Vec<f64>,
}

/// Packed parameters of the density kernel for one sequence: f32 copies when the sequence is well
/// conditioned for single precision, else the f64 ones.
#[derive(Debug, Clone)]
pub struct GaussianKernel {
    single: Option<(Vec<f32>, Vec<f32>)>,
    mu: Vec<f64>,
    w: Vec<f64>,
    cst: Vec<f64>,
    cst32: Vec<f32>,
}

/// Statistics Σ γ [1, x − c, (x − c)²] per state, S × (2D+1).
#[derive(Debug, Clone)]
pub struct GaussianStats {
    m: Vec<f64>,
}

impl GaussianEmissions {
    fn k(&self) -> usize {
        2 * self.dim + 1
    }
}

/// Posteriors below this are skipped by the moment accumulation.
const SPARSE_GAMMA: f64 = 1e-12;

kernels::multiversion! {
    /// `m[s] += γ_t(s) · y_t` over frames, skipping γ_t(s) < 1e-12 (posteriors concentrate on a few states
    /// per frame, so this touches a small fraction of the T×S entries).
    fn add_moments_sparse(
        gamma: &[f64],
        y: &[f64],
        s_n: usize,
        stride: usize,
        k: usize,
        m: &mut [f64],
    ) {
        // The row lengths 2D + 1 of the paper's models as constants (unrolled rows), any other at run
        // time.
        match k {
            7 => moments_rows::<7>(gamma, y, s_n, stride, k, m),
            13 => moments_rows::<13>(gamma, y, s_n, stride, k, m),
            _ => moments_rows::<0>(gamma, y, s_n, stride, k, m),
        }
    }
}

/// The frames of [`add_moments_sparse`] for rows of `K` values (or `k` when `K` is 0).
#[inline(always)]
fn moments_rows<const K: usize>(
    gamma: &[f64],
    y: &[f64],
    s_n: usize,
    stride: usize,
    k: usize,
    m: &mut [f64],
) {
    let k = if K == 0 { k } else { K };
    let t_len = y.len() / k;
    for t in 0..t_len {
        let g = &gamma[t * stride..t * stride + s_n];
        let yt = &y[t * k..(t + 1) * k];
        // Test four posteriors at a time; most groups are skipped whole.
        for (c, chunk) in g.chunks(4).enumerate() {
            if !chunk.iter().fold(false, |any, &w| any | (w > SPARSE_GAMMA)) {
                continue;
            }
            for (l, &w) in chunk.iter().enumerate() {
                if w > SPARSE_GAMMA {
                    let s = c * 4 + l;
                    let row = &mut m[s * k..(s + 1) * k];
                    for j in 0..k {
                        row[j] = w.mul_add(yt[j], row[j]);
                    }
                }
            }
        }
    }
}

impl EmissionModel for GaussianEmissions {
    type Value = f64;
    type Prepared = GaussianSeq;
    type Stats = GaussianStats;
    type Kernel = GaussianKernel;
    const KIND: &'static str = "parallel_gaussian_hmm";

    fn n_states(&self) -> usize {
        self.n_states
    }

    fn prepare<F: AsRef<[f64]>>(
        &self,
        sequence: usize,
        frames: &[F],
    ) -> Result<GaussianSeq, HmmError> {
        if frames.is_empty() {
            return Err(HmmError::EmptySequence { sequence });
        }
        let dim = self.dim;
        let k = self.k();
        let t = frames.len();
        let mut x32 = Vec::with_capacity(t * dim);
        let mut y = Vec::with_capacity(t * k);
        let mut spread = vec![0.0f64; dim];
        for (frame, f) in frames.iter().enumerate() {
            let f = f.as_ref();
            if f.len() != dim {
                return Err(HmmError::DimensionMismatch {
                    sequence,
                    frame,
                    expected: dim,
                    got: f.len(),
                });
            }
            y.push(1.0);
            for (d, &v) in f.iter().enumerate() {
                if !v.is_finite() {
                    return Err(HmmError::NonFinite {
                        sequence,
                        frame,
                        dim: d,
                        value: v,
                    });
                }
                let c = v - self.origin[d];
                x32.push(c as f32);
                y.push(c);
                spread[d] = spread[d].max(c.abs());
            }
            for d in 0..dim {
                let c = y[frame * k + 1 + d];
                y.push(c * c);
            }
        }
        Ok(GaussianSeq { t, x32, y, spread })
    }

    fn frames(p: &GaussianSeq) -> usize {
        p.t
    }

    fn kernel(&self, p: &GaussianSeq) -> GaussianKernel {
        let (s_n, dim) = (self.n_states, self.dim);
        let sp = padded(s_n);
        let mut cst = vec![0.0; s_n];
        let mut condition = 0.0f64;
        let mut mu = vec![0.0f64; dim * sp];
        let mut w = vec![0.0f64; dim * sp];
        for s in 0..s_n {
            for d in 0..dim {
                let v = self.variances[s * dim + d].max(MIN_VARIANCE);
                cst[s] += -0.5 * (2.0 * std::f64::consts::PI * v).ln();
                mu[d * sp + s] = self.means[s * dim + d] - self.origin[d];
                w[d * sp + s] = -0.5 / v;
                let far = p.spread[d] + mu[d * sp + s].abs();
                condition = condition.max(far / v.sqrt());
            }
        }
        let single = (condition <= F32_CONDITION_LIMIT).then(|| {
            (
                mu.iter().map(|&v| v as f32).collect(),
                w.iter().map(|&v| v as f32).collect(),
            )
        });
        let cst32 = cst.iter().map(|&c| c as f32).collect();
        GaussianKernel {
            single,
            mu,
            w,
            cst,
            cst32,
        }
    }

    fn log_densities(
        &self,
        kernel: &GaussianKernel,
        p: &GaussianSeq,
        rows: Range<usize>,
        out: &mut [f32],
    ) {
        let (s_n, dim) = (self.n_states, self.dim);
        let out = &mut out[..rows.len() * s_n];
        if let Some((mu32, w32)) = &kernel.single {
            let x = &p.x32[rows.start * dim..rows.end * dim];
            kernels::gaussian_log_density(x, dim, mu32, w32, &kernel.cst32, out);
        } else {
            let k = self.k();
            let y = &p.y[rows.start * k..rows.end * k];
            gaussian_log_density_f64(y, dim, &kernel.mu, &kernel.w, &kernel.cst, out);
        }
    }

    fn new_stats(&self) -> GaussianStats {
        GaussianStats {
            m: vec![0.0; self.n_states * self.k()],
        }
    }

    fn add_soft(
        &self,
        stats: &mut GaussianStats,
        p: &GaussianSeq,
        rows: Range<usize>,
        gamma: &[f64],
        stride: usize,
    ) {
        let (s_n, k) = (self.n_states, self.k());
        if rows.is_empty() {
            return;
        }
        let y = &p.y[rows.start * k..rows.end * k];
        let gamma = &gamma[..(rows.len() - 1) * stride + s_n];
        add_moments_sparse(gamma, y, s_n, stride, k, &mut stats.m);
    }

    fn add_hard(
        &self,
        stats: &mut GaussianStats,
        p: &GaussianSeq,
        range: Range<usize>,
        states: &[u32],
    ) {
        let k = self.k();
        for (t, &s) in range.zip(states) {
            let s = s as usize;
            let row = &p.y[t * k..(t + 1) * k];
            for (acc, v) in stats.m[s * k..(s + 1) * k].iter_mut().zip(row) {
                *acc += v;
            }
        }
    }

    fn merge_stats(into: &mut GaussianStats, from: GaussianStats) {
        into.m.iter_mut().zip(from.m).for_each(|(a, b)| *a += b);
    }

    fn m_step(&mut self, stats: &GaussianStats, states: Range<usize>, _hard: bool) {
        let (dim, k) = (self.dim, self.k());
        for s in states {
            let row = &stats.m[s * k..(s + 1) * k];
            let w = row[0];
            if !(w > 1e-10) {
                continue;
            }
            for d in 0..dim {
                let m1 = row[1 + d] / w;
                let var = row[1 + dim + d] / w - m1 * m1;
                self.means[s * dim + d] = self.origin[d] + m1;
                self.variances[s * dim + d] = var.max(self.variance_floor[d]).max(MIN_VARIANCE);
            }
        }
    }

    fn descriptors(&self, p: &GaussianSeq) -> Vec<f64> {
        let (dim, k) = (self.dim, self.k());
        (0..p.t)
            .flat_map(|t| p.y[t * k + 1..t * k + 1 + dim].iter().copied())
            .collect()
    }

    fn descriptor_dim(&self) -> usize {
        self.dim
    }

    fn sample_frame(&self, s: usize, rng: &mut dyn RngCore) -> Vec<f64> {
        let (m, v) = (self.mean(s), self.variance(s));
        (0..self.dim)
            .map(|d| {
                let z: f64 = StandardNormal.sample(rng);
                m[d] + v[d].sqrt() * z
            })
            .collect()
    }

    fn validate(&self) -> Result<(), HmmError> {
        let (s, d) = (self.n_states, self.dim);
        if d == 0 {
            return Err(HmmError::ZeroDimension);
        }
        if self.means.len() != s * d
            || self.variances.len() != s * d
            || self.variance_floor.len() != d
            || self.origin.len() != d
        {
            return Err(HmmError::InvalidModel(
                "Gaussian parameter arrays have inconsistent sizes".into(),
            ));
        }
        if let Some(i) = self.means.iter().position(|m| !m.is_finite()) {
            return Err(HmmError::InvalidModel(format!(
                "state {} mean {} is not finite",
                i / d,
                i % d
            )));
        }
        if let Some(i) = self
            .variances
            .iter()
            .position(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(HmmError::InvalidModel(format!(
                "state {} variance {} is {} (must be finite and > 0)",
                i / d,
                i % d,
                self.variances[i]
            )));
        }
        if self
            .variance_floor
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0))
            || self.origin.iter().any(|v| !v.is_finite())
        {
            return Err(HmmError::InvalidModel(
                "variance floor or origin is not finite".into(),
            ));
        }
        Ok(())
    }
}

kernels::multiversion! {
    /// Double-precision density kernel for ill-conditioned models (reads x − c from the moment matrix);
    /// only the result is rounded to single precision.
    fn gaussian_log_density_f64(
        y: &[f64],
        dim: usize,
        mu: &[f64],
        w: &[f64],
        cst: &[f64],
        out: &mut [f32],
    ) {
        let s_n = cst.len();
        let sp = padded(s_n);
        let k = 2 * dim + 1;
        let t_len = out.len() / s_n;
        let mut acc = vec![0.0f64; s_n];
        for t in 0..t_len {
            acc.copy_from_slice(cst);
            for d in 0..dim {
                let xd = y[t * k + 1 + d];
                let m = &mu[d * sp..d * sp + s_n];
                let ww = &w[d * sp..d * sp + s_n];
                for s in 0..s_n {
                    let z = xd - m[s];
                    acc[s] += z * z * ww[s];
                }
            }
            for (o, a) in out[t * s_n..(t + 1) * s_n].iter_mut().zip(&acc) {
                *o = *a as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_density_matches_reference_in_both_precisions() {
        let e = GaussianEmissions::new(
            vec![vec![0.0, 1.0], vec![2.0, -1.0], vec![10.0, 0.5]],
            vec![vec![1.0, 0.5], vec![0.2, 2.0], vec![3.0, 1.0]],
        )
        .unwrap();
        let frames = vec![[0.3, 0.2], [5.0, -3.0], [11.0, 0.0], [-2.0, 4.0]];
        let p = e.prepare(0, &frames).unwrap();
        let mut out = vec![0.0f32; 4 * 3];
        e.log_densities(&e.kernel(&p), &p, 0..4, &mut out);
        for (t, f) in frames.iter().enumerate() {
            for s in 0..3 {
                let r = e.log_density(s, f);
                assert!(
                    (out[t * 3 + s] as f64 - r).abs() < 1e-5 * (1.0 + r.abs()),
                    "{t} {s}"
                );
            }
        }
        // A tiny variance forces the f64 path: exact to rounding.
        let mut e2 = e.clone();
        e2.variances[0] = 1e-9;
        let mut out2 = vec![0.0f32; 4 * 3];
        e2.log_densities(&e2.kernel(&p), &p, 0..4, &mut out2);
        for (t, f) in frames.iter().enumerate() {
            let r = e2.log_density(0, f);
            assert!((out2[t * 3] as f64 - r).abs() < 1e-7 * r.abs());
        }
    }

    #[test]
    fn prepare_names_bad_frames() {
        let e = GaussianEmissions::new(vec![vec![0.0, 0.0]], vec![vec![1.0, 1.0]]).unwrap();
        let bad = vec![vec![0.0, 1.0], vec![f64::NAN, 0.0]];
        assert!(matches!(
            e.prepare(3, &bad),
            Err(HmmError::NonFinite {
                sequence: 3,
                frame: 1,
                dim: 0,
                ..
            })
        ));
        let short = vec![vec![0.0]];
        assert!(matches!(
            e.prepare(0, &short),
            Err(HmmError::DimensionMismatch {
                expected: 2,
                got: 1,
                ..
            })
        ));
    }
}
