//! The HMM engine of Stages I and II (§3.1, §3.2, Fig. 2, eqs. 10–19).
//!
//! - [`ParallelGaussianHmm`] — Λ of §3.1: M parallel left-to-right branches of N states, one diagonal
//!   Gaussian per state, non-emitting start/end states with the end looping back to the start, so a
//!   sequence is a concatenation of complete branch segments (eq. 11). Stage I fits one to the gesture
//!   features f^g and one to the prosody features f^p.
//! - [`iohmm::Iohmm`] — the IOHMM baseline of §5.3 that replaces Γgp for comparison.
//! - [`MultistreamDiscreteHmm`] — Γ of §3.2: the same topology with K discrete label streams sharing the
//!   state path, P(ℓ|s) = Π_i P(ℓ^i|s)^{κ_i} (eq. 18); [`MultistreamDiscreteHmm::split_stream`] gives the
//!   single-stream models Γg, Γp (same A and Π) used for synthesis (§4.1.3, eq. 19).
//!
//! Both are [`ParallelHmm`]s and share: Viterbi segmentation ([`ParallelHmm::decode`] → segments ε_l,
//! frame labels ℓ_t, state path), best-path segment scores log P(ε_l|λ_m)
//! ([`ParallelHmm::segment_log_likelihoods`]), the fitness measures α and β ([`ParallelHmm::fitness`],
//! eqs. 14–16; see [`model`] for the choices made), forward log-likelihoods, sampling (whole sequences, or
//! one branch for a given duration: [`ParallelHmm::sample_branch`]; d-step matrices and expected state
//! occupancies live on [`Topology`]), and JSON save/load with a `format_version`.
//!
//! Fitting is linfa style: `Params` → `check()` → `ValidParams` → `fit(&sequences, &ctl)`; a
//! model-order sweep over M returns α(M), β(M) and the models ([`HmmParams::sweep`]). Training is a
//! segment-clustering initialisation over seeded restarts followed by Baum–Welch ([`train`]); the
//! lattice recursions cost O(T·M·N) per pass plus O(T·M·N·D) for Gaussian densities and moments, and
//! never underflow (scaled passes with an exact log-space fallback). [`Trainer`] exposes single EM
//! iterations. Every error is a typed [`HmmError`]; nothing panics on user data.
//!
//! Precision: emission log-densities and exponentials are single precision (relative error ~1e-7 per
//! term), everything else — forward/backward variables, likelihood accumulation, M-step statistics — is
//! double precision; a log-likelihood agrees with a plain f64 log-space recursion to ~1e-8 relative.
//!
//! Sequences are slices of frames, each frame anything that is `AsRef<[f64]>` (features, e.g.
//! `Vec<[f64; 6]>` from `gesture::gesture_features`) or `AsRef<[usize]>` (labels, e.g. `[ℓ^g, ℓ^p]`).
//!
//! ```
//! use headgesture::hmm::{ParallelGaussianHmm, SequenceEnd};
//! use headgesture::progress::Control;
//!
//! // Two recurring 1-D patterns: a rise (1 → 7) and a dip (−1 → −7), five frames per state.
//! let rise = [1.0, 4.0, 7.0];
//! let dip = [-1.0, -4.0, -7.0];
//! let mut frames: Vec<[f64; 1]> = Vec::new();
//! for k in 0..40 {
//!     let pattern = if k % 3 == 0 { &dip } else { &rise };
//!     for (i, &level) in pattern.iter().enumerate() {
//!         for j in 0..5 {
//!             frames.push([level + 0.1 * ((k * 7 + i * 3 + j) % 5) as f64]);
//!         }
//!     }
//! }
//! let model = ParallelGaussianHmm::params(2, 3)
//!     .restarts(2)
//!     .seed(7)
//!     .fit(&[&frames], &Control::none())?;
//! let decoding = model.decode(&frames)?;
//! assert_eq!(decoding.segments.len(), 40);
//! let fit = model.fitness(&[&frames])?;
//! assert!(fit.beta > 0.0);
//! // Synthesis: a 20-frame pass through branch 0.
//! let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
//! let (states, values) = model.sample_branch(0, 20, SequenceEnd::Complete, &mut rng)?;
//! assert_eq!((states.len(), values.len()), (20, 20));
//! # Ok::<(), headgesture::hmm::HmmError>(())
//! ```

// `!(x > y)` is the NaN-rejecting comparison used throughout on purpose.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod discrete;
mod emission;
mod error;
mod gaussian;
pub mod iohmm;
mod kernels;
mod lattice;
pub mod model;
mod params;
pub mod reference;
mod simd;
mod sweep;
mod topology;
pub mod train;

pub use discrete::DiscreteEmissions;
pub use emission::Emissions;
pub use error::HmmError;
pub use gaussian::GaussianEmissions;
pub use model::{
    Decoding, FitReport, Fitness, MODEL_FORMAT_VERSION, ParallelHmm, Reseed, Sample, Trainer,
};
pub use params::{
    DiscreteHmmParams, DiscreteHmmValidParams, DiscreteSettings, GaussianHmmParams,
    GaussianHmmValidParams, GaussianSettings, HmmParams, HmmValidParams, ParamsKind,
};
pub use sweep::SweepPoint;
pub use topology::{DenseChain, MAX_STATES, Segment, SequenceEnd, StateRef, Topology};

/// The vector backend the HMM kernels run on this machine: "avx512", "avx2" or "portable" (the best
/// the CPU has, capped by `HEADGESTURE_SIMD=avx2|portable`). Every backend gives the same results bit
/// for bit; only the speed differs.
pub fn simd_backend() -> &'static str {
    simd::backend()
}

/// Λ of §3.1: parallel left-to-right HMM with diagonal-Gaussian emissions.
pub type ParallelGaussianHmm = ParallelHmm<GaussianEmissions>;

/// Γ of §3.2: parallel left-to-right HMM with discrete multistream emissions.
pub type MultistreamDiscreteHmm = ParallelHmm<DiscreteEmissions>;
