//! The emission side of a parallel HMM, abstracted so that one engine (lattice, training, decoding,
//! fitness) serves both the Gaussian model Λ (§3.1) and the discrete multistream model Γ (§3.2).
//!
//! [`Emissions`] is sealed: its two implementations are [`GaussianEmissions`](super::GaussianEmissions)
//! (frames of `f64` features) and [`DiscreteEmissions`](super::DiscreteEmissions) (frames of `usize`
//! labels, one per stream).

use std::fmt::Debug;
use std::ops::Range;

use rand::RngCore;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::error::HmmError;

/// Emission densities of a parallel HMM: one distribution per emitting state. Sealed.
pub trait Emissions: private::EmissionModel {}

impl<T: private::EmissionModel> Emissions for T {}

pub(crate) mod private {
    use super::*;

    pub trait EmissionModel: Clone + Send + Sync + Debug + Serialize + DeserializeOwned {
        /// One value of a frame (`f64` feature or `usize` label).
        type Value: Copy + Send + Sync + Debug + 'static;
        /// A validated sequence in the engine's internal layout.
        type Prepared: Clone + Send + Sync;
        /// Sufficient statistics for the M-step.
        type Stats: Send;
        /// Name of the model kind in saved files.
        const KIND: &'static str;

        fn n_states(&self) -> usize;

        /// Validates one sequence (index `sequence`, for error messages) and converts it.
        fn prepare<F: AsRef<[Self::Value]>>(
            &self,
            sequence: usize,
            frames: &[F],
        ) -> Result<Self::Prepared, HmmError>;

        fn frames(p: &Self::Prepared) -> usize;

        /// Per-sequence precomputation for [`Self::log_densities`] (packed parameters, log tables).
        type Kernel: Send + Sync;

        fn kernel(&self, p: &Self::Prepared) -> Self::Kernel;

        /// Log emission scores of frames `rows` under every state, row-major into `out`
        /// (`rows.len()` × S), in single precision (relative error ~1e-7).
        fn log_densities(
            &self,
            kernel: &Self::Kernel,
            p: &Self::Prepared,
            rows: Range<usize>,
            out: &mut [f32],
        );

        fn new_stats(&self) -> Self::Stats;

        /// Adds posterior-weighted statistics of frames `rows` (γ: `rows.len()` × S, row-major).
        fn add_soft(
            &self,
            stats: &mut Self::Stats,
            p: &Self::Prepared,
            rows: Range<usize>,
            gamma: &[f64],
        );

        /// Adds hard statistics of frames `range` assigned to the given flat states.
        fn add_hard(
            &self,
            stats: &mut Self::Stats,
            p: &Self::Prepared,
            range: Range<usize>,
            states: &[u32],
        );

        fn merge_stats(into: &mut Self::Stats, from: Self::Stats);

        /// Re-estimates the states in `states` from the statistics (states without data keep their
        /// parameters). `hard`: the statistics are hard counts of the initialisation (discrete
        /// emissions then smooth with a pseudocount of at least 0.5, so that segmental k-means is not
        /// locked by zero probabilities).
        fn m_step(&mut self, stats: &Self::Stats, states: Range<usize>, hard: bool);

        /// Per-frame descriptor used to cluster segments at initialisation: T × `descriptor_dim()`.
        fn descriptors(&self, p: &Self::Prepared) -> Vec<f64>;

        fn descriptor_dim(&self) -> usize;

        /// Draws one frame from state `s`.
        fn sample_frame(&self, s: usize, rng: &mut dyn RngCore) -> Vec<Self::Value>;

        /// Checks invariants after loading from a file.
        fn validate(&self) -> Result<(), HmmError>;
    }
}
