//! Four-lane f64 vectors for the lattice recursions ([`super::lattice`]): one generic kernel, two
//! backends. [`Avx2`] wraps `__m256d` (x86-64 with AVX2 and FMA, detected at run time, never assumed at
//! compile time); [`Portable`] is plain `[f64; 4]` arithmetic for every other CPU. Both compute the same
//! IEEE operations lane by lane (`fma` is a fused multiply–add in both), so the two paths give identical
//! results.
//!
//! The shifts (`shift_in`, `shift_out`) build the operand "state s − 1" / "state s + 1" of the
//! left-to-right recursions in registers from two aligned loads; a load at an offset of one lane from a
//! row the previous frame has just stored would stall on store forwarding.

/// Values below this are flushed to exactly 0 in the scaled passes, so that no product of two of them is
/// subnormal (subnormal arithmetic costs ~100 cycles per operation on x86).
pub(crate) const FLUSH: f64 = 1e-150;

/// Lanes per vector.
pub(crate) const W: usize = 4;

/// A vector of four f64 lanes. Loads and stores read or write `W` values at the start of the slice.
pub(crate) trait F64x4: Copy {
    fn zero() -> Self;
    fn splat(x: f64) -> Self;
    fn load(s: &[f64]) -> Self;
    /// Four f32 values, widened.
    fn load_f32(s: &[f32]) -> Self;
    fn store(self, s: &mut [f64]);
    fn add(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// self · a + b, fused.
    fn fma(self, a: Self, b: Self) -> Self;
    fn max(self, o: Self) -> Self;
    /// 0 where a lane is below [`FLUSH`].
    fn flush(self) -> Self;
    /// [prev₃, v₀, v₁, v₂].
    fn shift_in(self, prev: Self) -> Self;
    /// [v₁, v₂, v₃, next₀].
    fn shift_out(self, next: Self) -> Self;
    /// (v₀ + v₁) + (v₂ + v₃).
    fn sum(self) -> f64;
    fn hmax(self) -> f64;
}

/// Plain-array backend.
#[derive(Clone, Copy)]
pub(crate) struct Portable([f64; W]);

impl F64x4 for Portable {
    #[inline(always)]
    fn zero() -> Self {
        Self([0.0; W])
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; W])
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        Self([s[0], s[1], s[2], s[3]])
    }
    #[inline(always)]
    fn load_f32(s: &[f32]) -> Self {
        Self([s[0] as f64, s[1] as f64, s[2] as f64, s[3] as f64])
    }
    #[inline(always)]
    fn store(self, s: &mut [f64]) {
        s[..W].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l] + o.0[l]))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l] * o.0[l]))
    }
    #[inline(always)]
    fn fma(self, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l].mul_add(a.0[l], b.0[l])))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Self(std::array::from_fn(|l| {
            if o.0[l] > self.0[l] {
                o.0[l]
            } else {
                self.0[l]
            }
        }))
    }
    #[inline(always)]
    fn flush(self) -> Self {
        Self(std::array::from_fn(|l| {
            if self.0[l] < FLUSH { 0.0 } else { self.0[l] }
        }))
    }
    #[inline(always)]
    fn shift_in(self, prev: Self) -> Self {
        let v = self.0;
        Self([prev.0[3], v[0], v[1], v[2]])
    }
    #[inline(always)]
    fn shift_out(self, next: Self) -> Self {
        let v = self.0;
        Self([v[1], v[2], v[3], next.0[0]])
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        (self.0[0] + self.0[1]) + (self.0[2] + self.0[3])
    }
    #[inline(always)]
    fn hmax(self) -> f64 {
        let a = if self.0[1] > self.0[0] {
            self.0[1]
        } else {
            self.0[0]
        };
        let b = if self.0[3] > self.0[2] {
            self.0[3]
        } else {
            self.0[2]
        };
        if b > a { b } else { a }
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{F64x4, FLUSH, W};
    use std::arch::x86_64::*;

    /// AVX2 + FMA backend. Only ever used inside functions compiled with
    /// `#[target_feature(enable = "avx2,fma")]` that are called after run-time detection, so the
    /// intrinsics below are inlined into code for which the CPU has the features.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx2(__m256d);

    impl F64x4 for Avx2 {
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY (all methods): the callers run only on CPUs with AVX2 and FMA (see the type docs);
            // loads and stores go through slices indexed `[..W]`, so they are in bounds.
            unsafe { Self(_mm256_setzero_pd()) }
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Self(_mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(s: &[f64]) -> Self {
            let s = &s[..W];
            unsafe { Self(_mm256_loadu_pd(s.as_ptr())) }
        }
        #[inline(always)]
        fn load_f32(s: &[f32]) -> Self {
            let s = &s[..W];
            unsafe { Self(_mm256_cvtps_pd(_mm_loadu_ps(s.as_ptr()))) }
        }
        #[inline(always)]
        fn store(self, s: &mut [f64]) {
            let s = &mut s[..W];
            unsafe { _mm256_storeu_pd(s.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { Self(_mm256_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { Self(_mm256_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn fma(self, a: Self, b: Self) -> Self {
            unsafe { Self(_mm256_fmadd_pd(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // Lane-wise `if o > self { o } else { self }` (maxpd returns its second operand unless the
            // first is greater).
            unsafe { Self(_mm256_max_pd(o.0, self.0)) }
        }
        #[inline(always)]
        fn flush(self) -> Self {
            unsafe {
                let keep = _mm256_cmp_pd::<_CMP_NLT_UQ>(self.0, _mm256_set1_pd(FLUSH));
                Self(_mm256_and_pd(keep, self.0))
            }
        }
        #[inline(always)]
        fn shift_in(self, prev: Self) -> Self {
            unsafe {
                // [v3, v0, v1, v2] and [p3, p0, p1, p2]; take lane 0 from the latter.
                let v = _mm256_permute4x64_pd::<0b10_01_00_11>(self.0);
                let p = _mm256_permute4x64_pd::<0b10_01_00_11>(prev.0);
                Self(_mm256_blend_pd::<0b0001>(v, p))
            }
        }
        #[inline(always)]
        fn shift_out(self, next: Self) -> Self {
            unsafe {
                // [v1, v2, v3, v0] and [n1, n2, n3, n0]; take lane 3 from the latter.
                let v = _mm256_permute4x64_pd::<0b00_11_10_01>(self.0);
                let n = _mm256_permute4x64_pd::<0b00_11_10_01>(next.0);
                Self(_mm256_blend_pd::<0b1000>(v, n))
            }
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            let mut a = [0.0; W];
            self.store(&mut a);
            (a[0] + a[1]) + (a[2] + a[3])
        }
        #[inline(always)]
        fn hmax(self) -> f64 {
            let mut a = [0.0; W];
            self.store(&mut a);
            Portable(a).hmax()
        }
    }

    use super::Portable;
}

/// Tests set this to run the lattice kernels on the portable backend on any CPU.
#[cfg(test)]
pub(crate) static FORCE_PORTABLE: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// True if the AVX2 + FMA backend can run on this CPU.
#[inline]
pub(crate) fn avx2_fma() -> bool {
    #[cfg(test)]
    if FORCE_PORTABLE.load(std::sync::atomic::Ordering::Relaxed) {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation of a backend on fixed inputs, as arrays.
    fn ops<V: F64x4>() -> Vec<[f64; W]> {
        let a = V::load(&[1.5, -2.0, 3e-151, 4.0]);
        let b = V::load_f32(&[0.5, 2.0, -1.0, 8.0]);
        let c = V::splat(0.25);
        let out = |v: V| {
            let mut x = [0.0; W];
            v.store(&mut x);
            x
        };
        vec![
            out(a.add(b)),
            out(a.mul(b)),
            out(a.fma(b, c)),
            out(a.max(b)),
            out(a.flush()),
            out(a.shift_in(b)),
            out(a.shift_out(b)),
            out(V::zero()),
            [a.sum(), a.hmax(), b.sum(), b.hmax()],
        ]
    }

    #[test]
    fn portable_backend_is_lane_arithmetic() {
        let r = ops::<Portable>();
        assert_eq!(r[0], [2.0, 0.0, -1.0 + 3e-151, 12.0]);
        assert_eq!(r[3], [1.5, 2.0, 3e-151, 8.0]);
        assert_eq!(r[4], [1.5, 0.0, 0.0, 4.0]);
        assert_eq!(r[5], [8.0, 1.5, -2.0, 3e-151]);
        assert_eq!(r[6], [-2.0, 3e-151, 4.0, 0.5]);
        assert_eq!(r[8][1], 4.0);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_backend_matches_portable() {
        if !avx2_fma() {
            eprintln!("skipped: this CPU has no AVX2+FMA");
            return;
        }
        #[target_feature(enable = "avx2,fma")]
        fn run() -> Vec<[f64; W]> {
            ops::<Avx2>()
        }
        // SAFETY: the CPU supports AVX2 and FMA (checked above).
        let got = unsafe { run() };
        let want = ops::<Portable>();
        for (g, w) in got.iter().zip(&want) {
            for (x, y) in g.iter().zip(w) {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        }
    }
}
