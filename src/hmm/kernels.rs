//! Hot numeric loops of the HMM engine, written so that the compiler vectorises them, and compiled three
//! times: for the baseline x86-64 target, for AVX2+FMA and for AVX-512F (+AVX2+FMA), chosen at run time
//! ([`multiversion!`]); all lane-wise, so every version gives the same results. They use
//! `mul_add`, a single FMA instruction in the AVX2 build (the baseline build calls libm's `fma`: slower,
//! same results).
//!
//! - [`max`], [`max_f32`]: reductions with independent partial accumulators (strict IEEE order
//!   forbids the compiler from vectorising a plain running sum).
//! - [`exp_fast`]: a branch-free exponential (Cody–Waite reduction, degree-11 Taylor polynomial, relative
//!   error < 1e-14 on [−708, 709], exactly 0 below −708) that vectorises, unlike `f64::exp`;
//!   [`exp_f32`], its single-precision sibling (relative error ~1e-7, 0 below −87).
//! - [`gaussian_log_density`]: diagonal-Gaussian log-densities of every frame under every state, f32
//!   arithmetic on centred data (relative error ~1e-7 per term, see `gaussian.rs`).

/// Defines a function whose body is compiled for the baseline target, for AVX2+FMA and for AVX-512F;
/// the fastest version the CPU supports (and `HEADGESTURE_SIMD` allows, see [`super::simd`]) is
/// picked at run time. Arguments must be plain (non-generic) types.
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn inner($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                fn avx512($($arg: $ty),*) $(-> $ret)? {
                    inner($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    inner($($arg),*)
                }
                if $crate::hmm::simd::avx512() {
                    // SAFETY: as below, for AVX-512F.
                    return unsafe { avx512($($arg),*) };
                }
                if $crate::hmm::simd::avx2_fma() {
                    // SAFETY: `avx2` only differs from `inner` by the target features it is compiled
                    // with, and the CPU was just checked to support them.
                    return unsafe { avx2($($arg),*) };
                }
            }
            inner($($arg),*)
        }
    };
}
pub(crate) use multiversion;

const LANES: usize = 8;

/// max v in single precision (−∞ for an empty slice; NaN-free input assumed).
#[inline(always)]
pub(crate) fn max_f32(v: &[f32]) -> f32 {
    const L: usize = 8;
    let mut acc = [f32::NEG_INFINITY; L];
    let chunks = v.chunks_exact(L);
    let rem = chunks.remainder();
    for c in chunks {
        for l in 0..L {
            acc[l] = if c[l] > acc[l] { c[l] } else { acc[l] };
        }
    }
    let mut m = f32::NEG_INFINITY;
    for &r in rem.iter().chain(acc.iter()) {
        if r > m {
            m = r;
        }
    }
    m
}

/// max v (−∞ for an empty slice; NaN-free input assumed).
#[inline(always)]
pub(crate) fn max(v: &[f64]) -> f64 {
    let mut acc = [f64::NEG_INFINITY; LANES];
    let chunks = v.chunks_exact(LANES);
    let rem = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            acc[l] = if c[l] > acc[l] { c[l] } else { acc[l] };
        }
    }
    let mut m = f64::NEG_INFINITY;
    for &r in rem.iter().chain(acc.iter()) {
        if r > m {
            m = r;
        }
    }
    m
}

/// e^x, vectorisable; exactly 0 for x < −708 (and for −∞), saturates at e^709.
#[inline(always)]
pub(crate) fn exp_fast(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 · 2^52: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let underflow = x < -708.0;
    let xc = if underflow {
        -708.0
    } else if x > 709.0 {
        709.0
    } else {
        x
    };
    let t = xc.mul_add(LOG2E, MAGIC);
    let k = t - MAGIC;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // Taylor polynomial of e^r, |r| <= ln2/2, degree 11 (Horner).
    let mut p: f64 = 1.0 / 39_916_800.0;
    p = p.mul_add(r, 1.0 / 3_628_800.0);
    p = p.mul_add(r, 1.0 / 362_880.0);
    p = p.mul_add(r, 1.0 / 40_320.0);
    p = p.mul_add(r, 1.0 / 5_040.0);
    p = p.mul_add(r, 1.0 / 720.0);
    p = p.mul_add(r, 1.0 / 120.0);
    p = p.mul_add(r, 1.0 / 24.0);
    p = p.mul_add(r, 1.0 / 6.0);
    p = p.mul_add(r, 0.5);
    p = p.mul_add(r, 1.0);
    p = p.mul_add(r, 1.0);
    let ki = (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let scale = f64::from_bits((ki.wrapping_add(1023) << 52) as u64);
    if underflow { 0.0 } else { p * scale }
}

/// e^x in single precision, vectorisable (Cody–Waite reduction and the Cephes `expf` polynomial,
/// relative error ~1e-7); exactly 0 below −87 (where f32 would turn subnormal) and for −∞.
#[inline(always)]
pub(crate) fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 · 2^23: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let underflow = x < -87.0;
    let xc = if underflow {
        -87.0
    } else if x > 88.0 {
        88.0
    } else {
        x
    };
    let t = xc.mul_add(LOG2E, MAGIC);
    let k = t - MAGIC;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    let mut p: f32 = 1.987_569_1e-4;
    p = p.mul_add(r, 1.398_199_9e-3);
    p = p.mul_add(r, 8.333_452e-3);
    p = p.mul_add(r, 4.166_579_6e-2);
    p = p.mul_add(r, 1.666_666_5e-1);
    p = p.mul_add(r, 0.5);
    let e = p.mul_add(r * r, r) + 1.0;
    let ki = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    let scale = f32::from_bits((ki.wrapping_add(127) << 23) as u32);
    if underflow { 0.0 } else { e * scale }
}

/// Padded state count used by the f32 Gaussian kernel (a multiple of the SIMD block: one AVX-512 or
/// two AVX2 vectors).
pub(crate) const BLOCK: usize = 16;

pub(crate) fn padded(s: usize) -> usize {
    s.div_ceil(BLOCK) * BLOCK
}

multiversion! {
    /// `out[t*S + s] = cst[s] + Σ_d (x[t*D + d] − mu[d*SP + s])² · w[d*SP + s]` for every frame t and state
    /// s < S, where SP = `padded(S)` is the row length of `mu` and `w` (w = −1/(2σ²)); single precision.
    /// The sum over d runs first, from 0, then `cst` is added (the same rounding for every D).
    pub(crate) fn gaussian_log_density(
        x: &[f32],
        dim: usize,
        mu: &[f32],
        w: &[f32],
        cst: &[f32],
        out: &mut [f32],
    ) {
        let s_n = cst.len();
        let sp = padded(s_n);
        let mut cp = vec![0.0f32; sp];
        cp[..s_n].copy_from_slice(cst);
        let (mu, w) = (&mu[..dim * sp], &w[..dim * sp]);
        // The feature dimensions of the paper's models as constants (unrolled sums), any other at
        // run time.
        match dim {
            1 => density_rows::<1>(x, dim, mu, w, &cp, s_n, out),
            2 => density_rows::<2>(x, dim, mu, w, &cp, s_n, out),
            3 => density_rows::<3>(x, dim, mu, w, &cp, s_n, out),
            6 => density_rows::<6>(x, dim, mu, w, &cp, s_n, out),
            _ => density_rows::<0>(x, dim, mu, w, &cp, s_n, out),
        }
    }
}

/// The rows of [`gaussian_log_density`] for D = `D` (or `dim` when `D` is 0); `cp` is `cst` padded
/// to SP.
#[inline(always)]
fn density_rows<const D: usize>(
    x: &[f32],
    dim: usize,
    mu: &[f32],
    w: &[f32],
    cp: &[f32],
    s_n: usize,
    out: &mut [f32],
) {
    let dim = if D == 0 { dim } else { D };
    let sp = cp.len();
    let t_len = x.len() / dim;
    for t in 0..t_len {
        let xt = &x[t * dim..(t + 1) * dim];
        let o = &mut out[t * s_n..(t + 1) * s_n];
        for b in 0..sp / BLOCK {
            let mut v = [0.0f32; BLOCK];
            for (d, &xd) in xt.iter().enumerate() {
                let off = d * sp + b * BLOCK;
                let m = &mu[off..off + BLOCK];
                let ww = &w[off..off + BLOCK];
                for l in 0..BLOCK {
                    let z = xd - m[l];
                    v[l] = (z * z).mul_add(ww[l], v[l]);
                }
            }
            let c = &cp[b * BLOCK..(b + 1) * BLOCK];
            for l in 0..BLOCK {
                v[l] += c[l];
            }
            let n = (s_n - b * BLOCK).min(BLOCK);
            if n == BLOCK {
                o[b * BLOCK..(b + 1) * BLOCK].copy_from_slice(&v);
            } else {
                for l in 0..n {
                    o[b * BLOCK + l] = v[l];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_fast_matches_std() {
        let mut worst = 0.0f64;
        let mut x: f64 = -708.0;
        while x < 709.0 {
            let e = x.exp();
            let rel = ((exp_fast(x) - e) / e).abs();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 1e-14, "worst relative error {worst}");
        assert_eq!(exp_fast(-708.5), 0.0);
        assert_eq!(exp_fast(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp_fast(0.0), 1.0);
    }

    #[test]
    fn exp_f32_matches_std() {
        let mut worst = 0.0f64;
        let mut x: f32 = -87.0;
        while x < 0.5 {
            let e = (x as f64).exp();
            worst = worst.max(((exp_f32(x) as f64 - e) / e).abs());
            x += 0.00731;
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(exp_f32(-87.5), 0.0);
        assert_eq!(exp_f32(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn reductions() {
        let v: Vec<f64> = (0..37).map(|i| (i as f64 * 0.7).sin()).collect();
        assert_eq!(max(&v), v.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        let w: Vec<f32> = v.iter().map(|&x| x as f32).collect();
        assert_eq!(
            max_f32(&w),
            w.iter().cloned().fold(f32::NEG_INFINITY, f32::max)
        );
    }

    #[test]
    fn gaussian_kernel_matches_scalar() {
        let (s_n, dim, t_len) = (11, 3, 5);
        let sp = padded(s_n);
        let mut mu = vec![0.0f32; dim * sp];
        let mut w = vec![0.0f32; dim * sp];
        for d in 0..dim {
            for s in 0..s_n {
                mu[d * sp + s] = (s as f32 - 4.0) * 0.3 + d as f32;
                w[d * sp + s] = -0.5 / (0.5 + s as f32 * 0.1);
            }
        }
        let cst: Vec<f32> = (0..s_n).map(|s| -(s as f32)).collect();
        let x: Vec<f32> = (0..t_len * dim).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut out = vec![0.0f32; t_len * s_n];
        gaussian_log_density(&x, dim, &mu, &w, &cst, &mut out);
        for t in 0..t_len {
            for s in 0..s_n {
                let mut e = cst[s] as f64;
                for d in 0..dim {
                    let z = (x[t * dim + d] - mu[d * sp + s]) as f64;
                    e += z * z * w[d * sp + s] as f64;
                }
                assert!((out[t * s_n + s] as f64 - e).abs() < 1e-5);
            }
        }
    }
}
