//! The one error type of the HMM engine: invalid hyper-parameters (one variant each, with a message that
//! says how to fix it), invalid data (naming the sequence and frame), numerical dead ends, model files.

use crate::fsutil::FileError;
use crate::progress::Cancelled;

/// Everything that can go wrong in `hmm`. No function of the module panics on user data.
#[derive(Debug, thiserror::Error)]
pub enum HmmError {
    // ---- hyper-parameters ----
    #[error("the model needs at least one branch (M = 0); set n_branches to 1 or more")]
    ZeroBranches,
    #[error("each branch needs at least one state (N = 0); set n_states to 1 or more")]
    ZeroStates,
    #[error(
        "the model has {states} states, more than the supported {max}; reduce n_branches × n_states"
    )]
    TooManyStates { states: usize, max: usize },
    #[error(
        "variance floor {0} must be finite and > 0 (a fraction of each dimension's global variance, e.g. 0.01)"
    )]
    InvalidVarianceFloor(f64),
    #[error(
        "transition floor {value} must be in [0, {max}) for {branches} branches; use a small value such as 1e-6"
    )]
    InvalidTransitionFloor {
        value: f64,
        max: f64,
        branches: usize,
    },
    #[error("convergence tolerance {0} must be finite and >= 0 (nats per frame, e.g. 1e-5)")]
    InvalidTolerance(f64),
    #[error("the iteration cap is 0; allow at least one Baum–Welch iteration")]
    ZeroIterations,
    #[error("the number of restarts is 0; use at least one seeded restart")]
    ZeroRestarts,
    #[error("emission pseudocount {0} must be finite and >= 0 (e.g. 1e-3)")]
    InvalidPseudocount(f64),
    #[error("the discrete model needs at least one stream; give the alphabet size of each stream")]
    ZeroStreams,
    #[error("stream {stream} has an empty alphabet; its alphabet size must be at least 1")]
    EmptyAlphabet { stream: usize },
    #[error("stream weights: {got} given for {expected} streams; give one weight κ per stream")]
    StreamWeightCount { expected: usize, got: usize },
    #[error("stream {stream} weight κ = {value} must be finite and > 0 (the paper uses 1)")]
    InvalidStreamWeight { stream: usize, value: f64 },
    #[error("the branch range {start}..={end} is empty or starts at 0; give e.g. 2..=10")]
    InvalidBranchRange { start: usize, end: usize },

    // ---- data ----
    #[error("no training sequences were given")]
    NoSequences,
    #[error("sequence {sequence} is empty")]
    EmptySequence { sequence: usize },
    #[error(
        "sequence {sequence} has {frames} frames but a branch has {needed} states: a complete segment needs \
         at least {needed} frames (drop or merge the sequence, or use fewer states)"
    )]
    SequenceTooShort {
        sequence: usize,
        frames: usize,
        needed: usize,
    },
    #[error(
        "sequence {sequence}, frame {frame}: feature {dim} is {value} (NaN or infinite); clean or interpolate it"
    )]
    NonFinite {
        sequence: usize,
        frame: usize,
        dim: usize,
        value: f64,
    },
    #[error("sequence {sequence}, frame {frame}: {got} values, expected {expected}")]
    DimensionMismatch {
        sequence: usize,
        frame: usize,
        expected: usize,
        got: usize,
    },
    #[error(
        "sequence {sequence}, frame {frame}: stream {stream} label {symbol} is outside the alphabet 0..{alphabet}"
    )]
    SymbolOutOfRange {
        sequence: usize,
        frame: usize,
        stream: usize,
        symbol: usize,
        alphabet: usize,
    },
    #[error("feature dimension 0: each frame needs at least one value")]
    ZeroDimension,

    // ---- model construction / use ----
    #[error("invalid model parameter: {0}")]
    InvalidModel(String),
    #[error("branch {branch} does not exist (the model has {branches} branches)")]
    BranchOutOfRange { branch: usize, branches: usize },
    #[error(
        "duration {duration} is shorter than the {states} states of a branch; a complete pass needs {states} frames"
    )]
    DurationTooShort { duration: usize, states: usize },
    #[error("segment {start}..{end} is empty or outside the sequence of {frames} frames")]
    InvalidSegment {
        start: usize,
        end: usize,
        frames: usize,
    },
    #[error(
        "this operation needs a single-stream model; the model has {streams} streams (split it first)"
    )]
    NotSingleStream { streams: usize },
    #[error("stream {stream} does not exist (the model has {streams} streams)")]
    StreamOutOfRange { stream: usize, streams: usize },
    #[error(
        "sequence {sequence}: no state path can explain frame {frame} (probability 0 under the model); \
         for discrete models raise the emission pseudocount"
    )]
    NoValidPath { sequence: usize, frame: usize },

    // ---- files ----
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{path}: not a valid model file: {message}")]
    ModelFormat { path: String, message: String },
    #[error(
        "{path}: model format_version {found} is not supported (this build reads version {supported})"
    )]
    UnsupportedFormatVersion {
        path: String,
        found: u64,
        supported: u32,
    },
    #[error("{path}: holds a {found} model, expected a {expected} model")]
    WrongModelKind {
        path: String,
        found: String,
        expected: String,
    },

    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

impl HmmError {
    /// The index of the sequence the error is about, when it is about one.
    pub fn sequence(&self) -> Option<usize> {
        match self {
            HmmError::EmptySequence { sequence }
            | HmmError::SequenceTooShort { sequence, .. }
            | HmmError::NonFinite { sequence, .. }
            | HmmError::DimensionMismatch { sequence, .. }
            | HmmError::SymbolOutOfRange { sequence, .. }
            | HmmError::NoValidPath { sequence, .. } => Some(*sequence),
            _ => None,
        }
    }
}
