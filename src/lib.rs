//! # headgesture
//!
//! Learns how one speaker's head moves with the prosody of their speech and animates a 3D head from new
//! speech: an implementation of Sargin, Yemez, Erzin & Tekalp, "Analysis of Head Gesture and Prosody
//! Patterns for Prosody-Driven Head-Gesture Animation", IEEE TPAMI 30(8), 2008.
//!
//! The **core** (everything not behind a feature) has no GUI, GPU or OpenCV types:
//! `cargo test --no-default-features` builds and tests it alone. See `ARCHITECTURE.md` for the layers.

// Numerical kernels index several arrays in step; range loops read better there.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod audio;
pub mod corpus;
pub mod export;
pub mod fsutil;
pub mod gesture;
pub mod hmm;
pub mod jsonpath;
pub mod mesh;
pub mod metrics;
pub mod progress;
pub mod prosody;
pub mod sampling;
pub mod signal;
pub mod synthesis;
pub mod time;
pub mod video;

#[cfg(feature = "vision")]
pub mod vision;

#[cfg(feature = "gui")]
pub mod render;

#[cfg(feature = "gui")]
pub mod app;
