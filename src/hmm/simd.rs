//! f64 vectors for the lattice recursions ([`super::lattice`]): one generic kernel, run at one width,
//! eight lanes, on every CPU. [`Avx512`] wraps `__m512d` (x86-64 with AVX-512F), [`Pair`]`<`[`Avx2`]`>`
//! two `__m256d` (AVX2 and FMA), both detected at run time, never assumed at compile time;
//! `Portable<8>` is plain `[f64; 8]` arithmetic for every other CPU. Every backend computes the same
//! IEEE operations lane by lane (`fma` is a fused multiply–add in all), and reductions combine lanes
//! in the same pairwise order, so the three give identical results, bit for bit: a model trained on a
//! laptop with AVX2 is the model a server with AVX-512 trains from the same data and seed. (Outside
//! these kernels, the pitch tracker and the features call libm's `exp` and `ln`, which glibc builds
//! separately for FMA and non-FMA CPUs; those round differently, so a CPU without FMA can still
//! differ in the last bits.)
//!
//! `HEADGESTURE_SIMD=avx2` or `=portable` caps the backend (and that of the emission kernels,
//! [`super::kernels`]) below what the CPU offers, to time the slower paths on a fast machine; any other
//! value, or none, takes the best the CPU has. The results do not change, only the speed.
//!
//! The shifts (`shift_in`, `shift_out`) build the operand "state s − 1" / "state s + 1" of the
//! left-to-right recursions in registers from two aligned loads; a load at an offset of one lane from a
//! row the previous frame has just stored would stall on store forwarding.

/// Values below this are flushed to exactly 0 in the scaled passes, so that no product of two of them is
/// subnormal (subnormal arithmetic costs ~100 cycles per operation on x86).
pub(crate) const FLUSH: f64 = 1e-150;

/// A vector of `W` f64 lanes (a divisor of the row padding, 8). Loads and stores read or write `W`
/// values at the start of the slice.
pub(crate) trait F64v: Copy {
    /// Lanes per vector.
    const W: usize;
    fn zero() -> Self;
    fn splat(x: f64) -> Self;
    fn load(s: &[f64]) -> Self;
    /// W f32 values, widened.
    fn load_f32(s: &[f32]) -> Self;
    fn store(self, s: &mut [f64]);
    fn add(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// self · a + b, fused.
    fn fma(self, a: Self, b: Self) -> Self;
    fn max(self, o: Self) -> Self;
    /// 0 where a lane is below [`FLUSH`].
    fn flush(self) -> Self;
    /// [prev_{W−1}, v₀, …, v_{W−2}].
    fn shift_in(self, prev: Self) -> Self;
    /// [v₁, …, v_{W−1}, next₀].
    fn shift_out(self, next: Self) -> Self;
    /// Pairwise: (v₀ + v₁) + (v₂ + v₃) for four lanes, and so on.
    fn sum(self) -> f64;
    fn hmax(self) -> f64;
}

/// Pairwise sum of L lanes (L a power of two).
#[inline(always)]
fn pairwise_sum<const L: usize>(mut a: [f64; L]) -> f64 {
    let mut w = L;
    while w > 1 {
        for i in 0..w / 2 {
            a[i] = a[2 * i] + a[2 * i + 1];
        }
        w /= 2;
    }
    a[0]
}

/// Pairwise maximum of L lanes (L a power of two; `if b > a { b } else { a }` at each step).
#[inline(always)]
fn pairwise_max<const L: usize>(mut a: [f64; L]) -> f64 {
    let mut w = L;
    while w > 1 {
        for i in 0..w / 2 {
            let (x, y) = (a[2 * i], a[2 * i + 1]);
            a[i] = if y > x { y } else { x };
        }
        w /= 2;
    }
    a[0]
}

/// Plain-array backend of L lanes (4 or 8).
#[derive(Clone, Copy)]
pub(crate) struct Portable<const L: usize>([f64; L]);

impl<const L: usize> F64v for Portable<L> {
    const W: usize = L;
    #[inline(always)]
    fn zero() -> Self {
        Self([0.0; L])
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; L])
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        Self(std::array::from_fn(|l| s[l]))
    }
    #[inline(always)]
    fn load_f32(s: &[f32]) -> Self {
        Self(std::array::from_fn(|l| s[l] as f64))
    }
    #[inline(always)]
    fn store(self, s: &mut [f64]) {
        s[..L].copy_from_slice(&self.0);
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
        Self(std::array::from_fn(|l| {
            if l == 0 { prev.0[L - 1] } else { self.0[l - 1] }
        }))
    }
    #[inline(always)]
    fn shift_out(self, next: Self) -> Self {
        Self(std::array::from_fn(|l| {
            if l + 1 == L { next.0[0] } else { self.0[l + 1] }
        }))
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        pairwise_sum(self.0)
    }
    #[inline(always)]
    fn hmax(self) -> f64 {
        pairwise_max(self.0)
    }
}

/// Two vectors of W lanes as one of 2W: lanes 0..W in the first, W..2W in the second. Every
/// operation is the lane-wise one, the shifts carry the lane that crosses the halves, and the
/// reductions combine the halves last, which is the pairwise order of 2W lanes. So `Pair<Avx2>`
/// computes bit for bit what [`Avx512`] and `Portable<8>` compute: the lattice kernels run at one
/// width, eight lanes, on every CPU, and a model does not depend on the vector unit that trained it.
#[derive(Clone, Copy)]
pub(crate) struct Pair<V>(V, V);

impl<V: F64v> F64v for Pair<V> {
    const W: usize = 2 * V::W;
    #[inline(always)]
    fn zero() -> Self {
        Self(V::zero(), V::zero())
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self(V::splat(x), V::splat(x))
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        Self(V::load(s), V::load(&s[V::W..]))
    }
    #[inline(always)]
    fn load_f32(s: &[f32]) -> Self {
        Self(V::load_f32(s), V::load_f32(&s[V::W..]))
    }
    #[inline(always)]
    fn store(self, s: &mut [f64]) {
        self.0.store(s);
        self.1.store(&mut s[V::W..]);
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self(self.0.add(o.0), self.1.add(o.1))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Self(self.0.mul(o.0), self.1.mul(o.1))
    }
    #[inline(always)]
    fn fma(self, a: Self, b: Self) -> Self {
        Self(self.0.fma(a.0, b.0), self.1.fma(a.1, b.1))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Self(self.0.max(o.0), self.1.max(o.1))
    }
    #[inline(always)]
    fn flush(self) -> Self {
        Self(self.0.flush(), self.1.flush())
    }
    #[inline(always)]
    fn shift_in(self, prev: Self) -> Self {
        Self(self.0.shift_in(prev.1), self.1.shift_in(self.0))
    }
    #[inline(always)]
    fn shift_out(self, next: Self) -> Self {
        Self(self.0.shift_out(self.1), self.1.shift_out(next.0))
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        self.0.sum() + self.1.sum()
    }
    #[inline(always)]
    fn hmax(self) -> f64 {
        let (x, y) = (self.0.hmax(), self.1.hmax());
        if y > x { y } else { x }
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) use avx512::Avx512;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{F64v, FLUSH, pairwise_max, pairwise_sum};
    use std::arch::x86_64::*;

    const W: usize = 4;

    /// AVX2 + FMA backend. Only ever used inside functions compiled with
    /// `#[target_feature(enable = "avx2,fma")]` that are called after run-time detection, so the
    /// intrinsics below are inlined into code for which the CPU has the features.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx2(__m256d);

    impl F64v for Avx2 {
        const W: usize = W;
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
            pairwise_sum(a)
        }
        #[inline(always)]
        fn hmax(self) -> f64 {
            let mut a = [0.0; W];
            self.store(&mut a);
            pairwise_max(a)
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{F64v, FLUSH, pairwise_max, pairwise_sum};
    use std::arch::x86_64::*;

    const W: usize = 8;

    /// AVX-512F backend (eight lanes). Only ever used inside functions compiled with
    /// `#[target_feature(enable = "avx512f,avx2,fma")]` that are called after run-time detection.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx512(__m512d);

    impl F64v for Avx512 {
        const W: usize = W;
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY (all methods): the callers run only on CPUs with AVX-512F (see the type docs);
            // loads and stores go through slices indexed `[..W]`, so they are in bounds.
            unsafe { Self(_mm512_setzero_pd()) }
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Self(_mm512_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(s: &[f64]) -> Self {
            let s = &s[..W];
            unsafe { Self(_mm512_loadu_pd(s.as_ptr())) }
        }
        #[inline(always)]
        fn load_f32(s: &[f32]) -> Self {
            let s = &s[..W];
            unsafe { Self(_mm512_cvtps_pd(_mm256_loadu_ps(s.as_ptr()))) }
        }
        #[inline(always)]
        fn store(self, s: &mut [f64]) {
            let s = &mut s[..W];
            unsafe { _mm512_storeu_pd(s.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { Self(_mm512_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { Self(_mm512_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn fma(self, a: Self, b: Self) -> Self {
            unsafe { Self(_mm512_fmadd_pd(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // As maxpd: the second operand unless the first is greater.
            unsafe { Self(_mm512_max_pd(o.0, self.0)) }
        }
        #[inline(always)]
        fn flush(self) -> Self {
            unsafe {
                let keep = _mm512_cmp_pd_mask::<_CMP_NLT_UQ>(self.0, _mm512_set1_pd(FLUSH));
                Self(_mm512_maskz_mov_pd(keep, self.0))
            }
        }
        #[inline(always)]
        fn shift_in(self, prev: Self) -> Self {
            unsafe {
                // [prev | self] shifted right by seven lanes: [p7, v0, …, v6].
                let (v, p) = (_mm512_castpd_si512(self.0), _mm512_castpd_si512(prev.0));
                Self(_mm512_castsi512_pd(_mm512_alignr_epi64::<7>(v, p)))
            }
        }
        #[inline(always)]
        fn shift_out(self, next: Self) -> Self {
            unsafe {
                // [self | next] shifted right by one lane: [v1, …, v7, n0].
                let (v, n) = (_mm512_castpd_si512(self.0), _mm512_castpd_si512(next.0));
                Self(_mm512_castsi512_pd(_mm512_alignr_epi64::<1>(n, v)))
            }
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            let mut a = [0.0; W];
            self.store(&mut a);
            pairwise_sum(a)
        }
        #[inline(always)]
        fn hmax(self) -> f64 {
            let mut a = [0.0; W];
            self.store(&mut a);
            pairwise_max(a)
        }
    }
}

/// Asks the CPU to bring the cache lines of `bytes` bytes from `p` into cache (for writing when
/// `write`). `p` need not point to valid memory: a prefetch never faults and changes no result, it
/// only hides the latency of the rows the streaming passes will touch a few frames later.
#[inline(always)]
pub(crate) fn prefetch<T>(p: *const T, bytes: usize, write: bool) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_ET0, _MM_HINT_T0, _mm_prefetch};
        let p = p.cast::<i8>();
        let mut off = 0;
        while off < bytes + 63 {
            let q = p.wrapping_add(off);
            // SAFETY: a prefetch is only a hint; it never faults, whatever the address.
            unsafe {
                if write {
                    _mm_prefetch::<_MM_HINT_ET0>(q);
                } else {
                    _mm_prefetch::<_MM_HINT_T0>(q);
                }
            }
            off += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (p, bytes, write);
    }
}

#[cfg(test)]
thread_local! {
    /// Tests set this to pick the lattice kernels' backend on any CPU: 0 the best available, 1 AVX2 +
    /// FMA (if available), 2 two portable vectors of four lanes ([`Pair`]), 3 portable with eight
    /// lanes. Per thread, so that a test forcing a backend does not change the speed of other tests
    /// running at the same time.
    pub(crate) static FORCE: std::cell::Cell<u8> = const { std::cell::Cell::new(0) };
}

/// The backend this thread's test asked for ([`FORCE`]).
#[cfg(test)]
pub(crate) fn forced() -> u8 {
    FORCE.with(|f| f.get())
}

/// The best backend `HEADGESTURE_SIMD` allows: 2 any, 1 at most AVX2, 0 portable only. Read once.
fn cap() -> u8 {
    static CAP: std::sync::OnceLock<u8> = std::sync::OnceLock::new();
    *CAP.get_or_init(|| {
        let v = std::env::var("HEADGESTURE_SIMD").unwrap_or_default();
        match v.trim().to_ascii_lowercase().as_str() {
            "portable" => 0,
            "avx2" => 1,
            "" | "auto" | "avx512" => 2,
            _ => {
                eprintln!(
                    "warning: HEADGESTURE_SIMD={v:?} is none of avx512, avx2, portable; using the best the CPU has"
                );
                2
            }
        }
    })
}

/// The backend the lattice and emission kernels use on this thread: "avx512", "avx2" or "portable".
pub(crate) fn backend() -> &'static str {
    if avx512() {
        "avx512"
    } else if avx2_fma() {
        "avx2"
    } else {
        "portable"
    }
}

/// True if the AVX-512 backend can run on this CPU (and the kernels' scalar code may use AVX2 and
/// FMA), and `HEADGESTURE_SIMD` allows it.
#[inline]
pub(crate) fn avx512() -> bool {
    #[cfg(test)]
    if forced() != 0 {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        cap() >= 2 && std::is_x86_feature_detected!("avx512f") && avx2_fma()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// True if the AVX2 + FMA backend can run on this CPU, and `HEADGESTURE_SIMD` allows it.
#[inline]
pub(crate) fn avx2_fma() -> bool {
    #[cfg(test)]
    if forced() >= 2 {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        cap() >= 1 && std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation of a backend on fixed inputs (the first W of eight lanes), as vectors.
    fn ops<V: F64v>() -> Vec<Vec<f64>> {
        let a = V::load(&[1.5, -2.0, 3e-151, 4.0, 7.0, -1e-160, 0.125, 9.5]);
        let b = V::load_f32(&[0.5, 2.0, -1.0, 8.0, -3.0, 6.0, 1e-3, -0.25]);
        let c = V::splat(0.25);
        let out = |v: V| {
            let mut x = vec![0.0; V::W];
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
            vec![a.sum(), a.hmax(), b.sum(), b.hmax()],
        ]
    }

    fn same_bits(got: &[Vec<f64>], want: &[Vec<f64>]) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g.len(), w.len());
            for (x, y) in g.iter().zip(w) {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        }
    }

    #[test]
    fn portable_backend_is_lane_arithmetic() {
        let r = ops::<Portable<4>>();
        assert_eq!(r[0], [2.0, 0.0, -1.0 + 3e-151, 12.0]);
        assert_eq!(r[3], [1.5, 2.0, 3e-151, 8.0]);
        assert_eq!(r[4], [1.5, 0.0, 0.0, 4.0]);
        assert_eq!(r[5], [8.0, 1.5, -2.0, 3e-151]);
        assert_eq!(r[6], [-2.0, 3e-151, 4.0, 0.5]);
        assert_eq!(r[8][1], 4.0);
        let r = ops::<Portable<8>>();
        assert_eq!(r[5], [-0.25, 1.5, -2.0, 3e-151, 4.0, 7.0, -1e-160, 0.125]);
        assert_eq!(r[6], [-2.0, 3e-151, 4.0, 7.0, -1e-160, 0.125, 9.5, 0.5]);
        assert_eq!(r[4], [1.5, 0.0, 0.0, 4.0, 7.0, 0.0, 0.125, 9.5]);
        assert_eq!(r[8][1], 9.5);
        assert_eq!(
            r[8][0],
            ((1.5 + -2.0) + (3e-151 + 4.0)) + ((7.0 + -1e-160) + (0.125 + 9.5))
        );
    }

    /// Two four-lane vectors are one eight-lane vector: the same lanes, the shifts across the halves,
    /// and the sum and maximum in the eight-lane pairwise order (which four-lane sums of the halves,
    /// added, would not give if the halves were reduced in another order).
    #[test]
    fn a_pair_of_four_lanes_is_eight_lanes() {
        same_bits(&ops::<Pair<Portable<4>>>(), &ops::<Portable<8>>());
        let r = ops::<Pair<Portable<4>>>();
        assert_eq!(r[5], [-0.25, 1.5, -2.0, 3e-151, 4.0, 7.0, -1e-160, 0.125]);
        assert_eq!(r[6], [-2.0, 3e-151, 4.0, 7.0, -1e-160, 0.125, 9.5, 0.5]);
        assert_eq!(r[8][1], 9.5);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_backends_match_portable() {
        if !avx2_fma() {
            eprintln!("skipped: this CPU has no AVX2+FMA");
            return;
        }
        #[target_feature(enable = "avx2,fma")]
        fn run() -> Vec<Vec<f64>> {
            ops::<Avx2>()
        }
        // SAFETY: the CPU supports AVX2 and FMA (checked above).
        same_bits(&unsafe { run() }, &ops::<Portable<4>>());
        #[target_feature(enable = "avx2,fma")]
        fn run_pair() -> Vec<Vec<f64>> {
            ops::<Pair<Avx2>>()
        }
        // SAFETY: as above.
        same_bits(&unsafe { run_pair() }, &ops::<Portable<8>>());
        if !avx512() {
            eprintln!("AVX-512 part skipped: this CPU has no AVX-512F");
            return;
        }
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn run512() -> Vec<Vec<f64>> {
            ops::<Avx512>()
        }
        // SAFETY: the CPU supports AVX-512F (checked above).
        same_bits(&unsafe { run512() }, &ops::<Portable<8>>());
    }
}
