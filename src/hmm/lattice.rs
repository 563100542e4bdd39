//! Forward–backward and Viterbi recursions on the parallel left-to-right topology (§3.1, eq. 11), in
//! O(T·S) per pass for S = M·N states: a state is reached only from itself, from its left neighbour, or —
//! for a first state — from s_s, whose mass is the exit mass of all last states (one sum per frame).
//!
//! The passes work on blocks of frames so that log-densities and posteriors live in a cache-sized
//! buffer: the caller computes a block's log-densities, runs [`forward_block`] on it, and later hands
//! each block of posteriors from [`backward_block`] straight to the M-step statistics. Only α (f64) and
//! the exponentiated emissions b (f32, already single precision) are stored for the whole sequence.
//!
//! **Forward** (scaled): per frame the emission row is shifted by its maximum log-density `o_t` and
//! exponentiated, α̂_t = pred_t ⊙ b̂_t is normalised by c_t = Σ α̂_t, and
//! log P(F) = Σ_t (ln c_t + o_t) [+ ln Σ_s α_T(s) w(s), w the terminal weights]. Nothing grows with T,
//! so T = 10^6 and beyond is fine.
//!
//! **Backward**: β is renormalised to max 1 per frame (any per-frame scale cancels), and
//! γ_t = α_t ⊙ β_t / ⟨α_t, β_t⟩, ξ_t(s→s) = α_t(s) a_s b_{t+1}(s) β_{t+1}(s) / ⟨α_t, β_t⟩ are accumulated in
//! the same sweep.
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

use super::kernels::{dot, exp_f32, exp_fast, max, max_f32, multiversion};
use super::topology::Tables;

/// Values below this are flushed to exactly 0 in the scaled passes, so that no product of two of them is
/// subnormal (subnormal arithmetic costs ~100 cycles per operation on x86).
const FLUSH: f64 = 1e-150;
/// Below this a per-frame normaliser (or the complete-end weight) may have lost the mass that matters
/// to flushing or underflow: part of the sequence is redone in log space by [`log_window`].
const SMALL: f64 = 1e-100;
/// Below this a frame exponentiated in single precision is redone in double precision.
const SMALL_F32: f64 = 1e-24;

#[inline(always)]
fn flush(x: f64) -> f64 {
    if x < FLUSH { 0.0 } else { x }
}

multiversion! {
    /// Scaled forward pass over one block of frames. `logb` holds the block's log-densities (r×S).
    /// `alpha` holds the previous frame's normalised α in its first row when `has_prev`, followed by r
    /// rows that receive the block's α. `b` (r×S) receives the exponentiated, shifted emissions for the
    /// backward pass and `scales` the per-frame log normalisers ln c_t + o_t. `work` needs S values.
    /// Returns Σ scales, or the row at which the scaled representation gives up.
    ///
    /// Error bound: emissions are exponentiated in single precision (relative error ~1e-7 per frame's
    /// normaliser, ~1e-8 relative on a long sequence's log-likelihood) and terms more than 87 nats below a
    /// frame's best state are dropped (≤ 1.6e-38 of the mass, ≤ 1.6e-14 of it once c > 1e-24); forward
    /// masses below `FLUSH` are dropped (≤ S·1e-150). A frame whose normaliser falls below 1e-24 is redone
    /// in double precision around its best reachable state.
    pub(crate) fn forward_block(
        tab: &Tables,
        logb: &[f32],
        alpha: &mut [f64],
        has_prev: bool,
        b: &mut [f32],
        scales: &mut [f64],
        work: &mut [f64],
    ) -> Result<f64, usize> {
        let s_n = tab.s;
        let rows = logb.len() / s_n;
        // Phase 1, independent of the recursion: per-frame offsets and single-precision exponentials.
        for r in 0..rows {
            let row = &logb[r * s_n..(r + 1) * s_n];
            let off = max_f32(row);
            if off == f32::NEG_INFINITY {
                return Err(r);
            }
            scales[r] = off as f64;
            let brow = &mut b[r * s_n..(r + 1) * s_n];
            for s in 0..s_n {
                brow[s] = exp_f32(row[s] - off);
            }
        }
        // Phase 2: the recursion, a short chain per frame.
        let pred = &mut work[..s_n];
        let stay = &tab.stay[..s_n];
        let lead = &tab.lead_in[..s_n];
        let start = &tab.start[..s_n];
        let (m_n, n_n) = (tab.m, tab.n);
        let first = usize::from(has_prev);
        let mut total = 0.0;
        for r in 0..rows {
            let (before, rest) = alpha.split_at_mut((r + first) * s_n);
            let cur = &mut rest[..s_n];
            let brow = &mut b[r * s_n..(r + 1) * s_n];
            let mut c = if r + first == 0 {
                pred.copy_from_slice(start);
                let mut acc = 0.0;
                for s in 0..s_n {
                    cur[s] = start[s] * brow[s] as f64;
                    acc += cur[s];
                }
                acc
            } else {
                let prev = &before[(r + first - 1) * s_n..(r + first) * s_n];
                let mut entry = 0.0;
                for m in 0..m_n {
                    entry += prev[m * n_n + n_n - 1] * tab.exit[m];
                }
                predict(prev, stay, lead, start, entry, brow, pred, cur)
            };
            if !(c > SMALL_F32) {
                // The states the past can reach sit far below the frame's best one: redo the frame in
                // double precision, shifted by the best reachable joint term ln pred + log b, so that
                // c ≥ 1. Emissions of unreachable states never carry posterior mass and are stored as 0;
                // reachable ones must fit single precision for the backward pass (else: log space).
                let row = &logb[r * s_n..(r + 1) * s_n];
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
                    cur[s] = pred[s] * brow[s] as f64;
                    c += cur[s];
                }
                scales[r] = best;
                if !(c > SMALL && c.is_finite()) {
                    return Err(r);
                }
            }
            let inv = 1.0 / c;
            for v in cur.iter_mut() {
                *v = flush(*v * inv);
            }
            scales[r] += c.ln();
        }
        for sc in scales.iter() {
            total += sc;
        }
        Ok(total)
    }
}

/// pred[s] = prev[s]·a_s + prev[s−1]·(1 − a_{s−1}) + entry·π(s) and cur[s] = pred[s]·b[s]; returns
/// Σ cur. The shifted operand prev[s−1] is assembled in registers from aligned 4-lane loads (carrying
/// the last lane over): a misaligned load of the row the previous frame has just stored would stall on
/// store forwarding every vector.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn predict(
    prev: &[f64],
    stay: &[f64],
    lead: &[f64],
    start: &[f64],
    entry: f64,
    b: &[f32],
    pred: &mut [f64],
    cur: &mut [f64],
) -> f64 {
    let n = pred.len();
    let (prev, stay, lead, start) = (&prev[..n], &stay[..n], &lead[..n], &start[..n]);
    let (b, cur) = (&b[..n], &mut cur[..n]);
    let mut carry = 0.0;
    let mut acc = [0.0f64; 4];
    let whole = n / 4 * 4;
    for c in (0..whole).step_by(4) {
        let v = [prev[c], prev[c + 1], prev[c + 2], prev[c + 3]];
        let sh = [carry, v[0], v[1], v[2]];
        carry = v[3];
        for l in 0..4 {
            let p = v[l].mul_add(
                stay[c + l],
                sh[l].mul_add(lead[c + l], entry * start[c + l]),
            );
            pred[c + l] = p;
            let x = p * b[c + l] as f64;
            cur[c + l] = x;
            acc[l] += x;
        }
    }
    let mut total = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for s in whole..n {
        let p = prev[s] * stay[s] + carry * lead[s] + entry * start[s];
        carry = prev[s];
        pred[s] = p;
        cur[s] = p * b[s] as f64;
        total += cur[s];
    }
    total
}

/// ln Σ_s α_T(s) w(s) for the complete end (None if it is too small for the scaled representation).
pub(crate) fn end_log_weight(tab: &Tables, last_alpha: &[f64]) -> Option<f64> {
    if !tab.complete {
        return Some(0.0);
    }
    let (m_n, n_n) = (tab.m, tab.n);
    let z: f64 = (0..m_n)
        .map(|m| last_alpha[m * n_n + n_n - 1] * tab.exit[m])
        .sum();
    if z > SMALL { Some(z.ln()) } else { None }
}

// Backward state carried in `work` between frames and blocks: β_t (≤ 1, not normalised) in [0, S), two
// u buffers in [S, 3S) (u_{t+1} on β_t's scale, alternating), and the scalars k_t = 1/max β_t,
// n_t = ⟨α_t, β_t⟩ (if known), a flag for n and the u parity in [3S, 3S + 4).
const K: usize = 0;
const N: usize = 1;
const N_KNOWN: usize = 2;
const FLIP: usize = 3;

/// Starts the backward pass at the last frame: β_T = terminal weights.
pub(crate) fn backward_start(tab: &Tables, work: &mut [f64]) {
    let s_n = tab.s;
    work[..s_n].copy_from_slice(&tab.end_w[..s_n]);
    let mx = max(&work[..s_n]);
    let sc = &mut work[3 * s_n..3 * s_n + 4];
    sc[K] = if mx > 0.0 { 1.0 / mx } else { 1.0 };
    sc[N_KNOWN] = 0.0;
    sc[FLIP] = 0.0;
}

/// Continues the backward pass below a log-space window: `work` holds β_{t0} (max 1, from
/// [`log_window`]) and `b_t0` is the stored emission row of frame t0; sets up β_{t0−1}.
pub(crate) fn backward_resume(tab: &Tables, b_t0: &[f32], work: &mut [f64]) {
    let s_n = tab.s;
    let (beta, rest) = work.split_at_mut(s_n);
    let (ua, rest) = rest.split_at_mut(s_n);
    let (ub, sc) = rest.split_at_mut(s_n);
    // backward_block's first frame will read u_prev = ua (FLIP = 0).
    let mut e = 0.0;
    for s in 0..s_n {
        ua[s] = flush(b_t0[s] as f64 * beta[s]);
        e += tab.start[s] * ua[s];
    }
    let _ = ub;
    sc[K] = descend(tab, ua, e, beta);
    sc[N_KNOWN] = 0.0;
    sc[FLIP] = 0.0;
}

/// β ← A u (u = b_t ⊙ β_t·k_t, e = Σ π u): the move right within branches and the exit of last states
/// into s_s; returns the new k = 1/max β (β ≤ 1 because u ≤ 1).
#[inline(always)]
fn descend(tab: &Tables, u: &[f64], e: f64, beta: &mut [f64]) -> f64 {
    let s_n = tab.s;
    let (m_n, n_n) = (tab.m, tab.n);
    retreat(
        u,
        &tab.stay[..s_n],
        &tab.lead_in[1..s_n + 1],
        &mut beta[..s_n],
    );
    for m in 0..m_n {
        beta[m * n_n + n_n - 1] += tab.exit[m] * e;
    }
    let mx = max(&beta[..s_n]);
    if mx > 0.0 { 1.0 / mx } else { 1.0 }
}

multiversion! {
    /// Backward pass over the block of frames `t0..t0+r`, last frame first, after [`backward_start`],
    /// [`backward_resume`] or the block after it. `b` and `alpha` are the block's rows of the stored
    /// emissions and forward variables; `gamma` (r×S) receives the posteriors. Adds Σ γ_t(s) to `occ`,
    /// Σ ξ_t(s→s) to `self_count` and γ_T to `last` (for frames t + 1 < `t_len` and t + 1 = `t_len`).
    /// `work` carries the backward state between blocks (3·S + 4 values). Errors with the frame where the
    /// posterior normaliser gets too small for the scaled representation.
    ///
    /// Per frame this is two passes over the states: posteriors, counts and the next u in one, β_{t−1}
    /// (with its maximum) and ⟨α_{t−1}, β_{t−1}⟩ in the other; β's normalisation is applied lazily (γ is
    /// scale-free, u absorbs k).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward_block(
        tab: &Tables,
        b: &[f32],
        alpha: &[f64],
        gamma: &mut [f64],
        t0: usize,
        t_len: usize,
        work: &mut [f64],
        occ: &mut [f64],
        self_count: &mut [f64],
        last: &mut [f64],
    ) -> Result<(), usize> {
        let s_n = tab.s;
        let rows = alpha.len() / s_n;
        let (beta, rest) = work[..3 * s_n + 4].split_at_mut(s_n);
        let (ua, rest) = rest.split_at_mut(s_n);
        let (ub, sc) = rest.split_at_mut(s_n);
        let (occ, self_count, last) = (&mut occ[..s_n], &mut self_count[..s_n], &mut last[..s_n]);
        let stay = &tab.stay[..s_n];
        let start = &tab.start[..s_n];
        let (mut k, mut n, mut n_known, mut flip) = (sc[K], sc[N], sc[N_KNOWN] != 0.0, sc[FLIP] != 0.0);
        for r in (0..rows).rev() {
            let t = t0 + r;
            let a = &alpha[r * s_n..(r + 1) * s_n];
            if !n_known {
                n = dot(a, beta);
            }
            if !(n * k > SMALL && n.is_finite()) {
                return Err(t);
            }
            let inv = 1.0 / n;
            let (u_prev, u_new) = if flip { (&mut *ub, &mut *ua) } else { (&mut *ua, &mut *ub) };
            let g = &mut gamma[r * s_n..(r + 1) * s_n];
            let bt = &b[r * s_n..(r + 1) * s_n];
            let mut e = 0.0;
            if t + 1 < t_len {
                for s in 0..s_n {
                    let v = a[s] * beta[s] * inv;
                    self_count[s] = (a[s] * stay[s]).mul_add(u_prev[s] * inv, self_count[s]);
                    g[s] = v;
                    occ[s] += v;
                    let un = flush(bt[s] as f64 * beta[s] * k);
                    u_new[s] = un;
                    e = start[s].mul_add(un, e);
                }
            } else {
                for s in 0..s_n {
                    let v = a[s] * beta[s] * inv;
                    g[s] = v;
                    occ[s] += v;
                    last[s] += v;
                    let un = flush(bt[s] as f64 * beta[s] * k);
                    u_new[s] = un;
                    e += start[s] * un;
                }
            }
            if t > 0 {
                k = descend(tab, u_new, e, beta);
                flip = !flip;
                if r > 0 {
                    n = dot(&alpha[(r - 1) * s_n..r * s_n], beta);
                    n_known = true;
                } else {
                    n_known = false;
                }
            }
        }
        sc[K] = k;
        sc[N] = n;
        sc[N_KNOWN] = if n_known { 1.0 } else { 0.0 };
        sc[FLIP] = if flip { 1.0 } else { 0.0 };
        Ok(())
    }
}

/// beta[s] = u[s]·a_s + u[s+1]·(1 − a_s) (0 past the end), with the shifted operand assembled in
/// registers from aligned loads (see [`predict`]). `lead_next[s]` = lead_in[s+1].
#[inline(always)]
fn retreat(u: &[f64], stay: &[f64], lead_next: &[f64], beta: &mut [f64]) {
    let n = beta.len();
    let (u, stay, lead_next) = (&u[..n], &stay[..n], &lead_next[..n]);
    let whole = n / 4 * 4;
    let mut carry = 0.0;
    for s in (whole..n).rev() {
        beta[s] = u[s] * stay[s] + carry * lead_next[s];
        carry = u[s];
    }
    for c in (0..whole).step_by(4).rev() {
        let v = [u[c], u[c + 1], u[c + 2], u[c + 3]];
        let sh = [v[1], v[2], v[3], carry];
        carry = v[0];
        for l in 0..4 {
            beta[c + l] = v[l].mul_add(stay[c + l], sh[l] * lead_next[c + l]);
        }
    }
}

multiversion! {
    /// Viterbi recursion over one block of frames starting at frame `t0` (the first block initialises
    /// from π). `work` carries δ between blocks (3·S values); `bp` (r×S) and `entry_from` (r) receive the
    /// block's back-pointers. Returns the sum of the per-frame renormalisation offsets, or the frame at
    /// which every path has probability 0.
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
    /// Forward–backward in log space over a window of frames t0..T: the fallback for sequences where the
    /// scaled passes lose the mass that matters (typically a complete end costing hundreds of nats
    /// because the recording stops in the middle of a pattern, which no per-frame scaling can represent).
    /// All buffers are indexed from the window's first frame.
    ///
    /// With `from_start` (t0 = 0) the window starts from the start distribution. Otherwise the first row
    /// of `la` must hold the scaled forward's normalised α_{t0}, and the identity
    /// P(F) ∝ Σ_s α_{t0}(s) β_{t0}(s) validates it: if that sum is below `SMALL` with β_{t0} normalised to
    /// max 1, the states the end needs were flushed from α_{t0}, and `Ok(None)` asks for a larger window.
    ///
    /// `logb` holds the window's log-densities (its first row is not read unless `from_start`). Rows of
    /// log α are renormalised to max 0 per frame and posteriors are normalised per frame, so nothing
    /// grows with T. `la` receives γ when `with_stats`; `work` needs 6·S values and returns β_{t0}
    /// (max 1) in its first S. Counts are added for the window's frames when `with_stats`. Returns
    /// ln P(F | Λ) when `from_start`, else ln P(F | Λ) − Σ_{t ≤ t0} scale_t (what the window adds to the
    /// scaled forward up to t0); or the window row at which the probability becomes 0.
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
        let ln_end: Vec<f64> = tab.end_w.iter().map(|w| w.ln()).collect();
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

    /// Scaled passes in blocks of `block` frames; returns (log-likelihood, γ, counts, α, b, scales).
    #[allow(clippy::type_complexity)]
    fn scaled(
        tab: &Tables,
        logb: &[f32],
        block: usize,
    ) -> (f64, Vec<f64>, [Vec<f64>; 3], Vec<f64>, Vec<f32>, Vec<f64>) {
        let s = tab.s;
        let t = logb.len() / s;
        let mut alpha = vec![0.0; t * s];
        let mut b = vec![0.0f32; t * s];
        let mut scales = vec![0.0; t];
        let mut work = vec![0.0; 6 * s + 4];
        let mut ll = 0.0;
        for t0 in (0..t).step_by(block) {
            let t1 = (t0 + block).min(t);
            let a = &mut alpha[t0.saturating_sub(1) * s..t1 * s];
            let (bb, sc) = (&mut b[t0 * s..t1 * s], &mut scales[t0..t1]);
            ll += forward_block(tab, &logb[t0 * s..t1 * s], a, t0 > 0, bb, sc, &mut work).unwrap();
        }
        ll += end_log_weight(tab, &alpha[(t - 1) * s..]).unwrap();
        let mut gamma = vec![0.0; t * s];
        let mut c = [vec![0.0; s], vec![0.0; s], vec![0.0; s]];
        backward_start(tab, &mut work);
        let mut t1 = t;
        while t1 > 0 {
            let t0 = t1.saturating_sub(block);
            let [o, sc, l] = &mut c;
            let (bb, a, g) = (
                &b[t0 * s..t1 * s],
                &alpha[t0 * s..t1 * s],
                &mut gamma[t0 * s..t1 * s],
            );
            backward_block(tab, bb, a, g, t0, t, &mut work, o, sc, l).unwrap();
            t1 = t0;
        }
        (ll, gamma, c, alpha, b, scales)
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
            let mut work = vec![0.0; 6 * s + 4];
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
            la[..s].copy_from_slice(&alpha[t0 * s..(t0 + 1) * s]);
            let mut c3 = [vec![0.0; s], vec![0.0; s], vec![0.0; s]];
            let [o3, s3, l3] = &mut c3;
            let tail = log_window(&tab, &win, &mut la, &mut work, false, true, o3, s3, l3)
                .unwrap()
                .unwrap();
            win.clear();
            backward_resume(&tab, &b[t0 * s..(t0 + 1) * s], &mut work);
            let mut g3 = vec![0.0; t0 * s];
            backward_block(
                &tab,
                &b[..t0 * s],
                &alpha[..t0 * s],
                &mut g3,
                0,
                t,
                &mut work,
                o3,
                s3,
                l3,
            )
            .unwrap();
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
