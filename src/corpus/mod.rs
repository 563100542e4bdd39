//! Corpora (§5.1): the manifest describing one speaker's stories and where their head motion comes from,
//! importers converting angles measured elsewhere to the paper's convention (§2.1, eqs. 3–4), a builder for
//! folders laid out like `../shared/data/talking_heads`, and the synthetic speaker with planted ground truth.
//!
//! - [`manifest`]: `corpus.json` ([`Manifest`]), checked as a whole ([`check_manifest`], [`Corpus::load`]).
//! - [`import`]: angle CSV importers (project layout, talking_heads, OpenFace 2) and the project frame.
//! - [`talking_heads`]: `headgesture corpus from-talking-heads`.
//! - [`synthetic`]: `headgesture corpus synth`.
//! - [`probe`]: video facts from `ffprobe` for the checks.

pub mod import;
pub mod manifest;
pub mod probe;
pub mod synthetic;
pub mod talking_heads;

pub use import::{AngleFormat, ImportError, ImportedAngles, import_angles};
pub use manifest::{
    CheckOptions, CheckReport, Corpus, CorpusError, FORMAT_VERSION, Manifest, Motion, Problem,
    ProblemKind, Split, StereoCalibration, Story, TrackingRecord, check_manifest,
};
