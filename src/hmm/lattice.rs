//! Forward–backward and Viterbi recursions on the parallel left-to-right topology (§3.1, eq. 11), in
//! O(T·S) per pass for S = M·N states: a state is reached only from itself, from its left neighbour, or —
//! for a first state — from s_s, whose mass is the exit mass of all last states (one sum per frame).
//!
//! The passes work on blocks of frames so that log-densities and posteriors live in a cache-sized
//! buffer: the caller computes a block's log-densities, runs [`forward_block`] on it, and later hands
//! each block of posteriors from [`backward_block`] straight to the M-step statistics. Only α (f64) and
//! the exponentiated emissions b (f32, already single precision) are stored for the whole sequence, in
//! rows of SP = S rounded up to a multiple of 8 (`Tables::sp`; padding states have no transitions and
//! stay 0), so that the recursions run on whole vectors of 8 lanes on every CPU ([`super::simd`]).
//!
//! **Forward** (scaled): per frame the emission row is shifted by its maximum log-density `o_t` and
//! exponentiated, α̃_t = pred(α̂_{t−1}) ⊙ b̂_t has the sum c_t and α̂_t = α̃_t / c_t, and
//! log P(F) = Σ_t (ln c_t + o_t) [+ ln Σ_s α̂_T(s) w(s), w the terminal weights]. The stored rows are α̃
//! (the division by c_t is folded into the next frame). Nothing grows with T, so T = 10^6 and beyond is
//! fine.
//!
//! **Backward** (Rabiner's scaling, u_t = b̂_t ⊙ β_t / c_t, with a power-of-two correction when max β
//! drifts), and γ_t = α_t ⊙ β_t / ⟨α_t, β_t⟩, ξ_t(s→s) = α_t(s) a_s b_{t+1}(s) β_{t+1}(s) / ⟨α_t, β_t⟩
//! are accumulated in the same sweep (any per-frame scale of α or β cancels).
//!
//! **Subnormals** are never produced: values below 1e-150 are flushed to 0 (see [`forward_block`] for
//! the error bound), which keeps the passes at full SIMD speed.
//!
//! **Fallback**: if a scaled pass meets a normaliser below 1e-100, [`log_window`] redoes part of the
//! sequence in log space (exact, a few times slower per frame). When the complete end costs that much
//! (a recording that stops in the middle of a pattern) only a tail window is redone, starting from the
//! scaled forward variables and validated by Σ_s α_t(s) β_t(s) at its first frame, and the scaled
//! backward continues below it; the window grows ×4 until that check passes. A mid-sequence frame that
//! even double precision cannot rescue sends the whole sequence to log space. Callers only see the
//! right answer.
//!
//! **Viterbi**: log-space, renormalised per frame, 1-byte back-pointers (stay / move in) plus the branch
//! whose last state fed s_s at each frame.

use super::kernels::{exp_f32, exp_fast, max, max_f32, multiversion};
use super::simd::{self, F64v, FLUSH};
use super::topology::Tables;

/// Below this a per-frame normaliser (or the complete-end weight) may have lost the mass that matters
/// to flushing or underflow: part of the sequence is redone in log space by [`log_window`].
const SMALL: f64 = 1e-100;
/// Frames ahead of the current one whose rows the scaled passes prefetch.
const AHEAD: usize = 8;
/// Below this a frame exponentiated in single precision is redone in double precision.
const SMALL_F32: f64 = 1e-24;

#[inline(always)]
fn flush(x: f64) -> f64 {
    if x < FLUSH { 0.0 } else { x }
}

/// Calls the generic kernel `$f::<V>` with the AVX-512 backend when the CPU has AVX-512F, AVX2 and
/// FMA, else with two AVX2 + FMA vectors when it has both (the kernel is then compiled with those
/// features), else with the eight-lane portable one: eight lanes on every CPU, so the same results.
macro_rules! dispatch {
    ($f:ident($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty) => {{
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx512f,avx2,fma")]
            #[allow(clippy::too_many_arguments)]
            fn avx512($($arg: $ty),*) -> $ret {
                $f::<simd::Avx512>($($arg),*)
            }
            #[target_feature(enable = "avx2,fma")]
            #[allow(clippy::too_many_arguments)]
            fn avx2($($arg: $ty),*) -> $ret {
                $f::<simd::Pair<simd::Avx2>>($($arg),*)
            }
            if simd::avx512() {
                // SAFETY: the CPU supports AVX-512F, AVX2 and FMA (just checked).
                return unsafe { avx512($($arg),*) };
            }
            if simd::avx2_fma() {
                // SAFETY: the CPU supports AVX2 and FMA (just checked).
                return unsafe { avx2($($arg),*) };
            }
        }
        #[cfg(test)]
        if simd::forced() == 2 {
            return $f::<simd::Pair<simd::Portable<4>>>($($arg),*);
        }
        $f::<simd::Portable<8>>($($arg),*)
    }};
}

/// Defines `$vis fn $name(args) -> ret` running the body, a kernel generic over the vector type `$v`,
/// through [`dispatch!`]: the signature is written once.
macro_rules! simd_kernel {
    ($(#[$m:meta])* $vis:vis fn $name:ident<$v:ident>($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[allow(clippy::too_many_arguments)]
            #[inline(always)]
            fn kernel<$v: F64v>($($arg: $ty),*) -> $ret $body
            dispatch!(kernel($($arg: $ty),*) -> $ret)
        }
    };
}

simd_kernel! {
    /// Scaled forward pass over one block of frames. `logb` holds the block's log-densities (r×S).
    /// `alpha` holds the previous frame's α̃ in its first row when `has_prev`, followed by r rows
    /// (of SP values) that receive the block's α̃; `inv_c` likewise holds 1/c of the previous frame
    /// (when `has_prev`) and receives 1/c_t of the block's frames. `b` (r×SP) receives the
    /// exponentiated, shifted emissions for the backward pass and `scales` the per-frame log
    /// normalisers ln c_t + o_t. `work` needs S values. Returns Σ scales, or the row at which the
    /// scaled representation gives up.
    ///
    /// Normalisation is lazy: the stored row is α̃_t = pred(α̂_{t−1}) ⊙ b̂_t with c_t = Σ α̃_t,
    /// i.e. c_t times the normalised α̂_t; the division by c_t is folded into the next frame's
    /// emissions, so the sum and the division run beside the recursion instead of in its dependency
    /// chain.
    ///
    /// Error bound: emissions are exponentiated in single precision (relative error ~1e-7 per
    /// frame's normaliser, ~1e-8 relative on a long sequence's log-likelihood) and terms more than
    /// 87 nats below a frame's best state are dropped (≤ 1.6e-38 of the mass, ≤ 1.6e-14 of it once
    /// c > 1e-24); forward masses below `FLUSH` are dropped (≤ S·1e-150 absolute, ≤ S·1e-126 of a
    /// frame's mass c_t > 1e-24). A frame whose normaliser falls below 1e-24 is redone in double
    /// precision around its best reachable state.
    pub(crate) fn forward_block<V>(
        tab: &Tables,
        logb: &[f32],
        alpha: &mut [f64],
        inv_c: &mut [f64],
        has_prev: bool,
        b: &mut [f32],
        scales: &mut [f64],
        work: &mut [f64],
    ) -> Result<f64, usize> {
        let (s_n, sp) = (tab.s, tab.sp);
        let rows = logb.len() / s_n;
        let first = usize::from(has_prev);
        for r in 0..rows {
            // Per-frame offset and single-precision exponentials: independent of the recursion, so
            // the CPU overlaps them with the previous frame's dependency chain.
            let row = &logb[r * s_n..(r + 1) * s_n];
            let off = max_f32(row);
            if off == f32::NEG_INFINITY {
                return Err(r);
            }
            let brow = &mut b[r * sp..(r + 1) * sp];
            // The rows this pass writes AHEAD frames later (possibly in the next block).
            simd::prefetch(brow.as_ptr().wrapping_add(AHEAD * sp), sp * 4, true);
            simd::prefetch(
                alpha.as_ptr().wrapping_add((r + first + AHEAD) * sp),
                sp * 8,
                true,
            );
            for s in 0..s_n {
                brow[s] = exp_f32(row[s] - off);
            }
            brow[s_n..].fill(0.0);
            let (before, rest) = alpha.split_at_mut((r + first) * sp);
            let cur = &mut rest[..sp];
            let prev = if r + first == 0 {
                None
            } else {
                let g = inv_c[r + first - 1];
                Some((&before[(r + first - 1) * sp..(r + first) * sp], g))
            };
            let mut c = match prev {
                None => init::<V>(&tab.start[..sp], brow, cur),
                Some((prev, g)) => predict::<V>(tab, prev, g, brow, cur),
            };
            let mut offset = off as f64;
            if !(c > SMALL_F32) {
                // The states the past can reach sit far below the frame's best one: redo the frame
                // in double precision, shifted by the best reachable joint term ln pred + log b, so
                // that c ≥ 1. Emissions of unreachable states never carry posterior mass and are
                // stored as 0; reachable ones must fit single precision for the backward pass
                // (else: log space).
                let pred = &mut work[..s_n];
                match prev {
                    None => pred.copy_from_slice(&tab.start[..s_n]),
                    Some((prev, g)) => prediction(tab, prev, g, pred),
                }
                let mut best = f64::NEG_INFINITY;
                for s in 0..s_n {
                    if pred[s] > 0.0 && row[s] > f32::NEG_INFINITY {
                        best = best.max(pred[s].ln() + row[s] as f64);
                    }
                }
                if best == f64::NEG_INFINITY {
                    return Err(r);
                }
                c = 0.0;
                for s in 0..s_n {
                    let x = row[s] as f64 - best;
                    if pred[s] > 0.0 && x > 88.0 {
                        return Err(r);
                    }
                    let e = if pred[s] > 0.0 { x.exp() } else { 0.0 };
                    brow[s] = if e < 1e-37 { 0.0 } else { e as f32 };
                    let v = pred[s] * brow[s] as f64;
                    c += v;
                    cur[s] = flush(v);
                }
                offset = best;
                if !(c > SMALL && c.is_finite()) {
                    return Err(r);
                }
            }
            inv_c[r + first] = 1.0 / c;
            scales[r] = offset;
        }
        // scales[r] += ln c_r = −ln(1/c_r), vectorised.
        let ic = &inv_c[first..first + rows];
        for (sc, &i) in scales[..rows].iter_mut().zip(ic) {
            *sc -= ln_pos(i);
        }
        let mut total = 0.0;
        for sc in scales[..rows].iter() {
            total += sc;
        }
        Ok(total)
    }
}

/// ln x for a positive normal x, vectorisable: exponent from the bits, ln of the mantissa m ∈ [1, 2)
/// by [`ln1p_unit`] (relative error < 1e-15; absolute < 2e-16 near x = 1).
#[inline(always)]
fn ln_pos(x: f64) -> f64 {
    const MANTISSA: u64 = (1 << 52) - 1;
    let bits = x.to_bits();
    let m = f64::from_bits((bits & MANTISSA) | (1023 << 52));
    // The biased exponent, converted without a 64-bit integer conversion (which AVX2 lacks).
    let e =
        f64::from_bits((bits >> 52) | 0x4330_0000_0000_0000) - (4_503_599_627_370_496.0 + 1023.0);
    e.mul_add(std::f64::consts::LN_2, ln1p_unit(m - 1.0))
}

/// Σ_m v(last state of m)·(1 − a): the mass entering s_s (two partial sums).
#[inline(always)]
fn entry_mass(tab: &Tables, prev: &[f64]) -> f64 {
    let (exit, n_n) = (&tab.exit[..tab.m], tab.n);
    let (mut e0, mut e1) = (0.0, 0.0);
    let mut m = 0;
    while m + 1 < exit.len() {
        e0 = prev[m * n_n + n_n - 1].mul_add(exit[m], e0);
        e1 = prev[(m + 1) * n_n + n_n - 1].mul_add(exit[m + 1], e1);
        m += 2;
    }
    if m < exit.len() {
        e0 = prev[m * n_n + n_n - 1].mul_add(exit[m], e0);
    }
    e0 + e1
}

/// Σ_m π_m v(first state of m): the mass leaving s_s (two partial sums).
#[inline(always)]
fn start_mass(tab: &Tables, v: &[f64]) -> f64 {
    let (start, m_n, n_n) = (&tab.start, tab.m, tab.n);
    let (mut e0, mut e1) = (0.0, 0.0);
    let mut m = 0;
    while m + 1 < m_n {
        e0 = start[m * n_n].mul_add(v[m * n_n], e0);
        e1 = start[(m + 1) * n_n].mul_add(v[(m + 1) * n_n], e1);
        m += 2;
    }
    if m < m_n {
        e0 = start[m * n_n].mul_add(v[m * n_n], e0);
    }
    e0 + e1
}

/// pred[s] = g·(prev[s]·a_s + prev[s−1]·(1 − a_{s−1}) + entry·π(s)) for s < S: the prediction, for the
/// double-precision redo of a frame.
fn prediction(tab: &Tables, prev: &[f64], g: f64, pred: &mut [f64]) {
    let entry = entry_mass(tab, prev);
    let mut carry = 0.0;
    for s in 0..pred.len() {
        pred[s] = g * (prev[s] * tab.stay[s] + carry * tab.lead_in[s] + entry * tab.start[s]);
        carry = prev[s];
    }
}

/// cur = flush(π ⊙ b) for the first frame; returns Σ π ⊙ b.
#[inline(always)]
fn init<V: F64v>(start: &[f64], b: &[f32], cur: &mut [f64]) -> f64 {
    let mut acc = V::zero();
    for c in (0..cur.len()).step_by(V::W) {
        let x = V::load(&start[c..]).mul(V::load_f32(&b[c..]));
        acc = acc.add(x);
        x.flush().store(&mut cur[c..]);
    }
    acc.sum()
}

/// cur[s] = flush(g·b[s]·(prev[s]·a_s + prev[s−1]·(1 − a_{s−1}) + entry·π(s))) over the SP states,
/// entry = the mass entering s_s; returns Σ cur before flushing (two accumulators keep the sum's
/// dependency chain short).
#[inline(always)]
fn predict<V: F64v>(tab: &Tables, prev: &[f64], g: f64, b: &[f32], cur: &mut [f64]) -> f64 {
    let sp = cur.len();
    let w = V::W;
    let entry = V::splat(entry_mass(tab, prev));
    let vg = V::splat(g);
    let (prev, stay, lead, start) = (
        &prev[..sp],
        &tab.stay[..sp],
        &tab.lead_in[..sp],
        &tab.start[..sp],
    );
    let b = &b[..sp];
    let t = PredictRow {
        stay,
        lead,
        start,
        b,
        entry,
        vg,
    };
    let mut carry = V::zero();
    let (mut acc0, mut acc1) = (V::zero(), V::zero());
    let mut c = 0;
    while c + 2 * w <= sp {
        let v0 = V::load(&prev[c..]);
        let v1 = V::load(&prev[c + w..]);
        acc0 = acc0.add(predict_step(t, c, v0, carry, cur));
        acc1 = acc1.add(predict_step(t, c + w, v1, v0, cur));
        carry = v1;
        c += 2 * w;
    }
    if c < sp {
        acc0 = acc0.add(predict_step(t, c, V::load(&prev[c..]), carry, cur));
    }
    acc0.add(acc1).sum()
}

/// The per-frame operands of [`predict_step`]: transition tables, emissions, the mass entering s_s
/// and the previous frame's 1/c, all broadcast or sliced to SP.
#[derive(Clone, Copy)]
struct PredictRow<'a, V> {
    stay: &'a [f64],
    lead: &'a [f64],
    start: &'a [f64],
    b: &'a [f32],
    entry: V,
    vg: V,
}

/// The predicted states of [`predict`] from c: one vector `v` of the previous row (and `carry`, the
/// one before it); stores the flushed value, returns the raw one. (A function, not a closure, so that
/// it inherits the kernel's target features when inlined.)
#[inline(always)]
fn predict_step<V: F64v>(t: PredictRow<'_, V>, c: usize, v: V, carry: V, cur: &mut [f64]) -> V {
    let PredictRow {
        stay,
        lead,
        start,
        b,
        entry,
        vg,
    } = t;
    let p = v.fma(
        V::load(&stay[c..]),
        v.shift_in(carry)
            .fma(V::load(&lead[c..]), entry.mul(V::load(&start[c..]))),
    );
    let x = p.mul(vg.mul(V::load_f32(&b[c..])));
    x.flush().store(&mut cur[c..]);
    x
}

/// ln Σ_s α̂_T(s) w(s) for the complete end, from the last stored row α̃_T and 1/c_T (None if it is
/// too small for the scaled representation).
pub(crate) fn end_log_weight(tab: &Tables, last_alpha: &[f64], inv_c: f64) -> Option<f64> {
    if !tab.complete {
        return Some(0.0);
    }
    let (m_n, n_n) = (tab.m, tab.n);
    let z: f64 = (0..m_n)
        .map(|m| last_alpha[m * n_n + n_n - 1] * tab.exit[m])
        .sum::<f64>()
        * inv_c;
    if z > SMALL { Some(z.ln()) } else { None }
}

// Backward state carried in `work` between frames and blocks (rows of SP values): β_t (any scale) in
// [0, SP), two u buffers in [SP, 3SP) (u_{t+1} on β_t's scale, alternating), the scalars f (a one-off
// rescaling of the next u), n_t = ⟨α̃_t, β_t⟩ (if known), a flag for n and the u parity in
// [3SP, 3SP + 4), and per-block count accumulators in [3SP + 4, 6SP + 4).
const F: usize = 0;
const N: usize = 1;
const N_KNOWN: usize = 2;
const FLIP: usize = 3;
/// β is rescaled (by a power of two, one frame late) when its maximum leaves [2^−100, 2^100].
const BETA_HI: f64 = 1.267_650_600_228_229_4e30;
const BETA_LO: f64 = 1.0 / BETA_HI;

/// Values of `work` the scaled passes need for S states (padded to `sp`).
pub(crate) fn work_len(sp: usize) -> usize {
    6 * sp + 4
}

/// Starts the backward pass at the last frame: β_T = terminal weights / max.
pub(crate) fn backward_start(tab: &Tables, work: &mut [f64]) {
    let sp = tab.sp;
    let mx = max(&tab.end_w[..sp]);
    let k = if mx > 0.0 { 1.0 / mx } else { 1.0 };
    for (w, &e) in work[..sp].iter_mut().zip(&tab.end_w[..sp]) {
        *w = e * k;
    }
    let sc = &mut work[3 * sp..3 * sp + 4];
    sc[F] = 1.0;
    sc[N_KNOWN] = 0.0;
    sc[FLIP] = 0.0;
}

/// Continues the backward pass below a log-space window: `work` holds β_{t0} (max 1, S values, from
/// [`log_window`]) and `b_t0` is the stored emission row of frame t0; sets up β_{t0−1}.
pub(crate) fn backward_resume(tab: &Tables, b_t0: &[f32], work: &mut [f64]) {
    let (s_n, sp) = (tab.s, tab.sp);
    let (beta, rest) = work.split_at_mut(sp);
    let (ua, rest) = rest.split_at_mut(sp);
    let (_, sc) = rest.split_at_mut(sp);
    beta[s_n..].fill(0.0);
    // backward_block's first frame will read u_prev = ua (FLIP = 0).
    for s in 0..sp {
        ua[s] = flush(b_t0[s] as f64 * beta[s]);
    }
    descend_any(tab, ua, beta);
    sc[F] = 1.0;
    sc[N_KNOWN] = 0.0;
    sc[FLIP] = 0.0;
}

/// [`descend`] with the best backend.
fn descend_any(tab: &Tables, u: &[f64], beta: &mut [f64]) {
    dispatch!(descend(tab: &Tables, u: &[f64], beta: &mut [f64]) -> ())
}

/// β ← A u: the move right within branches and the exit of last states into s_s (whose mass is
/// Σ_m π_m u(first state of m)), assembled in vectors (one FMA more than scalar updates of the last
/// states, but no partial store in front of the next frame's vector loads).
#[inline(always)]
fn descend<V: F64v>(tab: &Tables, u: &[f64], beta: &mut [f64]) {
    let sp = tab.sp;
    let e = V::splat(start_mass(tab, u));
    let (u, beta) = (&u[..sp], &mut beta[..sp]);
    let (stay, lead_next, exit_at) = (&tab.stay[..sp], &tab.lead_in[1..sp + 1], &tab.exit_at[..sp]);
    let mut next = V::zero();
    for c in (0..sp).step_by(V::W).rev() {
        let v = V::load(&u[c..]);
        let sh = v.shift_out(next);
        next = v;
        let x = v.fma(
            V::load(&stay[c..]),
            sh.fma(V::load(&lead_next[c..]), e.mul(V::load(&exit_at[c..]))),
        );
        x.store(&mut beta[c..]);
    }
}

/// Σ a ⊙ b over SP values (two accumulators).
#[inline(always)]
fn dot_v<V: F64v>(a: &[f64], b: &[f64]) -> f64 {
    let (w, n) = (V::W, a.len());
    let (mut a0, mut a1) = (V::zero(), V::zero());
    let mut c = 0;
    while c + 2 * w <= n {
        a0 = V::load(&a[c..]).fma(V::load(&b[c..]), a0);
        a1 = V::load(&a[c + w..]).fma(V::load(&b[c + w..]), a1);
        c += 2 * w;
    }
    if c < n {
        a0 = V::load(&a[c..]).fma(V::load(&b[c..]), a0);
    }
    a0.add(a1).sum()
}

/// max v over SP values (two accumulators).
#[inline(always)]
fn max_v<V: F64v>(v: &[f64]) -> f64 {
    let (w, n) = (V::W, v.len());
    let (mut a0, mut a1) = (V::zero(), V::zero());
    let mut c = 0;
    while c + 2 * w <= n {
        a0 = a0.max(V::load(&v[c..]));
        a1 = a1.max(V::load(&v[c + w..]));
        c += 2 * w;
    }
    if c < n {
        a0 = a0.max(V::load(&v[c..]));
    }
    a0.max(a1).hmax()
}

simd_kernel! {
    /// Backward pass over the block of frames `t0..t0+r`, last frame first, after
    /// [`backward_start`], [`backward_resume`] or the block after it. `b`, `alpha` (rows of SP) and
    /// `inv_c` are the block's rows of the stored emissions, forward variables and inverse
    /// normalisers; `gamma` (r×SP) receives the posteriors. Adds Σ γ_t(s) to `occ`, Σ ξ_t(s→s) to
    /// `self_count` and γ_T to `last` (S values each; for frames t + 1 < `t_len` and t + 1 =
    /// `t_len`). `work` carries the backward state between blocks ([`work_len`] values). Errors
    /// with the frame where the posterior normaliser gets too small for the scaled representation:
    /// ⟨α̂_t, β_t / max β_t⟩ < 1e-100 means the forward flushed the states the future needs.
    ///
    /// Scaling (Rabiner's): u_t = b̂_t ⊙ β_t / c_t with the forward's c_t, so β stays near 1 where
    /// the posterior mass is, without a per-frame reduction in the recursion's dependency chain; a
    /// maximum outside [2^−100, 2^100] is corrected one frame late by a power of two. γ and ξ are
    /// scale-free (normalised by n_t per frame). Per frame this is two passes over the states:
    /// posteriors, counts and the next u in one, β_{t−1} and ⟨α̃_{t−1}, β_{t−1}⟩ in the other.
    pub(crate) fn backward_block<V>(
        tab: &Tables,
        b: &[f32],
        alpha: &[f64],
        inv_c: &[f64],
        gamma: &mut [f64],
        t0: usize,
        t_len: usize,
        work: &mut [f64],
        occ: &mut [f64],
        self_count: &mut [f64],
        last: &mut [f64],
    ) -> Result<(), usize> {
        let (s_n, sp) = (tab.s, tab.sp);
        let rows = alpha.len() / sp;
        let (beta, rest) = work[..work_len(sp)].split_at_mut(sp);
        let (ua, rest) = rest.split_at_mut(sp);
        let (ub, rest) = rest.split_at_mut(sp);
        let (sc, rest) = rest.split_at_mut(4);
        let (occ_v, rest) = rest.split_at_mut(sp);
        let (self_v, last_v) = rest.split_at_mut(sp);
        occ_v.fill(0.0);
        self_v.fill(0.0);
        last_v.fill(0.0);
        let stay = &tab.stay[..sp];
        let (mut f, mut n, mut n_known, mut flip) =
            (sc[F], sc[N], sc[N_KNOWN] != 0.0, sc[FLIP] != 0.0);
        let mut result = Ok(());
        for r in (0..rows).rev() {
            let t = t0 + r;
            let a = &alpha[r * sp..(r + 1) * sp];
            // The rows this pass reads AHEAD frames earlier (possibly in the previous block).
            simd::prefetch(a.as_ptr().wrapping_sub(AHEAD * sp), sp * 8, false);
            simd::prefetch(b.as_ptr().wrapping_add(r * sp).wrapping_sub(AHEAD * sp), sp * 4, false);
            let mx = max_v::<V>(beta);
            if !n_known {
                n = dot_v::<V>(a, beta);
            }
            if !(n * inv_c[r] > SMALL * mx && n.is_finite() && mx.is_finite()) {
                result = Err(t);
                break;
            }
            let inv = V::splat(1.0 / n);
            let gt = V::splat(inv_c[r] * f);
            // One frame late: β_{t−1} has about β_t's scale, so a drifting maximum is corrected in
            // the next u by a power of two (exact).
            f = if (BETA_LO..=BETA_HI).contains(&mx) {
                1.0
            } else {
                pow2_inverse(mx)
            };
            let (u_prev, u_new) = if flip {
                (&mut *ub, &mut *ua)
            } else {
                (&mut *ua, &mut *ub)
            };
            let g = &mut gamma[r * sp..(r + 1) * sp];
            let bt = &b[r * sp..(r + 1) * sp];
            let not_last = t + 1 < t_len;
            for c in (0..sp).step_by(V::W) {
                let (av, bv) = (V::load(&a[c..]), V::load(&beta[c..]));
                let v = av.mul(bv).mul(inv);
                v.store(&mut g[c..]);
                V::load(&occ_v[c..]).add(v).store(&mut occ_v[c..]);
                if not_last {
                    let sv = av.mul(V::load(&stay[c..]));
                    sv.fma(V::load(&u_prev[c..]).mul(inv), V::load(&self_v[c..]))
                        .store(&mut self_v[c..]);
                } else {
                    V::load(&last_v[c..]).add(v).store(&mut last_v[c..]);
                }
                V::load_f32(&bt[c..])
                    .mul(bv.mul(gt))
                    .flush()
                    .store(&mut u_new[c..]);
            }
            if t > 0 {
                descend::<V>(tab, u_new, beta);
                flip = !flip;
                if r > 0 {
                    n = dot_v::<V>(&alpha[(r - 1) * sp..r * sp], beta);
                    n_known = true;
                } else {
                    n_known = false;
                }
            }
        }
        sc[F] = f;
        sc[N] = n;
        sc[N_KNOWN] = if n_known { 1.0 } else { 0.0 };
        sc[FLIP] = if flip { 1.0 } else { 0.0 };
        for s in 0..s_n {
            occ[s] += occ_v[s];
            self_count[s] += self_v[s];
            last[s] += last_v[s];
        }
        result
    }
}

/// 2^−e for the exponent e of x (positive, finite, normal): brings x into [1, 2).
#[inline(always)]
fn pow2_inverse(x: f64) -> f64 {
    let e = ((x.to_bits() >> 52) & 0x7ff) as i64 - 1023;
    f64::from_bits(((1023 - e) as u64) << 52)
}

multiversion! {
    /// Viterbi recursion over one block of frames starting at frame `t0` (the first block
    /// initialises from π). `work` carries δ between blocks (3·S values); `bp` (r×S) and
    /// `entry_from` (r) receive the block's back-pointers. Returns the sum of the per-frame
    /// renormalisation offsets, or the frame at which every path has probability 0.
    pub(crate) fn viterbi_block(
        tab: &Tables,
        logb: &[f32],
        t0: usize,
        work: &mut [f64],
        bp: &mut [u8],
        entry_from: &mut [u32],
    ) -> Result<f64, usize> {
        let s_n = tab.s;
        let rows = logb.len() / s_n;
        let (m_n, n_n) = (tab.m, tab.n);
        let (delta, rest) = work[..3 * s_n].split_at_mut(s_n);
        let (prev, src) = rest.split_at_mut(s_n);
        let ln_stay = &tab.ln_stay[..s_n];
        let ln_lead = &tab.ln_lead[..s_n];
        let mut total = 0.0;
        for r in 0..rows {
            let lb = &logb[r * s_n..(r + 1) * s_n];
            if t0 + r == 0 {
                for s in 0..s_n {
                    delta[s] = if s.is_multiple_of(n_n) { ln_lead[s] + lb[s] as f64 } else { f64::NEG_INFINITY };
                }
                bp[..s_n].fill(0);
                entry_from[0] = 0;
            } else {
                prev.copy_from_slice(delta);
                let mut e = f64::NEG_INFINITY;
                let mut em = 0u32;
                for m in 0..m_n {
                    let v = prev[m * n_n + n_n - 1] + tab.ln_exit[m];
                    if v > e {
                        e = v;
                        em = m as u32;
                    }
                }
                entry_from[r] = em;
                src[1..].copy_from_slice(&prev[..s_n - 1]);
                for m in 0..m_n {
                    src[m * n_n] = e;
                }
                let row_bp = &mut bp[r * s_n..(r + 1) * s_n];
                for s in 0..s_n {
                    let st = prev[s] + ln_stay[s];
                    let adv = src[s] + ln_lead[s];
                    let take = adv > st;
                    delta[s] = if take { adv } else { st } + lb[s] as f64;
                    row_bp[s] = take as u8;
                }
            }
            let mx = max(delta);
            if mx == f64::NEG_INFINITY {
                return Err(t0 + r);
            }
            for d in delta.iter_mut() {
                *d -= mx;
            }
            total += mx;
        }
        Ok(total)
    }
}

/// Ends a Viterbi pass: best final state (a last state that exits, for a complete end), back-tracking
/// into `path` (flat states) and `starts` (segment starts). Returns the final term of the score, or None
/// if no path ends legally.
pub(crate) fn viterbi_finish(
    tab: &Tables,
    work: &[f64],
    bp: &[u8],
    entry_from: &[u32],
    path: &mut [u32],
    starts: &mut [bool],
) -> Option<f64> {
    let (s_n, m_n, n_n) = (tab.s, tab.m, tab.n);
    let t_len = path.len();
    let delta = &work[..s_n];
    let mut best = f64::NEG_INFINITY;
    let mut s_end = 0usize;
    if tab.complete {
        for m in 0..m_n {
            let v = delta[m * n_n + n_n - 1] + tab.ln_exit[m];
            if v > best {
                best = v;
                s_end = m * n_n + n_n - 1;
            }
        }
    } else {
        for (s, &v) in delta.iter().enumerate() {
            if v > best {
                best = v;
                s_end = s;
            }
        }
    }
    if best == f64::NEG_INFINITY {
        return None;
    }
    let mut s = s_end;
    for t in (0..t_len).rev() {
        path[t] = s as u32;
        starts[t] = t == 0;
        if t == 0 {
            break;
        }
        if bp[t * s_n + s] == 1 {
            if s.is_multiple_of(n_n) {
                starts[t] = true;
                s = entry_from[t] as usize * n_n + n_n - 1;
            } else {
                s -= 1;
            }
        }
    }
    Some(best)
}

/// Best-path log score of frames `t0..t1` under branch m alone: ln π_m + the best path that starts in the
/// first state at t0 and (if `complete`) is in the last state at t1 − 1 and exits; otherwise it may stop in
/// any state. `d` needs N values. −∞ if the branch cannot produce the segment.
pub(crate) fn segment_score(
    tab: &Tables,
    logb: &[f32],
    t0: usize,
    t1: usize,
    branch: usize,
    complete: bool,
    d: &mut [f64],
) -> f64 {
    let (s_n, n_n) = (tab.s, tab.n);
    let s0 = branch * n_n;
    let d = &mut d[..n_n];
    d.fill(f64::NEG_INFINITY);
    d[0] = tab.ln_lead[s0] + logb[t0 * s_n + s0] as f64;
    for t in t0 + 1..t1 {
        let lb = &logb[t * s_n + s0..t * s_n + s0 + n_n];
        for k in (0..n_n).rev() {
            let st = d[k] + tab.ln_stay[s0 + k];
            let adv = if k > 0 {
                d[k - 1] + tab.ln_lead[s0 + k]
            } else {
                f64::NEG_INFINITY
            };
            d[k] = st.max(adv) + lb[k] as f64;
        }
    }
    if complete {
        d[n_n - 1] + tab.ln_exit[branch]
    } else {
        d.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// ln(1 + y) for y in [0, 1], vectorisable: 2·atanh(y / (2 + y)) by its odd series (|z| ≤ 1/3, 16
/// terms, relative error < 1e-15).
#[inline(always)]
fn ln1p_unit(y: f64) -> f64 {
    let z = y / (2.0 + y);
    let w = z * z;
    let mut p: f64 = 1.0 / 31.0;
    p = p.mul_add(w, 1.0 / 29.0);
    p = p.mul_add(w, 1.0 / 27.0);
    p = p.mul_add(w, 1.0 / 25.0);
    p = p.mul_add(w, 1.0 / 23.0);
    p = p.mul_add(w, 1.0 / 21.0);
    p = p.mul_add(w, 1.0 / 19.0);
    p = p.mul_add(w, 1.0 / 17.0);
    p = p.mul_add(w, 1.0 / 15.0);
    p = p.mul_add(w, 1.0 / 13.0);
    p = p.mul_add(w, 1.0 / 11.0);
    p = p.mul_add(w, 1.0 / 9.0);
    p = p.mul_add(w, 1.0 / 7.0);
    p = p.mul_add(w, 1.0 / 5.0);
    p = p.mul_add(w, 1.0 / 3.0);
    p = p.mul_add(w, 1.0);
    2.0 * z * p
}

/// ln(e^a + e^b), branch-free (−∞ if both are −∞).
#[inline(always)]
fn lse2(a: f64, b: f64) -> f64 {
    let (hi, lo) = if a > b { (a, b) } else { (b, a) };
    let d = lo - hi;
    let d = if d < -708.0 || d.is_nan() { -709.0 } else { d };
    let v = hi + ln1p_unit(exp_fast(d));
    if hi == f64::NEG_INFINITY { hi } else { v }
}

/// ln Σ e^{v_i}.
#[inline(always)]
fn lse(v: &[f64]) -> f64 {
    let mx = max(v);
    if mx == f64::NEG_INFINITY {
        return mx;
    }
    let mut acc = [0.0f64; 8];
    let chunks = v.chunks_exact(8);
    let mut rest = 0.0;
    for x in chunks.remainder() {
        rest += exp_fast(x - mx);
    }
    for c in chunks {
        for l in 0..8 {
            acc[l] += exp_fast(c[l] - mx);
        }
    }
    mx + (rest + acc.iter().sum::<f64>()).ln()
}

multiversion! {
    /// Forward–backward in log space over a window of frames t0..T: the fallback for sequences
    /// where the scaled passes lose the mass that matters (typically a complete end costing
    /// hundreds of nats because the recording stops in the middle of a pattern, which no per-frame
    /// scaling can represent). All buffers are indexed from the window's first frame.
    ///
    /// With `from_start` (t0 = 0) the window starts from the start distribution. Otherwise the
    /// first row of `la` must hold the scaled forward's normalised α_{t0}, and the identity P(F) ∝
    /// Σ_s α_{t0}(s) β_{t0}(s) validates it: if that sum is below `SMALL` with β_{t0} normalised to
    /// max 1, the states the end needs were flushed from α_{t0}, and `Ok(None)` asks for a larger
    /// window.
    ///
    /// `logb` holds the window's log-densities (its first row is not read unless `from_start`).
    /// Rows of log α are renormalised to max 0 per frame and posteriors are normalised per frame,
    /// so nothing grows with T. `la` receives γ when `with_stats`; `work` needs 6·S values and
    /// returns β_{t0} (max 1) in its first S. Counts are added for the window's frames when
    /// `with_stats`. Returns ln P(F | Λ) when `from_start`, else ln P(F | Λ) − Σ_{t ≤ t0} scale_t
    /// (what the window adds to the scaled forward up to t0); or the window row at which the
    /// probability becomes 0.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn log_window(
        tab: &Tables,
        logb: &[f32],
        la: &mut [f64],
        work: &mut [f64],
        from_start: bool,
        with_stats: bool,
        occ: &mut [f64],
        self_count: &mut [f64],
        last: &mut [f64],
    ) -> Result<Option<f64>, usize> {
        let (s_n, m_n, n_n) = (tab.s, tab.m, tab.n);
        let t_len = logb.len() / s_n;
        let ninf = f64::NEG_INFINITY;
        let (beta_out, rest) = work[..6 * s_n].split_at_mut(s_n);
        let (src, rest) = rest.split_at_mut(s_n);
        let (lb, rest) = rest.split_at_mut(s_n);
        let (raw, rest) = rest.split_at_mut(s_n);
        let (v, tmp) = rest.split_at_mut(s_n);
        let ln_stay = &tab.ln_stay[..s_n];
        let ln_lead = &tab.ln_lead[..s_n];
        // Forward: rows of la hold log α − (running offset).
        let mut offset = 0.0;
        for t in 0..t_len {
            let (before, after) = la.split_at_mut(t * s_n);
            let cur = &mut after[..s_n];
            if t == 0 {
                if from_start {
                    let lbt = &logb[..s_n];
                    for s in 0..s_n {
                        cur[s] = if s.is_multiple_of(n_n) { ln_lead[s] + lbt[s] as f64 } else { ninf };
                    }
                } else {
                    for c in cur.iter_mut() {
                        *c = if *c > 0.0 { c.ln() } else { ninf };
                    }
                }
            } else {
                let lbt = &logb[t * s_n..(t + 1) * s_n];
                let prev = &before[(t - 1) * s_n..t * s_n];
                let mut entry = ninf;
                for m in 0..m_n {
                    entry = lse2(entry, prev[m * n_n + n_n - 1] + tab.ln_exit[m]);
                }
                src[1..].copy_from_slice(&prev[..s_n - 1]);
                for m in 0..m_n {
                    src[m * n_n] = entry;
                }
                for s in 0..s_n {
                    cur[s] = lse2(prev[s] + ln_stay[s], src[s] + ln_lead[s]) + lbt[s] as f64;
                }
            }
            let mx = max(cur);
            if mx == ninf {
                return Err(t);
            }
            for c in cur.iter_mut() {
                *c -= mx;
            }
            offset += mx;
        }
        let ln_end: Vec<f64> = tab.end_w[..s_n].iter().map(|w| w.ln()).collect();
        let fin = &la[(t_len - 1) * s_n..t_len * s_n];
        for s in 0..s_n {
            tmp[s] = fin[s] + ln_end[s];
        }
        let z = lse(tmp);
        if z == ninf {
            return Err(t_len - 1);
        }
        // For a window the first row held ln α̂_{t0} (offset 0), so `offset` counts from there.
        let ll = offset + z;
        if !with_stats && from_start {
            return Ok(Some(ll));
        }
        // Backward: lb holds log β of frame t+1 renormalised to max 0; raw is log β_t before that.
        let ln_adv = &tab.ln_adv[..s_n];
        for t in (0..t_len).rev() {
            if t + 1 == t_len {
                raw.copy_from_slice(&ln_end);
            } else {
                let lbt = &logb[(t + 1) * s_n..(t + 2) * s_n];
                for s in 0..s_n {
                    v[s] = lbt[s] as f64 + lb[s];
                }
                let mut e = ninf;
                for m in 0..m_n {
                    e = lse2(e, ln_lead[m * n_n] + v[m * n_n]);
                }
                for s in 0..s_n - 1 {
                    raw[s] = lse2(ln_stay[s] + v[s], ln_adv[s] + v[s + 1]);
                }
                raw[s_n - 1] = ln_stay[s_n - 1] + v[s_n - 1];
                for m in 0..m_n {
                    let i = m * n_n + n_n - 1;
                    raw[i] = lse2(raw[i], tab.ln_exit[m] + e);
                }
            }
            let mx = max(raw);
            if mx == ninf {
                return Err(t);
            }
            let row = &mut la[t * s_n..(t + 1) * s_n];
            for s in 0..s_n {
                tmp[s] = row[s] + raw[s];
            }
            let n = lse(tmp);
            if n == ninf {
                return Err(t);
            }
            if t == 0 && !from_start && n - mx < SMALL.ln() {
                return Ok(None);
            }
            if with_stats {
                if t + 1 < t_len {
                    for s in 0..s_n {
                        self_count[s] += exp_fast(row[s] + ln_stay[s] + v[s] - n);
                    }
                }
                for s in 0..s_n {
                    let g = exp_fast(tmp[s] - n);
                    row[s] = g;
                    occ[s] += g;
                }
                if t + 1 == t_len {
                    for s in 0..s_n {
                        last[s] += row[s];
                    }
                }
            }
            for s in 0..s_n {
                lb[s] = raw[s] - mx;
            }
        }
        for s in 0..s_n {
            beta_out[s] = flush(exp_fast(lb[s]));
        }
        Ok(Some(ll))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::topology::{SequenceEnd, Topology};

    #[test]
    fn log_helpers() {
        for y in [0.0, 1e-300, 1e-9, 0.3, 0.999, 1.0] {
            let e = f64::ln_1p(y);
            assert!((ln1p_unit(y) - e).abs() <= 1e-15 * e.max(1e-300), "{y}");
        }
        // ln_pos against libm over the range of the forward's 1/c_t (and beyond), including exact
        // powers of two and values just either side of 1.
        for x in [
            1e-300f64,
            1e-38,
            1e-24,
            0.5,
            0.999_999_999,
            1.0,
            1.000_000_001,
            2.0,
            3.7,
            1e24,
            1e300,
        ] {
            let e = x.ln();
            assert!(
                (ln_pos(x) - e).abs() <= 2e-16 + 1e-15 * e.abs(),
                "{x}: {} vs {e}",
                ln_pos(x)
            );
        }
        for (a, b) in [
            (0.0, 0.0),
            (-3.0, 2.0),
            (-1e3, 0.0),
            (f64::NEG_INFINITY, -2.0),
        ] {
            let e: f64 = if a == f64::NEG_INFINITY {
                b
            } else {
                (a.exp() + b.exp()).ln()
            };
            assert!((lse2(a, b) - e).abs() < 1e-14, "{a} {b}");
        }
        assert_eq!(
            lse2(f64::NEG_INFINITY, f64::NEG_INFINITY),
            f64::NEG_INFINITY
        );
    }

    /// Scaled passes in blocks of `block` frames; returns (log-likelihood, γ, counts, α̂, b,
    /// scales), γ with rows of S values, α̂ and b with rows of SP values.
    #[allow(clippy::type_complexity)]
    fn scaled(
        tab: &Tables,
        logb: &[f32],
        block: usize,
    ) -> (f64, Vec<f64>, [Vec<f64>; 3], Vec<f64>, Vec<f32>, Vec<f64>) {
        let (s, sp) = (tab.s, tab.sp);
        let t = logb.len() / s;
        let mut alpha = vec![0.0; t * sp];
        let mut inv_c = vec![0.0; t];
        let mut b = vec![0.0f32; t * sp];
        let mut scales = vec![0.0; t];
        let mut work = vec![0.0; work_len(sp)];
        let mut ll = 0.0;
        for t0 in (0..t).step_by(block) {
            let t1 = (t0 + block).min(t);
            let a = &mut alpha[t0.saturating_sub(1) * sp..t1 * sp];
            let ic = &mut inv_c[t0.saturating_sub(1)..t1];
            let (bb, sc) = (&mut b[t0 * sp..t1 * sp], &mut scales[t0..t1]);
            let lb = &logb[t0 * s..t1 * s];
            ll += forward_block(tab, lb, a, ic, t0 > 0, bb, sc, &mut work).unwrap();
        }
        ll += end_log_weight(tab, &alpha[(t - 1) * sp..], inv_c[t - 1]).unwrap();
        let mut gamma = vec![0.0; t * sp];
        let mut c = [vec![0.0; s], vec![0.0; s], vec![0.0; s]];
        backward_start(tab, &mut work);
        let mut t1 = t;
        while t1 > 0 {
            let t0 = t1.saturating_sub(block);
            let [o, sc, l] = &mut c;
            let (bb, a, g) = (
                &b[t0 * sp..t1 * sp],
                &alpha[t0 * sp..t1 * sp],
                &mut gamma[t0 * sp..t1 * sp],
            );
            let ic = &inv_c[t0..t1];
            backward_block(tab, bb, a, ic, g, t0, t, &mut work, o, sc, l).unwrap();
            t1 = t0;
        }
        // Callers see the normalised α̂.
        for (row, ic) in alpha.chunks_mut(sp).zip(&inv_c) {
            row.iter_mut().for_each(|a| *a *= ic);
        }
        (ll, compact(&gamma, s, sp), c, alpha, b, scales)
    }

    /// The first S values of every row of SP.
    fn compact(v: &[f64], s: usize, sp: usize) -> Vec<f64> {
        v.chunks(sp).flat_map(|r| r[..s].iter().copied()).collect()
    }

    /// Every backend gives the same results bit for bit on whole passes: AVX-512, two AVX2 vectors,
    /// two four-lane portable vectors and eight portable lanes (on a CPU without AVX2 or AVX-512 the
    /// first two runs are portable too). S = 9 and 21 pad to 16 and 24 states: whole pairs of
    /// eight-lane vectors, and a pair plus one. Four-lane vectors used as such (before the pairs)
    /// summed in another order and failed this test in the last bits.
    #[test]
    fn portable_and_simd_passes_agree() {
        for n in [3, 7] {
            let loops: Vec<f64> = (0..3 * n)
                .map(|i| 0.2 + 0.7 * ((i * 5 % 11) as f64 / 11.0))
                .collect();
            let topo =
                Topology::new(3, n, loops, vec![0.2, 0.5, 0.3], SequenceEnd::Complete).unwrap();
            let tab = topo.tables();
            let (t, s) = (40, 3 * n);
            let logb: Vec<f32> = (0..t * s).map(|i| -((i * 37 % 13) as f32) * 1.9).collect();
            let run = |force: u8| {
                simd::FORCE.with(|f| f.set(force));
                let (ll, gamma, c, alpha, b, scales) = scaled(&tab, &logb, 7);
                simd::FORCE.with(|f| f.set(0));
                let mut bits: Vec<u64> = [ll]
                    .iter()
                    .chain(&gamma)
                    .chain(c.iter().flatten())
                    .map(|x| x.to_bits())
                    .collect();
                bits.extend(alpha.iter().chain(&scales).map(|x| x.to_bits()));
                bits.extend(b.iter().map(|x| u64::from(x.to_bits())));
                bits
            };
            let portable = run(3);
            for force in [0, 1, 2] {
                assert!(
                    run(force) == portable,
                    "backend {force} differs from portable"
                );
            }
        }
    }

    #[test]
    fn blocks_and_log_space_windows_agree() {
        for end in [SequenceEnd::Complete, SequenceEnd::Free] {
            let topo = Topology::new(
                2,
                3,
                vec![0.6, 0.3, 0.8, 0.5, 0.7, 0.4],
                vec![0.4, 0.6],
                end,
            )
            .unwrap();
            let tab = topo.tables();
            let (t, s) = (23, 6);
            let logb: Vec<f32> = (0..t * s).map(|i| -((i * 37 % 11) as f32) * 0.7).collect();
            let (ll, gamma, c1, alpha, b, scales) = scaled(&tab, &logb, t);
            // Blocks of 5 frames give the same numbers.
            let (ll5, gamma5, c5, ..) = scaled(&tab, &logb, 5);
            assert!((ll - ll5).abs() < 1e-12 * ll.abs());
            for (x, y) in gamma
                .iter()
                .zip(&gamma5)
                .chain(c1.iter().flatten().zip(c5.iter().flatten()))
            {
                assert!((x - y).abs() < 1e-12);
            }
            // The whole sequence in log space.
            let sp = tab.sp;
            let mut work = vec![0.0; work_len(sp)];
            let mut la = vec![0.0; t * s];
            let mut c2 = [vec![0.0; s], vec![0.0; s], vec![0.0; s]];
            let [o2, s2, l2] = &mut c2;
            let ll2 = log_window(&tab, &logb, &mut la, &mut work, true, true, o2, s2, l2)
                .unwrap()
                .unwrap();
            assert!((ll - ll2).abs() < 1e-7 * ll.abs());
            for (a, g) in gamma.iter().zip(&la) {
                assert!((a - g).abs() < 1e-6);
            }
            for (x, y) in c1.iter().flatten().zip(c2.iter().flatten()) {
                assert!((x - y).abs() < 1e-6);
            }
            // A window over the last 9 frames, continued by the scaled backward.
            let t0 = t - 9;
            let mut win = logb[t0 * s..].to_vec();
            let mut la = vec![0.0; 9 * s];
            la[..s].copy_from_slice(&alpha[t0 * sp..t0 * sp + s]);
            let mut c3 = [vec![0.0; s], vec![0.0; s], vec![0.0; s]];
            let [o3, s3, l3] = &mut c3;
            let tail = log_window(&tab, &win, &mut la, &mut work, false, true, o3, s3, l3)
                .unwrap()
                .unwrap();
            win.clear();
            backward_resume(&tab, &b[t0 * sp..(t0 + 1) * sp], &mut work);
            let mut g3 = vec![0.0; t0 * sp];
            backward_block(
                &tab,
                &b[..t0 * sp],
                &alpha[..t0 * sp],
                &vec![1.0; t0],
                &mut g3,
                0,
                t,
                &mut work,
                o3,
                s3,
                l3,
            )
            .unwrap();
            let mut g3 = compact(&g3, s, sp);
            g3.extend_from_slice(&la);
            let ll3 = scales[..=t0].iter().sum::<f64>() + tail;
            assert!((ll - ll3).abs() < 1e-7 * ll.abs());
            for (a, g) in gamma.iter().zip(&g3) {
                assert!((a - g).abs() < 1e-6);
            }
            for (x, y) in c1.iter().flatten().zip(c3.iter().flatten()) {
                assert!((x - y).abs() < 1e-6);
            }
        }
    }
}
